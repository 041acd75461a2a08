#include "geometry/hat_gradients.hpp"

#include <Eigen/Geometry>

namespace blendcore::detail {

std::vector<FaceGradients> hat_gradients(const VerticesRef& V, const FacesRef& F) {
  std::vector<FaceGradients> out(static_cast<size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose();
    const Eigen::Vector3d b = V.row(F(f, 1)).transpose();
    const Eigen::Vector3d c = V.row(F(f, 2)).transpose();
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    const double double_area = normal.norm();
    const Eigen::Vector3d unit_normal = normal / double_area;
    // ∇φ_j = n̂ × e_j / (2A), e_j the edge opposite corner j, counter-clockwise.
    FaceGradients& g = out[static_cast<size_t>(f)];
    g.hat.row(0) = unit_normal.cross(c - b).transpose() / double_area;
    g.hat.row(1) = unit_normal.cross(a - c).transpose() / double_area;
    g.hat.row(2) = unit_normal.cross(b - a).transpose() / double_area;
    g.area = 0.5 * double_area;
  }
  return out;
}

}  // namespace blendcore::detail
