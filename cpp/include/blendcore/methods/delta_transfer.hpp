// blendcore/methods/delta_transfer.hpp — the trivial baseline: copy the reference's displacements.
//
// For a source s (n by 3) and a reference neutral n_r with the same vertex count and order,
// a reference blendshape r becomes  o = s + (r − n_r). Exact for a linear face model whose
// identity and expression modes add (ICT-FaceKit), blind to scale, rotation and shape
// differences otherwise. Same API as the other transfer classes; immutable and thread-safe.
//
// Through a Correspondence (any topology, pose and units): the reference displacement is
// evaluated at every source vertex's point on the reference, d = sample(r − n_r) (reference
// frame), faded out where the reference does not cover the source (w, coverage_falloff.hpp),
// and mapped into the source frame by the similarity: o = s + scale · R · (w ⊙ d).
#pragma once

#include <memory>
#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

class DeltaTransfer {
 public:
  /// source_V  n by 3; source_F  m by 3 triangles (validated, kept for a uniform API);
  /// reference_neutral  n by 3, vertex i corresponding to source vertex i.
  DeltaTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                const VerticesRef& reference_neutral);
  /// Any topology: reference_neutral n_r by 3 (the reference the correspondence was fitted
  /// to, on its triangles correspondence.reference_faces()); correspondence from
  /// fit_correspondence for this source. falloff_band: the distance (source units) over which
  /// motion fades to zero beyond the covered region; 0 picks a tenth of the fitted reference's
  /// bounding-box diagonal.
  DeltaTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                const VerticesRef& reference_neutral, const Correspondence& correspondence,
                double falloff_band = 0.0);

  /// reference_V n_r by 3 -> o, n by 3 (see above).
  Vertices transfer(const VerticesRef& reference_V) const;
  /// shape_count blendshapes stacked, (shape_count·n_r) by 3 -> (shape_count·n) by 3.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;

  Index vertex_count() const { return source_.rows(); }
  Index face_count() const { return face_count_; }
  const Vertices& source_vertices() const { return source_; }
  const Vertices& reference_neutral() const { return neutral_; }
  Index reference_vertex_count() const { return neutral_.rows(); }
  /// The correspondence it transfers through, or null for the same topology.
  const Correspondence* correspondence() const { return correspondence_.get(); }
  /// Per source vertex: 1 where the reference covers it, fading to 0 (empty: same topology).
  const Eigen::VectorXd& falloff() const { return falloff_; }

 private:
  Vertices source_;
  Vertices neutral_;
  Index face_count_ = 0;
  std::shared_ptr<const Correspondence> correspondence_;
  Eigen::VectorXd falloff_;
};

}  // namespace blendcore
