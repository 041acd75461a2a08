// blendcore/geometry/closest_point.hpp — closest points on a triangle mesh, with barycentric
// coordinates, through an axis-aligned bounding-box (AABB) tree.
//
// Used by ExpressionCloning (Noh & Neumann 2001) for its dense correspondence: every source
// vertex is projected onto the warped reference surface, and the barycentric coordinates of
// the projection say how to interpolate the reference's motion vectors there.
//
// The tree is built once in O(m log m) (median split of the face centroids along the longest
// axis, leaves of at most 4 triangles) and each query is a depth-first descent, nearer child
// first, pruning boxes farther away than the best point found so far: O(log m) for points
// near the surface. The tree is immutable after construction; queries are const and safe to
// run from several threads at once.
//
// Speed-ups that never change an answer (the same triangle, the same coordinates, bit for bit):
//   * a hint, a triangle the answer is probably near (the previous answer of a point that
//     moved a little): its distance bounds the descent from the start, so far fewer boxes are
//     opened; the descent still returns the first triangle in its order at the least distance,
//     exactly what it returns without the hint;
//   * for a normal-filtered query, every node also bounds its triangles' normals (a box of
//     their components): a node none of whose triangles can pass the filter is not opened
//     (it could contribute nothing), with a margin far above rounding.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The closest point of a query point on a mesh.
struct SurfacePoint {
  /// Index of the triangle the closest point lies on (ties: any of them).
  Index face = -1;
  /// Barycentric coordinates (w0, w1, w2) w.r.t. the triangle's corners F(face, 0..2):
  /// each >= 0, summing to 1; point = w0·V(F(face,0)) + w1·V(F(face,1)) + w2·V(F(face,2)).
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
  /// The closest point itself.
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  /// Squared Euclidean distance from the query point to `point`.
  double squared_distance = 0.0;
};

/// The closest point to p on the triangle (a, b, c), with its barycentric coordinates
/// (exact case analysis over the triangle's Voronoi regions; degenerate triangles are
/// handled as their longest edge).
SurfacePoint closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                       const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// An AABB tree over the triangles of a mesh, answering closest-point queries.
class TriangleTree {
 public:
  /// V  n by 3 vertices;  F  m by 3 triangles (validated: finite, indices in range; degenerate
  /// triangles are allowed). The tree keeps its own copy of the mesh.
  TriangleTree(const VerticesRef& V, const FacesRef& F);

  /// The closest point of the surface to p.
  SurfacePoint closest_point(const Eigen::Vector3d& p) const;
  /// The closest point to p among the triangles whose unit normal n_f (counter-clockwise
  /// winding) satisfies n_f · direction >= min_cosine (direction: a unit vector, e.g. the
  /// query's own surface normal). Keeps a projection on the side of a thin feature that faces
  /// the same way (upper lip onto upper lip). If no triangle qualifies, the unfiltered
  /// closest point is returned.
  SurfacePoint closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& direction,
                             double min_cosine) const;
  /// The same two queries with a hint: `hint` is a triangle index (or −1, no hint) whose
  /// distance bounds the search from the start (a triangle the filter rejects is ignored as a
  /// hint). The answer is exactly the one without the hint, only found sooner when the hint
  /// is near it.
  SurfacePoint closest_point(const Eigen::Vector3d& p, Index hint) const;
  SurfacePoint closest_point(const Eigen::Vector3d& p, const Eigen::Vector3d& direction,
                             double min_cosine, Index hint) const;
  /// The closest point to p no farther than max_distance (≥ 0), among the triangles that pass
  /// the normal filter (direction: a unit vector, or null for every triangle); face = −1 when
  /// none lies within it (and no fallback to the unfiltered point). When there is one, it is
  /// exactly the answer of closest_point (it only saves the boxes beyond max_distance: the
  /// query far from the surface is the cheap one).
  SurfacePoint closest_point_within(const Eigen::Vector3d& p, const Eigen::Vector3d* direction, double min_cosine,
                                    double max_distance) const;
  /// closest_point() for every row of P (q by 3).
  std::vector<SurfacePoint> closest_points(const VerticesRef& P) const;

  /// The same triangles at new positions V (as many rows as before, finite): the boxes are
  /// refitted bottom-up and the face normals recomputed, the hierarchy kept. Queries stay
  /// exact (the boxes still bound their triangles); after a large deformation pruning gets
  /// slower and a new tree is the better choice. O(m); not thread-safe against queries.
  void refit(const VerticesRef& V);

  Index vertex_count() const { return V_.rows(); }
  Index face_count() const { return F_.rows(); }

 private:
  struct Node {
    Eigen::Vector3d lo, hi;    // bounding box of the node's triangles
    Eigen::Vector3d nlo = Eigen::Vector3d::Zero(), nhi = Eigen::Vector3d::Zero();  // box of their unit normals
    int left = -1;             // child nodes (-1 in a leaf)
    int right = -1;
    int begin = 0;  // leaf: faces order_[begin, end)
    int end = 0;
  };
  int build(int begin, int end);
  void bound_normals();
  SurfacePoint search(const Eigen::Vector3d& p, const Eigen::Vector3d* direction, double min_cosine,
                      Index hint, double limit) const;

  Vertices V_;
  Faces F_;
  std::vector<int> order_;  // face indices, permuted so that every node owns a range
  std::vector<Node> nodes_;
  std::vector<Eigen::Vector3d> centroids_;  // used only while building
  std::vector<Eigen::Vector3d> normals_;    // unit face normals (zero if degenerate)
  int depth_ = 0;                           // levels below the root (the descent's stack)
};

/// One-off form: closest points of the rows of P (q by 3) on the mesh (V, F). Builds a
/// TriangleTree; keep one yourself for repeated queries.
std::vector<SurfacePoint> closest_points(const VerticesRef& V, const FacesRef& F,
                                         const VerticesRef& P);

}  // namespace blendcore
