#include "methods/correspondence_mapping.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/geometry/coverage_falloff.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore::detail {

void validate_correspondence(const Correspondence& correspondence, Index source_vertex_count,
                             const VerticesRef& reference_neutral, const FacesRef& reference_F) {
  if (correspondence.source_vertex_count() != source_vertex_count) {
    std::ostringstream out;
    out << "correspondence was fitted to a source of " << correspondence.source_vertex_count()
        << " vertices, but source_V has " << source_vertex_count;
    throw std::invalid_argument(out.str());
  }
  if (correspondence.reference_vertex_count() != reference_neutral.rows()) {
    std::ostringstream out;
    out << "correspondence was fitted to a reference of " << correspondence.reference_vertex_count()
        << " vertices, but reference_neutral has " << reference_neutral.rows();
    throw std::invalid_argument(out.str());
  }
  const Faces& fitted_F = correspondence.reference_faces();
  if (fitted_F.rows() != reference_F.rows() || !(fitted_F == Faces(reference_F))) {
    throw std::invalid_argument(
        "correspondence was fitted to a reference with other triangles than reference_F "
        "(fit the correspondence to this reference)");
  }
}

double default_falloff_band(const Correspondence& correspondence) {
  const Vertices& fitted = correspondence.fitted_reference();
  const double diagonal = (fitted.colwise().maxCoeff() - fitted.colwise().minCoeff()).norm();
  return 0.1 * diagonal;
}

CorrespondenceMapping map_through(const Correspondence& correspondence, const VerticesRef& source_V,
                                  const FacesRef& source_F, const VerticesRef& reference_neutral,
                                  double band, const std::vector<std::uint8_t>* covered_override) {
  CorrespondenceMapping out;
  out.band = band > 0.0 ? band : default_falloff_band(correspondence);
  out.source_in_reference = correspondence.similarity().to_reference(source_V);
  const std::vector<std::uint8_t>& covered =
      covered_override != nullptr ? *covered_override : correspondence.covered();
  out.falloff = coverage_falloff(source_V, source_F, covered, out.band);
  for (Index i = 0; i < out.falloff.size(); ++i) {
    if (out.falloff(i) == 0.0) out.anchors.push_back(static_cast<int>(i));
  }
  // The reference triangle under each covered source triangle's centroid, from the
  // correspondence alone (see the header): the corners' shared triangle, or the one closest to
  // the mean of their points on the reference neutral.
  const std::vector<int>& triangle = correspondence.reference_triangles();
  const Vertices on_reference = correspondence.sample(reference_neutral);
  const TriangleTree tree(reference_neutral, correspondence.reference_faces());
  out.triangle_map.assign(static_cast<size_t>(source_F.rows()), -1);
  for (Index f = 0; f < source_F.rows(); ++f) {
    const int a = source_F(f, 0), b = source_F(f, 1), c = source_F(f, 2);
    if (!covered[static_cast<size_t>(a)] || !covered[static_cast<size_t>(b)] ||
        !covered[static_cast<size_t>(c)]) {
      continue;
    }
    const int ta = triangle[static_cast<size_t>(a)];
    if (ta == triangle[static_cast<size_t>(b)] && ta == triangle[static_cast<size_t>(c)]) {
      out.triangle_map[static_cast<size_t>(f)] = ta;
      continue;
    }
    const Eigen::Vector3d centroid =
        ((on_reference.row(a) + on_reference.row(b) + on_reference.row(c)) / 3.0).transpose();
    out.triangle_map[static_cast<size_t>(f)] = tree.closest_point(centroid).face;
  }
  return out;
}

void to_source_in_place(const Correspondence& correspondence, Eigen::Ref<RowMatrixXd> X) {
  const Similarity& similarity = correspondence.similarity();
  const Eigen::Matrix3d sR = similarity.scale * similarity.rotation;
  for (Index i = 0; i < X.rows(); ++i) {
    X.row(i) = (sR * X.row(i).transpose() + similarity.translation).transpose();
  }
}

}  // namespace blendcore::detail
