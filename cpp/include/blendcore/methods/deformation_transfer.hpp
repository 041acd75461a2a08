// blendcore/methods/deformation_transfer.hpp — Sumner & Popović 2004, "Deformation transfer for
// triangle meshes", as a solver object built once per source mesh.
//
// For every reference triangle the deformation gradient from the reference neutral to the
// blendshape is Q = Ṽ V⁻¹, with V = [v2 − v1, v3 − v1, v4 − v1] and the fourth vertex
// v4 = v1 + (v2 − v1) × (v3 − v1) / sqrt(|(v2 − v1) × (v3 − v1)|) (their Eq. 1–3). The output
// vertices x (and one free fourth vertex per source triangle) minimize
//     Σ_j || T_j(x) − Q_c(j) ||_F²,    T_j = [x2 − x1, x3 − x1, x4 − x1] S_j⁻¹,
// S_j the source triangle's frame and c(j) its reference triangle (their Eq. 5, unweighted).
// The three axes share one normal matrix that depends only on the source: it is factorized
// once (CholeskySolver) and all blendshapes are solved as one multi-column right-hand side.
//
// Translation: the energy sees only differences, so each connected component of the source
// is free to translate. One vertex per component is pinned during the solve, then the
// component is shifted so that the mean displacement of its triangles' centroids equals the
// mean displacement of the corresponding reference triangles' centroids (r − n_r). With the
// source equal to the reference neutral this reproduces the reference blendshape exactly,
// and the reference neutral itself transfers to the source unchanged (Q = I).
//
// Through a Correspondence (any topology, pose and units; correspondence/correspondence.hpp):
// the source is mapped into the reference frame by the inverse similarity, each source
// triangle takes the deformation gradient of the reference triangle under its centroid (decided
// by the correspondence alone: the triangle its corners share, else the one nearest the mean of
// their points on the reference, so rounding of the source cannot flip it), triangles the reference does not cover keep their shape (Q = I), source
// vertices farther than `falloff_band` from the covered region are anchored at their rest
// position (so motion fades to zero there, smoothly, through the least squares), and the result
// is mapped back by the similarity: rotating or scaling the source rotates or scales the result.
#pragma once

#include <memory>
#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

class DeformationTransfer {
 public:
  /// source_V  n by 3, source_F  m by 3; reference_neutral  n_r by 3, reference_F  m_r by 3.
  /// triangle_correspondence  m source-triangle -> reference-triangle indices in [0, m_r);
  /// empty means the same triangulation (m == m_r, triangle j <-> triangle j).
  /// Throws std::invalid_argument for bad input (naming the argument), NumericalError if the
  /// factorization fails.
  DeformationTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                      const VerticesRef& reference_neutral, const FacesRef& reference_F,
                      const std::vector<int>& triangle_correspondence = {});
  /// Any topology, through `correspondence` (fitted from this source to this reference).
  /// falloff_band: source units; 0 picks a tenth of the fitted reference's bounding-box diagonal.
  DeformationTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                      const VerticesRef& reference_neutral, const FacesRef& reference_F,
                      const Correspondence& correspondence, double falloff_band = 0.0);
  ~DeformationTransfer();
  DeformationTransfer(DeformationTransfer&&) noexcept;
  DeformationTransfer& operator=(DeformationTransfer&&) noexcept;
  DeformationTransfer(const DeformationTransfer&) = delete;
  DeformationTransfer& operator=(const DeformationTransfer&) = delete;

  /// reference_V  n_r by 3 (a blendshape of the reference neutral) -> o, n by 3.
  Vertices transfer(const VerticesRef& reference_V) const;
  /// shape_count blendshapes stacked, (shape_count·n_r) by 3 -> (shape_count·n) by 3, one
  /// multi-column solve. An empty batch gives an empty result.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;

  Index vertex_count() const;
  Index face_count() const;
  Index reference_vertex_count() const;
  const Vertices& source_vertices() const;
  /// The reference triangle of every source triangle (-1: not covered, keeps its shape).
  const std::vector<int>& triangle_correspondence() const;
  /// The correspondence it transfers through, or null.
  const Correspondence* correspondence() const;
  /// Source vertices held at their rest position (far from the covered region).
  const std::vector<int>& anchors() const;
  /// Connected components of the source (one translation fixed per component).
  int component_count() const;
  /// Size of the factorized normal matrix (n + m unknowns less one pinned per component).
  Index system_size() const;
  Index factor_nonzeros() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
