// blendcore/correspondence/symmetry_plane.hpp — the plane of a mesh's mirror symmetry, found
// from the surface alone: the left-right plane of a face, a head or a whole body, in any pose,
// unit or facing, mirrored or not.
//
// Samples (triangle centroids spread by area) are reflected through a candidate plane and
// matched onto the surface (closest normal-compatible point, the reflected normal against the
// surface's); the plane is scored by the mean truncated distance of the reflections (fraction
// of the RMS radius, truncated at 0.1; an incompatible or boundary match counts as 0.1).
// Candidates: the three principal axes and 60 directions spread over the half sphere, each
// through the area-weighted centroid. The best few are refined by reflective ICP: the pairs
// (p, q) with q the match of p's reflection give the normal as the principal direction of the
// p − q and the offset as the mean of n·(p + q)/2, over the best 70 % of the pairs.
//
// Reference: Mitra, Guibas & Pauly 2006 (symmetry by reflected matches), Combès et al. 2008
// (ICP on the mirrored surface for the mid-sagittal plane).
#pragma once

#include <Eigen/Core>

#include "blendcore/types.hpp"

namespace blendcore {

class MatchSurface;
struct MeshMoments;

struct SymmetryPlane {
  Eigen::Vector3d normal = Eigen::Vector3d::UnitX();  ///< unit
  double offset = 0.0;   ///< the plane is normal · x = offset
  /// Mean truncated reflection distance over the RMS radius (0: exact mirror symmetry; a
  /// face, head or body 0.003–0.03; a mesh with no mirror plane 0.05–0.1).
  double score = 0.0;
};

struct SymmetryOptions {
  int samples = 1000;         ///< surface samples (triangle centroids, spread by area)
  int direction_count = 60;   ///< candidate normals over the half sphere (plus the 3 principal axes)
  int refined = 5;            ///< best candidates refined by reflective ICP
  int iterations = 12;        ///< reflective ICP steps
  int threads = 0;            ///< 0: all cores (the result does not depend on it)
};

/// The mirror plane of (V, F) (V n by 3, F m by 3, validated by the caller; nonzero area).
SymmetryPlane find_symmetry_plane(const VerticesRef& V, const FacesRef& F,
                                  const SymmetryOptions& options = SymmetryOptions());

/// The same, on a surface and its moments that the caller has already made (a MatchSurface of
/// (V, F) and mesh_moments(V, F)): the same plane, to the bit, without building them again (a
/// 500k-vertex scan's tree takes most of a second).
SymmetryPlane find_symmetry_plane(const MatchSurface& surface, const MeshMoments& moments,
                                  const SymmetryOptions& options = SymmetryOptions());

}  // namespace blendcore
