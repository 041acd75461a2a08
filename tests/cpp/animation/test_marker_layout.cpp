// Tests of animation/marker_layout.hpp: the proposed layout's markers are distinct, off the
// boundary, anchored where the rig does not move and on what moves; each moving marker is the
// best design choice (checked by brute force) and keeps the spacing; deterministic.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <algorithm>
#include <blendcore/animation/marker_layout.hpp>
#include <blendcore/geometry/boundary_loops.hpp>
#include <cmath>
#include <limits>
#include <set>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

/// A 20 by 20 grid (10 by 10 units) with two targets that move only its right half (x > 5).
struct Rig {
  test_meshes::Mesh mesh = test_meshes::grid(20, 20, 10.0, 10.0, 0.3);
  Vertices targets;
  Rig() {
    const Index n = mesh.V.rows();
    targets.resize(2 * n, 3);
    for (Index j = 0; j < 2; ++j) {
      for (Index v = 0; v < n; ++v) {
        const double x = mesh.V(v, 0), y = mesh.V(v, 1);
        const double amount = x > 5.0 ? (x - 5.0) * (j == 0 ? 0.2 : 0.1 * std::sin(y)) : 0.0;
        targets.row(j * n + v) = mesh.V.row(v) + Eigen::RowVector3d(0, 0, amount);
      }
    }
  }
};

TEST(MarkerLayout, StableAnchorsStillAndMovingMarkersWhereTheMotionIs) {
  const Rig rig;
  const std::vector<int> layout = propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 30);
  ASSERT_EQ(layout.size(), 30u);
  EXPECT_EQ(std::set<int>(layout.begin(), layout.end()).size(), 30u);
  std::set<int> boundary;
  for (const auto& loop : boundary_loops(rig.mesh.F, rig.mesh.V.rows())) boundary.insert(loop.begin(), loop.end());
  for (int v : layout) EXPECT_EQ(boundary.count(v), 0u) << "marker on the boundary: " << v;
  // the first max(4, 30/6) = 5 are the stable ones: where nothing moves (x ≤ 5)
  for (int i = 0; i < 5; ++i) EXPECT_LE(rig.mesh.V(layout[i], 0), 5.0 + 1e-12);
  // the moving ones are on the moving half
  int moving_half = 0;
  for (size_t i = 5; i < layout.size(); ++i) moving_half += rig.mesh.V(layout[i], 0) > 5.0;
  EXPECT_EQ(moving_half, 25);
  // deterministic
  EXPECT_EQ(layout, propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 30));
}

TEST(MarkerLayout, EachMovingMarkerIsTheBestDesignChoiceAndKeepsTheSpacing) {
  // Brute force on the grid: after the stable markers, each marker must be the candidate (off
  // the boundary, `spacing` from the markers so far) that most lowers trace((AᵀA/σ² + I/v)⁻¹),
  // computed here with a dense inverse per candidate instead of the layout's Woodbury update.
  const Rig rig;
  const Index n = rig.mesh.V.rows();
  MarkerLayoutOptions options;
  options.noise = 0.05;
  options.spacing = 1.1;
  const int count = 14;
  const std::vector<int> layout = propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, count, options);
  std::set<int> boundary;
  for (const auto& loop : boundary_loops(rig.mesh.F, n)) boundary.insert(loop.begin(), loop.end());
  const auto rows = [&](int v) {
    Eigen::MatrixXd g(3, 2);
    for (Index j = 0; j < 2; ++j) g.col(j) = (rig.targets.row(j * n + v) - rig.mesh.V.row(v)).transpose() / options.noise;
    return g;
  };
  const int stable = 5;  // max(4, 14 / 6)
  Eigen::MatrixXd precision = Eigen::MatrixXd::Identity(2, 2) / kPriorWeightVariance;
  for (int i = 0; i < stable; ++i) precision += rows(layout[i]).transpose() * rows(layout[i]);
  for (int i = stable; i < count; ++i) {
    double best = -1.0;
    int at = -1;
    for (Index v = 0; v < n; ++v) {
      if (boundary.count(static_cast<int>(v))) continue;
      double nearest = std::numeric_limits<double>::infinity();
      for (int c = 0; c < i; ++c) nearest = std::min(nearest, (rig.mesh.V.row(v) - rig.mesh.V.row(layout[c])).norm());
      if (nearest < options.spacing) continue;
      const Eigen::MatrixXd g = rows(static_cast<int>(v));
      const double gain = precision.inverse().trace() - (precision + g.transpose() * g).inverse().trace();
      if (gain > best + 1e-12 * std::abs(best)) best = gain, at = static_cast<int>(v);
    }
    ASSERT_EQ(layout[i], at) << "marker " << i;
    precision += rows(at).transpose() * rows(at);
    for (int c = stable; c < i; ++c) EXPECT_GE((rig.mesh.V.row(layout[i]) - rig.mesh.V.row(layout[c])).norm(), options.spacing);
  }
}

TEST(MarkerLayout, BadInputNamesTheArgument) {
  const Rig rig;
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 4); }, "count must be at least 5");
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 100000); }, "count = 100000 is more than");
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, Vertices(0, 3), 0, 10); }, "a rig without targets");
  Faces F = rig.mesh.F;
  F(3, 1) = 100000;
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, F, rig.targets, 2, 10); }, "faces");
  Vertices still(2 * rig.mesh.V.rows(), 3);
  still << rig.mesh.V, rig.mesh.V;
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, still, 2, 10); }, "no target moves");
  MarkerLayoutOptions options;
  options.noise = 0.0;
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 10, options); }, "noise must be a finite length > 0");
  options = {};
  options.spacing = -1.0;
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 10, options); }, "spacing must be a finite length >= 0");
  options.spacing = 4.0;  // the grid is 10 by 10: 30 markers do not fit 4 apart
  expect_invalid([&] { propose_marker_layout(rig.mesh.V, rig.mesh.F, rig.targets, 2, 30, options); }, "markers fit 4 apart (spacing)");
}

}  // namespace
}  // namespace blendcore
