// FitReference: the reference's side of the correspondence fit, prepared once (fit_reference.hpp).
#include "blendcore/correspondence/fit_reference.hpp"

#include <stdexcept>

#include "blendcore/geometry/contact_detection.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {

FitReference::FitReference(const VerticesRef& reference_V, const FacesRef& reference_F, const FitOptions& options) {
  validate_mesh(reference_V, reference_F, "reference_V", "reference_F");
  if (options.node_count < 4) throw std::invalid_argument("node_count must be >= 4");
  V_ = reference_V;
  F_ = reference_F;
  mean_edge_ = blendcore::mean_edge_length(V_, F_);
  moments_ = mesh_moments(V_, F_);
  node_count_ = options.node_count;
  graph_ = build_deformation_graph(V_, F_, node_count_);
  threads_ = options.threads;
}

const SymmetryPlane& FitReference::mirror_plane() const {
  std::call_once(plane_once_, [this] {
    SymmetryOptions symmetry;
    symmetry.threads = threads_;
    plane_ = find_symmetry_plane(V_, F_, symmetry);
  });
  return plane_;
}

}  // namespace blendcore
