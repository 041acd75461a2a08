// Tests of parts/surface_binding.hpp: points on the skin move exactly as the skin under them, a
// rigid motion of the skin moves bound points rigidly (offsets turned with it), a lash card grown
// from one edge of a sheet follows that edge and not the nearer other sheet, and the errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/parts/surface_binding.hpp>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

Vertices moved_rigidly(const Vertices& V, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Vertices out(V.rows(), 3);
  for (Index i = 0; i < V.rows(); ++i) out.row(i) = (R * V.row(i).transpose() + t).transpose();
  return out;
}

TEST(SurfaceBinding, PointsOnTheSkinMoveAsTheSkinUnderThem) {
  const test_meshes::Mesh skin = test_meshes::grid(8, 8, 4.0, 4.0, 0.3);
  // points on the surface: barycentric mixes of triangle corners
  Vertices points(3, 3);
  points.row(0) = (skin.V.row(skin.F(5, 0)) + skin.V.row(skin.F(5, 1)) + skin.V.row(skin.F(5, 2))) / 3.0;
  points.row(1) = 0.7 * skin.V.row(skin.F(40, 0)) + 0.3 * skin.V.row(skin.F(40, 2));
  points.row(2) = skin.V.row(skin.F(77, 1));
  const SurfaceBinding binding(points, skin.V, skin.F);
  Vertices bent = skin.V;
  for (Index i = 0; i < bent.rows(); ++i) bent(i, 2) += 0.5 * bent(i, 0) * bent(i, 0) - 0.2 * bent(i, 1);
  const Vertices out = binding.apply(bent);
  // the same barycentric mixes of the bent skin
  const Vertices expected_bent = [&] {
    Vertices e(3, 3);
    e.row(0) = (bent.row(skin.F(5, 0)) + bent.row(skin.F(5, 1)) + bent.row(skin.F(5, 2))) / 3.0;
    e.row(1) = 0.7 * bent.row(skin.F(40, 0)) + 0.3 * bent.row(skin.F(40, 2));
    e.row(2) = bent.row(skin.F(77, 1));
    return e;
  }();
  EXPECT_LT((out - expected_bent).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((binding.apply(skin.V) - points).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(SurfaceBinding, ARigidMotionOfTheSkinMovesBoundPointsRigidly) {
  const test_meshes::Mesh skin = test_meshes::grid(10, 10, 4.0, 4.0, 0.4);
  Vertices points(4, 3);
  points << 1.0, 1.2, 0.6, 2.5, 2.0, -0.4, 3.1, 0.7, 0.9, 2.0, 3.0, 0.2;
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, -0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(3.0, -1.0, 2.0);
  const SurfaceBinding binding(points, skin.V, skin.F);
  const Vertices out = binding.apply(moved_rigidly(skin.V, R, t));
  EXPECT_LT((out - moved_rigidly(points, R, t)).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(SurfaceBinding, ALashCardFollowsTheEdgeItGrowsFrom) {
  // Two sheets, an "upper lid" at y in [1, 2] and a "lower lid" at y in [-2, -1], z = 0. A card
  // rooted on the upper sheet's lower edge hangs down towards the lower sheet: its tip is nearer
  // the lower sheet than the upper one.
  const test_meshes::Mesh sheet = test_meshes::grid(4, 8, 4.0, 1.0);
  Vertices V(2 * sheet.V.rows(), 3);
  Faces F(2 * sheet.F.rows(), 3);
  for (Index i = 0; i < sheet.V.rows(); ++i) {
    V.row(i) = sheet.V.row(i) + Eigen::RowVector3d(0.0, 1.0, 0.0);
    V.row(sheet.V.rows() + i) = sheet.V.row(i) + Eigen::RowVector3d(0.0, -2.0, 0.0);
  }
  F.topRows(sheet.F.rows()) = sheet.F;
  F.bottomRows(sheet.F.rows()) = sheet.F.array() + static_cast<int>(sheet.V.rows());
  Vertices card(6, 3);
  card << 1.0, 1.0, 0.0, 2.0, 1.0, 0.0, 3.0, 1.0, 0.0,     // roots on the upper sheet's edge
      1.0, -0.8, 0.1, 2.0, -0.8, 0.2, 3.0, -0.8, 0.1;       // tips, nearer the lower sheet
  Faces card_F(4, 3);
  card_F << 0, 1, 4, 0, 4, 3, 1, 2, 5, 1, 5, 4;
  const SurfaceBinding binding(card, card_F, V, F);
  EXPECT_EQ(binding.roots()[0], 1);
  EXPECT_EQ(binding.roots()[3], 0);
  // the upper sheet turns about its top edge (y = 2) by 60° (the lid closing); the lower stays
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.047, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Vertices deformed = V;
  for (Index i = 0; i < sheet.V.rows(); ++i)
    deformed.row(i) = (R * (V.row(i).transpose() - Eigen::Vector3d(0, 2, 0)) + Eigen::Vector3d(0, 2, 0)).transpose();
  const Vertices out = binding.apply(deformed);
  for (Index i = 0; i < card.rows(); ++i) {
    const Eigen::Vector3d expected = R * (card.row(i).transpose() - Eigen::Vector3d(0, 2, 0)) + Eigen::Vector3d(0, 2, 0);
    EXPECT_LT((out.row(i).transpose() - expected).norm(), 1e-6) << "card vertex " << i;
  }
}

TEST(KeepInFront, PutsBackWhatWentBehindTheSkinAndLeavesTheRest) {
  // a sheet at z = 0 facing +z (counter-clockwise seen from +z); three points in front at rest
  const test_meshes::Mesh skin = test_meshes::grid(4, 4, 4.0, 4.0);
  Vertices rest(3, 3), moved(3, 3);
  rest << 1.0, 1.0, 0.5, 2.0, 2.0, 0.5, 3.0, 1.5, -0.2;  // the third is behind at rest
  moved << 1.0, 1.0, -0.3, 2.0, 2.0, 0.2, 3.0, 1.5, -0.4;
  RowMatrixXd out = moved;
  const Index count = keep_in_front(rest, out, skin.V, skin.V, skin.F, 0.01);
  EXPECT_EQ(count, 1);
  EXPECT_NEAR(out(0, 2), 0.01, 1e-12);  // put back, 0.01 in front
  EXPECT_NEAR(out(0, 0), 1.0, 1e-12);
  EXPECT_EQ(out.row(1), moved.row(1));  // in front: untouched
  EXPECT_EQ(out.row(2), moved.row(2));  // behind at rest already: untouched
  RowMatrixXd short_moved = moved.topRows(2);
  expect_invalid([&] { keep_in_front(rest, short_moved, skin.V, skin.V, skin.F, 0.0); }, "moved");
  expect_invalid([&] { keep_in_front(rest, out, skin.V, skin.V.topRows(3), skin.F, 0.0); }, "skin_moved");
  expect_invalid([&] { keep_in_front(rest, out, skin.V, skin.V, skin.F, -1.0); }, "margin");
}

TEST(SurfaceBinding, BadInputNamesTheArgument) {
  const test_meshes::Mesh skin = test_meshes::grid(3, 3);
  Vertices points(1, 3);
  points << 0.5, 0.5, 0.1;
  Vertices nan_points = points;
  nan_points(0, 0) = std::nan("");
  expect_invalid([&] { SurfaceBinding(nan_points, skin.V, skin.F); }, "points");
  Faces bad_F = skin.F;
  bad_F(0, 0) = 999;
  expect_invalid([&] { SurfaceBinding(points, skin.V, bad_F); }, "skin_F");
  Faces card_F(1, 3);
  card_F << 0, 1, 2;
  expect_invalid([&] { SurfaceBinding(points, card_F, skin.V, skin.F); }, "part_F");
  const SurfaceBinding binding(points, skin.V, skin.F);
  expect_invalid([&] { (void)binding.apply(skin.V.topRows(3)); }, "deformed_skin_V");
  expect_invalid([&] { (void)binding.apply_many(skin.V.topRows(5)); }, "deformed_skins");
}

}  // namespace
}  // namespace blendcore
