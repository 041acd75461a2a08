// The methods through a Correspondence (methods/*.hpp, their Correspondence constructors) and the
// coverage falloff they fade motion with (geometry/coverage_falloff.hpp), on meshes built in code
// whose correspondence is known exactly.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/geometry/coverage_falloff.hpp>
#include <blendcore/methods/contact_aware_transfer.hpp>
#include <blendcore/methods/deformation_transfer.hpp>
#include <blendcore/methods/delta_transfer.hpp>
#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_meshes::grid;
using test_meshes::Mesh;
using test_support::expect_invalid;

/// The identity correspondence of a mesh onto itself (vertex i -> a triangle holding it, weight 1
/// at its corner), with the source placed by `similarity` and `covered` as given.
Correspondence self_correspondence(const Mesh& reference, const Similarity& similarity,
                                   std::vector<std::uint8_t> covered) {
  const Index n = reference.V.rows();
  std::vector<int> triangle(static_cast<size_t>(n), -1);
  Vertices barycentric = Vertices::Zero(n, 3);
  for (Index f = 0; f < reference.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int v = reference.F(f, k);
      if (triangle[static_cast<size_t>(v)] >= 0) continue;
      triangle[static_cast<size_t>(v)] = static_cast<int>(f);
      barycentric(v, k) = 1.0;
    }
  }
  return Correspondence(triangle, barycentric, std::move(covered), similarity,
                        similarity.to_source(reference.V), reference.F);
}

/// A blendshape of the grid: the right part bent upwards, the rest still.
Vertices bent(const Vertices& V) {
  Vertices out = V;
  for (Index i = 0; i < V.rows(); ++i) {
    const double x = V(i, 0);
    if (x > 0.5) out(i, 2) += 0.4 * (x - 0.5) * (x - 0.5);
  }
  return out;
}

Similarity placed() {
  Similarity s;
  s.scale = 10.0;
  s.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 1.0, 0.3).normalized()).toRotationMatrix();
  s.translation = Eigen::Vector3d(1.0, -2.0, 0.5);
  return s;
}

TEST(CoverageFalloff, EdgeDistanceAndSmoothStepOnAGrid) {
  const Mesh m = grid(10, 10);  // spacing 0.1 over the unit square
  std::vector<std::uint8_t> covered(static_cast<size_t>(m.V.rows()), 0);
  for (Index i = 0; i < m.V.rows(); ++i) covered[static_cast<size_t>(i)] = m.V(i, 0) <= 0.2 + 1e-12;
  const Eigen::VectorXd d = distance_to_covered(m.V, m.F, covered);
  const Eigen::VectorXd w = coverage_falloff(m.V, m.F, covered, 0.5);
  for (Index i = 0; i < m.V.rows(); ++i) {
    // along the grid's horizontal edges the shortest path is x - 0.2
    EXPECT_NEAR(d(i), std::max(0.0, m.V(i, 0) - 0.2), 1e-12);
    const double t = std::clamp(1.0 - d(i) / 0.5, 0.0, 1.0);
    EXPECT_DOUBLE_EQ(w(i), t * t * (3.0 - 2.0 * t));
  }
  std::vector<std::uint8_t> none(static_cast<size_t>(m.V.rows()), 0);
  EXPECT_TRUE(std::isinf(distance_to_covered(m.V, m.F, none)(0)));
  EXPECT_EQ(coverage_falloff(m.V, m.F, none, 0.5).maxCoeff(), 0.0);
  expect_invalid([&] { coverage_falloff(m.V, m.F, covered, 0.0); }, "band");
  expect_invalid([&] { coverage_falloff(m.V, m.F, std::vector<std::uint8_t>(3, 1), 0.5); }, "covered");
}

TEST(TransferThroughCorrespondence, ResultsFollowTheSimilarity) {
  // The same mesh as source, placed by a similarity: each method through the exact
  // correspondence gives the similarity applied to its same-topology result.
  const Mesh reference = grid(8, 9, 1.0, 0.8, 0.3);
  const Vertices shape = bent(reference.V);
  const Similarity s = placed();
  const Vertices source = s.to_source(reference.V);
  const Correspondence corr =
      self_correspondence(reference, s, std::vector<std::uint8_t>(static_cast<size_t>(reference.V.rows()), 1));
  const double size = 10.0;

  const Vertices dt_same = DeformationTransfer(reference.V, reference.F, reference.V, reference.F).transfer(shape);
  const Vertices dt = DeformationTransfer(source, reference.F, reference.V, reference.F, corr).transfer(shape);
  EXPECT_LT((dt - s.to_source(dt_same)).cwiseAbs().maxCoeff(), 1e-9 * size);

  const Vertices ca_same = ContactAwareTransfer(reference.V, reference.F, reference.V, reference.F).transfer(shape);
  const Vertices ca = ContactAwareTransfer(source, reference.F, reference.V, reference.F, RowMatrixXd(0, 3), 0, corr)
                          .transfer(shape);
  EXPECT_LT((ca - s.to_source(ca_same)).cwiseAbs().maxCoeff(), 1e-9 * size);

  const Vertices delta = DeltaTransfer(source, reference.F, reference.V, corr).transfer(shape);
  EXPECT_LT((delta - s.to_source(shape)).cwiseAbs().maxCoeff(), 1e-9 * size);
  // and the neutral transfers to the source
  EXPECT_LT((DeltaTransfer(source, reference.F, reference.V, corr).transfer(reference.V) - source)
                .cwiseAbs()
                .maxCoeff(),
            1e-12 * size);
}

TEST(TransferThroughCorrespondence, UncoveredVerticesFarAwayStayExactlyAtRest) {
  const Mesh reference = grid(10, 10, 1.0, 1.0, 0.2);
  std::vector<std::uint8_t> covered(static_cast<size_t>(reference.V.rows()), 0);
  for (Index i = 0; i < reference.V.rows(); ++i) covered[static_cast<size_t>(i)] = reference.V(i, 0) >= 0.4;
  const Correspondence corr = self_correspondence(reference, Similarity{}, covered);
  const Vertices shape = bent(reference.V);
  const DeformationTransfer dt(reference.V, reference.F, reference.V, reference.F, corr, 0.2);
  const ContactAwareTransfer ca(reference.V, reference.F, reference.V, reference.F, RowMatrixXd(0, 3), 0, corr,
                                ContactAwareOptions{std::nullopt, 1.0, 10.0, 0.1, 0.0, 0.0, 0.01, 0.2});
  for (const auto& [anchors, out] : {std::pair{dt.anchors(), dt.transfer(shape)},
                                     std::pair{ca.anchors(), ca.transfer(shape)}}) {
    // anchored: farther than 0.2 from x = 0.4, i.e. x < 0.2 (within rounding of the grid)
    ASSERT_FALSE(anchors.empty());
    for (int v : anchors) {
      EXPECT_LT(reference.V(v, 0), 0.2 + 1e-9);
      EXPECT_EQ((out.row(v) - reference.V.row(v)).cwiseAbs().maxCoeff(), 0.0);
    }
    // the covered, bent part moves
    double moved = 0.0;
    for (Index i = 0; i < reference.V.rows(); ++i) moved = std::max(moved, (out.row(i) - reference.V.row(i)).norm());
    EXPECT_GT(moved, 0.05);
  }
  const DeltaTransfer delta(reference.V, reference.F, reference.V, corr, 0.2);
  const Vertices out = delta.transfer(shape);
  for (Index i = 0; i < reference.V.rows(); ++i) {
    if (reference.V(i, 0) < 0.2 - 1e-9) EXPECT_EQ((out.row(i) - reference.V.row(i)).norm(), 0.0);
  }
}

TEST(ContactAwareTransfer, ClosesASlitThatTheSourceJoinsWithTriangles) {
  // The reference: a 12 x 12 grid with a slit (row 5, columns 2..8 removed), closed by its
  // blendshape (the upper lid, row 6, comes down onto the lower one). The source: the same
  // vertices with a taller slit, but the slit filled by the grid's own triangles (the lids
  // joined, as MediaPipe's), through the exact vertex-to-vertex correspondence.
  const int rows = 12, cols = 12;
  const Mesh grid_mesh = grid(rows, cols, 1.0, 1.0, 0.0);
  auto id = [cols](int i, int j) { return i * (cols + 1) + j; };
  Faces slit(grid_mesh.F.rows() - 2 * 7, 3);
  std::vector<int> joining;  // the source triangles inside the slit
  Index row = 0;
  for (Index f = 0; f < grid_mesh.F.rows(); ++f) {
    const Index square = f / 2, i = square / cols, j = square % cols;
    if (i == 5 && j >= 2 && j <= 8) {
      joining.push_back(static_cast<int>(f));
      continue;
    }
    slit.row(row++) = grid_mesh.F.row(f);
  }
  const Mesh reference{grid_mesh.V, slit};
  const double h = 1.0 / rows;
  Vertices closed = reference.V;
  for (int i = 6; i <= rows; ++i) {
    for (int j = 3; j <= 8; ++j) closed(id(i, j), 1) -= h * std::exp(-0.7 * (i - 6));
  }
  Vertices S = reference.V;
  for (int i = 6; i <= rows; ++i) {
    for (int j = 0; j <= cols; ++j) S(id(i, j), 1) += 0.5 * h;
  }
  const Correspondence corr = self_correspondence(
      reference, Similarity{}, std::vector<std::uint8_t>(static_cast<size_t>(S.rows()), 1));
  auto lid_gap = [&](const Vertices& X) {
    double sum = 0.0;
    for (int j = 3; j <= 8; ++j) sum += (X.row(id(6, j)) - X.row(id(5, j))).norm();
    return sum / 6.0;
  };
  const ContactAwareTransfer joined(S, grid_mesh.F, reference.V, reference.F, closed, 1, corr);
  ASSERT_EQ(joined.closed_openings().size(), 1u);
  EXPECT_TRUE(joined.openings().size() == 1u);  // the slit, carried onto the source's vertices
  const std::vector<int>& bridged = joined.bridged_faces();
  EXPECT_GE(bridged.size(), 10u);
  for (int f : bridged) EXPECT_NE(std::find(joining.begin(), joining.end(), f), joining.end());
  for (int f : joined.contacts().face) {
    EXPECT_EQ(std::find(bridged.begin(), bridged.end(), f), bridged.end());
  }
  ContactAwareOptions off;
  off.bridge_openings = false;
  const ContactAwareTransfer plain(S, grid_mesh.F, reference.V, reference.F, closed, 1, corr, off);
  EXPECT_TRUE(plain.bridged_faces().empty());
  const double neutral_gap = lid_gap(S);
  // measured: bridged 0.008 of the neutral gap, without bridging 0.14
  EXPECT_LT(lid_gap(joined.transfer(closed)), 0.05 * neutral_gap);
  EXPECT_GT(lid_gap(plain.transfer(closed)), 0.1 * neutral_gap);
  EXPECT_LT((joined.transfer(reference.V) - S).cwiseAbs().maxCoeff(), 1e-10);  // neutral -> source
  // With the slit open on the source too, nothing is bridged and the result is unchanged.
  const ContactAwareTransfer holed(S, slit, reference.V, reference.F, closed, 1, corr);
  const ContactAwareTransfer holed_off(S, slit, reference.V, reference.F, closed, 1, corr, off);
  EXPECT_TRUE(holed.closed_openings().empty());
  EXPECT_TRUE(holed.bridged_faces().empty());
  EXPECT_EQ(holed.transfer(closed), holed_off.transfer(closed));
}

TEST(TransferThroughCorrespondence, CorrespondenceForAnotherMeshIsRefused) {
  const Mesh reference = grid(4, 4);
  const Mesh other = grid(5, 5);
  const Correspondence corr =
      self_correspondence(reference, Similarity{}, std::vector<std::uint8_t>(static_cast<size_t>(reference.V.rows()), 1));
  expect_invalid([&] { DeformationTransfer(other.V, other.F, reference.V, reference.F, corr); }, "correspondence");
  expect_invalid([&] { DeformationTransfer(reference.V, reference.F, other.V, other.F, corr); }, "correspondence");
  expect_invalid([&] { DeltaTransfer(other.V, other.F, reference.V, corr); }, "correspondence");
  expect_invalid(
      [&] { ContactAwareTransfer(other.V, other.F, reference.V, reference.F, RowMatrixXd(0, 3), 0, corr); },
      "correspondence");
  expect_invalid([&] { DeformationTransfer(reference.V, reference.F, reference.V, reference.F, corr, -1.0); },
                 "falloff_band");
  expect_invalid([&] { DeltaTransfer(reference.V, reference.F, reference.V, corr).transfer(other.V); }, "reference_V");
}

}  // namespace
}  // namespace blendcore
