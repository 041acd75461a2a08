// Internal: what the transfer methods take from a Correspondence (correspondence/
// correspondence.hpp), computed once per source mesh.
//
// The motion is applied in the REFERENCE frame: the source is mapped there by the inverse of
// the correspondence's similarity (source_in_reference), the method works on it as if the
// source were modelled like the reference (units, orientation), and the result is mapped back
// (to_source). Rotating or scaling the source therefore rotates or scales the result.
//
// Where the reference does not cover the source, motion fades out: `falloff` is 1 on covered
// vertices and falls smoothly (geometry/coverage_falloff.hpp) to 0 within `band` (source
// units) of them; vertices at 0 are `anchors` (they keep their rest position). Source triangles
// are mapped to the reference triangle under their centroid (on the fitted reference), which
// never produces the degenerate triangles that resampling the reference at the source's
// vertices does; triangles with an uncovered corner get -1 (keep their shape).
#pragma once

#include <cstdint>
#include <vector>

#include "blendcore/correspondence/correspondence.hpp"
#include "blendcore/types.hpp"

namespace blendcore::detail {

struct CorrespondenceMapping {
  Vertices source_in_reference;    ///< n by 3: the source in the reference frame
  std::vector<int> triangle_map;   ///< m: reference triangle under each source triangle, or -1
  Eigen::VectorXd falloff;         ///< n: 1 covered … 0 far from any covered vertex
  std::vector<int> anchors;        ///< vertices with falloff 0, in increasing order
  double band = 0.0;               ///< the falloff distance used, in source units
};

/// Checks that `correspondence` was made for this source (its vertex count) and this reference
/// (vertex count and the same triangles); std::invalid_argument naming "correspondence".
void validate_correspondence(const Correspondence& correspondence, Index source_vertex_count,
                             const VerticesRef& reference_neutral, const FacesRef& reference_F);

/// The default falloff distance: a tenth of the fitted reference's bounding-box diagonal (in
/// source units), so about 2.5 cm for a face region in centimetres.
double default_falloff_band(const Correspondence& correspondence);

/// Builds the mapping. band <= 0: default_falloff_band. Inputs are validated by the caller.
/// `covered` (n flags), if not null, replaces the correspondence's own coverage (used by
/// ContactAwareTransfer to count vertices inside a closed-over opening as covered).
CorrespondenceMapping map_through(const Correspondence& correspondence, const VerticesRef& source_V,
                                  const FacesRef& source_F, const VerticesRef& reference_neutral,
                                  double band, const std::vector<std::uint8_t>* covered = nullptr);

/// Maps n by 3 points of the reference frame back to the source frame (s R x + t), in place.
void to_source_in_place(const Correspondence& correspondence, Eigen::Ref<RowMatrixXd> X);

}  // namespace blendcore::detail
