// blendcore/cholesky_solver.hpp — factor a sparse symmetric positive-definite matrix once,
// solve against it many times.
//
// The one place blendcore factorizes: the structure-aware solver (I + λK) and the baselines'
// normal equations all go through it, so every speed-up of the solve serves all of them.
// The factorization (Eigen's SimplicialLDLT with AMD ordering) is hidden behind a pimpl so
// no Eigen solver type appears in a public header. Immutable after construction: solve() is
// const and safe to call from several threads at once.
#pragma once

#include <memory>

#include "blendcore/types.hpp"

namespace blendcore {

class CholeskySolver {
 public:
  /// Factorizes the n by n SPD matrix A (only its lower triangle is read). Throws
  /// std::invalid_argument if A is not square and NumericalError if the factorization fails
  /// (A not positive definite, or not finite).
  explicit CholeskySolver(const SparseMatrix& A);
  ~CholeskySolver();
  CholeskySolver(CholeskySolver&&) noexcept;
  CholeskySolver& operator=(CholeskySolver&&) noexcept;
  CholeskySolver(const CholeskySolver&) = delete;
  CholeskySolver& operator=(const CholeskySolver&) = delete;

  /// X = A⁻¹ B for an n by c right-hand side (the columns are independent). Throws
  /// std::invalid_argument if B has the wrong row count and NumericalError if the result
  /// is not finite.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;

  /// n.
  Index size() const;
  /// Non-zeros of the factor L (strictly lower part): the work of one back-substitution.
  Index factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
