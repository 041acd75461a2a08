// RigidPartMotion: see the header.
#include "blendcore/parts/rigid_part_motion.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "blendcore/io/validation.hpp"

namespace blendcore {

RigidPartMotion::RigidPartMotion(const VerticesRef& rest, const VerticesRef& shapes) {
  validate_vertices(rest, "rest");
  const Index r = rest.rows();
  if (r < kMinRigidMarkers)
    throw std::invalid_argument("rest: a rigid part needs at least 3 vertices, got " + std::to_string(r));
  const Eigen::RowVector3d centre = rest.colwise().mean();
  const RowMatrixXd centred = rest.rowwise() - centre;
  // the spread along the principal axes (ascending): a line has only one that is not zero
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> axes(centred.transpose() * centred);
  const Eigen::Vector3d spread = axes.eigenvalues();
  if (!(spread(1) > 1e-18 * std::max(spread(2), 1e-300)))
    throw std::invalid_argument("rest: the part's vertices lie on one line (its rotation is undefined)");
  if (shapes.cols() != 3 || shapes.rows() % r != 0)
    throw std::invalid_argument("shapes must stack k copies of the part's " + std::to_string(r) +
                                " vertices as (k*" + std::to_string(r) + ", 3), got " +
                                shape_string(shapes.rows(), shapes.cols()));
  if (shapes.rows() > 0) validate_vertices(shapes, "shapes");
  const Index k = shapes.rows() / r;
  const Eigen::VectorXd weights = Eigen::VectorXd::Ones(r);
  motions_.reserve(static_cast<size_t>(k));
  for (Index j = 0; j < k; ++j) motions_.push_back(weighted_rigid_fit(rest, shapes.middleRows(j * r, r), weights));
}

const RigidMotion& RigidPartMotion::motion(Index j) const {
  if (j < 0 || j >= shape_count())
    throw std::invalid_argument("j: shape " + std::to_string(j) + " out of range [0, " +
                                std::to_string(shape_count()) + ")");
  return motions_[static_cast<size_t>(j)];
}

double RigidPartMotion::rotation_degrees(Index j) const {
  // atan2 of the sine (the axis vector of R's skew part) and the cosine: accurate near 0 and π
  const Eigen::Matrix3d& R = motion(j).rotation;
  const Eigen::Vector3d axis(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * axis.norm(), 0.5 * (R.trace() - 1.0)) * 180.0 / M_PI;
}

Vertices RigidPartMotion::apply_many(const VerticesRef& points, const Similarity& placement) const {
  validate_vertices(points, "points");
  validate_similarity(placement, "placement");
  const Index p = points.rows();
  const Vertices local = placement.to_reference(points);  // S⁻¹(x)
  Vertices out(shape_count() * p, 3);
  const Eigen::Matrix3d sR = placement.scale * placement.rotation;
  for (Index j = 0; j < shape_count(); ++j) {
    const RigidMotion& m = motions_[static_cast<size_t>(j)];
    const Eigen::Matrix3d turn = m.rotation - Eigen::Matrix3d::Identity();
    for (Index i = 0; i < p; ++i) {
      const Eigen::Vector3d step = turn * local.row(i).transpose() + m.translation;
      out.row(j * p + i) = points.row(i) + (sR * step).transpose();
    }
  }
  return out;
}

}  // namespace blendcore
