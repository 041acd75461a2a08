// Projection of the source onto the fitted reference, and its coverage (see the header).
#include "blendcore/correspondence/coverage.hpp"

#include "blendcore/correspondence/surface_matching.hpp"

namespace blendcore {

SourceProjection project_onto_fitted(const VerticesRef& fitted, const FacesRef& reference_F,
                                     const VerticesRef& source_points, const VerticesRef& source_normals,
                                     const CoverageOptions& options, const std::vector<Index>& hints) {
  const MatchSurface surface(fitted, reference_F);
  const auto matches =
      surface.match_all(source_points, source_normals, options.min_normal_cosine, options.threads, hints);
  const Index n = source_points.rows();
  SourceProjection out;
  out.triangles.resize(static_cast<size_t>(n));
  out.barycentric.resize(n, 3);
  out.covered.resize(static_cast<size_t>(n));
  out.distance.resize(static_cast<size_t>(n));
  for (Index i = 0; i < n; ++i) {
    const SurfaceMatch& m = matches[static_cast<size_t>(i)];
    out.triangles[static_cast<size_t>(i)] = static_cast<int>(m.face);
    // clean barycentric coordinates: ≥ 0, summing to 1
    Eigen::Vector3d w = m.barycentric.cwiseMax(0.0);
    w /= w.sum();
    out.barycentric.row(i) = w.transpose();
    out.distance[static_cast<size_t>(i)] = m.distance;
    bool covered = m.distance <= options.max_distance && m.normal_compatible;
    if (m.boundary && m.distance > options.boundary_distance) covered = false;
    out.covered[static_cast<size_t>(i)] = covered ? 1 : 0;
  }
  return out;
}

}  // namespace blendcore
