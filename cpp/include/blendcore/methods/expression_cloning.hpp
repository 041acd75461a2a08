// blendcore/methods/expression_cloning.hpp — Noh & Neumann 2001, "Expression cloning", as a
// transfer object built once per (source, reference neutral) pair.
//
// Terminology follows blendcore: the *reference* rig (neutral n, blendshapes r) is the
// paper's animated "source model"; the *source* mesh s is the new face that receives them.
// The two meshes may have different topologies and vertex counts.
//
// Construction (everything that depends only on s and n):
//  1. Warp: an RBF warp W (rbf_warp.hpp) maps the reference landmarks onto
//     the source landmarks exactly; the whole reference neutral is warped, W(n).
//  2. Dense correspondence: every source vertex s_i is projected onto the
//     warped reference surface (closest point on its triangles, AABB tree, closest_point.hpp),
//     giving a reference triangle and barycentric coordinates β_i. (Noh & Neumann project
//     cylindrically; the closest point needs no axis.) Only triangles whose normal is within
//     90° of the source vertex normal are candidates (projection_min_cosine = 0): without
//     this, vertices of thin features jump to the facing surface (upper lip onto lower lip,
//     lid onto lid) and the result gets rough — on ICT identities the filter lowers the
//     error against the linear model by 13–31% and the gradient term of Eq. 8 by 2–3.5×.
//  3. Motion-vector adjustment, per source vertex, a 3×3 map M_i = σ_i R_i:
//     - orientation R_i: the rotation that best maps the local frame of the reference neutral
//       at the corresponding point onto the source's local frame at s_i, found by orthogonal
//       Procrustes (Kabsch) on the source one-ring edges s_k − s_i paired with their images
//       p_k − p_i on the reference neutral (p = the corresponding points, unwarped), plus the
//       pair (reference normal, source normal) weighted like an edge, plus a weak (1e-3)
//       pull to the rotation of the warp's affine part (decides only degenerate patches);
//     - scale σ_i = sqrt(area of the source one-ring / area of its image on the reference
//       neutral) — the paper's local-size ratio, measured on the same patch in both meshes,
//       so it does not depend on either mesh's resolution. Where the image degenerates
//       (source vertices beyond the reference's border all project onto it) the global ratio
//       σ_g = sqrt(total source area / total image area) is used, and σ_i is clamped to
//       [σ_g/4, 4σ_g].
//     Both are taken over a patch wider than the one-ring: `adjustment_rings` times, each
//     vertex's Procrustes sums and areas are replaced by their mean over its closed one-ring
//     (still one Procrustes problem and one area ratio per vertex, on a weighted k-ring).
//     One ring follows the projection's noise; on three ICT identities 4 rings cut the error
//     against the linear model by 16–49% (0 rings: no widening, the plain one-ring).
// Transfer (a gather):  o_i = s_i + M_i Σ_c β_ic (r − n)_{F(face_i, c)}.
//
// Transferring the reference neutral returns s exactly. When s is the reference neutral
// itself (same landmarks), W is the identity up to solver precision and o = r to ~1e-10.
// Immutable after construction; const members are safe to call from several threads.
#pragma once

#include <memory>
#include <vector>

#include "blendcore/geometry/rbf_warp.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

class ExpressionCloning {
 public:
  /// source_V  n by 3, source_F  m by 3: the mesh that receives the blendshapes.
  /// reference_neutral  n_r by 3, reference_F  m_r by 3: the reference rig's neutral.
  /// source_landmarks, reference_landmarks: L >= 4 vertex indices each (same L, no
  /// duplicates, in range), landmark j of the source corresponds to landmark j of the
  /// reference; the reference landmarks must be pairwise distinct positions, not coplanar.
  /// kernel: the warp's RBF (rbf_warp.hpp). adjustment_rings in [0, 64]: how far the
  /// rotation/scale patches are widened (see above). projection_min_cosine in [-1, 1]: a
  /// source vertex projects only onto reference triangles whose normal is within
  /// acos(projection_min_cosine) of its own (-1: any triangle).
  /// Throws std::invalid_argument naming the argument; NumericalError if the warp fails.
  ExpressionCloning(const VerticesRef& source_V, const FacesRef& source_F,
                    const VerticesRef& reference_neutral, const FacesRef& reference_F,
                    const std::vector<Index>& source_landmarks,
                    const std::vector<Index>& reference_landmarks,
                    RbfKernel kernel = RbfKernel::multiquadric, int adjustment_rings = 4,
                    double projection_min_cosine = 0.0);
  ~ExpressionCloning();
  ExpressionCloning(ExpressionCloning&&) noexcept;
  ExpressionCloning& operator=(ExpressionCloning&&) noexcept;
  ExpressionCloning(const ExpressionCloning&) = delete;
  ExpressionCloning& operator=(const ExpressionCloning&) = delete;

  /// One blendshape of the reference rig, n_r by 3 (same vertex order as reference_neutral).
  /// Returns o, n by 3.
  Vertices transfer(const VerticesRef& reference_V) const;
  /// shape_count blendshapes stacked, (shape_count·n_r) by 3 → (shape_count·n) by 3.
  /// An empty batch (shape_count 0, no rows) gives an empty result.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;
  /// The same for a list of blendshapes (each n_r by 3).
  std::vector<Vertices> transfer_many(const std::vector<Eigen::MatrixXd>& references) const;

  Index vertex_count() const;
  Index face_count() const;
  Index reference_vertex_count() const;
  Index landmark_count() const;
  int adjustment_rings() const;
  double projection_min_cosine() const;
  RbfKernel kernel() const;
  const Vertices& source_vertices() const;
  /// W(reference_neutral), n_r by 3: the reference neutral warped onto the source.
  const Vertices& warped_reference() const;
  /// The warp itself.
  const RbfWarp& warp() const;
  /// For each source vertex, the reference triangle its projection lies on (length n).
  const Eigen::VectorXi& correspondence_faces() const;
  /// For each source vertex, the barycentric coordinates on that triangle (n by 3).
  const Vertices& correspondence_barycentrics() const;
  /// Distance from each source vertex to the warped reference surface (length n).
  const Eigen::VectorXd& projection_distances() const;
  /// The motion-vector maps M_i = σ_i R_i, row-major flattened (n by 9).
  const Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>& local_transforms() const;
  /// σ_i (length n).
  const Eigen::VectorXd& local_scales() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
