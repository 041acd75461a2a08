// Tests of correspondence/correspondence.hpp: the result type's checks, the similarity's maps
// and sampling reference data at the source's points.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/correspondence/correspondence.hpp>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

Similarity some_similarity() {
  Similarity s;
  s.scale = 2.5;
  s.rotation = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  s.translation = Eigen::Vector3d(1.0, -2.0, 0.5);
  return s;
}

/// A correspondence whose source vertices are the reference grid's vertices themselves
/// (each at a corner of one of its triangles), shuffled.
struct Fixture {
  test_meshes::Mesh reference = test_meshes::grid(4, 5, 1.0, 1.0, 0.2);
  std::vector<int> triangles;
  Vertices barycentric;
  std::vector<std::uint8_t> covered;
  std::vector<int> vertex_of;  // source vertex i is reference vertex vertex_of[i]
  Fixture() {
    const Index n = reference.V.rows();
    // the first triangle containing each vertex, and which corner it is
    std::vector<int> face(n, -1), corner(n, -1);
    for (Index f = 0; f < reference.F.rows(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int v = reference.F(f, k);
        if (face[v] < 0) {
          face[v] = static_cast<int>(f);
          corner[v] = k;
        }
      }
    }
    barycentric = Vertices::Zero(n, 3);
    for (Index i = 0; i < n; ++i) {
      const int v = static_cast<int>((i * 7) % n);  // 7 is coprime with 30
      vertex_of.push_back(v);
      triangles.push_back(face[v]);
      barycentric(i, corner[v]) = 1.0;
      covered.push_back(i % 3 == 0 ? 0 : 1);
    }
  }
  Correspondence make() const {
    return Correspondence(triangles, barycentric, covered, some_similarity(),
                          some_similarity().to_source(reference.V), reference.F);
  }
};

TEST(Similarity, MapsAreInverse) {
  const Similarity s = some_similarity();
  const test_meshes::Mesh m = test_meshes::grid(3, 3);
  const Vertices there = s.to_source(m.V);
  for (Index i = 0; i < m.V.rows(); ++i) {
    const Eigen::Vector3d expected = s.scale * s.rotation * m.V.row(i).transpose() + s.translation;
    EXPECT_LT((there.row(i).transpose() - expected).norm(), 1e-12);
  }
  EXPECT_LT((s.to_reference(there) - m.V).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Correspondence, KeepsWhatItIsGiven) {
  const Fixture fx;
  const Correspondence c = fx.make();
  EXPECT_EQ(c.source_vertex_count(), fx.reference.V.rows());
  EXPECT_EQ(c.reference_vertex_count(), fx.reference.V.rows());
  EXPECT_EQ(c.reference_triangles(), fx.triangles);
  EXPECT_EQ(c.covered(), fx.covered);
  EXPECT_EQ(c.covered_count(), 20);
  EXPECT_DOUBLE_EQ(c.similarity().scale, 2.5);
  EXPECT_EQ(c.reference_faces(), fx.reference.F);
}

TEST(Correspondence, SampleInterpolatesAtTheSourcePoints) {
  const Fixture fx;
  const Correspondence c = fx.make();
  // Sampling the reference positions gives back the reference vertex each source vertex is.
  const Vertices at = c.sample(fx.reference.V);
  for (Index i = 0; i < at.rows(); ++i) {
    EXPECT_LT((at.row(i) - fx.reference.V.row(fx.vertex_of[i])).norm(), 1e-15);
  }
  // A point inside a triangle: the barycentric combination of its corners.
  std::vector<int> t{3};
  Vertices w(1, 3);
  w << 0.2, 0.3, 0.5;
  const Correspondence one(t, w, {1}, Similarity(), fx.reference.V, fx.reference.F);
  const auto f = fx.reference.F.row(3);
  const Eigen::RowVector3d expected = 0.2 * fx.reference.V.row(f(0)) +
                                      0.3 * fx.reference.V.row(f(1)) +
                                      0.5 * fx.reference.V.row(f(2));
  EXPECT_LT((one.sample(fx.reference.V).row(0) - expected).norm(), 1e-15);
}

TEST(Correspondence, SampleManyIsSampleOfEachBlock) {
  const Fixture fx;
  const Correspondence c = fx.make();
  const Index nr = fx.reference.V.rows();
  Vertices stacked(3 * nr, 3);
  for (int k = 0; k < 3; ++k) stacked.middleRows(k * nr, nr) = fx.reference.V * (k + 1.0);
  const Vertices many = c.sample_many(stacked, 3);
  ASSERT_EQ(many.rows(), 3 * c.source_vertex_count());
  for (int k = 0; k < 3; ++k) {
    const Vertices one = c.sample(stacked.middleRows(k * nr, nr));
    EXPECT_EQ(many.middleRows(k * c.source_vertex_count(), c.source_vertex_count()), one);
  }
  expect_invalid([&] { c.sample_many(stacked, 2); }, "reference_data must have shape (60, 3)");
  expect_invalid([&] { c.sample(stacked); }, "reference_data must have shape (30, 3)");
  Vertices bad = fx.reference.V;
  bad(2, 1) = std::nan("");
  expect_invalid([&] { c.sample(bad); }, "reference_data must be finite");
}

TEST(Correspondence, RejectsBadArguments) {
  const Fixture fx;
  const Similarity s = some_similarity();
  const Vertices fitted = s.to_source(fx.reference.V);
  auto make = [&](std::vector<int> t, Vertices w, std::vector<std::uint8_t> c, Similarity sim,
                  Vertices fr, Faces f) {
    Correspondence(std::move(t), std::move(w), std::move(c), sim, std::move(fr), std::move(f));
  };
  std::vector<int> t = fx.triangles;
  t[4] = static_cast<int>(fx.reference.F.rows());
  expect_invalid([&] { make(t, fx.barycentric, fx.covered, s, fitted, fx.reference.F); },
                 "reference_triangles[4] = 40 is out of range [0, 40)");
  expect_invalid([&] { make({}, Vertices(0, 3), {}, s, fitted, fx.reference.F); },
                 "reference_triangles must not be empty");
  Vertices w = fx.barycentric;
  w(5, 0) += 0.1;
  expect_invalid([&] { make(fx.triangles, w, fx.covered, s, fitted, fx.reference.F); },
                 "barycentric row 5");
  expect_invalid([&] { make(fx.triangles, fx.barycentric.topRows(3), fx.covered, s, fitted, fx.reference.F); },
                 "barycentric must have shape (30, 3)");
  std::vector<std::uint8_t> c = fx.covered;
  c.pop_back();
  expect_invalid([&] { make(fx.triangles, fx.barycentric, c, s, fitted, fx.reference.F); },
                 "covered must have 30 entries");
  c = fx.covered;
  c[2] = 2;
  expect_invalid([&] { make(fx.triangles, fx.barycentric, c, s, fitted, fx.reference.F); },
                 "covered[2] must be 0 or 1");
  Similarity bad = s;
  bad.scale = -1.0;
  expect_invalid([&] { make(fx.triangles, fx.barycentric, fx.covered, bad, fitted, fx.reference.F); },
                 "similarity: scale must be finite and > 0");
  bad = s;
  bad.rotation *= -1.0;
  expect_invalid([&] { make(fx.triangles, fx.barycentric, fx.covered, bad, fitted, fx.reference.F); },
                 "proper rotation");
  bad = s;
  bad.rotation(0, 1) += 0.01;
  expect_invalid([&] { make(fx.triangles, fx.barycentric, fx.covered, bad, fitted, fx.reference.F); },
                 "orthonormal");
  Vertices nan_fitted = fitted;
  nan_fitted(0, 0) = std::nan("");
  expect_invalid([&] { make(fx.triangles, fx.barycentric, fx.covered, s, nan_fitted, fx.reference.F); },
                 "fitted_reference");
  Faces f = fx.reference.F;
  f(1, 1) = 99;
  expect_invalid([&] { make(fx.triangles, fx.barycentric, fx.covered, s, fitted, f); },
                 "reference_F");
}

}  // namespace
}  // namespace blendcore
