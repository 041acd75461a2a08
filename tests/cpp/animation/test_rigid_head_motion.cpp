// Tests of animation/rigid_head_motion.hpp and stable_markers.hpp: a known rotation and
// translation recovered, with outliers and missing markers, and the errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/animation/rigid_head_motion.hpp>
#include <blendcore/animation/stable_markers.hpp>
#include <cmath>
#include <random>

#include "expect_invalid.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

struct Scene {
  RowMatrixXd rest, observed;
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
};

Scene make_scene(int count, double noise, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-8.0, 8.0);
  std::normal_distribution<double> normal(0.0, noise);
  Scene s;
  s.R = Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.3, -1.0, 0.4).normalized()).toRotationMatrix();
  s.t = Eigen::Vector3d(10.0, -4.0, 7.5);
  s.rest.resize(count, 3);
  s.observed.resize(count, 3);
  for (int i = 0; i < count; ++i) {
    s.rest.row(i) << unit(rng), unit(rng), 0.3 * unit(rng);
    s.observed.row(i) = (s.R * s.rest.row(i).transpose() + s.t).transpose();
    for (int c = 0; c < 3; ++c) s.observed(i, c) += noise > 0 ? normal(rng) : 0.0;
  }
  return s;
}

TEST(RigidHeadMotion, RecoversAKnownMotionExactly) {
  const Scene s = make_scene(12, 0.0, 1);
  const RigidMotion fit = fit_rigid_motion(s.rest, s.observed);
  EXPECT_LT((fit.rotation - s.R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((fit.translation - s.t).norm(), 1e-11);
  EXPECT_NEAR(fit.rotation.determinant(), 1.0, 1e-12);
  EXPECT_LT(fit.residual_rms, 1e-11);
  EXPECT_EQ(fit.markers_used, 12);
}

TEST(RigidHeadMotion, OutliersDoNotSpoilTheRobustFit) {
  Scene s = make_scene(16, 0.01, 2);
  // three markers that moved with an expression (or were mislabelled): 1–3 units off
  s.observed.row(2) += Eigen::RowVector3d(0.0, 1.0, 0.4);
  s.observed.row(7) += Eigen::RowVector3d(-2.0, 0.5, 0.0);
  s.observed.row(11) += Eigen::RowVector3d(0.3, 0.3, 3.0);
  const RigidMotion robust = fit_rigid_motion(s.rest, s.observed);
  RigidFitOptions plain;
  plain.welsch_constant = std::numeric_limits<double>::infinity();
  const RigidMotion least_squares = fit_rigid_motion(s.rest, s.observed, plain);
  const double robust_error = Eigen::AngleAxisd(robust.rotation * s.R.transpose()).angle();
  const double plain_error = Eigen::AngleAxisd(least_squares.rotation * s.R.transpose()).angle();
  EXPECT_LT(robust_error, 2e-3);               // noise level: 0.01 on ~8 units
  EXPECT_LT((robust.translation - s.t).norm(), 0.02);
  EXPECT_GT(plain_error, 5.0 * robust_error);  // the outliers do spoil a plain fit
}

TEST(RigidHeadMotion, MissingMarkersAreSkipped) {
  Scene s = make_scene(8, 0.0, 3);
  s.observed(1, 0) = std::nan("");
  s.observed.row(5).setConstant(std::nan(""));
  const RigidMotion fit = fit_rigid_motion(s.rest, s.observed);
  EXPECT_EQ(fit.markers_used, 6);
  EXPECT_LT((fit.rotation - s.R).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(std::isfinite(fit.residual_rms));
}

TEST(RigidHeadMotion, TooFewMarkersNameTheFrame) {
  Scene s = make_scene(6, 0.0, 4);
  const Index m = 6;
  RowMatrixXd frames(3 * m, 3);
  for (int t = 0; t < 3; ++t) frames.middleRows(t * m, m) = s.observed;
  for (int i = 0; i < 4; ++i) frames.row(2 * m + i).setConstant(std::nan(""));
  expect_invalid([&] { fit_rigid_head_motion(s.rest, frames, 3, {0, 1, 2, 3, 4}); },
                 "frames[2] has 1 of its 5 stable markers present");
  const auto motions = fit_rigid_head_motion(s.rest, frames.topRows(2 * m), 2, {0, 1, 2, 3, 4});
  ASSERT_EQ(motions.size(), 2u);
  EXPECT_LT((motions[1].rotation - s.R).cwiseAbs().maxCoeff(), 1e-12);
  expect_invalid([&] { fit_rigid_head_motion(s.rest, frames, 3, {0, 9}); }, "stable[1] = 9");
}

TEST(StableMarkers, TheLeastMovingQuarterAndAtLeastFour) {
  Eigen::VectorXd motion(10);
  motion << 5, 0.1, 3, 0.2, 9, 0.1, 4, 7, 0.05, 2;
  EXPECT_EQ(least_moving_markers(motion), (std::vector<int>{1, 3, 5, 8}));  // max(4, ⌈10/4⌉)
  Eigen::VectorXd many = Eigen::VectorXd::LinSpaced(40, 40.0, 1.0);     // decreasing
  const auto chosen = least_moving_markers(many);
  ASSERT_EQ(chosen.size(), 10u);
  EXPECT_EQ(chosen.front(), 30);
  EXPECT_EQ(chosen.back(), 39);
}

}  // namespace
}  // namespace blendcore
