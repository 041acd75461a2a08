#include "blendcore/animation/symmetric_smoothing.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <string>

#include "animation/principal_pivoting_exchange.hpp"
#include "blendcore/errors.hpp"

namespace blendcore {
namespace {

constexpr double kGradientTolerance = 1e-10;
/// A pivot of L_t below this share of its diagonal entry of S_t (squared) is a singular block
/// that rounding made positive (as in bounded_least_squares.cpp).
constexpr double kPivotFloor = 1e-14;

double holding_value(BoxBound b) { return b == BoxBound::Upper ? 1.0 : 0.0; }

/// z = the solution of H_FF z_F = c_F − H_FU z_U on `partition`, z held at 0 / 1 elsewhere
/// (ws.solution, k by N), by the block-tridiagonal Cholesky factorization of H_FF. Frame t's
/// factor depends only on the free sets of frames 0 … t, so a step keeps the factors (and
/// couplings) of the frames before the first whose free set changed, and the forward
/// substitution of those before the first whose partition changed, less one (a neighbour held
/// at 1 enters the right-hand side): the same arithmetic as a fresh factorization, done once.
void solve_free_chain(const std::vector<const Eigen::MatrixXd*>& G, const Eigen::Ref<const Eigen::MatrixXd>& c,
                      double lambda, const std::vector<BoxBound>& partition, SmoothingWorkspace& ws) {
  const Index k = c.rows(), N = c.cols();
  const bool fresh = static_cast<Index>(ws.free.size()) != N || ws.solved.size() != partition.size();
  if (fresh) {
    ws.free.assign(static_cast<size_t>(N), {});
    ws.factor.assign(static_cast<size_t>(N), Eigen::MatrixXd(k, k));
    ws.coupling.assign(static_cast<size_t>(N), Eigen::MatrixXd(k, k));
    ws.forward.assign(static_cast<size_t>(N), Eigen::VectorXd(k));
  }
  ws.solution.resize(k, N);
  const auto bound = [&](Index t, Index i) { return partition[static_cast<size_t>(t * k + i)]; };
  Index first_free_change = N, first_change = N;
  std::vector<Index> F;
  for (Index t = 0; t < N; ++t) {
    F.clear();
    bool changed = fresh;
    for (Index i = 0; i < k; ++i) {
      if (bound(t, i) == BoxBound::Free) F.push_back(i);
      ws.solution(i, t) = holding_value(bound(t, i));
      changed = changed || bound(t, i) != ws.solved[static_cast<size_t>(t * k + i)];
    }
    if (changed && first_change == N) first_change = t;
    if ((fresh || F != ws.free[static_cast<size_t>(t)]) && first_free_change == N) first_free_change = t;
    ws.free[static_cast<size_t>(t)] = F;
  }
  ws.solved = partition;
  const Index from = std::min(first_free_change, std::max<Index>(0, first_change - 1));
  for (Index t = from; t < N; ++t) {
    const std::vector<Index>& Ft = ws.free[static_cast<size_t>(t)];
    const Index f = static_cast<Index>(Ft.size());
    const Eigen::MatrixXd& Gt = *G[static_cast<size_t>(t)];
    const bool refactor = t >= first_free_change;
    auto S = ws.factor[static_cast<size_t>(t)].topLeftCorner(f, f);
    auto r = ws.forward[static_cast<size_t>(t)].head(f);
    if (refactor) {
      const double degree = static_cast<double>((t > 0) + (t + 1 < N));
      for (Index b = 0; b < f; ++b) {
        for (Index a = b; a < f; ++a) S(a, b) = Gt(std::max(Ft[a], Ft[b]), std::min(Ft[a], Ft[b]));
        S(b, b) += lambda * degree;
      }
    }
    // the right-hand side: c_F minus the held unknowns' share (G_t's held-at-1 columns, and the
    // −λ coupling with a neighbour's unknown held at 1)
    for (Index a = 0; a < f; ++a) {
      const Index i = Ft[a];
      double v = c(i, t);
      for (Index j = 0; j < k; ++j) {
        if (bound(t, j) == BoxBound::Upper) v -= Gt(std::max(i, j), std::min(i, j));
      }
      if (t > 0 && bound(t - 1, i) == BoxBound::Upper) v += lambda;
      if (t + 1 < N && bound(t + 1, i) == BoxBound::Upper) v += lambda;
      r(a) = v;
    }
    // X_t = L_{t−1}⁻¹ B_tᵀ, B_t (f_t by f_{t−1}) = −λ where both frames have unknown i free
    const Index p = t > 0 ? static_cast<Index>(ws.free[static_cast<size_t>(t - 1)].size()) : 0;
    auto X = ws.coupling[static_cast<size_t>(t)].topLeftCorner(p, f);
    if (p > 0 && f > 0 && lambda != 0.0) {
      if (refactor) {
        const std::vector<Index>& P = ws.free[static_cast<size_t>(t - 1)];
        X.setZero();
        for (Index a = 0, b = 0; a < f && b < p;) {  // both lists are sorted
          if (Ft[a] == P[b]) X(b++, a++) = -lambda;
          else if (Ft[a] < P[b]) ++a;
          else ++b;
        }
        ws.factor[static_cast<size_t>(t - 1)].topLeftCorner(p, p).triangularView<Eigen::Lower>().solveInPlace(X);
        S.selfadjointView<Eigen::Lower>().rankUpdate(X.transpose(), -1.0);
      }
      r.noalias() -= X.transpose() * ws.forward[static_cast<size_t>(t - 1)].head(p);
    }
    if (f == 0) continue;
    if (refactor) {
      Eigen::VectorXd& diagonal = ws.diagonal;
      diagonal = S.diagonal();
      Eigen::Ref<Eigen::MatrixXd> block(S);
      Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(block);  // in place: S becomes L_t
      bool singular = llt.info() != Eigen::Success;
      for (Index a = 0; a < f && !singular; ++a) singular = !(S(a, a) * S(a, a) > kPivotFloor * diagonal(a));
      if (singular) {
        ws.solved.clear();  // the factors are not valid
        throw NumericalError("symmetric smoothing: a block of the take's normal matrix is not positive definite "
                             "(frame " + std::to_string(t) + " of the chunk; the targets' marker displacements "
                             "are linearly dependent there and the temporal weight is 0)");
      }
    }
    S.triangularView<Eigen::Lower>().solveInPlace(r);  // y_t
  }
  // backward: L_tᵀ x_t = y_t − X_{t+1} x_{t+1}
  Eigen::VectorXd& x = ws.backward;
  Index next = 0;  // the free count of frame t + 1
  for (Index t = N - 1; t >= 0; --t) {
    const std::vector<Index>& Ft = ws.free[static_cast<size_t>(t)];
    const Index f = static_cast<Index>(Ft.size());
    if (f == 0) {
      next = 0;
      continue;
    }
    Eigen::VectorXd& y = ws.step;
    y = ws.forward[static_cast<size_t>(t)].head(f);
    if (t + 1 < N && next > 0 && lambda != 0.0) {
      y.noalias() -= ws.coupling[static_cast<size_t>(t + 1)].topLeftCorner(f, next) * x.head(next);
    }
    ws.factor[static_cast<size_t>(t)].topLeftCorner(f, f).triangularView<Eigen::Lower>().transpose().solveInPlace(y);
    x.resize(k);
    x.head(f) = y;
    for (Index a = 0; a < f; ++a) ws.solution(Ft[a], t) = y(a);
    next = f;
  }
}

}  // namespace

SmoothingReport solve_smoothing_qp(const std::vector<const Eigen::MatrixXd*>& G,
                                   const Eigen::Ref<const Eigen::MatrixXd>& c, double lambda,
                                   Eigen::MatrixXd& w, std::vector<BoxBound>& bounds,
                                   SmoothingWorkspace& ws) {
  const Index k = c.rows(), N = c.cols();
  SmoothingReport report;
  double largest_c = c.size() > 0 ? c.cwiseAbs().maxCoeff() : 0.0, largest_h = 0.0;
  for (Index t = 0; t < N; ++t) largest_h = std::max(largest_h, G[static_cast<size_t>(t)]->diagonal().cwiseAbs().maxCoeff());
  largest_h += 2.0 * lambda;
  report.tolerance = kGradientTolerance * (1.0 + largest_c + largest_h);
  ws.solved.clear();  // the factors left from another problem are not this one's
  std::vector<BoxBound>& partition = ws.partition;
  partition = bounds;
  PrincipalPivotingExchange exchange(k * N);
  std::vector<Index> wrong;
  const long max_steps = 50 + 20 * static_cast<long>(k) * static_cast<long>(N);
  for (long step = 1; step <= max_steps; ++step) {
    solve_free_chain(G, c, lambda, partition, ws);
    const Eigen::MatrixXd& z = ws.solution;
    // the gradient H z − c, frame by frame
    ws.gradient.noalias() = -c;
    for (Index t = 0; t < N; ++t) {
      ws.gradient.col(t).noalias() += G[static_cast<size_t>(t)]->selfadjointView<Eigen::Lower>() * z.col(t);
      if (lambda == 0.0) continue;
      if (t > 0) ws.gradient.col(t) += lambda * (z.col(t) - z.col(t - 1));
      if (t + 1 < N) ws.gradient.col(t) += lambda * (z.col(t) - z.col(t + 1));
    }
    wrong.clear();
    double violation = 0.0;
    for (Index t = 0; t < N; ++t) {
      for (Index i = 0; i < k; ++i) {
        const BoxBound b = partition[static_cast<size_t>(t * k + i)];
        if (b == BoxBound::Free) {
          if (z(i, t) < 0.0 || z(i, t) > 1.0) wrong.push_back(t * k + i);
        } else {
          const double g = ws.gradient(i, t);
          const double inward = b == BoxBound::Lower ? -g : g;
          if (inward > report.tolerance) wrong.push_back(t * k + i);
          else violation = std::max(violation, inward);
        }
      }
    }
    if (wrong.empty()) {
      w = z;
      bounds = partition;
      report.steps = static_cast<int>(step);
      report.kkt_violation = std::max(0.0, violation);
      return report;
    }
    const auto flip = [&](Index u) {
      BoxBound& b = partition[static_cast<size_t>(u)];
      if (b != BoxBound::Free) b = BoxBound::Free;
      else b = z(u % k, u / k) < 0.0 ? BoxBound::Lower : BoxBound::Upper;
    };
    exchange.exchange(wrong, flip);
  }
  throw NumericalError("symmetric smoothing: the block-principal-pivoting steps did not end after " +
                       std::to_string(max_steps) + " steps");
}

}  // namespace blendcore
