// blendcore/animation/marker_layout.hpp — where to put capture markers on a rig, for users
// without a layout of their own.
//
// The rule (deterministic; distances are straight-line distances on the neutral):
// 1. Candidates are the vertices the faces use that are not on the mesh's boundary (no
//    markers on an eyelid rim, a lip's inner edge or the mesh's cut).
// 2. A vertex's motion is its largest displacement over the targets, max_j |target_j − neutral|.
// 3. Stable markers, the rigid fit's anchors: s = max(4, ⌊count / 6⌋) of them, spread by
//    farthest-point sampling over the least-moving tenth of the candidates (on a face: forehead,
//    temples, nose bridge, the rim), starting from the least-moving candidate.
// 4. The remaining markers by optimal design, one at a time: the candidate at least `spacing`
//    from every marker so far that most lowers the weights' summed posterior variance,
//    trace((AᵀA/σ² + I/v)⁻¹) (Bayesian A-optimality; A: the targets' displacements at the
//    markers chosen, 3 rows a marker; σ = `noise`, the capture's noise per coordinate; v the
//    weights' prior variance, kPriorWeightVariance). A marker is worth what it adds to what the
//    others already see: the lids get markers for the eye looks (which move them 2–3 mm), the
//    lips for the shapes that only differ there, and no region gets more than it tells. On
//    ICT's face with 60 markers and 1 mm noise this lowers the weights' error by 12–35 % against
//    the previous farthest-point spread weighted by motion (docs/animation.md), and the
//    bound of benchmarks/marker_accuracy_bound.py (an oracle linear smoother) from 0.076 to 0.066.
// Ties go to the lower vertex index.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The weights' prior variance in the design: a weight's spread over a take in which most shapes
/// rest at 0 most of the time (std 0.18; the benchmark's takes have 0.034).
inline constexpr double kPriorWeightVariance = 1.0 / 30.0;

struct MarkerLayoutOptions {
  /// The capture's noise per coordinate, in the rig's units (> 0): 1 mm for a rig in centimetres.
  /// The design weighs it against kPriorWeightVariance; 0.3–3 mm give layouts that measure alike.
  double noise = 0.1;
  /// The least distance between two moving markers, in the rig's units (≥ 0): 8 mm in
  /// centimetres, about what facial capture glues on in the densest regions.
  double spacing = 0.8;
};

/// neutral (n, 3), faces (f, 3), targets (k·n, 3) with k = target_count ≥ 1, count ≥ 5 (and at
/// most the candidates). Returns `count` distinct vertex indices: the stable markers first, then
/// the moving ones in the order chosen. std::invalid_argument names a bad argument (also when
/// `count` markers do not fit `spacing` apart).
std::vector<int> propose_marker_layout(const VerticesRef& neutral, const FacesRef& faces,
                                       const VerticesRef& targets, Index target_count, int count,
                                       const MarkerLayoutOptions& options = {});

}  // namespace blendcore
