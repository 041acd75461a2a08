// blendcore/correspondence/coverage.hpp — the last step of the fit: every source vertex is
// projected onto the FITTED reference (its closest point among the normal-compatible
// triangles), which gives its reference triangle and barycentric coordinates in the
// reference's topology; and whether the reference covers it.
//
// A source vertex is not covered when
//   * its closest point is farther than max_distance (the reference does not reach there:
//     a neck, the back of a head),
//   * its closest point lies on the fitted reference's boundary and is farther than
//     boundary_distance (it lies beyond the rim: ears, eyeballs behind the lid opening), or
//   * its normal makes more than acos(min_normal_cosine) with the fitted surface's (the
//     inside of a mouth bag facing the lips).
// A vertex with no normal (in no face) is judged by distance alone.
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

struct CoverageOptions {
  double max_distance = 0.0;       ///< reference units (fit.cpp derives it from the residuals)
  double boundary_distance = 0.0;  ///< reference units
  double min_normal_cosine = 0.5;
  int threads = 0;
};

struct SourceProjection {
  std::vector<int> triangles;            ///< n reference triangles
  Vertices barycentric;                  ///< n by 3
  std::vector<std::uint8_t> covered;     ///< n flags
  std::vector<double> distance;          ///< n distances to the fitted reference (reference units)
};

/// Projects source_points (n by 3, with unit normals source_normals, the reference frame) onto
/// the fitted reference (fitted n_r by 3, reference_F). hints: empty, or a reference triangle
/// (or −1) per source point that its projection is probably near (they only speed the search
/// up; the result is the same).
SourceProjection project_onto_fitted(const VerticesRef& fitted, const FacesRef& reference_F,
                                     const VerticesRef& source_points, const VerticesRef& source_normals,
                                     const CoverageOptions& options, const std::vector<Index>& hints = {});

}  // namespace blendcore
