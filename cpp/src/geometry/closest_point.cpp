#include "blendcore/geometry/closest_point.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <limits>
#include <stdexcept>

#include "blendcore/io/validation.hpp"

namespace blendcore {

namespace {

/// Closest point on the segment [a, b]; t in [0, 1] is the weight of b.
double closest_on_segment(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                          const Eigen::Vector3d& b, double& t) {
  const Eigen::Vector3d ab = b - a;
  const double length_squared = ab.squaredNorm();
  t = length_squared > 0.0 ? std::clamp((p - a).dot(ab) / length_squared, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).squaredNorm();
}

SurfacePoint make_point(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                        const Eigen::Vector3d& b, const Eigen::Vector3d& c, double w0, double w1,
                        double w2) {
  SurfacePoint s;
  s.barycentric = Eigen::Vector3d(w0, w1, w2);
  s.point = w0 * a + w1 * b + w2 * c;
  s.squared_distance = (s.point - p).squaredNorm();
  return s;
}

double box_squared_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& lo,
                            const Eigen::Vector3d& hi) {
  double d = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double excess = std::max({lo(k) - p(k), 0.0, p(k) - hi(k)});
    d += excess * excess;
  }
  return d;
}

constexpr int kLeafSize = 4;

}  // namespace

SurfacePoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a;
  const Eigen::Vector3d ac = c - a;
  const double longest =
      std::max({ab.squaredNorm(), ac.squaredNorm(), (c - b).squaredNorm()});
  if (!(ab.cross(ac).squaredNorm() > 1e-24 * longest * longest)) {
    // Degenerate (needle or point): the closest point lies on one of the edges.
    double t_ab = 0.0, t_bc = 0.0, t_ca = 0.0;
    const double d_ab = closest_on_segment(p, a, b, t_ab);
    const double d_bc = closest_on_segment(p, b, c, t_bc);
    const double d_ca = closest_on_segment(p, c, a, t_ca);
    if (d_ab <= d_bc && d_ab <= d_ca) return make_point(p, a, b, c, 1.0 - t_ab, t_ab, 0.0);
    if (d_bc <= d_ca) return make_point(p, a, b, c, 0.0, 1.0 - t_bc, t_bc);
    return make_point(p, a, b, c, t_ca, 0.0, 1.0 - t_ca);
  }
  // Classify p against the Voronoi regions of the corners, the edges and the face, with
  // the dot products of p's offsets and the two edges from a.
  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap);
  const double d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return make_point(p, a, b, c, 1.0, 0.0, 0.0);

  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp);
  const double d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return make_point(p, a, b, c, 0.0, 1.0, 0.0);

  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return make_point(p, a, b, c, 1.0 - v, v, 0.0);
  }

  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp);
  const double d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return make_point(p, a, b, c, 0.0, 0.0, 1.0);

  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return make_point(p, a, b, c, 1.0 - w, 0.0, w);
  }

  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return make_point(p, a, b, c, 0.0, 1.0 - w, w);
  }

  // Inside the face: va, vb, vc are proportional to the barycentric coordinates.
  const double denominator = 1.0 / (va + vb + vc);
  const double v = vb * denominator;
  const double w = vc * denominator;
  return make_point(p, a, b, c, 1.0 - v - w, v, w);
}

TriangleTree::TriangleTree(const VerticesRef& V, const FacesRef& F) {
  validate_vertices(V, "V");
  validate_faces(F, V.rows(), "F");
  V_ = V;
  F_ = F;
  const int m = static_cast<int>(F_.rows());
  order_.resize(static_cast<size_t>(m));
  centroids_.resize(static_cast<size_t>(m));
  for (int f = 0; f < m; ++f) {
    order_[static_cast<size_t>(f)] = f;
    centroids_[static_cast<size_t>(f)] =
        (V_.row(F_(f, 0)) + V_.row(F_(f, 1)) + V_.row(F_(f, 2))).transpose() / 3.0;
  }
  normals_.resize(static_cast<size_t>(m));
  for (int f = 0; f < m; ++f) {
    const Eigen::Vector3d a = V_.row(F_(f, 0)).transpose();
    const Eigen::Vector3d normal =
        (V_.row(F_(f, 1)).transpose() - a).cross(V_.row(F_(f, 2)).transpose() - a);
    const double length = normal.norm();
    normals_[static_cast<size_t>(f)] = length > 0.0 ? Eigen::Vector3d(normal / length)
                                                    : Eigen::Vector3d::Zero();
  }
  nodes_.reserve(static_cast<size_t>(2 * (m / kLeafSize + 1)));
  build(0, m);
  centroids_.clear();
  centroids_.shrink_to_fit();
}

void TriangleTree::refit(const VerticesRef& V) {
  if (V.rows() != V_.rows() || V.cols() != 3) {
    throw std::invalid_argument("V must have shape " + shape_string(V_.rows(), 3) + " to refit the tree, got " +
                                shape_string(V.rows(), V.cols()));
  }
  if (!V.allFinite()) throw std::invalid_argument("V must be finite to refit the tree");
  V_ = V;
  for (Index f = 0; f < F_.rows(); ++f) {
    const Eigen::Vector3d a = V_.row(F_(f, 0)).transpose();
    const Eigen::Vector3d normal =
        (V_.row(F_(f, 1)).transpose() - a).cross(V_.row(F_(f, 2)).transpose() - a);
    const double length = normal.norm();
    normals_[static_cast<size_t>(f)] = length > 0.0 ? Eigen::Vector3d(normal / length)
                                                    : Eigen::Vector3d::Zero();
  }
  // Children come after their parent in nodes_ (build numbers a node before its subtrees).
  for (size_t k = nodes_.size(); k-- > 0;) {
    Node& node = nodes_[k];
    if (node.left < 0) {
      node.lo.setConstant(std::numeric_limits<double>::infinity());
      node.hi.setConstant(-std::numeric_limits<double>::infinity());
      for (int i = node.begin; i < node.end; ++i) {
        const int f = order_[static_cast<size_t>(i)];
        for (int corner = 0; corner < 3; ++corner) {
          const Eigen::Vector3d x = V_.row(F_(f, corner)).transpose();
          node.lo = node.lo.cwiseMin(x);
          node.hi = node.hi.cwiseMax(x);
        }
      }
    } else {
      const Node& l = nodes_[static_cast<size_t>(node.left)];
      const Node& r = nodes_[static_cast<size_t>(node.right)];
      node.lo = l.lo.cwiseMin(r.lo);
      node.hi = l.hi.cwiseMax(r.hi);
    }
  }
}

int TriangleTree::build(int begin, int end) {
  Node node;
  node.lo.setConstant(std::numeric_limits<double>::infinity());
  node.hi.setConstant(-std::numeric_limits<double>::infinity());
  Eigen::Vector3d centroid_lo = node.lo, centroid_hi = node.hi;
  for (int i = begin; i < end; ++i) {
    const int f = order_[static_cast<size_t>(i)];
    for (int corner = 0; corner < 3; ++corner) {
      const Eigen::Vector3d x = V_.row(F_(f, corner)).transpose();
      node.lo = node.lo.cwiseMin(x);
      node.hi = node.hi.cwiseMax(x);
    }
    centroid_lo = centroid_lo.cwiseMin(centroids_[static_cast<size_t>(f)]);
    centroid_hi = centroid_hi.cwiseMax(centroids_[static_cast<size_t>(f)]);
  }
  const int index = static_cast<int>(nodes_.size());
  nodes_.push_back(node);
  if (end - begin <= kLeafSize) {
    nodes_[static_cast<size_t>(index)].begin = begin;
    nodes_[static_cast<size_t>(index)].end = end;
    return index;
  }
  int axis = 0;
  (centroid_hi - centroid_lo).maxCoeff(&axis);
  const int middle = begin + (end - begin) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + middle, order_.begin() + end,
                   [&](int f, int g) {
                     return centroids_[static_cast<size_t>(f)](axis) <
                            centroids_[static_cast<size_t>(g)](axis);
                   });
  const int left = build(begin, middle);
  const int right = build(middle, end);
  nodes_[static_cast<size_t>(index)].left = left;
  nodes_[static_cast<size_t>(index)].right = right;
  return index;
}

void TriangleTree::descend(int index, const Eigen::Vector3d& p, SurfacePoint& best,
                           const Eigen::Vector3d* direction, double min_cosine) const {
  const Node& node = nodes_[static_cast<size_t>(index)];
  if (node.left < 0) {
    for (int i = node.begin; i < node.end; ++i) {
      const int f = order_[static_cast<size_t>(i)];
      if (direction != nullptr && normals_[static_cast<size_t>(f)].dot(*direction) < min_cosine) {
        continue;
      }
      SurfacePoint candidate = closest_point_on_triangle(
          p, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
          V_.row(F_(f, 2)).transpose());
      if (candidate.squared_distance < best.squared_distance) {
        candidate.face = f;
        best = candidate;
      }
    }
    return;
  }
  const Node& left = nodes_[static_cast<size_t>(node.left)];
  const Node& right = nodes_[static_cast<size_t>(node.right)];
  const double d_left = box_squared_distance(p, left.lo, left.hi);
  const double d_right = box_squared_distance(p, right.lo, right.hi);
  const bool left_first = d_left <= d_right;
  const int near_child = left_first ? node.left : node.right;
  const int far_child = left_first ? node.right : node.left;
  const double d_near = left_first ? d_left : d_right;
  const double d_far = left_first ? d_right : d_left;
  if (d_near < best.squared_distance) descend(near_child, p, best, direction, min_cosine);
  if (d_far < best.squared_distance) descend(far_child, p, best, direction, min_cosine);
}

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p) const {
  SurfacePoint best;
  best.squared_distance = std::numeric_limits<double>::infinity();
  descend(0, p, best, nullptr, 0.0);
  return best;
}

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& direction,
                                         double min_cosine) const {
  SurfacePoint best;
  best.squared_distance = std::numeric_limits<double>::infinity();
  descend(0, p, best, &direction, min_cosine);
  return best.face >= 0 ? best : closest_point(p);
}

std::vector<SurfacePoint> TriangleTree::closest_points(const VerticesRef& P) const {
  if (P.cols() != 3) {
    throw std::invalid_argument("P must have shape (q, 3), got " +
                                shape_string(P.rows(), P.cols()));
  }
  if (P.rows() > 0) validate_vertices(P, "P");
  std::vector<SurfacePoint> out(static_cast<size_t>(P.rows()));
  for (Index i = 0; i < P.rows(); ++i) {
    out[static_cast<size_t>(i)] = closest_point(P.row(i).transpose());
  }
  return out;
}

std::vector<SurfacePoint> closest_points(const VerticesRef& V, const FacesRef& F,
                                         const VerticesRef& P) {
  return TriangleTree(V, F).closest_points(P);
}

}  // namespace blendcore
