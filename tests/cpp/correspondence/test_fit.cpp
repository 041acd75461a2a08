// Tests of the correspondence fit and its stages (correspondence/*.hpp) on meshes built in code
// whose true correspondence is known.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/correspondence/deformation_graph.hpp>
#include <blendcore/correspondence/fit.hpp>
#include <blendcore/correspondence/similarity_alignment.hpp>
#include <blendcore/correspondence/surface_matching.hpp>
#include <blendcore/correspondence/vertex_fit.hpp>
#include <cmath>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

double height(double u, double v) { return test_meshes::relief_height(u, v); }

test_meshes::Mesh patch(int rows, int cols, double bend, Eigen::MatrixXd* uv = nullptr) {
  return test_meshes::relief_patch(rows, cols, bend, uv);
}

Similarity some_similarity() {
  Similarity s;
  s.scale = 7.5;
  s.rotation = Eigen::AngleAxisd(2.2, Eigen::Vector3d(0.3, -1.0, 0.6).normalized()).toRotationMatrix();
  s.translation = Eigen::Vector3d(30.0, -4.0, 11.0);
  return s;
}

/// Mean distance, over the covered source vertices, between the reference point the fit
/// gives and the true one, (u, v, height(u, v)) of the reference patch.
double mean_error(const Correspondence& c, const test_meshes::Mesh& reference, const Eigen::MatrixXd& uv) {
  const Vertices at = c.sample(reference.V);
  double total = 0.0;
  Index count = 0;
  for (Index i = 0; i < at.rows(); ++i) {
    if (!c.covered()[static_cast<size_t>(i)]) continue;
    const Eigen::RowVector3d truth(uv(i, 0), uv(i, 1), height(uv(i, 0), uv(i, 1)));
    total += (at.row(i) - truth).norm();
    ++count;
  }
  return count ? total / static_cast<double>(count) : 1e9;
}

TEST(SurfaceMatching, RejectsBoundaryAndOppositeNormals) {
  const test_meshes::Mesh g = test_meshes::grid(4, 4);  // z = 0, normals +z
  const MatchSurface surface(g.V, g.F);
  const Eigen::Vector3d up(0, 0, 1);
  SurfaceMatch inside = surface.match(Eigen::Vector3d(0.4, 0.6, 0.2), up, 0.5);
  EXPECT_TRUE(inside.valid);
  EXPECT_NEAR(inside.distance, 0.2, 1e-12);
  EXPECT_LT((inside.point - Eigen::Vector3d(0.4, 0.6, 0.0)).norm(), 1e-12);
  SurfaceMatch beyond = surface.match(Eigen::Vector3d(1.5, 0.5, 0.0), up, 0.5);
  EXPECT_TRUE(beyond.boundary);
  EXPECT_FALSE(beyond.valid);
  SurfaceMatch flipped = surface.match(Eigen::Vector3d(0.4, 0.6, 0.2), -up, 0.5);
  EXPECT_FALSE(flipped.normal_compatible);
  EXPECT_FALSE(flipped.valid);
  const auto flags = boundary_vertex_flags(g.F, g.V.rows());
  int count = 0;
  for (auto f : flags) count += f;
  EXPECT_EQ(count, 16);  // the 5x5 grid's rim
}

TEST(SurfaceMatching, ARefittedTreeAnswersAsANewOne) {
  const test_meshes::Mesh a = patch(12, 12, 0.0);
  const test_meshes::Mesh b = patch(12, 12, 1.0);  // same triangles, moved
  MatchSurface refitted(a.V, a.F);
  refitted.refit(b.V);
  const MatchSurface fresh(b.V, b.F);
  const Eigen::Vector3d up(0, 0, 1);
  for (int k = 0; k < 200; ++k) {
    const Eigen::Vector3d p(std::sin(k * 1.3) * 1.2, std::cos(k * 0.7) * 1.2, std::sin(k * 0.3));
    const SurfaceMatch x = refitted.match(p, up, 0.2), y = fresh.match(p, up, 0.2);
    EXPECT_NEAR(x.distance, y.distance, 1e-12);
    EXPECT_EQ(x.valid, y.valid);
  }
  expect_invalid([&] { refitted.refit(b.V.topRows(5)); }, "V must have shape");
}

TEST(SurfaceMatching, HintsAndGivenNormalsChangeNoMatch) {
  const test_meshes::Mesh a = patch(14, 14, 0.0);
  const test_meshes::Mesh b = patch(14, 14, 0.7);
  const MatchSurface surface(a.V, a.F);
  Vertices P(300, 3), N(300, 3);
  for (Index k = 0; k < P.rows(); ++k) {
    P.row(k) << std::sin(k * 1.3) * 1.2, std::cos(k * 0.7) * 1.2, std::sin(k * 0.3);
    N.row(k) = Eigen::RowVector3d(std::sin(k * 0.9), std::cos(k * 1.1), 1.5).normalized();
  }
  const auto plain = surface.match_all(P, N, 0.5, 1);
  std::vector<Index> hints(static_cast<size_t>(P.rows()));
  for (size_t k = 0; k < hints.size(); ++k) hints[k] = k % 3 == 0 ? plain[k].face : static_cast<Index>((k * 7) % a.F.rows());
  const auto hinted = surface.match_all(P, N, 0.5, 2, hints);
  for (size_t k = 0; k < plain.size(); ++k) {
    EXPECT_EQ(hinted[k].face, plain[k].face);
    EXPECT_EQ(hinted[k].barycentric, plain[k].barycentric);
    EXPECT_EQ(hinted[k].distance, plain[k].distance);
    EXPECT_EQ(hinted[k].valid, plain[k].valid);
  }
  expect_invalid([&] { surface.match_all(P, N, 0.5, 1, std::vector<Index>(3, 0)); }, "hints must be empty");
  // refit with the normals given answers as refit computing them
  MatchSurface x(a.V, a.F), y(a.V, a.F);
  x.refit(b.V);
  y.refit(b.V, vertex_normals(b.V, b.F));
  const auto mx = x.match_all(P, N, 0.5, 1), my = y.match_all(P, N, 0.5, 1);
  for (size_t k = 0; k < mx.size(); ++k) {
    EXPECT_EQ(mx[k].face, my[k].face);
    EXPECT_EQ(mx[k].normal, my[k].normal);
  }
  expect_invalid([&] { y.refit(b.V, b.V.topRows(4)); }, "N must have shape");
  EXPECT_EQ(boundary_vertex_flags(a.F, boundary_edge_flags(a.F, a.V.rows()), a.V.rows()),
            boundary_vertex_flags(a.F, a.V.rows()));
}

TEST(SurfaceMatching, AMatchWithinADistanceIsTheMatchOrNone) {
  // Points from on the surface to 2 units off it: within the limit the match is match()'s to
  // the bit; beyond it, none (invalid, infinitely far), normal-filtered or not.
  const test_meshes::Mesh a = patch(14, 14, 0.0);
  const MatchSurface surface(a.V, a.F);
  Vertices P(400, 3), N(400, 3);
  for (Index k = 0; k < P.rows(); ++k) {
    P.row(k) << std::sin(k * 1.3) * 1.5, std::cos(k * 0.7) * 1.5, 2.0 * std::sin(k * 0.3);
    N.row(k) = Eigen::RowVector3d(std::sin(k * 0.9), std::cos(k * 1.1), 1.5).normalized();
  }
  for (double cosine : {0.5, -2.0}) {
    for (double limit : {0.0, 0.05, 0.3, 1.0}) {
      const auto plain = surface.match_all(P, N, cosine, 1);
      const auto within = surface.match_all_within(P, N, cosine, limit, 2);
      int inside = 0, outside = 0;
      for (size_t k = 0; k < plain.size(); ++k) {
        // the limit applies to the normal-compatible triangles (match() falls back to the
        // plain closest point when none is compatible: then it is no valid match)
        const bool near = plain[k].distance <= limit && plain[k].normal_compatible;
        if (near) {
          ++inside;
          EXPECT_EQ(within[k].face, plain[k].face);
          EXPECT_EQ(within[k].barycentric, plain[k].barycentric);
          EXPECT_EQ(within[k].distance, plain[k].distance);
          EXPECT_EQ(within[k].valid, plain[k].valid);
          EXPECT_EQ(within[k].boundary, plain[k].boundary);
        } else if (plain[k].distance > limit) {
          ++outside;
          EXPECT_FALSE(within[k].valid);
          EXPECT_EQ(within[k].face, -1);
          EXPECT_TRUE(std::isinf(within[k].distance));
        }
      }
      if (limit >= 1.0) EXPECT_GT(inside, 100) << limit;
      if (limit == 0.3) EXPECT_GT(inside, 0) << limit;
      if (limit <= 0.3) EXPECT_GT(outside, 50) << limit;
    }
  }
  const TriangleTree tree(a.V, a.F);
  expect_invalid([&] { tree.closest_point_within(Eigen::Vector3d::Zero(), nullptr, 0.0, -1.0); },
                 "max_distance must be >= 0");
}

TEST(SimilarityAlignment, UmeyamaRecoversASimilarity) {
  const test_meshes::Mesh p = patch(6, 6, 0.0);
  const Similarity truth = some_similarity();
  const Similarity s = similarity_from_points(p.V, truth.to_source(p.V));
  EXPECT_NEAR(s.scale, truth.scale, 1e-9);
  EXPECT_LT((s.rotation - truth.rotation).norm(), 1e-9);
  EXPECT_LT((s.translation - truth.translation).norm(), 1e-8);
}

TEST(SimilarityAlignment, FindsAnyRotationAndScaleWithoutInput) {
  const test_meshes::Mesh reference = patch(30, 30, 0.0);
  const Similarity truth = some_similarity();
  const test_meshes::Mesh other = patch(41, 37, 0.0);  // same surface, other triangles
  const Vertices source_V = truth.to_source(other.V);
  const MatchSurface source(source_V, other.F);
  const AlignmentResult a =
      align_similarity(reference.V, reference.F, source, mesh_moments(source_V, other.F), AlignmentOptions());
  EXPECT_NEAR(a.similarity.scale / truth.scale, 1.0, 0.01);
  EXPECT_LT(Eigen::AngleAxisd(a.similarity.rotation.transpose() * truth.rotation).angle(), 0.02);
  EXPECT_LT((a.similarity.translation - truth.translation).norm(), 0.02 * truth.scale);
}

TEST(DeformationGraph, WeightsAndARigidMotionReproduced) {
  const test_meshes::Mesh reference = patch(20, 20, 0.0);
  DeformationGraph g = build_deformation_graph(reference.V, reference.F, 40);
  EXPECT_EQ(g.nodes.rows(), 40);
  for (Index i = 0; i < reference.V.rows(); ++i) {
    EXPECT_NEAR(g.vertex_weights.row(i).sum(), 1.0, 1e-12);
    EXPECT_GE(g.vertex_nodes(i, 0), 0);
  }
  for (size_t j = 0; j < g.neighbours.size(); ++j) EXPECT_GE(g.neighbours[j].size(), 1u);
  // A rigid motion has zero smoothness and rigidity energy: the graph reaches it exactly.
  Similarity motion = some_similarity();
  motion.scale = 1.0;
  const Vertices targets = motion.to_source(reference.V);
  DeformationGraphSolver solver(std::move(g), reference.V);
  const std::vector<double> weights(static_cast<size_t>(reference.V.rows()), 1.0);
  for (int it = 0; it < 30; ++it) solver.step(targets, weights, 1.0, 0.1, {}, Vertices(0, 3), 0.0);
  EXPECT_LT((solver.deformed() - targets).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(VertexFit, ATranslationCostsNoStiffness) {
  const test_meshes::Mesh reference = patch(10, 10, 0.0);
  VertexFitSolver fit(reference.V, reference.F);
  Vertices targets = reference.V;
  targets.col(2).array() += 0.3;
  const std::vector<double> weights(static_cast<size_t>(reference.V.rows()), 1.0);
  const Vertices& X = fit.step(targets, weights, 10.0, {}, Vertices(0, 3), 0.0);
  EXPECT_LT((X - targets).cwiseAbs().maxCoeff(), 1e-6);
}

class Fit : public ::testing::Test {
 protected:
  test_meshes::Mesh reference = patch(36, 36, 0.0);
  Eigen::MatrixXd uv;
  test_meshes::Mesh source = patch(47, 43, 0.3, &uv);  // other topology, other shape
};

TEST_F(Fit, RecoversTheKnownCorrespondenceAnyPoseAndUnits) {
  const Similarity motion = some_similarity();
  const Vertices moved = motion.to_source(source.V);
  FitReport report;
  const Correspondence c = fit_correspondence(moved, source.F, reference.V, reference.F, {}, {},
                                              FitOptions(), &report);
  // 0.02 of a patch 2 units wide, about one tenth of the reference's edge length (0.056)
  EXPECT_LT(mean_error(c, reference, uv), 0.02);
  EXPECT_GT(report.covered_fraction, 0.9);
  EXPECT_NEAR(c.similarity().scale / motion.scale, 1.0, 0.05);
  EXPECT_LT(report.residual_p95, 0.01 * motion.scale);
  EXPECT_EQ(report.components.size(), 1u);
  EXPECT_TRUE(report.components[0].fitted);
  // The fitted reference lies on the source: its vertices' distances to the source surface.
  const MatchSurface surface(moved, source.F);
  const Vertices& fitted = c.fitted_reference();
  double worst = 0.0;
  for (Index i = 0; i < fitted.rows(); ++i) {
    const SurfaceMatch m = surface.match(fitted.row(i).transpose(), Eigen::Vector3d::Zero(), -2.0);
    if (!m.boundary) worst = std::max(worst, m.distance);
  }
  EXPECT_LT(worst, 0.05 * motion.scale);
}

TEST_F(Fit, MovesWithTheSourceExactly) {
  // The fit runs in the source's own canonical pose: a rotated, rescaled, moved copy gets the
  // same reference points (to the bit) and a similarity and fitted reference moved with it.
  const Similarity motion = some_similarity();
  const Correspondence a = fit_correspondence(source.V, source.F, reference.V, reference.F, {}, {});
  const Correspondence b = fit_correspondence(motion.to_source(source.V), source.F, reference.V, reference.F, {}, {});
  EXPECT_EQ(a.reference_triangles(), b.reference_triangles());
  EXPECT_EQ(a.barycentric(), b.barycentric());
  EXPECT_EQ(a.covered(), b.covered());
  EXPECT_NEAR(b.similarity().scale / a.similarity().scale, motion.scale, 1e-12 * motion.scale);
  EXPECT_LT((b.similarity().rotation - motion.rotation * a.similarity().rotation).norm(), 1e-12);
  const Vertices moved_fit = motion.to_source(a.fitted_reference());
  EXPECT_LT((b.fitted_reference() - moved_fit).cwiseAbs().maxCoeff(), 1e-12 * motion.scale * 2.0);
}

TEST_F(Fit, IsBitIdenticalAcrossRunsAndThreadCounts) {
  FitOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const Correspondence a = fit_correspondence(source.V, source.F, reference.V, reference.F, {}, {}, one);
  const Correspondence b = fit_correspondence(source.V, source.F, reference.V, reference.F, {}, {}, two);
  const Correspondence c = fit_correspondence(source.V, source.F, reference.V, reference.F, {}, {}, two);
  EXPECT_EQ(a.reference_triangles(), b.reference_triangles());
  EXPECT_EQ(a.barycentric(), b.barycentric());
  EXPECT_EQ(a.fitted_reference(), b.fitted_reference());
  EXPECT_EQ(b.fitted_reference(), c.fitted_reference());
  EXPECT_EQ(a.covered(), c.covered());
}

TEST_F(Fit, LeavesAnExtraComponentUncovered) {
  // A small closed "eyeball" (a tetrahedron) floating behind the patch.
  const test_meshes::Mesh ball = test_meshes::tetrahedron();
  Vertices V(source.V.rows() + ball.V.rows(), 3);
  V << source.V, (ball.V * 0.1).rowwise() + Eigen::RowVector3d(0.3, 0.2, -1.2);
  Faces F(source.F.rows() + ball.F.rows(), 3);
  F << source.F, ball.F.array() + static_cast<int>(source.V.rows());
  FitReport report;
  const Correspondence c = fit_correspondence(V, F, reference.V, reference.F, {}, {}, FitOptions(), &report);
  ASSERT_EQ(report.components.size(), 2u);
  EXPECT_TRUE(report.components[0].fitted);
  EXPECT_FALSE(report.components[1].fitted);
  for (Index i = source.V.rows(); i < V.rows(); ++i) EXPECT_EQ(c.covered()[static_cast<size_t>(i)], 0);
}

TEST_F(Fit, LandmarksAreCheckedAndUsed) {
  const std::vector<int> s{0, 100, 500}, r{0, 90, 400};
  expect_invalid([&] { fit_correspondence(source.V, source.F, reference.V, reference.F, s, {0, 1}); },
                 "source_landmarks and reference_landmarks must have the same length, got 3 and 2");
  expect_invalid([&] { fit_correspondence(source.V, source.F, reference.V, reference.F, {0, 1, 99999}, r); },
                 "source_landmarks[2] = 99999 is out of range");
  expect_invalid([&] { fit_correspondence(source.V, source.F, reference.V, reference.F, s, {0, 90, 90}); },
                 "reference_landmarks repeats vertex 90");
  // Corner landmarks (true pairs): the fit still recovers the map.
  const Index sc = source.V.rows() - 1, rc = reference.V.rows() - 1;
  const int scols = 43, rcols = 36;
  const std::vector<int> sl{0, static_cast<int>(sc), scols, static_cast<int>(sc) - scols};
  const std::vector<int> rl{0, static_cast<int>(rc), rcols, static_cast<int>(rc) - rcols};
  const Correspondence c = fit_correspondence(source.V, source.F, reference.V, reference.F, sl, rl);
  EXPECT_LT(mean_error(c, reference, uv), 0.02);
}

TEST(FitBadInput, RefusesASphereAndAPlaneWithTheFigures) {
  const test_meshes::Mesh reference = patch(30, 30, 0.0);
  // A flat plane: nothing of the patch's relief to fit onto.
  test_meshes::Mesh plane = test_meshes::grid(30, 30, 3.0, 3.0);
  expect_invalid([&] { fit_correspondence(plane.V, plane.F, reference.V, reference.F, {}, {}); },
                 "the reference could not be fitted onto this source");
  FitOptions force;
  force.force = true;
  FitReport report;
  fit_correspondence(plane.V, plane.F, reference.V, reference.F, {}, {}, force, &report);
  EXPECT_FALSE(report.accepted);
  EXPECT_NE(report.quality.find("alignment score"), std::string::npos);
  Vertices bad = plane.V;
  bad(3, 1) = std::nan("");
  expect_invalid([&] { fit_correspondence(bad, plane.F, reference.V, reference.F, {}, {}); }, "source_V");
  Faces badF = plane.F;
  badF(0, 0) = 100000;
  expect_invalid([&] { fit_correspondence(plane.V, badF, reference.V, reference.F, {}, {}); }, "source_F");
}

TEST(Components, LabelsLargestFirst) {
  Faces F(3, 3);
  F << 5, 6, 7, 0, 1, 2, 1, 2, 3;
  Index count = 0;
  const std::vector<int> label = connected_components(F, 9, &count);
  EXPECT_EQ(count, 4);  // {0,1,2,3}, {5,6,7}, then the lone vertices 4 and 8
  EXPECT_EQ(label[0], 0);
  EXPECT_EQ(label[3], 0);
  EXPECT_EQ(label[6], 1);
  EXPECT_EQ(label[4], 2);
  EXPECT_EQ(label[8], 3);
}

}  // namespace
}  // namespace blendcore
