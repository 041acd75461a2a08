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
// 4. Every target seen: in target order, a target that none of the markers so far sees moving
//    by half its own largest displacement gets a marker at its most-moving candidate (while
//    markers are left). On ICT this brings the condition number of the markers' displacement
//    matrix from 3,900 to 530 (the lips' inner rows and the lids).
// 5. The remaining markers: farthest-point sampling over all candidates where a vertex's
//    score is its distance to the markers chosen so far times its relative motion, the largest
//    over the targets of its displacement divided by that target's own largest displacement. So
//    markers spread over the moving regions (lips, jaw, lids, brows), densest where the motion
//    is, and a target that moves little (an eye look that only moves the lids by 2 mm) still gets
//    markers where it moves most, as one that moves a lot (the jaw) does: every target is seen.
// Ties go to the lower vertex index.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// neutral (n, 3), faces (f, 3), targets (k·n, 3) with k = target_count ≥ 1, count ≥ 5 (and at
/// most the candidates). Returns `count` distinct vertex indices: the stable markers first, then
/// the moving ones in the order chosen. std::invalid_argument names a bad argument.
std::vector<int> propose_marker_layout(const VerticesRef& neutral, const FacesRef& faces,
                                       const VerticesRef& targets, Index target_count, int count);

}  // namespace blendcore
