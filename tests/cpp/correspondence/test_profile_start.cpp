// Tests of the face's placement from the source's own geometry: the mirror plane
// (symmetry_plane.hpp) and the midline-profile starts (profile_start.hpp), on the sample face
// (exactly mirror-symmetric about x = 0) moved by known similarities.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <blendcore/correspondence/profile_start.hpp>
#include <blendcore/correspondence/similarity_alignment.hpp>
#include <blendcore/correspondence/surface_matching.hpp>
#include <blendcore/correspondence/symmetry_plane.hpp>
#include <cmath>

#include "test_meshes.hpp"

namespace blendcore {
namespace {

Similarity placement(double scale, double angle, const Eigen::Vector3d& axis, const Eigen::Vector3d& t) {
  Similarity s;
  s.scale = scale;
  s.rotation = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  s.translation = t;
  return s;
}

double angle_between(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  const double c = std::clamp(((A.transpose() * B).trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

TEST(SymmetryPlane, TheSampleFacesMidPlane) {
  const auto face = test_meshes::sample_neutral();
  const SymmetryPlane plane = find_symmetry_plane(face.V, face.F);
  EXPECT_GT(std::abs(plane.normal.x()), std::cos(1.0 * M_PI / 180.0));  // within 1° of x
  EXPECT_LT(std::abs(plane.offset), 0.05);                              // cm, the face is ~18 cm wide
  EXPECT_LT(plane.score, 0.02);
}

TEST(SymmetryPlane, MovesWithTheMesh) {
  const auto face = test_meshes::sample_neutral();
  const Similarity s = placement(0.001, 2.1, Eigen::Vector3d(0.3, -1.0, 0.5), Eigen::Vector3d(4.0, -2.0, 7.0));
  const Vertices moved = s.to_source(face.V);
  const SymmetryPlane plane = find_symmetry_plane(moved, face.F);
  const Eigen::Vector3d expected = s.rotation * Eigen::Vector3d::UnitX();
  EXPECT_GT(std::abs(plane.normal.dot(expected)), std::cos(1.0 * M_PI / 180.0));
  // the plane passes through the moved face's midline points
  double worst = 0.0;
  for (Index i = 0; i < face.V.rows(); ++i) {
    if (std::abs(face.V(i, 0)) < 1e-9) worst = std::max(worst, std::abs(plane.normal.dot(moved.row(i).transpose()) - plane.offset));
  }
  EXPECT_LT(worst, 0.01 * 0.001 * 18.0);  // 1 % of the face's width
}

TEST(SymmetryPlane, ASurfaceMadeAlreadyGivesThePlaneToTheBit) {
  // the fit hands its source's MatchSurface and moments in, so as not to build them twice
  const auto face = test_meshes::sample_neutral();
  const Similarity s = placement(3.0, 0.7, Eigen::Vector3d(1.0, 2.0, -0.5), Eigen::Vector3d(-1.0, 0.5, 2.0));
  const Vertices moved = s.to_source(face.V);
  const SymmetryPlane from_arrays = find_symmetry_plane(moved, face.F);
  const MatchSurface surface(moved, face.F);
  const SymmetryPlane from_surface = find_symmetry_plane(surface, mesh_moments(moved, face.F));
  EXPECT_EQ(from_surface.normal, from_arrays.normal);
  EXPECT_EQ(from_surface.offset, from_arrays.offset);
  EXPECT_EQ(from_surface.score, from_arrays.score);
  EXPECT_GT(std::abs(from_surface.normal.dot(s.rotation * Eigen::Vector3d::UnitX())), std::cos(1.0 * M_PI / 180.0));
}

TEST(SymmetryPlane, AMeshWithoutAMirrorScoresWorse) {
  // the face's right half bent away: no plane maps it onto itself
  auto face = test_meshes::sample_neutral();
  const double exact = find_symmetry_plane(face.V, face.F).score;
  for (Index i = 0; i < face.V.rows(); ++i) {
    if (face.V(i, 0) > 0.0) face.V(i, 2) += 0.08 * face.V(i, 0) * face.V(i, 0);
  }
  EXPECT_GT(find_symmetry_plane(face.V, face.F).score, exact + 0.01);
}

/// Whether one of the first `within` starts is the true placement: within 10°, the scale within
/// the search's step (×0.75: the alignment refines it), the nose tip within 5 % of the face's size.
bool finds(const std::vector<Similarity>& starts, const Similarity& truth, size_t within, double size) {
  for (size_t k = 0; k < std::min(within, starts.size()); ++k) {
    const Similarity& s = starts[k];
    const Eigen::Vector3d tip = Eigen::Vector3d(0.0, 0.0, 13.0);  // about the nose tip (cm)
    if (angle_between(s.rotation, truth.rotation) < 10.0 && std::abs(std::log(s.scale / truth.scale)) < 0.36 &&
        (s.scale * s.rotation * tip + s.translation - truth.scale * truth.rotation * tip - truth.translation).norm() <
            0.05 * truth.scale * size) {
      return true;
    }
  }
  return false;
}

TEST(ProfileStart, FindsTheFaceInAnyPoseAndUnit) {
  const auto face = test_meshes::sample_neutral();
  const SymmetryPlane reference_plane = find_symmetry_plane(face.V, face.F);
  for (const Similarity& truth :
       {placement(1.0, 0.0, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero()),
        placement(10.0, M_PI, Eigen::Vector3d::UnitZ(), Eigen::Vector3d(1.0, 2.0, 3.0)),        // upside down, mm
        placement(1e-2, M_PI / 2, Eigen::Vector3d::UnitX(), Eigen::Vector3d(0.0, 1.7, 0.0)),    // z up, metres
        placement(1e4, 2.5, Eigen::Vector3d(1.0, 1.0, -0.4), Eigen::Vector3d(-3e4, 0.0, 1e4))}) {  // micrometres
    const Vertices source = truth.to_source(face.V);
    const SymmetryPlane source_plane = find_symmetry_plane(source, face.F);
    const auto starts = profile_start_candidates(face.V, face.F, reference_plane, source, face.F, source_plane);
    ASSERT_FALSE(starts.empty());
    EXPECT_TRUE(finds(starts, truth, 3, 29.0)) << "scale " << truth.scale;
  }
}

TEST(ProfileStart, FindsAMirroredFace) {
  const auto face = test_meshes::sample_neutral();
  const SymmetryPlane reference_plane = find_symmetry_plane(face.V, face.F);
  // mirrored (x → −x, the triangles turned to keep their normals out): the face is its own
  // mirror image, so the truth is the identity placement
  Vertices mirrored = face.V;
  mirrored.col(0) *= -1.0;
  Faces turned = face.F;
  turned.col(1).swap(turned.col(2));
  const SymmetryPlane source_plane = find_symmetry_plane(mirrored, turned);
  const auto starts = profile_start_candidates(face.V, face.F, reference_plane, mirrored, turned, source_plane);
  EXPECT_TRUE(finds(starts, placement(1.0, 0.0, Eigen::Vector3d::UnitX(), Eigen::Vector3d::Zero()), 3, 29.0));
}

TEST(ProfileStart, EveryStartIsAProperSimilarity) {
  const auto face = test_meshes::sample_neutral();
  const SymmetryPlane plane = find_symmetry_plane(face.V, face.F);
  for (const Similarity& s : profile_start_candidates(face.V, face.F, plane, face.V, face.F, plane)) {
    EXPECT_NEAR(s.rotation.determinant(), 1.0, 1e-9);
    EXPECT_LT((s.rotation.transpose() * s.rotation - Eigen::Matrix3d::Identity()).norm(), 1e-9);
    EXPECT_GT(s.scale, 0.0);
  }
}

}  // namespace
}  // namespace blendcore
