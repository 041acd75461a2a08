#include "blendcore/cholesky_solver.hpp"

#include <Eigen/SparseCholesky>
#include <algorithm>
#include <stdexcept>
#include <string>
#include <vector>

#include "blendcore/errors.hpp"
#include "blendcore/validation.hpp"
#include "parallel.hpp"
#include "triangular_solve.hpp"

namespace blendcore {

struct CholeskySolver::Impl {
  Eigen::SimplicialLDLT<SparseMatrix> factor;
  /// Row i of A is row permutation[i] of the factor (identity when Eigen did not permute).
  Eigen::VectorXi permutation;
  /// 1 / d_j, computed as Eigen's solve does (D⁻¹ applied as a product).
  Eigen::VectorXd inv_diag;
  /// L's arrays, viewed in place (no copy of the factor is kept).
  detail::LdltFactorView view;
};

namespace {

/// Widest panel the fast path forms: 24 doubles per row are three AVX-512 registers.
constexpr Index kMaxPanel = 24;

/// Splits c columns into panels: widest first, then the widths that have a kernel.
std::vector<std::pair<Index, Index>> panels(Index c) {
  static constexpr Index widths[] = {24, 16, 12, 8, 6, 4, 3, 2, 1};
  std::vector<std::pair<Index, Index>> out;  // (first column, width)
  Index start = 0;
  while (start < c) {
    const Index left = c - start;
    Index w = 1;
    for (Index candidate : widths) {
      if (candidate <= left && candidate <= kMaxPanel) { w = candidate; break; }
    }
    out.emplace_back(start, w);
    start += w;
  }
  return out;
}

}  // namespace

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
  const Index n = A.rows();
  impl->permutation.resize(n);
  if (impl->factor.permutationP().size() == n) {
    impl->permutation = impl->factor.permutationP().indices();
  } else {
    for (Index i = 0; i < n; ++i) impl->permutation[i] = static_cast<int>(i);
  }
  impl->inv_diag = d.cwiseInverse();
  const SparseMatrix& L = impl->factor.matrixL().nestedExpression();
  impl->view.n = n;
  impl->view.outer = L.outerIndexPtr();
  impl->view.inner = L.innerIndexPtr();
  impl->view.values = L.valuePtr();
  impl->view.inv_diag = impl->inv_diag.data();
  impl_ = std::move(impl);
}

CholeskySolver::~CholeskySolver() = default;
CholeskySolver::CholeskySolver(CholeskySolver&&) noexcept = default;
CholeskySolver& CholeskySolver::operator=(CholeskySolver&&) noexcept = default;

namespace {

void check_rows(Index expected, Index rows, Index cols) {
  if (rows != expected) {
    throw std::invalid_argument("B must have " + std::to_string(expected) +
                                " rows, got shape " + shape_string(rows, cols));
  }
}

template <typename Result>
void check_finite(const Result& X) {
  if (!X.allFinite()) {
    throw NumericalError("blendcore: the sparse solve produced non-finite values");
  }
}

}  // namespace

Eigen::MatrixXd CholeskySolver::solve(const Eigen::MatrixXd& B) const { return solve(B, 0); }

Eigen::MatrixXd CholeskySolver::solve(const Eigen::MatrixXd& B, int threads) const {
  check_rows(size(), B.rows(), B.cols());
  const Index n = size();
  const int* perm = impl_->permutation.data();
  const auto parts = panels(B.cols());
  Eigen::MatrixXd X(n, B.cols());
  const int workers = detail::resolve_thread_count(threads);
  std::vector<std::vector<double>> buffers(static_cast<size_t>(
      std::max<Index>(1, std::min<Index>(workers, static_cast<Index>(parts.size())))));
  detail::parallel_tasks(static_cast<Index>(parts.size()), workers, [&](Index t, int worker) {
    const auto [first, w] = parts[static_cast<size_t>(t)];
    std::vector<double>& panel = buffers[static_cast<size_t>(worker)];
    panel.resize(static_cast<size_t>(n * w));
    for (Index c = 0; c < w; ++c) {
      const double* b = B.col(first + c).data();
      for (Index i = 0; i < n; ++i) panel[static_cast<size_t>(perm[i] * w + c)] = b[i];
    }
    detail::ldlt_solve_block(impl_->view, panel.data(), w);
    for (Index c = 0; c < w; ++c) {
      double* x = X.col(first + c).data();
      for (Index i = 0; i < n; ++i) x[i] = panel[static_cast<size_t>(perm[i] * w + c)];
    }
  });
  check_finite(X);
  return X;
}

RowMatrixXd CholeskySolver::solve_rows(const Eigen::Ref<const RowMatrixXd>& B,
                                       int threads) const {
  check_rows(size(), B.rows(), B.cols());
  const Index n = size();
  const int* perm = impl_->permutation.data();
  const auto parts = panels(B.cols());
  RowMatrixXd X(n, B.cols());
  const int workers = detail::resolve_thread_count(threads);
  std::vector<std::vector<double>> buffers(static_cast<size_t>(
      std::max<Index>(1, std::min<Index>(workers, static_cast<Index>(parts.size())))));
  detail::parallel_tasks(static_cast<Index>(parts.size()), workers, [&](Index t, int worker) {
    const auto [first, w] = parts[static_cast<size_t>(t)];
    std::vector<double>& panel = buffers[static_cast<size_t>(worker)];
    panel.resize(static_cast<size_t>(n * w));
    for (Index i = 0; i < n; ++i) {
      double* row = panel.data() + perm[i] * w;
      for (Index c = 0; c < w; ++c) row[c] = B(i, first + c);
    }
    detail::ldlt_solve_block(impl_->view, panel.data(), w);
    for (Index i = 0; i < n; ++i) {
      const double* row = panel.data() + perm[i] * w;
      for (Index c = 0; c < w; ++c) X(i, first + c) = row[c];
    }
  });
  check_finite(X);
  return X;
}

Eigen::MatrixXd CholeskySolver::solve_reference(const Eigen::MatrixXd& B) const {
  check_rows(size(), B.rows(), B.cols());
  Eigen::MatrixXd X = impl_->factor.solve(B);
  check_finite(X);
  return X;
}

const Eigen::VectorXi& CholeskySolver::permutation() const { return impl_->permutation; }

void CholeskySolver::solve_permuted(double* X, Index width) const {
  detail::ldlt_solve_block(impl_->view, X, width);
}

Index CholeskySolver::size() const { return impl_->factor.rows(); }

Index CholeskySolver::factor_nonzeros() const {
  return impl_->factor.matrixL().nestedExpression().nonZeros();
}

}  // namespace blendcore
