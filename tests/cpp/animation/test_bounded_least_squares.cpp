// Tests of animation/bounded_least_squares.hpp: the active-set box QP against a brute-force
// search over every working set, warm starts, the checked entry point's errors.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <blendcore/animation/bounded_least_squares.hpp>
#include <blendcore/errors.hpp>
#include <random>

#include "expect_invalid.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

/// The minimizer of ½wᵀQw − cᵀw over [0,1]^k by trying all 3^k assignments (free / 0 / 1):
/// each free block solved exactly, the best feasible point kept. An independent reference.
Eigen::VectorXd brute_force(const Eigen::MatrixXd& Q, const Eigen::VectorXd& c) {
  const int k = static_cast<int>(c.size());
  int total = 1;
  for (int i = 0; i < k; ++i) total *= 3;
  double best = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best_w;
  for (int code = 0; code < total; ++code) {
    std::vector<int> state(k), free;
    for (int i = 0, x = code; i < k; ++i, x /= 3) state[i] = x % 3;
    Eigen::VectorXd w = Eigen::VectorXd::Zero(k);
    for (int i = 0; i < k; ++i) {
      if (state[i] == 2) w(i) = 1.0;
      if (state[i] == 0) free.push_back(i);
    }
    if (!free.empty()) {
      const int f = static_cast<int>(free.size());
      Eigen::MatrixXd QF(f, f);
      Eigen::VectorXd rhs(f);
      for (int a = 0; a < f; ++a) {
        rhs(a) = c(free[a]);
        for (int j = 0; j < k; ++j) if (state[j] == 2) rhs(a) -= Q(free[a], j);
        for (int b = 0; b < f; ++b) QF(a, b) = Q(free[a], free[b]);
      }
      const Eigen::VectorXd z = QF.ldlt().solve(rhs);
      bool feasible = true;
      for (int a = 0; a < f; ++a) feasible &= z(a) >= 0.0 && z(a) <= 1.0;
      if (!feasible) continue;
      for (int a = 0; a < f; ++a) w(free[a]) = z(a);
    }
    const double value = 0.5 * w.dot(Q * w) - c.dot(w);
    if (value < best) best = value, best_w = w;
  }
  return best_w;
}

TEST(BoundedLeastSquares, MatchesBruteForceOverEveryWorkingSet) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  int at_lower = 0, at_upper = 0, inside = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const int k = 6, rows = 15;
    Eigen::MatrixXd A(rows, k);
    Eigen::VectorXd b(rows);
    for (int i = 0; i < A.size(); ++i) A.data()[i] = normal(rng);
    // b from weights in [−1, 2] plus noise: solutions at both bounds and inside
    Eigen::VectorXd w0(k);
    for (int i = 0; i < k; ++i) w0(i) = 0.5 + 1.5 * std::tanh(normal(rng));
    b = A * w0;
    for (int i = 0; i < rows; ++i) b(i) += 0.3 * normal(rng);
    const Eigen::VectorXd w = bounded_least_squares(A, b);
    const Eigen::VectorXd expected = brute_force(A.transpose() * A, A.transpose() * b);
    EXPECT_LT((w - expected).cwiseAbs().maxCoeff(), 1e-10) << "trial " << trial;
    for (int i = 0; i < k; ++i) {
      at_lower += w(i) == 0.0;
      at_upper += w(i) == 1.0;
      inside += w(i) > 0.0 && w(i) < 1.0;
    }
  }
  // the trials exercise both bounds and the interior
  EXPECT_GT(at_lower, 20);
  EXPECT_GT(at_upper, 20);
  EXPECT_GT(inside, 20);
}

TEST(BoundedLeastSquares, InteriorSolutionIsTheNormalEquations) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.1, 0.9);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd A(30, 8);
  for (int i = 0; i < A.size(); ++i) A.data()[i] = normal(rng);
  Eigen::VectorXd truth(8);
  for (int i = 0; i < 8; ++i) truth(i) = unit(rng);
  const Eigen::VectorXd w = bounded_least_squares(A, A * truth);
  EXPECT_LT((w - truth).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(BoundedLeastSquares, AnyWarmStartEndsAtTheSameBits) {
  std::mt19937 rng(11);
  std::normal_distribution<double> normal;
  const int k = 12;
  Eigen::MatrixXd A(40, k);
  Eigen::VectorXd b(40);
  for (int i = 0; i < A.size(); ++i) A.data()[i] = normal(rng);
  for (int i = 0; i < 40; ++i) b(i) = 2.0 * normal(rng);
  const Eigen::MatrixXd Q = A.transpose() * A;
  const Eigen::VectorXd c = A.transpose() * b;
  Eigen::VectorXd reference = Eigen::VectorXd::Zero(k);
  std::vector<BoxBound> bounds(k, BoxBound::Lower);
  BoxQpWorkspace workspace;
  solve_unit_box_qp(Q, c, reference, bounds, workspace);
  std::uniform_int_distribution<int> pick(0, 2);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd w(k);
    std::vector<BoxBound> start(k);
    for (int i = 0; i < k; ++i) {
      start[i] = static_cast<BoxBound>(pick(rng));
      w(i) = unit(rng);
    }
    solve_unit_box_qp(Q, c, w, start, workspace);
    EXPECT_EQ(w, reference) << "trial " << trial;  // bit for bit: the last free-block solve
    EXPECT_EQ(start, bounds);
  }
}

TEST(BoundedLeastSquares, TheLeadingBlockOfTheLastFactorServesTheWeightsAlone) {
  // A joint problem (k bounded unknowns, 3 unbounded after them), then the bounded ones alone
  // with the joint matrix's leading block and another right-hand side: told so, the solve takes
  // the joint factor's leading block, and agrees with a fresh workspace to rounding.
  std::mt19937 rng(19);
  std::normal_distribution<double> normal;
  const int k = 8, extra = 3;
  int reused_agree = 0;
  for (int trial = 0; trial < 30; ++trial) {
    Eigen::MatrixXd A(40, k + extra);
    for (int i = 0; i < A.size(); ++i) A.data()[i] = normal(rng);
    const Eigen::MatrixXd J = A.transpose() * A;
    Eigen::VectorXd b(40);
    for (int i = 0; i < 40; ++i) b(i) = 1.5 * normal(rng);
    Eigen::VectorXd z = Eigen::VectorXd::Zero(k + extra);
    std::vector<BoxBound> joint(k + extra, BoxBound::Lower);
    BoxQpWorkspace workspace;
    solve_unit_box_qp(J, A.transpose() * b, z, joint, workspace, k);
    // the weights alone, a slightly moved right-hand side (as after the head's step)
    const Eigen::MatrixXd Q = J.topLeftCorner(k, k);
    Eigen::VectorXd c = A.leftCols(k).transpose() * b;
    for (int i = 0; i < k; ++i) c(i) += 0.01 * normal(rng);
    Eigen::VectorXd w = z.head(k), fresh_w = z.head(k);
    std::vector<BoxBound> bounds(joint.begin(), joint.begin() + k), fresh_bounds = bounds;
    workspace.leading_block_of_last = true;
    solve_unit_box_qp(Q, c, w, bounds, workspace);
    EXPECT_FALSE(workspace.leading_block_of_last);  // cleared by the solve
    BoxQpWorkspace fresh;
    solve_unit_box_qp(Q, c, fresh_w, fresh_bounds, fresh);
    EXPECT_EQ(bounds, fresh_bounds) << "trial " << trial;
    EXPECT_LT((w - fresh_w).cwiseAbs().maxCoeff(), 1e-12) << "trial " << trial;
    EXPECT_LT((w - brute_force(Q, c)).cwiseAbs().maxCoeff(), 1e-10) << "trial " << trial;
    reused_agree += bounds == std::vector<BoxBound>(joint.begin(), joint.begin() + k);
  }
  EXPECT_GT(reused_agree, 10);  // most trials took the reused factor's path (same free set)
}

TEST(BoundedLeastSquares, DependentColumnsAreANumericalError) {
  Eigen::MatrixXd A(5, 2);
  A.col(0) << 1, 2, 3, 4, 5;
  A.col(1) = A.col(0);
  const Eigen::VectorXd b = 0.5 * A.col(0);
  // both columns want in from w = 0, so both are freed: a singular block, reported, not a
  // made-up answer
  EXPECT_THROW(bounded_least_squares(A, b), NumericalError);
  const Eigen::MatrixXd Q = A.transpose() * A;
  const Eigen::VectorXd c = A.transpose() * b;
  Eigen::VectorXd start = Eigen::VectorXd::Constant(2, 0.5);
  std::vector<BoxBound> bounds(2, BoxBound::Free);
  BoxQpWorkspace workspace;
  EXPECT_THROW(solve_unit_box_qp(Q, c, start, bounds, workspace), NumericalError);
  // with one of them held at 0 the other alone fits b exactly
  start = Eigen::VectorXd::Zero(2);
  bounds = {BoxBound::Free, BoxBound::Lower};
  Eigen::MatrixXd Q1 = Q;
  Q1(1, 1) += 1e-3;  // the second column slightly dearer: it stays held
  solve_unit_box_qp(Q1, c, start, bounds, workspace);
  EXPECT_NEAR(start(0), 0.5, 1e-12);
  EXPECT_EQ(start(1), 0.0);
  // a ridge makes it definite: the two equal columns share the weight
  const Eigen::VectorXd shared = bounded_least_squares(A, b, 1e-9);
  EXPECT_NEAR(shared(0), 0.25, 1e-6);
  EXPECT_NEAR(shared(1), 0.25, 1e-6);
}

TEST(BoundedLeastSquares, BadInputNamesTheArgument) {
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, 2);
  expect_invalid([&] { bounded_least_squares(A, Eigen::VectorXd::Zero(2)); }, "b must have 3 entries");
  expect_invalid([&] { bounded_least_squares(Eigen::MatrixXd(3, 0), Eigen::VectorXd::Zero(3)); }, "A must have shape");
  Eigen::MatrixXd bad = A;
  bad(1, 1) = std::nan("");
  expect_invalid([&] { bounded_least_squares(bad, Eigen::VectorXd::Zero(3)); }, "A has a non-finite");
  expect_invalid([&] { bounded_least_squares(A, Eigen::VectorXd::Zero(3), -1.0); }, "ridge must be");
}

}  // namespace
}  // namespace blendcore
