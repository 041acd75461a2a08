// SurfaceBinding: see the header.
#include "blendcore/parts/surface_binding.hpp"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "blendcore/animation/rigid_head_motion.hpp"
#include "blendcore/geometry/contact_detection.hpp"
#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {
namespace {

/// The connected component (its smallest vertex) of every vertex of a part mesh.
std::vector<Index> components(Index count, const FacesRef& F) {
  std::vector<Index> parent(static_cast<size_t>(count));
  for (Index i = 0; i < count; ++i) parent[static_cast<size_t>(i)] = i;
  const auto find = [&](Index i) {
    while (parent[static_cast<size_t>(i)] != i) {
      parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
      i = parent[static_cast<size_t>(i)];
    }
    return i;
  };
  for (Index f = 0; f < F.rows(); ++f)
    for (int k = 1; k < 3; ++k) {
      const Index a = find(F(f, 0)), b = find(F(f, k));
      if (a != b) parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
    }
  std::vector<Index> out(static_cast<size_t>(count));
  for (Index i = 0; i < count; ++i) out[static_cast<size_t>(i)] = find(i);
  return out;
}

}  // namespace

SurfaceBinding::SurfaceBinding(const VerticesRef& points, const VerticesRef& skin_V, const FacesRef& skin_F) {
  validate_vertices(points, "points");
  validate_mesh(skin_V, skin_F, "skin_V", "skin_F");
  skin_F_ = skin_F;
  skin_V_ = skin_V;
  std::vector<Index> anchor(static_cast<size_t>(points.rows()));
  for (Index i = 0; i < points.rows(); ++i) anchor[static_cast<size_t>(i)] = i;
  bind(points, anchor);
}

SurfaceBinding::SurfaceBinding(const VerticesRef& points, const FacesRef& part_F, const VerticesRef& skin_V,
                               const FacesRef& skin_F) {
  validate_vertices(points, "points");
  validate_faces(part_F, points.rows(), "part_F");
  validate_mesh(skin_V, skin_F, "skin_V", "skin_F");
  skin_F_ = skin_F;
  skin_V_ = skin_V;
  const Index p = points.rows();
  const std::vector<Index> component = components(p, part_F);
  const TriangleTree tree(skin_V, skin_F);
  Eigen::VectorXd distance(p);
  for (Index i = 0; i < p; ++i)
    distance(i) = std::sqrt(tree.closest_point(points.row(i).transpose()).squared_distance);
  std::vector<double> nearest(static_cast<size_t>(p), std::numeric_limits<double>::infinity()),
      farthest(static_cast<size_t>(p), 0.0);
  for (Index i = 0; i < p; ++i) {
    const size_t c = static_cast<size_t>(component[static_cast<size_t>(i)]);
    nearest[c] = std::min(nearest[c], distance(i));
    farthest[c] = std::max(farthest[c], distance(i));
  }
  std::vector<std::vector<Index>> roots_of(static_cast<size_t>(p));
  for (Index i = 0; i < p; ++i) {
    const size_t c = static_cast<size_t>(component[static_cast<size_t>(i)]);
    if (distance(i) <= nearest[c] + 0.1 * (farthest[c] - nearest[c])) roots_of[c].push_back(i);
  }
  std::vector<Index> anchor(static_cast<size_t>(p));
  for (Index i = 0; i < p; ++i) {
    const std::vector<Index>& candidates = roots_of[static_cast<size_t>(component[static_cast<size_t>(i)])];
    Index best = candidates.front();
    double best_distance = std::numeric_limits<double>::infinity();
    for (const Index r : candidates) {
      const double d = (points.row(r) - points.row(i)).squaredNorm();
      if (d < best_distance) {
        best_distance = d;
        best = r;
      }
    }
    anchor[static_cast<size_t>(i)] = best;
  }
  bind(points, anchor, &component);
}

void SurfaceBinding::bind(const VerticesRef& points, const std::vector<Index>& anchor_point,
                          const std::vector<Index>* component) {
  skin_vertex_count_ = skin_V_.rows();
  const TriangleTree tree(skin_V_, skin_F_);
  const Index p = points.rows();
  std::vector<Index> slot(static_cast<size_t>(p), -1);  // the anchor of each root point
  anchor_of_.resize(static_cast<size_t>(p));
  roots_.assign(static_cast<size_t>(p), 0);
  for (Index i = 0; i < p; ++i) {
    if (anchor_point[static_cast<size_t>(i)] != i) continue;
    const SurfacePoint s = tree.closest_point(points.row(i).transpose());
    Anchor a;
    a.face = s.face;
    a.barycentric = s.barycentric;
    a.point = s.point;
    slot[static_cast<size_t>(i)] = static_cast<Index>(anchors_.size());
    anchors_.push_back(std::move(a));
    roots_[static_cast<size_t>(i)] = 1;
  }
  offsets_.resize(p, 3);
  std::vector<double> reach(anchors_.size(), 0.0);
  for (Index i = 0; i < p; ++i) {
    const Index a = slot[static_cast<size_t>(anchor_point[static_cast<size_t>(i)])];
    anchor_of_[static_cast<size_t>(i)] = a;
    offsets_.row(i) = points.row(i) - anchors_[static_cast<size_t>(a)].point.transpose();
    reach[static_cast<size_t>(a)] = std::max(reach[static_cast<size_t>(a)], offsets_.row(i).norm());
  }
  const double floor = 3.0 * mean_edge_length(skin_V_, skin_F_);
  std::vector<Index> root_point(anchors_.size());  // the point each anchor belongs to
  for (Index i = 0; i < p; ++i)
    if (slot[static_cast<size_t>(i)] >= 0) root_point[static_cast<size_t>(slot[static_cast<size_t>(i)])] = i;
  for (size_t a = 0; a < anchors_.size(); ++a) {
    Anchor& anchor = anchors_[a];
    std::vector<double> weights;
    if (component != nullptr) {  // the roots of the same component within 4 reaches
      const double radius = 4.0 * reach[a];
      const Index own = (*component)[static_cast<size_t>(root_point[a])];
      Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
      Eigen::Vector3d mean = Eigen::Vector3d::Zero();
      for (size_t b = 0; b < anchors_.size(); ++b) {
        if ((*component)[static_cast<size_t>(root_point[b])] != own) continue;
        const double d = (anchors_[b].point - anchor.point).norm();
        if (!(d <= radius)) continue;
        anchor.neighbours.push_back(static_cast<Index>(b));
        weights.push_back(std::exp(-(d / radius) * (d / radius)));
        mean += anchors_[b].point;
      }
      if (anchor.neighbours.size() >= 3) {
        mean /= static_cast<double>(anchor.neighbours.size());
        for (const Index b : anchor.neighbours) {
          const Eigen::Vector3d x = anchors_[static_cast<size_t>(b)].point - mean;
          spread += x * x.transpose();
        }
        const Eigen::Vector3d axes = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(spread).eigenvalues();
        anchor.by_roots = axes(1) > 1e-3 * axes(2);  // not on one line: they fix a rotation
      }
      if (!anchor.by_roots) {
        anchor.neighbours.clear();
        weights.clear();
      }
    }
    anchor.weights = Eigen::Map<const Eigen::VectorXd>(weights.data(), static_cast<Index>(weights.size()));
    // the skin around the anchor: what turns its root's own offset (and every offset when the
    // roots fix no rotation)
    const double radius = anchor.by_roots ? floor : std::max(reach[a], floor);
    std::vector<double> skin_weights;
    for (Index v = 0; v < skin_V_.rows(); ++v) {
      const double d = (skin_V_.row(v).transpose() - anchor.point).norm();
      if (d > radius) continue;
      anchor.skin_neighbours.push_back(v);
      skin_weights.push_back(std::exp(-(d / radius) * (d / radius)));
    }
    for (int k = 0; k < 3; ++k) {  // the triangle's own corners always count
      const Index v = skin_F_(anchor.face, k);
      if (std::find(anchor.skin_neighbours.begin(), anchor.skin_neighbours.end(), v) != anchor.skin_neighbours.end())
        continue;
      anchor.skin_neighbours.push_back(v);
      skin_weights.push_back(std::exp(-1.0));
    }
    anchor.skin_weights =
        Eigen::Map<const Eigen::VectorXd>(skin_weights.data(), static_cast<Index>(skin_weights.size()));
  }
}

std::vector<Index> SurfaceBinding::faces() const {
  std::vector<Index> out(anchor_of_.size());
  for (size_t i = 0; i < out.size(); ++i) out[i] = anchors_[static_cast<size_t>(anchor_of_[i])].face;
  return out;
}

Eigen::VectorXd SurfaceBinding::offsets() const { return offsets_.rowwise().norm(); }

Vertices SurfaceBinding::apply(const VerticesRef& deformed_skin_V) const {
  if (deformed_skin_V.rows() != skin_vertex_count_ || deformed_skin_V.cols() != 3)
    throw std::invalid_argument("deformed_skin_V must have shape (" + std::to_string(skin_vertex_count_) +
                                ", 3), got " + shape_string(deformed_skin_V.rows(), deformed_skin_V.cols()));
  validate_vertices(deformed_skin_V, "deformed_skin_V");
  std::vector<Eigen::Matrix3d> turn(anchors_.size());
  std::vector<Eigen::Vector3d> origin(anchors_.size());
  for (size_t a = 0; a < anchors_.size(); ++a) {
    const Anchor& anchor = anchors_[a];
    origin[a] = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) origin[a] += anchor.barycentric(k) * deformed_skin_V.row(skin_F_(anchor.face, k)).transpose();
  }
  std::vector<Eigen::Matrix3d> own_turn(anchors_.size());  // the skin's, for the root's own offset
  for (size_t a = 0; a < anchors_.size(); ++a) {
    const Anchor& anchor = anchors_[a];
    const Index q = static_cast<Index>(anchor.skin_neighbours.size());
    RowMatrixXd rest(q, 3), moved(q, 3);
    for (Index j = 0; j < q; ++j) {
      rest.row(j) = skin_V_.row(anchor.skin_neighbours[static_cast<size_t>(j)]);
      moved.row(j) = deformed_skin_V.row(anchor.skin_neighbours[static_cast<size_t>(j)]);
    }
    own_turn[a] = weighted_rigid_fit(rest, moved, anchor.skin_weights).rotation;
    if (!anchor.by_roots) {
      turn[a] = own_turn[a];
      continue;
    }
    const Index r = static_cast<Index>(anchor.neighbours.size());
    RowMatrixXd rows_rest(r, 3), rows_moved(r, 3);
    for (Index j = 0; j < r; ++j) {
      const size_t b = static_cast<size_t>(anchor.neighbours[static_cast<size_t>(j)]);
      rows_rest.row(j) = anchors_[b].point.transpose();
      rows_moved.row(j) = origin[b].transpose();
    }
    turn[a] = weighted_rigid_fit(rows_rest, rows_moved, anchor.weights).rotation;
  }
  Vertices out(point_count(), 3);
  for (Index i = 0; i < point_count(); ++i) {
    const size_t a = static_cast<size_t>(anchor_of_[static_cast<size_t>(i)]);
    const Eigen::Matrix3d& R = roots_[static_cast<size_t>(i)] ? own_turn[a] : turn[a];
    out.row(i) = (origin[a] + R * offsets_.row(i).transpose()).transpose();
  }
  return out;
}

Vertices SurfaceBinding::apply_many(const VerticesRef& deformed_skins) const {
  const Index n = skin_vertex_count_;
  if (deformed_skins.cols() != 3 || deformed_skins.rows() % n != 0)
    throw std::invalid_argument("deformed_skins must stack k skins of " + std::to_string(n) +
                                " vertices as (k*" + std::to_string(n) + ", 3), got " +
                                shape_string(deformed_skins.rows(), deformed_skins.cols()));
  const Index k = deformed_skins.rows() / n;
  Vertices out(k * point_count(), 3);
  for (Index j = 0; j < k; ++j)
    out.middleRows(j * point_count(), point_count()) = apply(deformed_skins.middleRows(j * n, n));
  return out;
}

namespace {

/// The signed distance of p to the surface at its closest point s (negative behind the face).
double signed_distance(const Eigen::Vector3d& p, const SurfacePoint& s, const VerticesRef& V, const FacesRef& F,
                       Eigen::Vector3d* normal) {
  const Eigen::Vector3d a = V.row(F(s.face, 0)).transpose(), b = V.row(F(s.face, 1)).transpose(),
                        c = V.row(F(s.face, 2)).transpose();
  Eigen::Vector3d n = (b - a).cross(c - a);
  if (n.norm() > 0.0) n.normalize();
  if (normal != nullptr) *normal = n;
  const double d = std::sqrt(s.squared_distance);
  return (p - s.point).dot(n) < 0.0 ? -d : d;
}

}  // namespace

Index keep_in_front(const VerticesRef& rest, Eigen::Ref<RowMatrixXd> moved, const VerticesRef& skin_rest,
                    const VerticesRef& skin_moved, const FacesRef& F, double margin) {
  validate_vertices(rest, "rest");
  validate_vertices(moved, "moved");
  if (moved.rows() != rest.rows() || moved.cols() != 3)
    throw std::invalid_argument("moved must have rest's shape (" + std::to_string(rest.rows()) + ", 3), got " +
                                shape_string(moved.rows(), moved.cols()));
  validate_mesh(skin_rest, F, "skin_rest", "F");
  if (skin_moved.rows() != skin_rest.rows() || skin_moved.cols() != 3)
    throw std::invalid_argument("skin_moved must have skin_rest's shape (" + std::to_string(skin_rest.rows()) +
                                ", 3), got " + shape_string(skin_moved.rows(), skin_moved.cols()));
  validate_vertices(skin_moved, "skin_moved");
  if (!std::isfinite(margin) || margin < 0.0)
    throw std::invalid_argument("margin must be a finite number >= 0, got " + std::to_string(margin));
  const TriangleTree at_rest(skin_rest, F), in_shape(skin_moved, F);
  Index count = 0;
  for (Index i = 0; i < rest.rows(); ++i) {
    const Eigen::Vector3d r = rest.row(i).transpose();
    if (signed_distance(r, at_rest.closest_point(r), skin_rest, F, nullptr) < 0.0) continue;  // behind at rest
    const Eigen::Vector3d m = moved.row(i).transpose();
    const SurfacePoint s = in_shape.closest_point(m);
    Eigen::Vector3d normal;
    if (signed_distance(m, s, skin_moved, F, &normal) >= 0.0) continue;
    moved.row(i) = (s.point + margin * normal).transpose();
    ++count;
  }
  return count;
}

}  // namespace blendcore
