// Tests of FitReference (correspondence/fit_reference.hpp): a fit through the reference prepared
// once is the fit through its arrays, to the bit, also from several threads at once and with a
// node count other than the prepared one; a bad reference is refused when it is prepared.
#include <gtest/gtest.h>

#include <blendcore/correspondence/fit.hpp>
#include <blendcore/correspondence/fit_reference.hpp>
#include <blendcore/correspondence/symmetry_plane.hpp>
#include <cmath>
#include <optional>
#include <thread>
#include <vector>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

namespace blendcore {
namespace {

using test_support::expect_invalid;

void expect_same(const Correspondence& a, const Correspondence& b) {
  EXPECT_EQ(a.reference_triangles(), b.reference_triangles());
  EXPECT_EQ(a.barycentric(), b.barycentric());
  EXPECT_EQ(a.covered(), b.covered());
  EXPECT_EQ(a.fitted_reference(), b.fitted_reference());
  EXPECT_EQ(a.similarity().scale, b.similarity().scale);
  EXPECT_EQ(a.similarity().rotation, b.similarity().rotation);
}

class PreparedFit : public ::testing::Test {
 protected:
  test_meshes::Mesh reference = test_meshes::relief_patch(36, 36, 0.0);
  // two sources of other topologies and shapes, the second turned and scaled
  std::vector<test_meshes::Mesh> sources = {test_meshes::relief_patch(47, 43, 0.3),
                                            test_meshes::relief_patch(30, 44, -0.2)};
  void SetUp() override {
    Vertices& V = sources[1].V;
    V = (V * 3.0).eval();
    V.col(0).swap(V.col(1));
    V.col(2) *= -1.0;  // a rotation by pi about the x = y diagonal, and a scale of 3
  }
};

TEST_F(PreparedFit, IsTheFitThroughTheArraysToTheBit) {
  const FitReference prepared(reference.V, reference.F);
  EXPECT_EQ(prepared.vertices(), reference.V);
  EXPECT_EQ(prepared.faces(), reference.F);
  EXPECT_EQ(prepared.node_count(), FitOptions().node_count);
  for (const auto& s : sources) {
    FitReport plain_report, prepared_report;
    const Correspondence plain = fit_correspondence(s.V, s.F, reference.V, reference.F, {}, {}, FitOptions(),
                                                    &plain_report);
    const Correspondence through = fit_correspondence(s.V, s.F, prepared, {}, {}, FitOptions(), &prepared_report);
    expect_same(plain, through);
    EXPECT_TRUE(prepared_report.accepted);
    EXPECT_EQ(plain_report.iterations, prepared_report.iterations);
    EXPECT_EQ(plain_report.residual_p95, prepared_report.residual_p95);
    EXPECT_EQ(plain_report.quality, prepared_report.quality);
  }
  // the mirror plane it holds is the one the symmetry search finds on the reference
  const SymmetryPlane plane = find_symmetry_plane(reference.V, reference.F);
  EXPECT_EQ(prepared.mirror_plane().normal, plane.normal);
  EXPECT_EQ(prepared.mirror_plane().offset, plane.offset);
  // the relief is mirror-symmetric in u: the plane is x = 0
  EXPECT_GT(std::abs(plane.normal.x()), 0.999);
  EXPECT_LT(std::abs(plane.offset), 1e-3);
}

TEST_F(PreparedFit, AnotherNodeCountBuildsItsOwnGraph) {
  FitOptions coarse;
  coarse.node_count = 60;
  const FitReference prepared(reference.V, reference.F);  // 200 nodes
  const Correspondence plain = fit_correspondence(sources[0].V, sources[0].F, reference.V, reference.F, {}, {}, coarse);
  const Correspondence through = fit_correspondence(sources[0].V, sources[0].F, prepared, {}, {}, coarse);
  expect_same(plain, through);  // not the fit on the prepared 200-node graph
}

TEST_F(PreparedFit, ServesFitsOnSeveralThreadsAtOnce) {
  // the mirror plane is found by whichever fit asks first, once
  const FitReference prepared(reference.V, reference.F);
  FitOptions one_thread;
  one_thread.threads = 1;
  std::vector<std::optional<Correspondence>> through(sources.size());
  std::vector<std::thread> workers;
  for (size_t k = 0; k < sources.size(); ++k) {
    workers.emplace_back([&, k] {
      through[k] = fit_correspondence(sources[k].V, sources[k].F, prepared, {}, {}, one_thread);
    });
  }
  for (auto& w : workers) w.join();
  for (size_t k = 0; k < sources.size(); ++k) {
    ASSERT_TRUE(through[k].has_value());
    expect_same(fit_correspondence(sources[k].V, sources[k].F, reference.V, reference.F, {}, {}), *through[k]);
  }
}

TEST_F(PreparedFit, ABadReferenceIsRefusedWhenPrepared) {
  Vertices bad = reference.V;
  bad(5, 2) = std::nan("");
  expect_invalid([&] { FitReference prepared(bad, reference.F); }, "reference_V");
  Faces wrong = reference.F;
  wrong(0, 1) = 1 << 20;
  expect_invalid([&] { FitReference prepared(reference.V, wrong); }, "reference_F");
  FitOptions few;
  few.node_count = 3;
  expect_invalid([&] { FitReference prepared(reference.V, reference.F, few); }, "node_count must be >= 4");
  // the landmarks are checked against the prepared reference's vertices
  const FitReference prepared(reference.V, reference.F);
  const int n = static_cast<int>(reference.V.rows());
  expect_invalid([&] { fit_correspondence(sources[0].V, sources[0].F, prepared, {0, 1, 2}, {0, 1, n}); },
                 "reference_landmarks[2]");
}

}  // namespace
}  // namespace blendcore
