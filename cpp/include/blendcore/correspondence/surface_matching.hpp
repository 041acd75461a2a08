// blendcore/correspondence/surface_matching.hpp — robust closest-point matching onto a target
// surface, the data term of every stage of the correspondence fit.
//
// A query point p with unit normal n_p is matched to its closest point q on the target
// surface among the triangles whose normal is within the allowed angle of n_p (the AABB tree
// of geometry/closest_point.hpp, filtered descent). The match is rejected (valid = false)
//   * when q lies on a boundary edge or boundary vertex of the target: the target ends there,
//     so the point has no counterpart (a cropped scan, the rim of a face region), and
//   * when the target's normal at q (the vertex normals interpolated with q's barycentric
//     coordinates) makes more than the allowed angle with n_p (a lip matched onto the other
//     lip, the front of a face onto the back of a head).
// Distances are not judged here: the caller turns them into robust weights
// (robust_weights below: Welsch's function with a scale from the median, trimmed).
//
// The matching follows the robust data terms of Amberg, Romdhani & Vetter, "Optimal Step
// Nonrigid ICP Algorithms for Surface Registration", CVPR 2007 (boundary and normal
// rejection) and Li, Sumner & Pauly, "Global Correspondence Optimization for Non-Rigid
// Registration of Depth Scans", SGP 2008 (point-to-plane with a point-to-point share).
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

/// Area-weighted unit vertex normals of (V, F) (counter-clockwise faces); a vertex in no
/// non-degenerate face gets the zero vector. n by 3.
Vertices vertex_normals(const VerticesRef& V, const FacesRef& F);

/// Unit face normals (m by 3; zero for a degenerate triangle).
Vertices face_normals(const VerticesRef& V, const FacesRef& F);

/// For every face f and corner k, whether the edge opposite corner k, (F(f,k+1), F(f,k+2)), is
/// a boundary edge (used by exactly one face). m by 3, 0 or 1. Non-manifold edges (three or more
/// faces) are not boundary.
Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> boundary_edge_flags(
    const FacesRef& F, Index vertex_count);

/// 1 for every vertex on a boundary edge, 0 otherwise (vertex_count entries).
std::vector<std::uint8_t> boundary_vertex_flags(const FacesRef& F, Index vertex_count);
/// The same from F's boundary_edge_flags, already known.
std::vector<std::uint8_t> boundary_vertex_flags(
    const FacesRef& F, const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>& edge_flags,
    Index vertex_count);

/// Whether a closest point (face f, barycentric w) lies on the boundary of the mesh: on a
/// boundary edge (the opposite coordinate is exactly 0, as closest_point_on_triangle reports
/// edge regions) or at a boundary vertex.
bool on_boundary(const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>& edge_flags,
                 Index face, const Eigen::Vector3d& barycentric);

/// One query's match.
struct SurfaceMatch {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   ///< q, the closest compatible point
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  ///< unit target normal at q
  double distance = 0.0;                             ///< |p − q|
  Index face = -1;                                   ///< triangle of q
  Eigen::Vector3d barycentric = Eigen::Vector3d::Zero();
  bool valid = false;  ///< false: on the target's boundary or normal-incompatible
  bool boundary = false;            ///< q lies on a boundary edge or vertex of the target
  bool normal_compatible = true;    ///< the normal test passed (or was not asked for)
};

/// A target surface prepared for matching: its AABB tree, vertex normals and boundary edges.
/// match() is const and safe from several threads (refit() is not, against them).
class MatchSurface {
 public:
  /// V  n by 3, F  m by 3 (validated: finite, indices in range; degenerate triangles allowed).
  MatchSurface(const VerticesRef& V, const FacesRef& F);
  /// The same, with the boundary edges of F already known (boundary_edge_flags(F)): for a
  /// mesh matched again and again as it deforms.
  MatchSurface(const VerticesRef& V, const FacesRef& F,
               Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> boundary_edges);

  /// The same triangles at new positions V (a deforming mesh): normals and the tree refitted.
  void refit(const VerticesRef& V);
  /// The same with V's vertex_normals already computed (N, n by 3).
  void refit(const VerticesRef& V, const VerticesRef& N);

  /// The match of point p (unit normal n_p; a zero normal disables the normal test) among
  /// triangles whose normal makes at most acos(min_cosine) with n_p (min_cosine ≤ −1: the
  /// plain closest point, no normal test, the fastest query).
  /// `hint`: a triangle the match is probably near (the previous match of a point that moved
  /// a little), or −1; it only speeds the search up, the match is the same
  /// (TriangleTree::closest_point).
  SurfaceMatch match(const Eigen::Vector3d& p, const Eigen::Vector3d& n_p, double min_cosine,
                     Index hint = -1) const;

  /// match() for every row of P with the normals N (same shape), on up to `threads` threads
  /// (0: all cores); the result does not depend on the thread count. hints: empty, or one
  /// triangle (or −1) per row of P.
  std::vector<SurfaceMatch> match_all(const VerticesRef& P, const VerticesRef& N, double min_cosine,
                                      int threads, const std::vector<Index>& hints = {}) const;

  /// match() limited to max_distance (≥ 0): a point with no compatible triangle that near gets
  /// an invalid match at an infinite distance, and no time is spent on the surface beyond it.
  /// Where a compatible triangle lies within it, the match is match()'s (without a hint).
  SurfaceMatch match_within(const Eigen::Vector3d& p, const Eigen::Vector3d& n_p, double min_cosine,
                            double max_distance) const;
  std::vector<SurfaceMatch> match_all_within(const VerticesRef& P, const VerticesRef& N, double min_cosine,
                                             double max_distance, int threads) const;

  const Vertices& vertices() const { return V_; }
  const Faces& faces() const { return F_; }
  const Vertices& normals() const { return normals_; }
  const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>& boundary_edges() const {
    return boundary_edges_;
  }

 private:
  SurfaceMatch matched(const SurfacePoint& s, const Eigen::Vector3d& n_p, bool use_normal, double min_cosine) const;

  Vertices V_;
  Faces F_;
  Vertices normals_;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> boundary_edges_;
  TriangleTree tree_;
};

/// Robust weights of matches: Welsch's function w = exp(−d² / (2σ²)) with
/// σ = max(sigma_factor · median distance of the valid matches, min_sigma), and 0 for invalid
/// matches and for distances beyond trim_factor · σ. Returns one weight per match.
std::vector<double> robust_weights(const std::vector<SurfaceMatch>& matches, double sigma_factor,
                                   double min_sigma, double trim_factor);

}  // namespace blendcore
