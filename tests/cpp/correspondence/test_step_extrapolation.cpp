// Tests of the extrapolation along aligned ICP steps (cpp/src/correspondence/step_extrapolation.hpp,
// private) and of the deformation graph's extend_last_step, which applies it.
#include <gtest/gtest.h>

#include <blendcore/correspondence/deformation_graph.hpp>
#include <cmath>

#include "correspondence/step_extrapolation.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

Vertices some_step(Index rows) {
  Vertices s(rows, 3);
  for (Index i = 0; i < rows; ++i) s.row(i) << 0.3 + 0.01 * static_cast<double>(i), -0.2, 0.1 * std::sin(static_cast<double>(i));
  return s;
}

TEST(StepExtrapolation, AGeometricSeriesIsSummed) {
  // Steps s, ρ s, ρ² s …: the rest of the series is ρ / (1 − ρ) times the last step.
  detail::StepExtrapolation e(0.9, 100.0);
  const Vertices s = some_step(7);
  EXPECT_EQ(e.factor(s), 0.0);  // no history yet
  for (double rho : {0.5, 0.8, 0.9}) {
    e.reset();
    EXPECT_EQ(e.factor(s), 0.0);
    EXPECT_NEAR(e.factor(rho * s), rho / (1.0 - rho), 1e-12);
    EXPECT_NEAR(e.factor(rho * rho * s), rho / (1.0 - rho), 1e-12);
  }
}

TEST(StepExtrapolation, StopsOnATurnAGrowingStepAndAtTheCap) {
  const Vertices s = some_step(7);
  detail::StepExtrapolation capped(0.9, 2.0);
  capped.factor(s);
  EXPECT_EQ(capped.factor(0.95 * s), 2.0);  // 19, capped
  detail::StepExtrapolation e(0.9, 100.0);
  e.factor(s);
  EXPECT_EQ(e.factor(-0.5 * s), 0.0);  // an overshoot: the step turns back
  e.factor(s);
  EXPECT_EQ(e.factor(1.5 * s), 0.0);   // growing: not a converging series
  Vertices turned = s;
  turned.col(0).swap(turned.col(1));    // about 90° away
  e.factor(s);
  EXPECT_EQ(e.factor(0.5 * turned), 0.0);
  e.factor(s);
  EXPECT_EQ(e.factor(Vertices::Zero(7, 3)), 0.0);  // settled
  detail::StepExtrapolation never(0.9, 0.0);
  never.factor(s);
  EXPECT_EQ(never.factor(0.5 * s), 0.0);
}

TEST(DeformationGraph, ExtendLastStepMovesThePositionsAlongTheirStep) {
  // The deformed positions are linear in the nodes' affine maps: extending the maps' last
  // step by a factor moves every vertex by that factor times its own last step.
  const test_meshes::Mesh m = test_meshes::grid(12, 12, 2.0, 2.0);
  DeformationGraphSolver solver(build_deformation_graph(m.V, m.F, 20), m.V);
  solver.extend_last_step(3.0);  // no step yet: nothing happens
  EXPECT_LT((solver.deformed() - m.V).cwiseAbs().maxCoeff(), 1e-12);
  Vertices targets = m.V;
  for (Index i = 0; i < targets.rows(); ++i) targets(i, 2) += 0.2 * m.V(i, 0) * m.V(i, 0) + 0.1 * m.V(i, 1);
  const std::vector<double> weights(static_cast<size_t>(m.V.rows()), 1.0);
  solver.step(targets, weights, 1.0, 0.01, {}, Vertices(0, 3), 0.0);
  const Vertices before = m.V;
  const Vertices after = solver.deformed();
  ASSERT_GT((after - before).cwiseAbs().maxCoeff(), 1e-3);
  solver.extend_last_step(1.5);
  EXPECT_LT((solver.deformed() - (after + 1.5 * (after - before))).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
}  // namespace blendcore
