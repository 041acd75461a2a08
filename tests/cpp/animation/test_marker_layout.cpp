// Tests of animation/marker_layout.hpp: the proposed layout's markers are distinct, off the
// boundary, anchored where the rig does not move and denser where it does; deterministic.
#include <gtest/gtest.h>

#include <algorithm>
#include <blendcore/animation/marker_layout.hpp>
#include <blendcore/geometry/boundary_loops.hpp>
#include <cmath>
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
}

}  // namespace
}  // namespace blendcore
