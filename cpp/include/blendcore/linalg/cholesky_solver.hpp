// blendcore/linalg/cholesky_solver.hpp — factor a sparse symmetric positive-definite matrix once,
// solve against it many times.
//
// The one place blendcore factorizes: the structure-aware solver (I + λK) and the baselines'
// normal equations all go through it, so every speed-up of the solve serves all of them.
// The factorization (Eigen's SimplicialLDLT with an AMD or METIS ordering, fill_ordering.hpp)
// is hidden behind a pimpl so no Eigen solver type appears in a public header. Immutable
// after construction: every solve is const and safe to call from several threads at once.
//
// Two solve paths over the same factor:
//   * solve() / solve_rows() — the fast path: right-hand sides are cut into row-major panels
//     of up to 12 columns, each solved in one forward and one backward pass over L
//     (triangular_solve.hpp), panels spread over std::threads; a single panel is itself
//     split over threads along the elimination tree (subtree_schedule.hpp), bit for bit;
//   * solve_reference() — Eigen's own SimplicialLDLT::solve, one column at a time: the
//     correctness reference every fast path is tested against (equal to ~1e-15 relative;
//     only the order of floating-point rounding differs).
#pragma once

#include <memory>

#include "blendcore/linalg/fill_ordering.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

namespace detail {
class Team;
}

class CholeskySolver {
 public:
  /// Factorizes the n by n SPD matrix A (only its lower triangle is read) with the given
  /// fill-reducing ordering (fill_ordering.hpp; automatic: AMD, or METIS from kMetisMinRows
  /// rows). Throws std::invalid_argument if A is not square (or METIS is asked for in a build
  /// without it) and NumericalError if the factorization fails (A not positive definite, or
  /// not finite).
  explicit CholeskySolver(const SparseMatrix& A,
                          FillOrdering ordering = FillOrdering::automatic);
  /// The same with a fill-reducing ordering computed beforehand (e.g. by fill_ordering on a
  /// thread of its own while A is assembled): row i of A becomes row ordering[i] of the
  /// factor. Throws std::invalid_argument if ordering is not a permutation of 0 … n−1.
  CholeskySolver(const SparseMatrix& A, const Eigen::VectorXi& ordering);
  /// The same, taking A over: it is released as soon as its permuted upper triangle exists,
  /// before the factor is allocated (lower peak memory on large meshes); A is left empty
  /// even if the factorization then throws.
  CholeskySolver(SparseMatrix&& A, const Eigen::VectorXi& ordering);
  /// The AMD ordering of a symmetric sparsity pattern (both triangles and the diagonal
  /// present; values are ignored): fill_ordering(pattern, FillOrdering::amd).
  static Eigen::VectorXi amd_ordering(const SparseMatrix& pattern);
  ~CholeskySolver();
  CholeskySolver(CholeskySolver&&) noexcept;
  CholeskySolver& operator=(CholeskySolver&&) noexcept;
  CholeskySolver(const CholeskySolver&) = delete;
  CholeskySolver& operator=(const CholeskySolver&) = delete;

  /// X = A⁻¹ B for an n by c right-hand side (the columns are independent). Throws
  /// std::invalid_argument if B has the wrong row count and NumericalError if the result
  /// is not finite.
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B) const;
  /// The same with an explicit thread count (0: all hardware threads, 1: the calling thread).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& B, int threads) const;
  /// X = A⁻¹ B for a row-major n by c block (e.g. Vertices), returned row-major; same checks.
  RowMatrixXd solve_rows(const Eigen::Ref<const RowMatrixXd>& B, int threads = 0) const;
  /// The reference path: Eigen's SimplicialLDLT::solve, column by column. Same checks.
  Eigen::MatrixXd solve_reference(const Eigen::MatrixXd& B) const;

  /// Low level, for callers that assemble right-hand sides themselves (the transfer's fast
  /// path): the fill-reducing ordering, row i of A is row permutation()[i] of the factor.
  const Eigen::VectorXi& permutation() const;
  /// Low level: solves in place for X, n by width row-major (leading dimension width), whose
  /// row permutation()[i] holds row i of the right-hand side; on return that row holds row i
  /// of the solution. No checks; runs on the calling thread.
  void solve_permuted(double* X, Index width) const;
  /// The same on `threads` threads (0: all hardware threads), split along the elimination
  /// tree: disjoint subtrees of the factor are solved at the same time, the columns above
  /// them by row blocks. The result is bit for bit that of the one-thread call.
  void solve_permuted(double* X, Index width, int threads) const;
  /// Internal: the same as one step of a team of threads that every member calls (see
  /// cpp/src/utilities/parallel.hpp), so a caller can put its own phases around it in one team. Call
  /// prepare_split_solve first (outside the team): it builds what the split needs, which may
  /// allocate and so throw; nothing in here throws.
  void solve_permuted(double* X, Index width, detail::Team& team) const;
  /// Builds (once) how a solve splits over threads; true if splitting pays for `threads`
  /// threads (0: all hardware threads), i.e. n ≥ kSplitMinRows, the elimination tree has
  /// independent subtrees to give out, and the machine is not already busy (its 1-minute
  /// load average below its hardware thread count: a team whose member the scheduler parks
  /// stalls at its barriers). The result is bit for bit the same either way.
  bool prepare_split_solve(int threads) const;
  /// Below this size one panel's solve is not split (thread start and barriers cost what the
  /// split saves: measured on the 9,409-vertex face region; the 26,719-vertex head gains).
  static constexpr Index kSplitMinRows = 16000;

  /// n.
  Index size() const;
  /// Non-zeros of the factor L (strictly lower part): the work of one back-substitution.
  Index factor_nonzeros() const;

 private:
  void factorize(const SparseMatrix& A, const Eigen::VectorXi& ordering, SparseMatrix* release);
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
