#include "correspondence/canonical_pose.hpp"

#include <cmath>
#include <stdexcept>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "blendcore/correspondence/similarity_alignment.hpp"

namespace blendcore::detail {

namespace {

/// Area-weighted third moment of (V, F) along `axis` about `centroid` (the corners' average
/// per triangle: enough to tell a direction from its opposite on a face, which is not symmetric
/// to rounding precision).
double third_moment(const VerticesRef& V, const FacesRef& F, const Eigen::Vector3d& centroid,
                    const Eigen::Vector3d& axis) {
  double total = 0.0;
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(),
                          c = V.row(F(f, 2)).transpose();
    const double area = 0.5 * (b - a).cross(c - a).norm();
    double sum = 0.0;
    for (const Eigen::Vector3d* p : {&a, &b, &c}) {
      const double d = (*p - centroid).dot(axis);
      sum += d * d * d;
    }
    total += area * sum / 3.0;
  }
  return total;
}

}  // namespace

CanonicalPose canonical_pose(const VerticesRef& V, const FacesRef& F) {
  MeshMoments moments;
  try {
    moments = mesh_moments(V, F);
  } catch (const std::invalid_argument&) {
    throw std::invalid_argument("source_F: the source has zero area; nothing to fit onto");
  }
  if (!(moments.rms_radius > 0.0)) {
    throw std::invalid_argument("source_F: the source has zero area; nothing to fit onto");
  }
  Eigen::Matrix3d axes = moments.axes;
  for (int k = 0; k < 2; ++k) {
    if (third_moment(V, F, moments.centroid, axes.col(k)) < 0.0) axes.col(k) *= -1.0;
  }
  if (axes.determinant() < 0.0) axes.col(2) *= -1.0;

  CanonicalPose out;
  out.pose.scale = moments.rms_radius;
  out.pose.rotation = axes;
  out.pose.translation = moments.centroid;
  out.vertices = out.pose.to_reference(V);
  const double grid = std::ldexp(1.0, 24);  // 2²⁴ steps per unit radius
  out.vertices = (out.vertices.array() * grid).round() / grid;
  return out;
}

}  // namespace blendcore::detail
