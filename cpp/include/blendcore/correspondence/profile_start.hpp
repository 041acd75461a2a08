// blendcore/correspondence/profile_start.hpp — where a face is on a source of any kind (a face
// mask, a head with skull and neck, a whole body), found from the two surfaces' own geometry,
// as starting similarities for the alignment (similarity_alignment.hpp).
//
// A principal-axis start assumes the source is shaped like the reference (a face region): a
// whole head's or a body's axes say nothing about where its face looks. Both meshes are
// mirror-symmetric, though, and a face's midline profile (forehead, nose, lips, chin) is the
// most distinctive curve it has. So:
//   1. both mirror planes are found (symmetry_plane.hpp) and the reference's is put onto the
//      source's, which leaves a rotation in the plane, a scale and a position in the plane;
//   2. each mesh is cut by its plane: the source's whole section (every curve of it: a body's
//      front and back, a head's mouth cavity) and the reference's profile core (the section
//      within profile_radius of its nose tip, the section point furthest along the
//      reference's mean normal: the reference is a face region, open, facing one way);
//   3. a 2D search: every in-plane rotation (angle_step), both mirror images (the plane's two
//      sides: a mirrored source is a face too), scales over the source section's size
//      (scales), and every position of the reference's nose tip on the source's section
//      (spaced a tenth of the scaled profile), scored by the mean truncated distance of the
//      profile's points to compatible section points (2D normals within 73°; truncated at
//      0.05 of the profile's size, the truncation counted for unmatched points);
//   4. the best `count` distinct placements, as 3D similarities.
// The alignment refines and ranks them in 3D with the whole reference surface, where eye
// sockets and cheeks decide between placements that the profile alone leaves close.
#pragma once

#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/correspondence/symmetry_plane.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

struct ProfileStartOptions {
  int count = 24;                 ///< distinct placements returned
  double angle_step = 12.0;       ///< degrees
  /// Scales tried, as the reference profile core's size over the source section's size.
  std::vector<double> scales = {2.5, 1.9, 1.4, 1.0, 0.75, 0.56, 0.42, 0.32, 0.24, 0.18, 0.13, 0.1, 0.075, 0.056};
  double profile_radius = 0.4;    ///< the core: within this fraction of the reference section's size of the nose tip
  int profile_points = 64;        ///< points of the core used by the search
  int threads = 0;                ///< 0: all cores (the result does not depend on it)
};

/// Starting similarities (source ≈ s R reference + t) best first; empty when either mesh has
/// no usable section (no triangle crosses its plane). The planes are passed in (found by
/// find_symmetry_plane) so that a caller that has them does not find them twice.
std::vector<Similarity> profile_start_candidates(const VerticesRef& reference_V, const FacesRef& reference_F,
                                                 const SymmetryPlane& reference_plane,
                                                 const VerticesRef& source_V, const FacesRef& source_F,
                                                 const SymmetryPlane& source_plane,
                                                 const ProfileStartOptions& options = ProfileStartOptions());

}  // namespace blendcore
