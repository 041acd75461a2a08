#include "blendcore/cholesky_solver.hpp"

#include <Eigen/SparseCholesky>
#include <stdexcept>
#include <string>

#include "blendcore/errors.hpp"
#include "blendcore/validation.hpp"

namespace blendcore {

struct CholeskySolver::Impl {
  Eigen::SimplicialLDLT<SparseMatrix> factor;
};

CholeskySolver::CholeskySolver(const SparseMatrix& A) {
  if (A.rows() != A.cols() || A.rows() == 0) {
    throw std::invalid_argument("A must be a non-empty square matrix, got shape " +
                                shape_string(A.rows(), A.cols()));
  }
  auto impl = std::make_unique<Impl>();
  impl->factor.compute(A);
  if (impl->factor.info() != Eigen::Success) {
    throw NumericalError("blendcore: the LDLT factorization failed (matrix not positive "
                         "definite or not finite)");
  }
  // LDLT "succeeds" on indefinite matrices; a positive-definite one has a positive diagonal.
  const Eigen::VectorXd& d = impl->factor.vectorD();
  if (!d.allFinite() || (d.array() <= 0.0).any()) {
    throw NumericalError("blendcore: the matrix to factorize is not positive definite");
  }
  impl_ = std::move(impl);
}

CholeskySolver::~CholeskySolver() = default;
CholeskySolver::CholeskySolver(CholeskySolver&&) noexcept = default;
CholeskySolver& CholeskySolver::operator=(CholeskySolver&&) noexcept = default;

Eigen::MatrixXd CholeskySolver::solve(const Eigen::MatrixXd& B) const {
  if (B.rows() != size()) {
    throw std::invalid_argument("B must have " + std::to_string(size()) + " rows, got shape " +
                                shape_string(B.rows(), B.cols()));
  }
  Eigen::MatrixXd X = impl_->factor.solve(B);
  if (!X.allFinite()) {
    throw NumericalError("blendcore: the sparse solve produced non-finite values");
  }
  return X;
}

Index CholeskySolver::size() const { return impl_->factor.rows(); }

Index CholeskySolver::factor_nonzeros() const {
  return impl_->factor.matrixL().nestedExpression().nonZeros();
}

}  // namespace blendcore
