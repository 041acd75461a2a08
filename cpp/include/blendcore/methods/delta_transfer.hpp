// blendcore/methods/delta_transfer.hpp — the trivial baseline: copy the reference's displacements.
//
// For a source s (n by 3) and a reference neutral n_r with the same vertex count and order,
// a reference blendshape r becomes  o = s + (r − n_r). Exact for a linear face model whose
// identity and expression modes add (ICT-FaceKit), blind to scale, rotation and shape
// differences otherwise. Same API as the other transfer classes; immutable and thread-safe.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

class DeltaTransfer {
 public:
  /// source_V  n by 3; source_F  m by 3 triangles (validated, kept for a uniform API);
  /// reference_neutral  n by 3, vertex i corresponding to source vertex i.
  DeltaTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                const VerticesRef& reference_neutral);

  /// reference_V n by 3 -> o = s + (reference_V − reference_neutral), n by 3.
  Vertices transfer(const VerticesRef& reference_V) const;
  /// shape_count blendshapes stacked, (shape_count·n) by 3 -> outputs stacked the same way.
  Vertices transfer_many(const VerticesRef& references, Index shape_count) const;

  Index vertex_count() const { return source_.rows(); }
  Index face_count() const { return face_count_; }
  const Vertices& source_vertices() const { return source_; }
  const Vertices& reference_neutral() const { return neutral_; }

 private:
  Vertices source_;
  Vertices neutral_;
  Index face_count_ = 0;
};

}  // namespace blendcore
