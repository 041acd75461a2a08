// blendcore/geometry/boundary_loops.hpp — the holes of an open triangle mesh and "virtual triangles"
// that span them (the openings of eyes and mouth in Saito 2013).
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The boundary loops of the triangle mesh F (over vertex_count vertices): each loop is the
/// ordered list of vertices along a closed chain of boundary edges (edges used by one
/// triangle), walked in the direction of its triangle's edge. Loops are sorted by length,
/// longest first. At a vertex where several boundary chains meet, the walk takes the first
/// outgoing boundary edge; every boundary edge is in exactly one loop.
std::vector<std::vector<int>> boundary_loops(const FacesRef& F, Index vertex_count);

/// The openings of a face mesh: every boundary loop but the one with the longest Euclidean
/// perimeter on V (the outer rim), and but loops of fewer than 3 vertices (the boundary of a
/// non-manifold bit walked back on itself: a triangle dangling off an edge, as scans have).
/// For the ICT face region: both eyes and the mouth.
std::vector<std::vector<int>> find_openings(const VerticesRef& V, const FacesRef& F);

/// Virtual triangles spanning one opening (a loop of vertex indices): the loop is cut at its
/// two vertices farthest apart (the corners of an eye or mouth) into two chains (upper and
/// lower lid, upper and lower lip), which are zipped together by normalized arc length on V.
/// Every virtual triangle joins the two chains. Returns k by 3 (loop.size() − 2 triangles).
Faces span_opening(const VerticesRef& V, const std::vector<int>& loop);

}  // namespace blendcore
