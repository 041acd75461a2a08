// Internal: the source's own canonical pose, so that the fit sees the same numbers for a
// rotated, rescaled or moved copy of a source and its result moves with the source exactly.
//
// The fit's robust steps (trimmed and Welsch-weighted matches, coverage thresholds) are
// discontinuous: fitted in the source's own frame, a copy that differs only by a rotation
// rounds differently, flips a few of those decisions and ends 1e-3 of the motion away. So the
// fit runs on the source brought to a pose computed from the source alone — its area-weighted
// centroid at the origin, its principal axes (area-weighted second moments, decreasing) along
// x, y, z, each axis's sign chosen so that the third moment along it is positive (the last one
// fixed by det = +1), its RMS radius 1 — with the coordinates rounded to a grid of 2⁻²⁴ (6e-8 of
// the radius, nanometres on a face), which absorbs the rounding between copies. The fit's
// similarity and fitted reference are then mapped back through the pose.
#pragma once

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore::detail {

struct CanonicalPose {
  /// canonical = pose.to_reference(source), source = pose.to_source(canonical)
  Similarity pose;
  /// the source's vertices in the canonical pose (n by 3), on the 2⁻²⁴ grid
  Vertices vertices;
};

/// The canonical pose of the mesh (V, F), validated by the caller (finite, indices in range).
/// Throws std::invalid_argument naming source_F when the mesh has zero area.
CanonicalPose canonical_pose(const VerticesRef& V, const FacesRef& F);

}  // namespace blendcore::detail
