// Tests of animation/symmetric_smoothing.hpp (the chain box QP) against a dense reference (the
// whole Hessian assembled and solved by bounded_least_squares.hpp's dense box QP) and the KKT
// conditions, and of MarkerRetargeter's "symmetric" smoothing built on it: the take's problem
// rebuilt here from the reported head motion and solved densely, missing markers, bit-identity
// across thread counts, chunks against one whole-take solve, and bad input.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <blendcore/animation/bounded_least_squares.hpp>
#include <blendcore/animation/marker_retargeter.hpp>
#include <blendcore/animation/symmetric_smoothing.hpp>
#include <cmath>
#include <random>

#include "animation/marker_test_rig.hpp"
#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;
using test_support::Rig;

/// The chain problem's Hessian H (kN by kN) and the dense box-QP minimizer, an independent path.
Eigen::MatrixXd dense_hessian(const std::vector<const Eigen::MatrixXd*>& G, Index k, double lambda) {
  const Index N = static_cast<Index>(G.size());
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(k * N, k * N);
  for (Index t = 0; t < N; ++t) {
    H.block(t * k, t * k, k, k) = *G[static_cast<size_t>(t)];
    if (t > 0) {
      H.block(t * k, t * k, k, k).diagonal().array() += lambda;
      H.block((t - 1) * k, (t - 1) * k, k, k).diagonal().array() += lambda;
      H.block(t * k, (t - 1) * k, k, k).diagonal().array() -= lambda;
      H.block((t - 1) * k, t * k, k, k).diagonal().array() -= lambda;
    }
  }
  return H;
}

Eigen::VectorXd dense_minimizer(const Eigen::MatrixXd& H, const Eigen::VectorXd& c) {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(c.size());
  std::vector<BoxBound> bounds(static_cast<size_t>(c.size()), BoxBound::Lower);
  BoxQpWorkspace ws;
  solve_unit_box_qp(H, c, w, bounds, ws);
  return w;
}

/// The largest breach of the KKT conditions of min ½wᵀHw − cᵀw on [0, 1]: a gradient component
/// that points into the box (or is nonzero inside it), or a coordinate outside it.
double kkt_breach(const Eigen::MatrixXd& H, const Eigen::VectorXd& c, const Eigen::VectorXd& w) {
  const Eigen::VectorXd g = H * w - c;
  double worst = 0.0;
  for (Index i = 0; i < w.size(); ++i) {
    worst = std::max({worst, -w(i), w(i) - 1.0});
    if (w(i) <= 0.0) worst = std::max(worst, -g(i));
    else if (w(i) >= 1.0) worst = std::max(worst, g(i));
    else worst = std::max(worst, std::abs(g(i)));
  }
  return worst;
}

struct Chain {
  Index k, N;
  std::vector<Eigen::MatrixXd> own;
  std::vector<const Eigen::MatrixXd*> G;
  Eigen::MatrixXd c;
  Chain(Index k_, Index N_, unsigned seed) : k(k_), N(N_), own(static_cast<size_t>(N_)), c(k_, N_) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> normal(0.0, 1.0);
    const Eigen::MatrixXd truth = Eigen::MatrixXd::NullaryExpr(k, N, [&] { return 0.5 + 0.8 * normal(rng); });
    for (Index t = 0; t < N; ++t) {
      // every third frame sees fewer rows than unknowns (a singular G_t: only the chain's
      // coupling makes it definite), the others more
      const Index rows = t % 3 == 1 ? k - 2 : 2 * k;
      const Eigen::MatrixXd A = Eigen::MatrixXd::NullaryExpr(rows, k, [&] { return normal(rng); });
      own[static_cast<size_t>(t)] = A.transpose() * A;
      G.push_back(&own[static_cast<size_t>(t)]);
      const Eigen::VectorXd b = A * truth.col(t) + 0.3 * Eigen::VectorXd::NullaryExpr(rows, [&] { return normal(rng); });
      c.col(t) = A.transpose() * b;
      c.col(t).array() -= 0.2;  // a sparsity term
    }
  }
  Eigen::VectorXd stacked_c() const { return Eigen::Map<const Eigen::VectorXd>(c.data(), k * N); }
};

TEST(SymmetricSmoothing, MatchesTheDenseBoxQpAndKeepsKkt) {
  for (unsigned seed : {1u, 2u, 3u}) {
    for (double lambda : {0.05, 1.0, 20.0}) {
      const Chain chain(7, 15, seed);
      Eigen::MatrixXd w;
      std::vector<BoxBound> bounds(static_cast<size_t>(chain.k * chain.N), BoxBound::Lower);
      SmoothingWorkspace ws;
      const SmoothingReport report = solve_smoothing_qp(chain.G, chain.c, lambda, w, bounds, ws);
      const Eigen::MatrixXd H = dense_hessian(chain.G, chain.k, lambda);
      const Eigen::VectorXd reference = dense_minimizer(H, chain.stacked_c());
      const Eigen::VectorXd got = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
      EXPECT_LT((got - reference).cwiseAbs().maxCoeff(), 1e-9) << "seed " << seed << " lambda " << lambda;
      EXPECT_LT(kkt_breach(H, chain.stacked_c(), got), 1e-9) << "seed " << seed << " lambda " << lambda;
      EXPECT_GE(got.minCoeff(), 0.0);
      EXPECT_LE(got.maxCoeff(), 1.0);
      EXPECT_LE(report.kkt_violation, report.tolerance);
      // both bounds are active somewhere and some unknowns are free: the test is not trivial
      EXPECT_TRUE((got.array() == 0.0).any() && (got.array() == 1.0).any());
      EXPECT_TRUE((got.array() > 0.0 && got.array() < 1.0).any());
      // the partition returned is the one the minimizer has
      for (Index u = 0; u < got.size(); ++u) {
        if (bounds[static_cast<size_t>(u)] == BoxBound::Lower) EXPECT_EQ(got(u), 0.0);
        if (bounds[static_cast<size_t>(u)] == BoxBound::Upper) EXPECT_EQ(got(u), 1.0);
      }
    }
  }
}

TEST(SymmetricSmoothing, TheStartOnlyChangesHowSoon) {
  const Chain chain(6, 20, 7);
  const double lambda = 2.0;
  Eigen::MatrixXd cold, warm, odd;
  std::vector<BoxBound> b_cold(static_cast<size_t>(6 * 20), BoxBound::Lower);
  SmoothingWorkspace ws;
  const SmoothingReport first = solve_smoothing_qp(chain.G, chain.c, lambda, cold, b_cold, ws);
  std::vector<BoxBound> b_warm = b_cold;
  const SmoothingReport again = solve_smoothing_qp(chain.G, chain.c, lambda, warm, b_warm, ws);
  EXPECT_EQ(again.steps, 1);  // the minimizer's own partition settles at once
  EXPECT_GT(first.steps, 1);
  EXPECT_TRUE(cold == warm);
  std::vector<BoxBound> b_odd(static_cast<size_t>(6 * 20), BoxBound::Upper);  // a bad start
  solve_smoothing_qp(chain.G, chain.c, lambda, odd, b_odd, ws);
  EXPECT_TRUE(cold == odd);
}

TEST(SymmetricSmoothing, WithoutCouplingEachFrameIsItsOwnBoxQp) {
  Chain chain(5, 6, 11);
  for (Index t = 0; t < chain.N; ++t) chain.own[static_cast<size_t>(t)].diagonal().array() += 0.1;  // definite
  Eigen::MatrixXd w;
  std::vector<BoxBound> bounds(static_cast<size_t>(5 * 6), BoxBound::Lower);
  SmoothingWorkspace ws;
  solve_smoothing_qp(chain.G, chain.c, 0.0, w, bounds, ws);
  for (Index t = 0; t < chain.N; ++t) {
    const Eigen::VectorXd reference = dense_minimizer(chain.own[static_cast<size_t>(t)], chain.c.col(t));
    EXPECT_LT((w.col(t) - reference).cwiseAbs().maxCoeff(), 1e-10);
  }
}

// --- MarkerRetargeter, smoothing = Symmetric -------------------------------------------------

/// T frames of weights with fast pulses (0 most of the time, up to 1), head motion and noise.
RowMatrixXd make_take(const Rig& rig, Index T, double noise, unsigned seed, RowMatrixXd* truth = nullptr) {
  const Index m = rig.m();
  const Eigen::MatrixXd A = rig.displacements();
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, noise);
  RowMatrixXd frames(T * m, 3), W(T, rig.k);
  for (Index t = 0; t < T; ++t) {
    for (Index j = 0; j < rig.k; ++j) {
      const double phase = std::sin(0.11 * static_cast<double>(t) * (1.0 + 0.3 * j) + j);
      W(t, j) = std::min(1.0, std::max(0.0, 1.6 * phase - 0.4));
    }
    const Eigen::VectorXd x = A * W.row(t).transpose();
    const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3 * std::sin(0.02 * t), Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
    const Eigen::Vector3d shift(2.0 * std::cos(0.01 * t), -1.0, 0.5);
    for (Index i = 0; i < m; ++i) {
      const Eigen::Vector3d p = rig.neutral.row(rig.markers[static_cast<size_t>(i)]).transpose() + x.segment<3>(3 * i);
      frames.row(t * m + i) = (R * p + shift).transpose();
      for (int a = 0; a < 3; ++a) frames(t * m + i, a) += noise > 0.0 ? gauss(rng) : 0.0;
    }
  }
  if (truth) *truth = W;
  return frames;
}

/// The take's symmetric problem rebuilt from the reported head motion (frame ≈ R · rest + t),
/// solved by the dense box QP: (T, k).
RowMatrixXd dense_take_solution(const Rig& rig, const MarkerRetargeter& solver, const RowMatrixXd& frames,
                                Index T, const MarkerSolution& out) {
  const Index m = rig.m(), k = rig.k;
  const Eigen::MatrixXd A = rig.displacements();
  std::vector<Eigen::MatrixXd> own(static_cast<size_t>(T));
  std::vector<const Eigen::MatrixXd*> G;
  Eigen::VectorXd c(k * T);
  for (Index t = 0; t < T; ++t) {
    Eigen::Matrix3d R;
    for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = out.head_rotation(t, i);
    const Eigen::Vector3d shift = out.head_translation.row(t).transpose();
    Eigen::MatrixXd At = Eigen::MatrixXd::Zero(3 * m, k);
    Eigen::VectorXd d = Eigen::VectorXd::Zero(3 * m);
    for (Index i = 0; i < m; ++i) {
      if (std::isnan(frames(t * m + i, 0))) continue;
      At.middleRows(3 * i, 3) = A.middleRows(3 * i, 3);
      d.segment<3>(3 * i) = R.transpose() * (frames.row(t * m + i).transpose() - shift) -
                            rig.neutral.row(rig.markers[static_cast<size_t>(i)]).transpose();
    }
    own[static_cast<size_t>(t)] = At.transpose() * At;
    own[static_cast<size_t>(t)].diagonal().array() += solver.ridge();
    G.push_back(&own[static_cast<size_t>(t)]);
    c.segment(t * k, k) = At.transpose() * d;
    c.segment(t * k, k).array() -= 0.5 * solver.sparsity_weight();
  }
  const Eigen::VectorXd w = dense_minimizer(dense_hessian(G, k, solver.temporal_weight()), c);
  RowMatrixXd result(T, k);
  for (Index t = 0; t < T; ++t) result.row(t) = w.segment(t * k, k).transpose();
  return result;
}

MarkerRetargeterOptions symmetric(double temporal, double sparsity) {
  MarkerRetargeterOptions o;
  o.smoothing = Smoothing::Symmetric;
  o.temporal = temporal;
  o.sparsity = sparsity;
  return o;
}

TEST(MarkerRetargeterSymmetric, SolvesTheTakesProblemExactly) {
  const Rig rig;
  const Index T = 60;
  RowMatrixXd truth;
  RowMatrixXd frames = make_take(rig, T, 0.05, 3, &truth);
  // missing markers: a dozen a frame in some frames
  const Index m = rig.m();
  for (Index t = 5; t < T; t += 4) {
    for (Index i = 0; i < 12; ++i) frames.row(t * m + (t * 7 + i * 3) % m).setConstant(std::nan(""));
  }
  MarkerRetargeterOptions o = symmetric(0.5, 0.01);
  o.chunk_frames = 0;  // one chunk: the whole take's problem
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, o);
  EXPECT_EQ(solver.smoothing(), Smoothing::Symmetric);
  const MarkerSolution out = solver.solve_detailed(frames, T, 1);
  const RowMatrixXd reference = dense_take_solution(rig, solver, frames, T, out);
  EXPECT_LT((out.weights - reference).cwiseAbs().maxCoeff(), 1e-8);
  EXPECT_GE(out.weights.minCoeff(), 0.0);
  EXPECT_LE(out.weights.maxCoeff(), 1.0);
  EXPECT_GT(out.missing.maxCoeff(), 0);
  // and it differs from the causal solve (the symmetric term did act)
  MarkerRetargeterOptions causal = o;
  causal.smoothing = Smoothing::Causal;
  const RowMatrixXd c = MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, causal).solve(frames, T);
  EXPECT_GT((c - out.weights).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(MarkerRetargeterSymmetric, WithoutRegularizersItIsThePerFrameSolve) {
  const Rig rig;
  RowMatrixXd truth;
  const RowMatrixXd frames = make_take(rig, 80, 0.0, 1, &truth);
  const RowMatrixXd w = MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, symmetric(0.0, 0.0)).solve(frames, 80);
  EXPECT_LT((w - truth).cwiseAbs().maxCoeff(), 1e-8);
}

TEST(MarkerRetargeterSymmetric, BitIdenticalForEveryThreadCountAndCloseToOneChunk) {
  const Rig rig;
  const Index T = 3 * MarkerRetargeter::kChunkFrames + 41;
  const RowMatrixXd frames = make_take(rig, T, 0.05, 8);
  const MarkerRetargeter solver(rig.neutral, rig.targets, rig.k, rig.markers, symmetric(0.3, 0.003));
  const MarkerSolution one = solver.solve_detailed(frames, T, 1);
  for (int threads : {2, 3, 8}) {
    const MarkerSolution other = solver.solve_detailed(frames, T, threads);
    EXPECT_TRUE(one.weights == other.weights) << threads << " threads";
    EXPECT_TRUE(one.residual == other.residual) << threads << " threads";
    EXPECT_TRUE(one.head_rotation == other.head_rotation) << threads << " threads";
  }
  MarkerRetargeterOptions whole = symmetric(0.3, 0.003);
  whole.chunk_frames = 0;
  const RowMatrixXd reference = MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, whole).solve(frames, T);
  // (on this well-seen rig the coupling decays within the overlap: the chunks agree with it)
  EXPECT_LT((one.weights - reference).cwiseAbs().maxCoeff(), 1e-9);
}

TEST(MarkerRetargeterSymmetric, BadInput) {
  const Rig rig;
  expect_invalid([] { smoothing_from_string("forward"); }, "smoothing must be \"causal\" or \"symmetric\", got \"forward\"");
  EXPECT_EQ(smoothing_from_string("symmetric"), Smoothing::Symmetric);
  EXPECT_EQ(to_string(Smoothing::Causal), "causal");
  MarkerRetargeterOptions o = symmetric(0.3, 0.003);
  o.method = RetargetMethod::Deng2006;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); },
                 "smoothing \"symmetric\" is an option of method \"least-squares\"");
  o = symmetric(0.3, 0.003);
  o.chunk_frames = -1;
  expect_invalid([&] { MarkerRetargeter(rig.neutral, rig.targets, rig.k, rig.markers, o); }, "chunk_frames must be >= 0");
}

}  // namespace
}  // namespace blendcore
