// blendcore/geometry/coverage_falloff.hpp — a weight that fades a transferred motion out where a
// correspondence does not cover the source (a neck, the back of a head, eyeballs the reference
// lacks), smoothly, with no step at the border of the covered region.
//
// d_i is the shortest-path distance along the mesh's edges (Euclidean edge lengths, in the
// mesh's units) from vertex i to the nearest covered vertex (0 on covered vertices, infinite in
// components that hold none). The weight is the C¹ smoothstep
//     w_i = t²(3 − 2t),   t = clamp(1 − d_i / band, 0, 1),
// so w = 1 on the covered region, falls to 0 at distance `band`, with zero slope at both ends,
// and is 0 beyond (and on components that the reference does not reach at all).
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The edge distance d_i (n) from every vertex of (V, F) to the nearest vertex with
/// covered[i] != 0; +infinity where none is reachable. V n by 3, F m by 3, covered n entries.
Eigen::VectorXd distance_to_covered(const VerticesRef& V, const FacesRef& F,
                                    const std::vector<std::uint8_t>& covered);

/// The falloff weights w (n) above. band > 0 and finite, in the mesh's units; std::invalid_argument
/// names the bad argument (band, covered's length, the mesh).
Eigen::VectorXd coverage_falloff(const VerticesRef& V, const FacesRef& F,
                                 const std::vector<std::uint8_t>& covered, double band);

}  // namespace blendcore
