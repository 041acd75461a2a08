#include "blendcore/linalg/cholesky_solver.hpp"

#include <Eigen/OrderingMethods>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <atomic>
#include <mutex>
#include <stdexcept>
#include <string>
#include <vector>

#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"
#include "utilities/parallel.hpp"
#include "linalg/subtree_schedule.hpp"
#include "linalg/triangular_solve.hpp"

namespace blendcore {

/// Eigen's SimplicialLDLT on a matrix that is already permuted, given as its upper
/// triangle. SimplicialLDLT::compute would run its ordering step even with NaturalOrdering<int>
/// (Eigen 3.4 tests for NaturalOrdering<Index>): a full symmetric copy and another copy of the
/// triangle, the latter alive while L is allocated. The protected preordered steps skip both.
class PreorderedLDLT
    : public Eigen::SimplicialLDLT<SparseMatrix, Eigen::Upper, Eigen::NaturalOrdering<int>> {
 public:
  void compute_preordered(const SparseMatrix& upper) {
    analyzePattern_preordered(upper, true);
    factorize_preordered<true>(upper);
  }
};

struct CholeskySolver::Impl {
  /// LDLᵀ of P A Pᵀ (no permutation inside Eigen).
  PreorderedLDLT factor;
  Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P, Pinv;
  /// Row i of A is row permutation[i] of the factor (identity when Eigen did not permute).
  Eigen::VectorXi permutation;
  /// 1 / d_j, computed as Eigen's solve does (D⁻¹ applied as a product).
  Eigen::VectorXd inv_diag;
  /// L's arrays, viewed in place (no copy of the factor is kept).
  detail::LdltFactorView view;
  /// How one panel's solve splits over threads, built for the machine's thread count on
  /// first use (most solvers never need it: batches are split by panels), hence mutable
  /// behind a once_flag. Teams of any size run it. Always built before a team starts, so
  /// nothing inside a team can throw.
  mutable std::once_flag schedule_once;
  mutable detail::SubtreeSchedule schedule;

  const detail::SubtreeSchedule& subtree_schedule() const {
    std::call_once(schedule_once, [&] {
      schedule = detail::build_subtree_schedule(view, detail::resolve_thread_count(0));
    });
    return schedule;
  }

  /// True if a panel is worth splitting over `threads` threads: the factor is big enough,
  /// its tree has independent subtrees, and the machine's cores are not already taken.
  bool split_pays(int threads) const {
    return threads > 1 && view.n >= kSplitMinRows && !detail::machine_is_busy() &&
           subtree_schedule().useful();
  }

  /// One panel on `threads` threads split along the elimination tree, or on this thread
  /// when that does not pay: bit for bit the same either way.
  void solve_split(double* X, Index width, int threads) const {
    if (!split_pays(threads)) {
      detail::ldlt_solve_block(view, X, width);
      return;
    }
    const detail::SubtreeSchedule& s = subtree_schedule();
    const int team_size = static_cast<int>(
        std::min<Index>(threads, std::max<Index>(s.tasks(), s.row_blocks)));
    detail::run_team(team_size, [&](detail::Team& team) {
      detail::split_solve(view, s, X, width, team);
    });
  }
};

namespace {

/// Widest panel the fast path forms: measured fastest on the head (0.21 ms per column at 12,
/// 0.23 at 24, 0.28 at 6).
constexpr Index kMaxPanel = 12;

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

Eigen::VectorXi CholeskySolver::amd_ordering(const SparseMatrix& pattern) {
  return fill_ordering(pattern, FillOrdering::amd);
}

namespace {

Eigen::VectorXi ordering_of_lower(const SparseMatrix& A, FillOrdering ordering) {
  if (A.rows() != A.cols() || A.rows() == 0) {
    throw std::invalid_argument("A must be a non-empty square matrix, got shape " +
                                shape_string(A.rows(), A.cols()));
  }
  SparseMatrix C;
  C = A.selfadjointView<Eigen::Lower>();
  return fill_ordering(C, ordering);
}

}  // namespace

CholeskySolver::CholeskySolver(const SparseMatrix& A, FillOrdering ordering)
    : CholeskySolver(A, ordering_of_lower(A, ordering)) {}

CholeskySolver::CholeskySolver(const SparseMatrix& A, const Eigen::VectorXi& ordering) {
  factorize(A, ordering, nullptr);
}

CholeskySolver::CholeskySolver(SparseMatrix&& A, const Eigen::VectorXi& ordering) {
  factorize(A, ordering, &A);
}

void CholeskySolver::factorize(const SparseMatrix& A, const Eigen::VectorXi& ordering,
                               SparseMatrix* release) {
  if (A.rows() != A.cols() || A.rows() == 0) {
    throw std::invalid_argument("A must be a non-empty square matrix, got shape " +
                                shape_string(A.rows(), A.cols()));
  }
  const Index n = A.rows();
  if (ordering.size() != n) {
    throw std::invalid_argument("ordering must have " + std::to_string(n) + " entries, got " +
                                std::to_string(ordering.size()));
  }
  std::vector<char> seen(static_cast<size_t>(n), 0);
  for (Index i = 0; i < n; ++i) {
    const int p = ordering[i];
    if (p < 0 || p >= n || seen[static_cast<size_t>(p)]) {
      throw std::invalid_argument("ordering must be a permutation of 0 … " +
                                  std::to_string(n - 1));
    }
    seen[static_cast<size_t>(p)] = 1;
  }
  auto impl = std::make_unique<Impl>();
  impl->P.indices() = ordering;
  impl->Pinv = impl->P.inverse();
  {
    SparseMatrix permuted(n, n);
    permuted.selfadjointView<Eigen::Upper>() = A.selfadjointView<Eigen::Lower>().twistedBy(impl->P);
    if (release != nullptr) *release = SparseMatrix();  // A is not needed any more
    impl->factor.compute_preordered(permuted);
  }
  if (impl->factor.info() != Eigen::Success) {
    throw NumericalError("blendcore: the LDLT factorization failed (matrix not positive "
                         "definite or not finite)");
  }
  // LDLT "succeeds" on indefinite matrices; a positive-definite one has a positive diagonal.
  const Eigen::VectorXd& d = impl->factor.vectorD();
  if (!d.allFinite() || (d.array() <= 0.0).any()) {
    throw NumericalError("blendcore: the matrix to factorize is not positive definite");
  }
  impl->permutation = ordering;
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

// X = A⁻¹ B panel by panel, in the factor's order: gather(panel, first, w) copies columns
// first … first+w−1 of B into a row-major panel (row perm[i] holds row i), the panel is solved
// in place, scatter(panel, first, w) copies it back. One loop for both the column-major
// (solve) and the row-major (solve_rows) entry points; panels run on their own threads.
template <typename Impl, typename Gather, typename Scatter>
void solve_in_panels(const Impl& impl, Index n, Index columns, int threads, Gather&& gather,
                     Scatter&& scatter) {
  const auto parts = panels(columns);
  const int workers = detail::resolve_thread_count(threads);
  if (parts.size() == 1 && impl.split_pays(workers)) {  // one panel: split the solve itself
    std::vector<double> panel(static_cast<size_t>(n * columns));
    gather(panel.data(), 0, columns);
    impl.solve_split(panel.data(), columns, workers);
    scatter(panel.data(), 0, columns);
    return;
  }
  std::vector<std::vector<double>> buffers(static_cast<size_t>(
      std::max<Index>(1, std::min<Index>(workers, static_cast<Index>(parts.size())))));
  detail::parallel_tasks(static_cast<Index>(parts.size()), workers, [&](Index t, int worker) {
    const auto [first, w] = parts[static_cast<size_t>(t)];
    std::vector<double>& panel = buffers[static_cast<size_t>(worker)];
    panel.resize(static_cast<size_t>(n * w));
    gather(panel.data(), first, w);
    detail::ldlt_solve_block(impl.view, panel.data(), w);
    scatter(panel.data(), first, w);
  });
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
  Eigen::MatrixXd X(n, B.cols());
  solve_in_panels(
      *impl_, n, B.cols(), threads,
      [&](double* panel, Index first, Index w) {
        for (Index c = 0; c < w; ++c) {
          const double* b = B.col(first + c).data();
          for (Index i = 0; i < n; ++i) panel[perm[i] * w + c] = b[i];
        }
      },
      [&](const double* panel, Index first, Index w) {
        for (Index c = 0; c < w; ++c) {
          double* x = X.col(first + c).data();
          for (Index i = 0; i < n; ++i) x[i] = panel[perm[i] * w + c];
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
  RowMatrixXd X(n, B.cols());
  solve_in_panels(
      *impl_, n, B.cols(), threads,
      [&](double* panel, Index first, Index w) {
        for (Index i = 0; i < n; ++i) {
          double* row = panel + perm[i] * w;
          for (Index c = 0; c < w; ++c) row[c] = B(i, first + c);
        }
      },
      [&](const double* panel, Index first, Index w) {
        for (Index i = 0; i < n; ++i) {
          const double* row = panel + perm[i] * w;
          for (Index c = 0; c < w; ++c) X(i, first + c) = row[c];
        }
      });
  check_finite(X);
  return X;
}

Eigen::MatrixXd CholeskySolver::solve_reference(const Eigen::MatrixXd& B) const {
  check_rows(size(), B.rows(), B.cols());
  // Eigen's SimplicialLDLT::solve with its ordering: x = Pᵀ (L D Lᵀ)⁻¹ P b, column by column.
  const Eigen::MatrixXd PB = impl_->P * B;
  Eigen::MatrixXd X = impl_->Pinv * impl_->factor.solve(PB);
  check_finite(X);
  return X;
}

const Eigen::VectorXi& CholeskySolver::permutation() const { return impl_->permutation; }

void CholeskySolver::solve_permuted(double* X, Index width) const {
  detail::ldlt_solve_block(impl_->view, X, width);
}

void CholeskySolver::solve_permuted(double* X, Index width, int threads) const {
  impl_->solve_split(X, width, detail::resolve_thread_count(threads));
}

bool CholeskySolver::prepare_split_solve(int threads) const {
  return impl_->split_pays(detail::resolve_thread_count(threads));
}

void CholeskySolver::solve_permuted(double* X, Index width, detail::Team& team) const {
  if (team.size() > 1 && impl_->split_pays(team.size())) {
    detail::split_solve(impl_->view, impl_->subtree_schedule(), X, width, team);
  } else {
    team.single([&] { detail::ldlt_solve_block(impl_->view, X, width); });
  }
}

Index CholeskySolver::size() const { return impl_->factor.rows(); }

Index CholeskySolver::factor_nonzeros() const {
  return impl_->factor.matrixL().nestedExpression().nonZeros();
}

}  // namespace blendcore
