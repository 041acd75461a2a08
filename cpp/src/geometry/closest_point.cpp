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

namespace {

/// closest_point_on_triangle's body, inlined into the tree's descent.
inline SurfacePoint closest_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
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

/// Whether some unit normal in the box [lo, hi] (componentwise) can pass the filter
/// n · direction >= min_cosine: the box's largest n · direction, with a margin far above its
/// rounding (a node is skipped only when every triangle in it surely fails).
inline bool normals_may_pass(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
                             const Eigen::Vector3d& direction, double min_cosine) {
  double most = 0.0;
  for (int k = 0; k < 3; ++k) most += std::max(lo(k) * direction(k), hi(k) * direction(k));
  return most >= min_cosine - 1e-9;
}

/// Stack entries of the descent; the tree's depth is checked against it when built.
constexpr int kMaxStack = 96;

}  // namespace

SurfacePoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  return closest_on_triangle(p, a, b, c);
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
  // Children come after their parent in nodes_: depths in one forward pass.
  std::vector<int> depth(nodes_.size(), 0);
  for (size_t k = 0; k < nodes_.size(); ++k) {
    const Node& node = nodes_[k];
    if (node.left < 0) continue;
    depth[static_cast<size_t>(node.left)] = depth[static_cast<size_t>(node.right)] = depth[k] + 1;
  }
  depth_ = depth.empty() ? 0 : *std::max_element(depth.begin(), depth.end());
  // A median split halves every range, so the depth is about log2(m / 4): never near the limit.
  if (depth_ + 2 > kMaxStack) throw std::logic_error("TriangleTree: the tree is deeper than its descent's stack");
  bound_normals();
}

void TriangleTree::bound_normals() {
  // Children come after their parent in nodes_ (build numbers a node before its subtrees).
  for (size_t k = nodes_.size(); k-- > 0;) {
    Node& node = nodes_[k];
    if (node.left < 0) {
      node.nlo.setConstant(std::numeric_limits<double>::infinity());
      node.nhi.setConstant(-std::numeric_limits<double>::infinity());
      for (int i = node.begin; i < node.end; ++i) {
        const Eigen::Vector3d& normal = normals_[static_cast<size_t>(order_[static_cast<size_t>(i)])];
        node.nlo = node.nlo.cwiseMin(normal);
        node.nhi = node.nhi.cwiseMax(normal);
      }
    } else {
      const Node& l = nodes_[static_cast<size_t>(node.left)];
      const Node& r = nodes_[static_cast<size_t>(node.right)];
      node.nlo = l.nlo.cwiseMin(r.nlo);
      node.nhi = l.nhi.cwiseMax(r.nhi);
    }
  }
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
  bound_normals();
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

SurfacePoint TriangleTree::search(const Eigen::Vector3d& p, const Eigen::Vector3d* direction,
                                  double min_cosine, Index hint, double limit) const {
  // Depth first, the nearer child first, a box opened only while it may hold a nearer point
  // than the best so far: the answer is the first triangle in this order at the least
  // distance. A hint's distance `bound` stands in for "the best so far" until a triangle is
  // found (a box within it is opened, a triangle within it taken), which keeps that answer.
  // `limit` (a squared distance) bounds it the same way, and nothing beyond it is an answer.
  SurfacePoint best;
  best.squared_distance = std::numeric_limits<double>::infinity();
  double bound = limit;
  bool hinted = false;
  if (hint >= 0 && hint < F_.rows() &&
      !(direction != nullptr && normals_[static_cast<size_t>(hint)].dot(*direction) < min_cosine)) {
    bound = std::min(bound, closest_on_triangle(p, V_.row(F_(hint, 0)).transpose(), V_.row(F_(hint, 1)).transpose(),
                                                V_.row(F_(hint, 2)).transpose())
                                .squared_distance);
    hinted = true;
  }
  bool found = false;
  struct Entry {
    int node;
    double distance;  // squared distance of the node's box
  };
  Entry stack[kMaxStack];
  int top = 0;
  stack[top++] = {0, -std::numeric_limits<double>::infinity()};
  while (top > 0) {
    const Entry entry = stack[--top];
    if (!(found ? entry.distance < best.squared_distance : entry.distance <= bound)) continue;
    const Node& node = nodes_[static_cast<size_t>(entry.node)];
    if (node.left < 0) {
      for (int i = node.begin; i < node.end; ++i) {
        const int f = order_[static_cast<size_t>(i)];
        if (direction != nullptr && normals_[static_cast<size_t>(f)].dot(*direction) < min_cosine) continue;
        SurfacePoint candidate = closest_on_triangle(p, V_.row(F_(f, 0)).transpose(), V_.row(F_(f, 1)).transpose(),
                                                     V_.row(F_(f, 2)).transpose());
        if (found ? candidate.squared_distance < best.squared_distance : candidate.squared_distance <= bound) {
          candidate.face = f;
          best = candidate;
          found = true;
        }
      }
      continue;
    }
    const Node& left = nodes_[static_cast<size_t>(node.left)];
    const Node& right = nodes_[static_cast<size_t>(node.right)];
    const double d_left = box_squared_distance(p, left.lo, left.hi);
    const double d_right = box_squared_distance(p, right.lo, right.hi);
    const bool left_first = d_left <= d_right;
    // a child none of whose triangles can pass the normal filter holds no answer
    const bool left_open = direction == nullptr || normals_may_pass(left.nlo, left.nhi, *direction, min_cosine);
    const bool right_open = direction == nullptr || normals_may_pass(right.nlo, right.nhi, *direction, min_cosine);
    // the far child is pushed first, so the near one (and its subtree) is searched first
    if (left_first) {
      if (right_open) stack[top++] = {node.right, d_right};
      if (left_open) stack[top++] = {node.left, d_left};
    } else {
      if (left_open) stack[top++] = {node.left, d_left};
      if (right_open) stack[top++] = {node.right, d_right};
    }
  }
  if (!found && hinted) {
    // the hint's own triangle not reached (its box and its distance differing by a rounding):
    // the search without it, as it would have run
    return search(p, direction, min_cosine, -1, limit);
  }
  return best;
}

constexpr double kNoLimit = std::numeric_limits<double>::infinity();

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p) const { return search(p, nullptr, 0.0, -1, kNoLimit); }

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p, Index hint) const {
  return search(p, nullptr, 0.0, hint, kNoLimit);
}

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& direction,
                                         double min_cosine) const {
  return closest_point(p, direction, min_cosine, -1);
}

SurfacePoint TriangleTree::closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& direction,
                                         double min_cosine, Index hint) const {
  const SurfacePoint best = search(p, &direction, min_cosine, hint, kNoLimit);
  // no triangle passes the filter: the plain closest point
  return best.face >= 0 ? best : search(p, nullptr, 0.0, hint, kNoLimit);
}

SurfacePoint TriangleTree::closest_point_within(const Eigen::Vector3d& p, const Eigen::Vector3d* direction,
                                                double min_cosine, double max_distance) const {
  if (!(max_distance >= 0.0)) throw std::invalid_argument("max_distance must be >= 0");
  return search(p, direction, min_cosine, -1, max_distance * max_distance);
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
