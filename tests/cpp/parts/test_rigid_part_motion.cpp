// Tests of parts/rigid_part_motion.hpp: a known rigid motion of the reference part is found, and
// carried onto a character's part through a similarity it moves that part rigidly by the same
// angle; the errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/parts/rigid_part_motion.hpp>
#include <cmath>
#include <random>

#include "expect_invalid.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

RowMatrixXd random_points(int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-2.0, 2.0);
  RowMatrixXd P(count, 3);
  for (int i = 0; i < count; ++i) P.row(i) << unit(rng), unit(rng), unit(rng);
  return P;
}

TEST(RigidPartMotion, FindsTheReferencePartsMotionAndCarriesItRigidly) {
  const RowMatrixXd rest = random_points(40, 3);
  const Eigen::Matrix3d Rj = Eigen::AngleAxisd(0.44, Eigen::Vector3d(1.0, 0.1, 0.0).normalized()).toRotationMatrix();
  const Eigen::Vector3d tj(0.0, -0.3, 0.2);
  RowMatrixXd shapes(80, 3);
  shapes.topRows(40) = rest;  // shape 0: no motion
  for (int i = 0; i < 40; ++i) shapes.row(40 + i) = (Rj * rest.row(i).transpose() + tj).transpose();
  const RigidPartMotion motion(rest, shapes);
  ASSERT_EQ(motion.shape_count(), 2);
  EXPECT_NEAR(motion.rotation_degrees(0), 0.0, 1e-6);
  EXPECT_NEAR(motion.rotation_degrees(1), 0.44 * 180.0 / M_PI, 1e-9);
  EXPECT_LT(motion.motion(1).residual_rms, 1e-12);

  // a character 10x larger, turned and moved: its part (other points) moves rigidly, same angle
  Similarity placement;
  placement.scale = 10.0;
  placement.rotation = Eigen::AngleAxisd(2.0, Eigen::Vector3d(0.3, 0.4, -1.0).normalized()).toRotationMatrix();
  placement.translation = Eigen::Vector3d(5.0, 1.0, -3.0);
  const RowMatrixXd part = random_points(25, 7) * 10.0;
  const Vertices moved = motion.apply_many(part, placement);
  ASSERT_EQ(moved.rows(), 50);
  EXPECT_LT((moved.topRows(25) - part).cwiseAbs().maxCoeff(), 1e-12);
  // the expected motion: S Rj S⁻¹
  const Vertices local = placement.to_reference(part);
  for (int i = 0; i < 25; ++i) {
    const Eigen::Vector3d expected = placement.scale * placement.rotation * (Rj * local.row(i).transpose() + tj) +
                                     placement.translation;
    EXPECT_LT((moved.row(25 + i).transpose() - expected).norm(), 1e-9);
  }
  const RigidPartMotion carried(part, moved.bottomRows(25));
  EXPECT_NEAR(carried.rotation_degrees(0), 0.44 * 180.0 / M_PI, 1e-9);
  EXPECT_LT(carried.motion(0).residual_rms, 1e-9);
}

TEST(RigidPartMotion, BadInputNamesTheArgument) {
  const RowMatrixXd rest = random_points(10, 1);
  expect_invalid([&] { RigidPartMotion(rest.topRows(2), rest.topRows(2)); }, "rest");
  RowMatrixXd line(5, 3);
  for (int i = 0; i < 5; ++i) line.row(i) << i, 2.0 * i, 0.0;
  expect_invalid([&] { RigidPartMotion(line, line); }, "one line");
  expect_invalid([&] { RigidPartMotion(rest, rest.topRows(7)); }, "shapes");
  RowMatrixXd nan_shapes = rest;
  nan_shapes(3, 1) = std::nan("");
  expect_invalid([&] { RigidPartMotion(rest, nan_shapes); }, "shapes");
  const RigidPartMotion motion(rest, rest);
  expect_invalid([&] { (void)motion.motion(1); }, "j");
  Similarity bad;
  bad.scale = -1.0;
  expect_invalid([&] { (void)motion.apply_many(rest, bad); }, "placement");
}

}  // namespace
}  // namespace blendcore
