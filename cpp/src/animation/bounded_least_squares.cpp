#include "blendcore/animation/bounded_least_squares.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "blendcore/errors.hpp"
#include "animation/principal_pivoting_exchange.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {
namespace {

/// The free set F of `bounds` into ws.free and the solution of Q_FF z_F = c_F − Q_FU 1 (the
/// unknowns held at 0 drop out, those at 1 move to the right-hand side) into ws.solution (|F|).
/// A pivot below 1e-14 of its diagonal entry is a singular block that rounding made positive:
/// NumericalError.
void solve_on_free_set(const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::VectorXd>& c,
                       const std::vector<BoxBound>& bounds, BoxQpWorkspace& ws, bool reuse_leading = false) {
  const Index k = c.size();
  ws.free.clear();
  for (Index i = 0; i < k; ++i) {
    if (bounds[i] == BoxBound::Free) ws.free.push_back(i);
  }
  const Index f = static_cast<Index>(ws.free.size());
  if (f == 0) return;
  ws.rhs.resize(f);
  for (Index a = 0; a < f; ++a) ws.rhs(a) = c(ws.free[a]);
  for (Index j = 0; j < k; ++j) {
    if (bounds[j] != BoxBound::Upper) continue;
    for (Index a = 0; a < f; ++a) ws.rhs(a) -= Q(ws.free[a], j);
  }
  const bool leading = reuse_leading && ws.factored_free.size() > ws.free.size() &&
                       std::equal(ws.free.begin(), ws.free.end(), ws.factored_free.begin()) &&
                       std::all_of(ws.factored_free.begin() + static_cast<std::ptrdiff_t>(f),
                                   ws.factored_free.end(), [k](Index i) { return i >= k; });
  if (leading) {  // the factor's leading f by f block is the Cholesky factor of this free block
    const auto L = ws.factor.matrixLLT().topLeftCorner(f, f);
    ws.solution = L.triangularView<Eigen::Lower>().solve(ws.rhs);
    L.transpose().triangularView<Eigen::Upper>().solveInPlace(ws.solution);
    return;
  }
  ws.free_block.resize(f, f);
  for (Index b = 0; b < f; ++b) {
    const Index j = ws.free[b];
    for (Index a = b; a < f; ++a) ws.free_block(a, b) = Q(ws.free[a], j);
  }
  ws.factored_free = ws.free;
  ws.factor.compute(ws.free_block);  // reads the lower triangle only
  bool singular = ws.factor.info() != Eigen::Success;
  for (Index a = 0; a < f && !singular; ++a) {
    const double pivot = ws.factor.matrixLLT()(a, a);
    singular = !(pivot * pivot > 1e-14 * ws.free_block(a, a));
  }
  if (singular) {
    throw NumericalError("bounded least squares: a block of the normal matrix is not positive "
                         "definite (the targets' marker displacements are linearly dependent; "
                         "a temporal weight > 0 makes it definite)");
  }
  ws.solution = ws.factor.solve(ws.rhs);
}

/// Q_FF z_F = c_F − Q_FU 1 on the free set of `bounds`, z held at 0 / 1 elsewhere: `z` (k).
void solve_free_block(const Eigen::Ref<const Eigen::MatrixXd>& Q, const Eigen::Ref<const Eigen::VectorXd>& c,
                      const std::vector<BoxBound>& bounds, BoxQpWorkspace& ws, Eigen::VectorXd& z,
                      bool reuse_leading = false) {
  const Index k = c.size();
  solve_on_free_set(Q, c, bounds, ws, reuse_leading);
  for (Index i = 0; i < k; ++i) z(i) = bounds[i] == BoxBound::Upper ? 1.0 : 0.0;
  for (size_t a = 0; a < ws.free.size(); ++a) z(ws.free[a]) = ws.solution(static_cast<Index>(a));
}

}  // namespace

int solve_unit_box_qp(const Eigen::Ref<const Eigen::MatrixXd>& Q,
                      const Eigen::Ref<const Eigen::VectorXd>& c, Eigen::VectorXd& w,
                      std::vector<BoxBound>& bounds, BoxQpWorkspace& ws, Index bounded) {
  const Index k = c.size();
  if (bounded < 0 || bounded > k) bounded = k;
  for (Index i = bounded; i < k; ++i) bounds[i] = BoxBound::Free;
  bool reuse_leading = ws.leading_block_of_last;  // the first free-block solve only
  ws.leading_block_of_last = false;
  const double gradient_tolerance =
      1e-12 * (1.0 + c.cwiseAbs().maxCoeff() + Q.diagonal().cwiseAbs().maxCoeff());
  // Fast path: block principal pivoting (Júdice & Pires 1994; Kim & Park 2011 for NNLS). From the
  // warm start's partition, solve the free block; every unknown that breaks its condition
  // (a free one outside [0, 1], a held one whose gradient points into the box) changes sides at
  // once; when that does not lower the count of such unknowns three times running, only the
  // one of largest index changes (Murty's rule, which ends). One factorization per step and,
  // frame to frame, two or three steps, however many weights near 0 come and go. It ends at
  // the partition whose free-block solve satisfies every condition: the minimizer.
  {
    std::vector<BoxBound> partition = bounds;
    Eigen::VectorXd& z = ws.gradient;
    z.resize(k);
    PrincipalPivotingExchange exchange(k);
    std::vector<Index> wrong;
    for (int step = 1; step <= 50; ++step) {
      solve_free_block(Q, c, partition, ws, z, reuse_leading);
      reuse_leading = false;
      wrong.clear();
      for (Index i = 0; i < bounded; ++i) {
        if (partition[i] == BoxBound::Free) {
          if (z(i) < 0.0 || z(i) > 1.0) wrong.push_back(i);
        } else {
          const double g = Q.col(i).dot(z) - c(i);
          if ((partition[i] == BoxBound::Lower ? -g : g) > gradient_tolerance) wrong.push_back(i);
        }
      }
      if (wrong.empty()) {
        w = z;
        bounds = partition;
        return step;
      }
      const auto flip = [&](Index i) {
        if (partition[i] != BoxBound::Free) partition[i] = BoxBound::Free;
        else partition[i] = z(i) < 0.0 ? BoxBound::Lower : BoxBound::Upper;
      };
      exchange.exchange(wrong, flip);
    }
    // did not settle (it may only in degenerate cases): the primal active set below, which ends
  }
  // A start that breaks the contract is made to keep it (held unknowns exactly at their bound,
  // free ones inside the box), so one stale entry cannot make the iterate infeasible.
  for (Index i = 0; i < bounded; ++i) {
    if (bounds[i] == BoxBound::Lower) w(i) = 0.0;
    else if (bounds[i] == BoxBound::Upper) w(i) = 1.0;
    else w(i) = std::min(1.0, std::max(0.0, w(i)));
  }
  // A bound unknown is freed only when its gradient pushes inward by more than this: rounding
  // of the gradient at the optimum must not free it again and again.
  const double tolerance = gradient_tolerance;
  const int max_steps = static_cast<int>(20 * k + 100);
  for (int step = 1; step <= max_steps; ++step) {
    solve_on_free_set(Q, c, bounds, ws);
    const Index f = static_cast<Index>(ws.free.size());
    // Does the free block's solution leave the box? Then step towards it up to the first bound.
    double alpha = 1.0;
    Index blocking = -1;
    BoxBound blocking_bound = BoxBound::Free;
    for (Index a = 0; a < f; ++a) {
      if (ws.free[a] >= bounded) continue;
      const double z = ws.solution(a), now = w(ws.free[a]);
      if (z < 0.0) {
        const double t = now / (now - z);
        if (t < alpha) alpha = t, blocking = a, blocking_bound = BoxBound::Lower;
      } else if (z > 1.0) {
        const double t = (1.0 - now) / (z - now);
        if (t < alpha) alpha = t, blocking = a, blocking_bound = BoxBound::Upper;
      }
    }
    if (blocking >= 0) {
      for (Index a = 0; a < f; ++a) {
        const Index i = ws.free[a];
        w(i) += alpha * (ws.solution(a) - w(i));
        if (i < bounded) w(i) = std::min(1.0, std::max(0.0, w(i)));
      }
      const Index i = ws.free[blocking];
      bounds[i] = blocking_bound;
      w(i) = blocking_bound == BoxBound::Upper ? 1.0 : 0.0;
      continue;
    }
    for (Index a = 0; a < f; ++a) w(ws.free[a]) = ws.solution(a);
    // KKT: at a held unknown the gradient Q w − c must point out of the box (≥ 0 at 0, ≤ 0 at
    // 1). Free every one that wants in (the next free-block solve still lowers the objective, so
    // the steps still end; freeing them together takes fewer steps than one at a time, which
    // matters from frame to frame, where a few weights near 0 come and go); none: w is the
    // minimizer.
    bool released = false;
    for (Index i = 0; i < bounded; ++i) {
      if (bounds[i] == BoxBound::Free) continue;
      const double g = Q.col(i).dot(w) - c(i);
      const double inward = bounds[i] == BoxBound::Lower ? -g : g;
      if (inward > tolerance) bounds[i] = BoxBound::Free, released = true;
    }
    if (!released) return step;
  }
  throw NumericalError("bounded least squares: the active-set steps did not end after " +
                       std::to_string(max_steps) + " steps");
}

Eigen::VectorXd bounded_least_squares(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                      const Eigen::Ref<const Eigen::VectorXd>& b, double ridge) {
  if (A.cols() < 1 || A.rows() < 1) {
    throw std::invalid_argument("A must have shape (rows, k) with rows, k >= 1, got " +
                                shape_string(A.rows(), A.cols()));
  }
  if (b.size() != A.rows()) {
    throw std::invalid_argument("b must have " + std::to_string(A.rows()) +
                                " entries (A's rows), got " + std::to_string(b.size()));
  }
  if (!A.allFinite()) throw std::invalid_argument("A has a non-finite entry");
  if (!b.allFinite()) throw std::invalid_argument("b has a non-finite entry");
  if (!(ridge >= 0.0) || !std::isfinite(ridge)) {
    throw std::invalid_argument("ridge must be finite and >= 0, got " + std::to_string(ridge));
  }
  Eigen::MatrixXd Q = A.transpose() * A;
  Q.diagonal().array() += ridge;
  const Eigen::VectorXd c = A.transpose() * b;
  Eigen::VectorXd w = Eigen::VectorXd::Zero(A.cols());
  std::vector<BoxBound> bounds(static_cast<size_t>(A.cols()), BoxBound::Lower);
  BoxQpWorkspace workspace;
  solve_unit_box_qp(Q, c, w, bounds, workspace);
  return w;
}

}  // namespace blendcore
