// Tests of animation/marker_retargeter.hpp (and cross_mapping.hpp under it): weights recovered
// from frames made with known weights and head motion, missing markers, bit-identical results
// for every thread count, deng2006 on a performer of another shape, and the input checks.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/animation/marker_retargeter.hpp>
#include <cmath>
#include <random>

#include "animation/marker_test_rig.hpp"
#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;
using test_support::Rig;

/// T frames of smooth weight curves in [0, 1] (some at 0, some at 1), with head motion.
struct Take {
  RowMatrixXd frames;
  RowMatrixXd weights;
  Index T;
  Take(const Rig& rig, Index frames_count, bool move_head) : T(frames_count) {
    const Index m = static_cast<Index>(rig.markers.size());
    frames.resize(T * m, 3);
    weights.resize(T, rig.k);
    for (Index t = 0; t < T; ++t) {
      Eigen::VectorXd w(rig.k);
      for (Index j = 0; j < rig.k; ++j) {
        w(j) = std::min(1.0, std::max(0.0, 0.5 + 0.7 * std::sin(0.05 * t * (j + 1) + j)));
      }
      weights.row(t) = w.transpose();
      const double a = move_head ? 0.4 * std::sin(0.02 * t) : 0.0;
      const Eigen::Matrix3d R = Eigen::AngleAxisd(a, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
      const Eigen::Vector3d shift = move_head ? Eigen::Vector3d(3.0 * std::cos(0.01 * t), -2.0, 1.0) : Eigen::Vector3d::Zero();
      frames.middleRows(t * m, m) = rig.frame(w, R, shift);
    }
  }
};

MarkerRetargeterOptions exact() {
  MarkerRetargeterOptions o;
  o.temporal = 0.0;
  o.sparsity = 0.0;
  return o;
}

TEST(MarkerRetargeter, RecoversKnownWeightsThroughHeadMotion) {
  const Rig rig;
  const Take take(rig, 300, true);
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, exact());
  const MarkerSolution out = solver.solve_detailed(take.frames, take.T, 2);
  EXPECT_LT((out.weights - take.weights).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(out.residual.maxCoeff(), 1e-8);
  EXPECT_EQ(out.missing.maxCoeff(), 0);
  // the reported head motion is the one applied
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4 * std::sin(0.02 * 100), Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  Eigen::Matrix3d reported;
  for (int i = 0; i < 9; ++i) reported(i / 3, i % 3) = out.head_rotation(100, i);
  EXPECT_LT((reported - R).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_EQ(solver.ridge(), 0.0);
}

TEST(MarkerRetargeter, RefittingTheHeadRemovesTheBiasOfAnchorsThatMove) {
  const Rig rig(false);  // every marker, the stable ones too, moves with the expressions
  const Take take(rig, 60, true);
  MarkerRetargeterOptions none = exact(), three = exact();
  none.rigid_refinements = 0;
  three.rigid_refinements = 3;
  const double error_none = (MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, none)
                                 .solve(take.frames, take.T) - take.weights).cwiseAbs().maxCoeff();
  const double error_one = (MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, exact())
                                .solve(take.frames, take.T) - take.weights).cwiseAbs().maxCoeff();
  const double error_three = (MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, three)
                                  .solve(take.frames, take.T) - take.weights).cwiseAbs().maxCoeff();
  EXPECT_GT(error_none, 0.02);
  EXPECT_LT(error_one, 0.5 * error_none);
  EXPECT_LT(error_three, 0.5 * error_one);
}

TEST(MarkerRetargeter, RegularizersAreRelativeToTheData) {
  const Rig rig;
  Vertices scaled_targets = rig.targets * 10.0;  // the same rig in other units
  const MarkerRetargeter a(rig.neutral, rig.targets, rig.k, rig.markers);
  const MarkerRetargeter b(rig.neutral * 10.0, scaled_targets, rig.k, rig.markers);
  EXPECT_NEAR(b.regularizer_scale() / a.regularizer_scale(), 100.0, 1e-9);
  EXPECT_NEAR(b.temporal_weight() / a.temporal_weight(), 100.0, 1e-9);
  const Take take(rig, 50, true);
  const RowMatrixXd wa = a.solve(take.frames, take.T);
  const RowMatrixXd wb = b.solve(take.frames * 10.0, take.T);
  EXPECT_LT((wa - wb).cwiseAbs().maxCoeff(), 1e-9);
  // the small regularizers cost little accuracy on clean data
  EXPECT_LT((wa - take.weights).cwiseAbs().maxCoeff(), 0.05);
}

TEST(MarkerRetargeter, MissingMarkersDropTheirRows) {
  const Rig rig;
  Take take(rig, 40, true);
  const Index m = static_cast<Index>(rig.markers.size());
  for (Index t = 0; t < take.T; ++t) {
    for (Index i = 0; i < 12; ++i) {
      const Index marker = (t * 7 + i * 3) % m;
      take.frames(t * m + marker, i % 3) = std::nan("");
    }
  }
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, exact());
  const MarkerSolution out = solver.solve_detailed(take.frames, take.T, 1);
  EXPECT_LT((out.weights - take.weights).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_GT(out.missing.minCoeff(), 0);
  EXPECT_LE(out.missing.maxCoeff(), 12);
}

TEST(MarkerRetargeter, OutlierMarkersAreDroppedWhenAsked) {
  const Rig rig;
  Take take(rig, 30, true);
  const Index m = static_cast<Index>(rig.markers.size());
  for (Index t = 0; t < take.T; ++t) take.frames.row(t * m + 11) += Eigen::RowVector3d(0.0, 3.0, -2.0);
  MarkerRetargeterOptions options = exact();
  const MarkerSolution plain = MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, options)
                                   .solve_detailed(take.frames, take.T);
  options.reject_outliers = true;
  const MarkerSolution robust = MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, options)
                                    .solve_detailed(take.frames, take.T);
  EXPECT_GT((plain.weights - take.weights).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_LT((robust.weights - take.weights).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_EQ(robust.rejected.minCoeff(), 1);
  EXPECT_EQ(robust.rejected.maxCoeff(), 1);
  EXPECT_EQ(plain.rejected.maxCoeff(), 0);
}

TEST(MarkerRetargeter, TooManyMissingMarkersNameTheFrame) {
  const Rig rig;
  Take take(rig, 10, false);
  const Index m = static_cast<Index>(rig.markers.size());
  for (Index i = 0; i < 25; ++i) take.frames.row(7 * m + i).setConstant(std::nan(""));
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers);
  expect_invalid([&] { solver.solve(take.frames, take.T); },
                 "frames[7] has 15 of 40 markers present (25 missing); at least min_markers = 20");
  Take stable_gone(rig, 4, false);
  for (int s : solver.stable_markers()) stable_gone.frames.row(2 * m + s).setConstant(std::nan(""));
  expect_invalid([&] { solver.solve(stable_gone.frames, stable_gone.T); }, "frames[2] has 0 of its 10 stable markers");
  Take infinite(rig, 3, false);
  infinite.frames(1 * m + 4, 2) = INFINITY;
  expect_invalid([&] { solver.solve(infinite.frames, infinite.T); }, "frames[1] has an infinite coordinate at marker 4");
}

TEST(MarkerRetargeter, BitIdenticalForEveryThreadCount) {
  const Rig rig;
  Take take(rig, 3 * MarkerRetargeter::kChunkFrames + 17, true);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0.0, 0.02);
  for (Index i = 0; i < take.frames.size(); ++i) take.frames.data()[i] += noise(rng);
  MarkerRetargeterOptions options;
  options.temporal = 0.05;  // the temporal term makes frames depend on the ones before
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, options);
  const MarkerSolution one = solver.solve_detailed(take.frames, take.T, 1);
  for (int threads : {2, 3, 8}) {
    const MarkerSolution other = solver.solve_detailed(take.frames, take.T, threads);
    EXPECT_TRUE(one.weights == other.weights) << threads << " threads";
    EXPECT_TRUE(one.residual == other.residual) << threads << " threads";
    EXPECT_TRUE(one.head_rotation == other.head_rotation) << threads << " threads";
  }
  EXPECT_TRUE(one.weights == solver.solve(take.frames, take.T, 0));
  // and the temporal term did act (the result is not the per-frame one)
  const MarkerRetargeter per_frame(rig.neutral, rig.targets, rig.k, rig.markers, exact());
  EXPECT_GT((per_frame.solve(take.frames, take.T) - one.weights).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(MarkerRetargeter, Deng2006OnAPerformerOfAnotherShape) {
  const Rig rig;
  const Index m = static_cast<Index>(rig.markers.size());
  const Index n = rig.neutral.rows();
  // the performer: another face (the rig's neutral bent and rescaled) whose expressions move
  // 1.3 times as far and in the rig's directions turned by 20°
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.35, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  auto performer = [&](const Eigen::VectorXd& w, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    RowMatrixXd out(m, 3);
    for (Index i = 0; i < m; ++i) {
      const Index v = rig.markers[static_cast<size_t>(i)];
      Eigen::Vector3d p = 1.1 * rig.neutral.row(v).transpose();
      p(2) += 0.05 * p(0) * p(1) / 10.0;
      for (Index j = 0; j < rig.k; ++j) p += 1.3 * w(j) * turn * (rig.targets.row(j * n + v) - rig.neutral.row(v)).transpose();
      out.row(i) = (R * p + t).transpose();
    }
    return out;
  };
  // key poses: the neutral, each target alone, and 12 mixes, some with head motion
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Index K = 1 + rig.k + 12;
  MarkerRetargeterOptions options;
  options.method = RetargetMethod::Deng2006;
  options.key_frames.resize(K * m, 3);
  options.key_weights = RowMatrixXd::Zero(K, rig.k);
  for (Index j = 0; j < K; ++j) {
    Eigen::VectorXd w = Eigen::VectorXd::Zero(rig.k);
    if (j >= 1 && j <= rig.k) w(j - 1) = 1.0;
    if (j > rig.k) for (Index s = 0; s < rig.k; ++s) w(s) = unit(rng);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.1 * j, Eigen::Vector3d::UnitY()).toRotationMatrix();
    options.key_frames.middleRows(j * m, m) = performer(w, R, Eigen::Vector3d(0.5 * j, 0, 0));
    options.key_weights.row(j) = w.transpose();
  }
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, options);
  EXPECT_EQ(solver.key_pose_count(), K);
  EXPECT_GE(solver.pca_components(), rig.k);
  EXPECT_GT(solver.kernel_width(), 0.0);
  // new frames, weights inside the key poses' range: the affine part maps them exactly
  const Index T = 30;
  RowMatrixXd frames(T * m, 3), truth(T, rig.k);
  for (Index t = 0; t < T; ++t) {
    Eigen::VectorXd w(rig.k);
    for (Index s = 0; s < rig.k; ++s) w(s) = unit(rng);
    truth.row(t) = w.transpose();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 1, 0).normalized()).toRotationMatrix();
    frames.middleRows(t * m, m) = performer(w, R, Eigen::Vector3d(1, 2, 3));
  }
  const MarkerSolution out = solver.solve_detailed(frames, T, 2);
  const double rms = std::sqrt((out.weights - truth).squaredNorm() / static_cast<double>(truth.size()));
  EXPECT_LT(rms, 0.01);
  // least squares on the rig's own markers gets this performer wrong (its face is not the rig's)
  const MarkerRetargeter ls(rig.neutral, rig.targets, rig.k, rig.markers, exact());
  const RowMatrixXd wrong = ls.solve(frames, T);
  EXPECT_GT(std::sqrt((wrong - truth).squaredNorm() / static_cast<double>(truth.size())), 5 * rms);
  // missing markers are filled from the PCA basis
  for (Index t = 0; t < T; ++t) frames.row(t * m + (t % 20) + 10).setConstant(std::nan(""));
  const RowMatrixXd filled = solver.solve(frames, T);
  EXPECT_LT(std::sqrt((filled - truth).squaredNorm() / static_cast<double>(truth.size())), 0.02);
}

TEST(MarkerRetargeter, LeastSquaresReadsAPerformerAgainstTheirOwnNeutral) {
  // The performer is the rig 1.3 times the size, turned and moved: their expressions are the rig's
  // carried by that similarity. Against their own neutral, least squares recovers the weights
  // exactly; against the rig's markers it cannot (the rigid fit has no scale).
  const Rig rig;
  const Index m = static_cast<Index>(rig.markers.size());
  const double c = 1.3;
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, -0.4, 0.3).normalized()).toRotationMatrix();
  const Eigen::Vector3d shift(4.0, -1.0, 2.5);
  const Take take(rig, 120, true);
  RowMatrixXd performer_frames(take.frames.rows(), 3);
  for (Index r = 0; r < take.frames.rows(); ++r) {
    performer_frames.row(r) = (c * Q * take.frames.row(r).transpose() + shift).transpose();
  }
  MarkerRetargeterOptions o = exact();
  o.performer_neutral = rig.frame(Eigen::VectorXd::Zero(rig.k), Eigen::Matrix3d::Identity(), Eigen::Vector3d::Zero());
  for (Index i = 0; i < m; ++i) o.performer_neutral.row(i) = (c * Q * o.performer_neutral.row(i).transpose() + shift).transpose();
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, o);
  EXPECT_NEAR(solver.performer_scale(), 1.0 / c, 1e-12);
  EXPECT_EQ((solver.rest_markers() - o.performer_neutral).cwiseAbs().maxCoeff(), 0.0);
  const MarkerSolution out = solver.solve_detailed(performer_frames, take.T, 2);
  EXPECT_LT((out.weights - take.weights).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_LT(out.residual.maxCoeff(), 1e-8);
  const MarkerRetargeter rig_rest(rig.neutral, rig.targets, rig.k, rig.markers, exact());
  EXPECT_GT((rig_rest.solve(performer_frames, take.T, 2) - take.weights).cwiseAbs().maxCoeff(), 0.1);
  // degenerate neutrals are refused
  MarkerRetargeterOptions bad = exact();
  bad.performer_neutral = RowMatrixXd::Zero(m, 3);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, bad); }, "performer_neutral: the markers are degenerate");
  bad.performer_neutral = RowMatrixXd::Zero(m - 1, 3);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, bad); }, "performer_neutral must have shape (40, 3)");
}

TEST(MarkerRetargeter, BadInputNamesTheArgument) {
  const Rig rig;
  const Index n = rig.neutral.rows();
  expect_invalid([&] { MarkerRetargeter(rig.neutral, Vertices(0, 3), 0, rig.markers); }, "a rig without targets");
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets.topRows(n), 2, rig.markers); }, "targets must have shape (k, 169, 3)");
  Vertices nan_neutral = rig.neutral;
  nan_neutral(3, 1) = std::nan("");
  expect_invalid([&] { MarkerRetargeter(nan_neutral, rig.targets, rig.k, rig.markers); }, "neutral has a non-finite coordinate");
  Vertices nan_targets = rig.targets;
  nan_targets(2 * n + 5, 0) = std::nan("");
  expect_invalid([&] { MarkerRetargeter(rig.neutral, nan_targets, rig.k, rig.markers); }, "targets[2] has a non-finite");
  std::vector<int> bad = rig.markers;
  bad[3] = static_cast<int>(n);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, bad); }, "marker_vertices[3] = 169 is not a vertex index");
  bad = rig.markers;
  bad[5] = bad[1];
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, bad); }, "marker_vertices[5] = 37 repeats marker_vertices[1]");
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, {1, 2, 3}); }, "at least 4 markers");
  MarkerRetargeterOptions o;
  o.temporal = -1.0;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "temporal must be finite and >= 0");
  o = {};
  o.min_markers = 41;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "min_markers must be in [1, 40]");
  o = {};
  o.stable_markers = {0, 1, 40};
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "stable_markers[2] = 40");
  o.stable_markers = {0, 1, 1};
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "stable_markers[2] = 1 is repeated");
  o.stable_markers = {0, 1};
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "stable_markers must name at least 3");
  // deng2006's key poses
  const Index m = 40;
  o = {};
  o.method = RetargetMethod::Deng2006;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "needs key poses");
  o.key_frames = RowMatrixXd::Zero(3 * m, 3);
  o.key_weights = RowMatrixXd::Zero(2, rig.k);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "key_poses weights must have shape (3, 6)");
  o.key_weights = RowMatrixXd::Constant(3, rig.k, 0.5);
  o.key_weights(1, 4) = 1.5;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "key_poses weights[1, 4] = 1.5 is outside [0, 1]");
  o.key_weights(1, 4) = 0.5;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "performer_neutral: deng2006 needs the performer's neutral");
  o.key_frames = RowMatrixXd::Zero(m, 3);
  o.key_weights = RowMatrixXd::Zero(1, rig.k);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "key_poses holds 1 pose; deng2006 needs at least 2");
  MarkerRetargeterOptions ls;
  ls.key_frames = RowMatrixXd::Zero(m, 3);
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, ls); }, "used by method \"deng2006\" only");
  expect_invalid([&] { retarget_method_from_string("rbf"); }, "method must be \"least-squares\" or \"deng2006\"");
  // frames
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers);
  expect_invalid([&] { solver.solve(RowMatrixXd::Zero(39, 3), 1); }, "frames must have shape (T, 40, 3)");
  EXPECT_EQ(solver.solve(RowMatrixXd(0, 3), 0).rows(), 0);
}

}  // namespace
}  // namespace blendcore
