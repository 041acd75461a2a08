// Tests for closest_point.hpp, rbf_warp.hpp, expression_cloning.hpp and
// example_based_cloning.hpp on small meshes built in code.
#include <blendcore/geometry/closest_point.hpp>
#include <blendcore/errors.hpp>
#include <blendcore/methods/example_based_cloning.hpp>
#include <blendcore/methods/expression_cloning.hpp>
#include <blendcore/geometry/rbf_warp.hpp>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <random>
#include <string>
#include <thread>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

using namespace blendcore;

namespace {

using test_support::expect_invalid;

double relative(const Vertices& a, const Vertices& b) { return (a - b).norm() / b.norm(); }

/// A smooth displacement field of the grid's plane coordinates.
Vertices displaced(const Vertices& V, double amount = 0.05) {
  Vertices out = V;
  for (Index i = 0; i < V.rows(); ++i) {
    const double x = V(i, 0), y = V(i, 1);
    out.row(i) += amount * Eigen::RowVector3d(std::sin(2 * x), std::cos(3 * y) - 1.0, x * y);
  }
  return out;
}

/// Vertex index of the grid point (x, y) (must be a grid point).
Index grid_index(int rows, int cols, double x, double y) {
  const int j = static_cast<int>(std::lround(x * cols));
  const int i = static_cast<int>(std::lround(y * rows));
  return i * (cols + 1) + j;
}

/// The 9 grid points (x, y) ∈ {0, ½, 1}², as vertex indices (rows and cols even).
std::vector<Index> nine_landmarks(int rows, int cols) {
  std::vector<Index> out;
  for (double y : {0.0, 0.5, 1.0})
    for (double x : {0.0, 0.5, 1.0}) out.push_back(grid_index(rows, cols, x, y));
  return out;
}

}  // namespace

// ---- closest_point.hpp ---------------------------------------------------------------

TEST(ClosestPoint, TriangleRegionsAgainstDenseSampling) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d a(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d b(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d c(normal(rng), normal(rng), normal(rng));
    const Eigen::Vector3d p = 2.0 * Eigen::Vector3d(normal(rng), normal(rng), normal(rng));
    const SurfacePoint s = closest_point_on_triangle(p, a, b, c);
    EXPECT_NEAR(s.barycentric.sum(), 1.0, 1e-12);
    EXPECT_GE(s.barycentric.minCoeff(), -1e-12);
    EXPECT_LT((s.point - (s.barycentric(0) * a + s.barycentric(1) * b + s.barycentric(2) * c))
                  .norm(),
              1e-12);
    // No sample of the triangle is closer than the answer.
    double best = std::numeric_limits<double>::infinity();
    const int steps = 60;
    for (int i = 0; i <= steps; ++i)
      for (int j = 0; i + j <= steps; ++j) {
        const double u = double(i) / steps, v = double(j) / steps;
        best = std::min(best, ((1 - u - v) * a + u * b + v * c - p).squaredNorm());
      }
    EXPECT_LE(s.squared_distance, best + 1e-12);
    EXPECT_GE(s.squared_distance, best - 0.2 * best - 1e-3);  // and it is near the sampled best
  }
}

TEST(ClosestPoint, DegenerateTriangleIsItsLongestEdge) {
  const Eigen::Vector3d a(0, 0, 0), b(1, 0, 0), c(2, 0, 0);
  const SurfacePoint s = closest_point_on_triangle(Eigen::Vector3d(1.5, 1.0, 0.0), a, b, c);
  EXPECT_NEAR(s.point.x(), 1.5, 1e-12);
  EXPECT_NEAR(s.squared_distance, 1.0, 1e-12);
}

TEST(ClosestPoint, TreeMatchesBruteForceOnRandomPoints) {
  const auto mesh = test_meshes::grid(17, 13, 2.0, 1.5, 0.4);
  const TriangleTree tree(mesh.V, mesh.F);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> x(-0.5, 2.5), y(-0.5, 2.0), z(-1.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d p(x(rng), y(rng), z(rng));
    double best = std::numeric_limits<double>::infinity();
    for (Index f = 0; f < mesh.F.rows(); ++f) {
      best = std::min(best, closest_point_on_triangle(p, mesh.V.row(mesh.F(f, 0)).transpose(),
                                                      mesh.V.row(mesh.F(f, 1)).transpose(),
                                                      mesh.V.row(mesh.F(f, 2)).transpose())
                                .squared_distance);
    }
    const SurfacePoint s = tree.closest_point(p);
    ASSERT_GE(s.face, 0);
    EXPECT_NEAR(s.squared_distance, best, 1e-12);
    Eigen::Vector3d q = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c) q += s.barycentric(c) * mesh.V.row(mesh.F(s.face, c)).transpose();
    EXPECT_LT((q - s.point).norm(), 1e-12);
  }
}

TEST(ClosestPoint, NormalFilteredQueryMatchesBruteForce) {
  const auto mesh = test_meshes::grid(9, 11, 2.0, 1.5, 0.6);
  const TriangleTree tree(mesh.V, mesh.F);
  std::mt19937 rng(13);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> x(-0.5, 2.5), y(-0.5, 2.0), z(-1.0, 1.0);
  int filtered_differs = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const Eigen::Vector3d p(x(rng), y(rng), z(rng));
    const Eigen::Vector3d direction =
        Eigen::Vector3d(normal(rng), normal(rng), normal(rng) + 1.0).normalized();
    const double min_cosine = 0.9;
    double best = std::numeric_limits<double>::infinity();
    for (Index f = 0; f < mesh.F.rows(); ++f) {
      const Eigen::Vector3d a = mesh.V.row(mesh.F(f, 0)).transpose();
      const Eigen::Vector3d b = mesh.V.row(mesh.F(f, 1)).transpose();
      const Eigen::Vector3d c = mesh.V.row(mesh.F(f, 2)).transpose();
      if ((b - a).cross(c - a).normalized().dot(direction) < min_cosine) continue;
      best = std::min(best, closest_point_on_triangle(p, a, b, c).squared_distance);
    }
    const SurfacePoint s = tree.closest_point(p, direction, min_cosine);
    if (std::isinf(best)) {  // nothing qualifies: the unfiltered answer
      EXPECT_NEAR(s.squared_distance, tree.closest_point(p).squared_distance, 1e-12);
    } else {
      EXPECT_NEAR(s.squared_distance, best, 1e-12);
      if (s.squared_distance > tree.closest_point(p).squared_distance + 1e-9) ++filtered_differs;
    }
  }
  EXPECT_GT(filtered_differs, 10);  // the filter did change answers
}

TEST(ClosestPoint, AHintNeverChangesTheAnswer) {
  // A hint only bounds the search: the answer is the same triangle with the same coordinates,
  // bit for bit, whatever the hint (near, far, rejected by the filter, out of range). Points
  // above grid vertices are ties between the triangles around the vertex: the first in the
  // descent's order must win with a hint too.
  const auto mesh = test_meshes::grid(9, 11, 2.0, 1.5, 0.3);
  const TriangleTree tree(mesh.V, mesh.F);
  std::mt19937 rng(17);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> x(-0.5, 2.5), y(-0.5, 2.0), z(-1.0, 1.0);
  std::uniform_int_distribution<Index> face(0, mesh.F.rows() - 1);
  auto same = [](const SurfacePoint& a, const SurfacePoint& b) {
    return a.face == b.face && a.barycentric == b.barycentric && a.point == b.point &&
           a.squared_distance == b.squared_distance;
  };
  int compared = 0;
  for (int trial = 0; trial < 400; ++trial) {
    Eigen::Vector3d p(x(rng), y(rng), z(rng));
    if (trial % 4 == 0) p = mesh.V.row(face(rng) % mesh.V.rows()).transpose() + Eigen::Vector3d(0, 0, 0.5);
    const Eigen::Vector3d direction = Eigen::Vector3d(normal(rng), normal(rng), normal(rng) + 1.0).normalized();
    const SurfacePoint plain = tree.closest_point(p);
    const SurfacePoint filtered = tree.closest_point(p, direction, 0.7);
    std::vector<Index> hints = {plain.face, filtered.face, face(rng), face(rng), -1, mesh.F.rows() + 5};
    for (Index h : hints) {
      EXPECT_TRUE(same(tree.closest_point(p, h), plain)) << "trial " << trial << " hint " << h;
      EXPECT_TRUE(same(tree.closest_point(p, direction, 0.7, h), filtered)) << "trial " << trial << " hint " << h;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 2400);
}

TEST(ClosestPoint, VerticesProjectOntoThemselves) {
  const auto mesh = test_meshes::grid(6, 5, 1.0, 1.0, 0.3);
  const auto points = closest_points(mesh.V, mesh.F, mesh.V);
  for (Index i = 0; i < mesh.V.rows(); ++i) {
    EXPECT_LT(points[static_cast<size_t>(i)].squared_distance, 1e-28);
  }
}

// ---- rbf_warp.hpp --------------------------------------------------------------------

class RbfWarpKernels : public ::testing::TestWithParam<RbfKernel> {};

TEST_P(RbfWarpKernels, InterpolatesLandmarksExactly) {
  std::mt19937 rng(3);
  std::normal_distribution<double> normal(0.0, 1.0);
  Vertices centers(20, 3), targets(20, 3);
  for (Index i = 0; i < 20; ++i) {
    centers.row(i) << normal(rng), normal(rng), normal(rng);
    targets.row(i) = 1.5 * centers.row(i) +
                     0.3 * Eigen::RowVector3d(normal(rng), normal(rng), normal(rng));
  }
  const RbfWarp warp(centers, targets, GetParam());
  EXPECT_LT((warp.apply(centers) - targets).cwiseAbs().maxCoeff(), 1e-10);
}

TEST_P(RbfWarpKernels, ReproducesAffineMapsAndTheIdentity) {
  std::mt19937 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  Vertices centers(12, 3), X(50, 3);
  for (Index i = 0; i < centers.rows(); ++i) centers.row(i) << normal(rng), normal(rng), normal(rng);
  for (Index i = 0; i < X.rows(); ++i) X.row(i) << normal(rng), normal(rng), normal(rng);
  const RbfWarp identity(centers, centers, GetParam());
  EXPECT_LT((identity.apply(X) - X).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(identity.rbf_weights().cwiseAbs().maxCoeff(), 1e-12);

  Eigen::Matrix3d A;
  A << 1.2, 0.1, -0.3, 0.0, 0.8, 0.2, 0.4, -0.1, 1.1;
  const Eigen::RowVector3d t(3.0, -1.0, 0.5);
  const Vertices targets = (centers * A.transpose()).rowwise() + t;
  const RbfWarp affine(centers, targets, GetParam());
  const Vertices expected = (X * A.transpose()).rowwise() + t;
  EXPECT_LT((affine.apply(X) - expected).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((affine.affine_matrix() - A).cwiseAbs().maxCoeff(), 1e-10);
  EXPECT_LT((affine.affine_offset() - t.transpose()).cwiseAbs().maxCoeff(), 1e-10);
}

INSTANTIATE_TEST_SUITE_P(Kernels, RbfWarpKernels,
                         ::testing::Values(RbfKernel::multiquadric, RbfKernel::biharmonic));

TEST(RbfWarp, RejectsTooFewCoincidentOrCoplanarCenters) {
  Vertices three(3, 3);
  three << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  expect_invalid([&] { RbfWarp(three, three); }, "at least 4 landmarks");
  Vertices planar(5, 3);
  planar << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 2, 3, 0;
  expect_invalid([&] { RbfWarp(planar, planar); }, "coplanar");
  Vertices coincident(5, 3);
  coincident << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 0, 0;
  expect_invalid([&] { RbfWarp(coincident, coincident); },
                 "centers has two landmarks at the same position (1 and 4");
  Vertices fewer(4, 3);
  fewer << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
  expect_invalid([&] { RbfWarp(coincident, fewer); }, "targets must have one row per centre");
  expect_invalid([] { parse_rbf_kernel("gaussian"); }, "kernel must be");
}

// ---- expression_cloning.hpp ----------------------------------------------------------

TEST(ExpressionCloning, SelfTransferReproducesTheReference) {
  const auto mesh = test_meshes::grid(10, 12, 1.0, 1.0, 0.3);
  const std::vector<Index> landmarks = nine_landmarks(10, 12);
  const ExpressionCloning cloning(mesh.V, mesh.F, mesh.V, mesh.F, landmarks, landmarks);
  EXPECT_LT((cloning.warped_reference() - mesh.V).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(cloning.projection_distances().maxCoeff(), 1e-12);
  const Vertices r = displaced(mesh.V);
  EXPECT_LT(relative(cloning.transfer(r), r), 1e-9);
  EXPECT_LT(relative(cloning.transfer(mesh.V), mesh.V), 1e-15);
}

TEST(ExpressionCloning, RotatedAndScaledSourceGetsRotatedAndScaledMotion) {
  const auto mesh = test_meshes::grid(10, 12, 1.0, 1.0, 0.3);
  const std::vector<Index> landmarks = nine_landmarks(10, 12);
  const Eigen::Matrix3d Q =
      Eigen::AngleAxisd(0.7, Eigen::Vector3d(1.0, 2.0, -0.5).normalized()).toRotationMatrix();
  const double c = 2.5;
  const Eigen::RowVector3d t(1.0, -3.0, 0.25);
  const Vertices source = ((c * mesh.V * Q.transpose()).rowwise() + t).eval();
  const ExpressionCloning cloning(source, mesh.F, mesh.V, mesh.F, landmarks, landmarks);
  const Vertices r = displaced(mesh.V);
  const Vertices expected = ((c * r * Q.transpose()).rowwise() + t).eval();
  EXPECT_LT(relative(cloning.transfer(r), expected), 1e-9);
  EXPECT_NEAR(cloning.local_scales().mean(), c, 1e-9);
}

TEST(ExpressionCloning, DifferentTopologyFollowsTheSmoothMotion) {
  // Reference: a 12 x 12 grid; source: an 8 x 6 grid of the same surface (other vertices,
  // other triangles). The landmarks are the 9 points both grids share.
  const auto reference = test_meshes::grid(12, 12, 1.0, 1.0, 0.3);
  const auto source = test_meshes::grid(8, 6, 1.0, 1.0, 0.3);
  const ExpressionCloning cloning(source.V, source.F, reference.V, reference.F,
                                  nine_landmarks(8, 6), nine_landmarks(12, 12));
  EXPECT_EQ(cloning.vertex_count(), source.V.rows());
  EXPECT_EQ(cloning.reference_vertex_count(), reference.V.rows());
  const Vertices o = cloning.transfer(displaced(reference.V));
  ASSERT_EQ(o.rows(), source.V.rows());
  ASSERT_TRUE(o.allFinite());
  const Vertices expected_motion = displaced(source.V) - source.V;
  const double error = relative(Vertices(o - source.V), expected_motion);
  EXPECT_LT(error, 0.02) << "relative error of the transferred motion " << error;
  EXPECT_LT(relative(cloning.transfer(reference.V), source.V), 1e-15);
}

TEST(ExpressionCloning, TransferManyEqualsTransfer) {
  const auto reference = test_meshes::grid(12, 12, 1.0, 1.0, 0.3);
  const auto source = test_meshes::grid(8, 6, 1.0, 1.0, 0.3);
  const ExpressionCloning cloning(source.V, source.F, reference.V, reference.F,
                                  nine_landmarks(8, 6), nine_landmarks(12, 12),
                                  RbfKernel::biharmonic);
  const Vertices r1 = displaced(reference.V, 0.05), r2 = displaced(reference.V, -0.02);
  Vertices stacked(2 * r1.rows(), 3);
  stacked << r1, r2;
  const Vertices many = cloning.transfer_many(stacked, 2);
  const Index n = source.V.rows();
  EXPECT_EQ((many.topRows(n) - cloning.transfer(r1)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((many.bottomRows(n) - cloning.transfer(r2)).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(cloning.transfer_many(Vertices(0, 3), 0).rows(), 0);
  const auto list = cloning.transfer_many(std::vector<Eigen::MatrixXd>{r1, r2});
  EXPECT_EQ((list[1] - cloning.transfer(r2)).cwiseAbs().maxCoeff(), 0.0);
}

TEST(ExpressionCloning, ConstTransferIsSafeFromSeveralThreads) {
  const auto reference = test_meshes::grid(12, 12, 1.0, 1.0, 0.3);
  const auto source = test_meshes::grid(8, 6, 1.0, 1.0, 0.3);
  const ExpressionCloning cloning(source.V, source.F, reference.V, reference.F,
                                  nine_landmarks(8, 6), nine_landmarks(12, 12));
  std::vector<Vertices> inputs, expected, results(8);
  for (int k = 0; k < 8; ++k) {
    inputs.push_back(displaced(reference.V, 0.01 * (k + 1)));
    expected.push_back(cloning.transfer(inputs.back()));
  }
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int k = t; k < 8; k += 4) results[static_cast<size_t>(k)] = cloning.transfer(inputs[static_cast<size_t>(k)]);
    });
  }
  for (auto& thread : threads) thread.join();
  for (int k = 0; k < 8; ++k) {
    EXPECT_EQ((results[static_cast<size_t>(k)] - expected[static_cast<size_t>(k)]).cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(ExpressionCloning, RejectsBadInputNamingTheArgument) {
  const auto mesh = test_meshes::grid(10, 12, 1.0, 1.0, 0.3);
  const std::vector<Index> lm = nine_landmarks(10, 12);
  const Index n = mesh.V.rows();
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, {0, 1, 2}); },
                 "source_landmarks and reference_landmarks must have the same length");
  expect_invalid(
      [&] { ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, {0, 1, 2}, {0, 1, 2}); },
      "at least 4 landmarks");
  std::vector<Index> out_of_range = lm;
  out_of_range[3] = n;
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, out_of_range, lm); },
                 "source_landmarks[3] = " + std::to_string(n) + " is out of range");
  std::vector<Index> negative = lm;
  negative[0] = -1;
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, negative); },
                 "reference_landmarks[0] = -1 is out of range");
  std::vector<Index> duplicated = lm;
  duplicated[5] = duplicated[2];
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, duplicated); },
                 "reference_landmarks has vertex");
  const auto flat = test_meshes::grid(10, 12, 1.0, 1.0, 0.0);
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, flat.V, flat.F, lm, lm); },
                 "reference_landmarks (their positions on reference_neutral) must not be coplanar");
  Vertices nan = mesh.V;
  nan(4, 1) = std::nan("");
  expect_invalid([&] { ExpressionCloning(nan, mesh.F, mesh.V, mesh.F, lm, lm); },
                 "source_V has a non-finite coordinate");
  expect_invalid([&] { ExpressionCloning(mesh.V, mesh.F, nan, mesh.F, lm, lm); },
                 "reference_neutral has a non-finite coordinate");
  const ExpressionCloning cloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, lm);
  expect_invalid(
      [&] {
        ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, lm, RbfKernel::multiquadric, 4,
                          std::nan(""));
      },
      "projection_min_cosine must be in [-1, 1]");
  expect_invalid(
      [&] {
        ExpressionCloning(mesh.V, mesh.F, mesh.V, mesh.F, lm, lm, RbfKernel::multiquadric, -2);
      },
      "adjustment_rings must be in [0, 64]");
  expect_invalid([&] { cloning.transfer(mesh.V.topRows(5)); }, "reference_V must stack");
  expect_invalid([&] { cloning.transfer(nan); }, "reference_V has a non-finite coordinate");
  expect_invalid([&] { cloning.transfer(Eigen::MatrixXd::Zero(n, 2)); },
                 "reference_V must have 3 columns");
}

// ---- example_based_cloning.hpp -------------------------------------------------------

namespace {

struct KeySet {
  Vertices source_keys, reference_keys;
};

/// k keys: the reference's from smooth fields, the source's from other smooth fields.
KeySet make_keys(const Vertices& source, const Vertices& reference, int k) {
  KeySet keys;
  keys.source_keys.resize(k * source.rows(), 3);
  keys.reference_keys.resize(k * reference.rows(), 3);
  for (int j = 0; j < k; ++j) {
    for (Index i = 0; i < reference.rows(); ++i) {
      const double x = reference(i, 0), y = reference(i, 1);
      keys.reference_keys.row(j * reference.rows() + i) =
          reference.row(i) + 0.05 * Eigen::RowVector3d(std::sin((j + 1) * x), std::cos((j + 2) * y),
                                                       std::sin(x * y * (j + 1)));
    }
    for (Index i = 0; i < source.rows(); ++i) {
      const double x = source(i, 0), y = source(i, 1);
      keys.source_keys.row(j * source.rows() + i) =
          source.row(i) + 0.07 * Eigen::RowVector3d(std::cos((j + 1) * y), x * (j + 1),
                                                    std::sin((j + 3) * x));
    }
  }
  return keys;
}

}  // namespace

TEST(ExampleBasedCloning, ReproducesEveryKeyAndTheNeutral) {
  const auto reference = test_meshes::grid(12, 12, 1.0, 1.0, 0.3);
  const auto source = test_meshes::grid(8, 6, 1.0, 1.0, 0.2);
  const int k = 4;
  const KeySet keys = make_keys(source.V, reference.V, k);
  const ExampleBasedCloning cloning(source.V, source.F, keys.source_keys, reference.V,
                                    keys.reference_keys, k);
  const Index n = source.V.rows(), n_r = reference.V.rows();
  for (int j = 0; j < k; ++j) {
    const Vertices key = keys.reference_keys.middleRows(j * n_r, n_r);
    const Vertices expected = keys.source_keys.middleRows(j * n, n);
    EXPECT_LT(relative(cloning.transfer(key), expected), 1e-12) << "key " << j;
    const Eigen::MatrixXd alpha = cloning.weights(key);
    EXPECT_LT((alpha - Eigen::VectorXd::Unit(k, j)).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_LT(relative(cloning.transfer(reference.V), source.V), 1e-15);
  // A combination of keys gives the same combination of source keys.
  Vertices mix = reference.V;
  Vertices expected_mix = source.V;
  for (int j = 0; j < k; ++j) {
    mix += (0.3 + 0.2 * j) * (keys.reference_keys.middleRows(j * n_r, n_r) - reference.V);
    expected_mix += (0.3 + 0.2 * j) * (keys.source_keys.middleRows(j * n, n) - source.V);
  }
  EXPECT_LT(relative(cloning.transfer(mix), expected_mix), 1e-12);
  const Vertices many = cloning.transfer_many(keys.reference_keys, k);
  EXPECT_LT(relative(many, keys.source_keys), 1e-12);
}

TEST(ExampleBasedCloning, RejectsBadInputNamingTheArgument) {
  const auto reference = test_meshes::grid(12, 12, 1.0, 1.0, 0.3);
  const auto source = test_meshes::grid(8, 6, 1.0, 1.0, 0.2);
  const KeySet keys = make_keys(source.V, reference.V, 3);
  expect_invalid(
      [&] {
        ExampleBasedCloning(source.V, source.F, keys.source_keys, reference.V,
                            keys.reference_keys, 2);
      },
      "source_keys must stack 2 shapes");
  expect_invalid(
      [&] {
        ExampleBasedCloning(source.V, source.F, keys.source_keys, reference.V,
                            keys.reference_keys.topRows(2 * reference.V.rows()), 3);
      },
      "reference_keys must stack 3 shapes");
  Vertices dependent = keys.reference_keys;
  dependent.middleRows(2 * reference.V.rows(), reference.V.rows()) = reference.V;  // = neutral
  expect_invalid(
      [&] {
        ExampleBasedCloning(source.V, source.F, keys.source_keys, reference.V, dependent, 3);
      },
      "linearly dependent");
  Vertices nan = keys.source_keys;
  nan(7, 2) = std::numeric_limits<double>::infinity();
  expect_invalid(
      [&] { ExampleBasedCloning(source.V, source.F, nan, reference.V, keys.reference_keys, 3); },
      "source_keys has a non-finite coordinate");
  expect_invalid(
      [&] {
        ExampleBasedCloning(source.V, source.F, keys.source_keys, reference.V,
                            keys.reference_keys, 0);
      },
      "at least one key shape");
  const ExampleBasedCloning cloning(source.V, source.F, keys.source_keys, reference.V,
                                    keys.reference_keys, 3);
  expect_invalid([&] { cloning.transfer(source.V); }, "reference_V must stack 1 shapes");
}
