// blendcore/geometry/contact_shapes.hpp — which blendshapes of a rig close the eyelids or the
// lips (the contact shapes Saito's contact-aware transfer needs), found from the rig itself.
//
// A contact pair of a target is two vertices i < j of one connected component of (neutral, F)
// — the skin, not an eyelash against an eyeball — that the target brings within `close` of
// each other, |t_i − t_j| ≤ close, although the neutral holds them at least `apart` apart,
// |n_i − n_j| ≥ apart: the lids of a blink, the lips of mouthClose. A target with at least a
// handful of such pairs is a contact shape (the caller picks the count; blendcore's default is
// 5 pairs at close = 0.8 mm, apart = 6 mm, see python/blendcore/contact_shapes.py for the
// calibration). Distances are in the rig's units.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// Contact pairs of every target: `targets` is (target_count·n) by 3, the targets (full
/// positions, the neutral's vertex order) stacked; returns target_count counts. Exact (every
/// pair within `close` is found, through a uniform grid of cell `close`), deterministic,
/// targets counted in parallel over `threads` (0: all hardware threads). Throws
/// std::invalid_argument for a bad mesh, targets of another shape or with non-finite
/// coordinates (naming the target), or unless 0 < close < apart < ∞.
std::vector<Index> contact_pair_counts(const VerticesRef& neutral, const FacesRef& F,
                                       const VerticesRef& targets, Index target_count,
                                       double close, double apart, int threads = 0);

}  // namespace blendcore
