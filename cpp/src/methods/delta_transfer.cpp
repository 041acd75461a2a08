#include "blendcore/methods/delta_transfer.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

#include "blendcore/io/validation.hpp"
#include "methods/correspondence_mapping.hpp"
#include "methods/deformation_system.hpp"

namespace blendcore {

DeltaTransfer::DeltaTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                             const VerticesRef& reference_neutral) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_vertices(reference_neutral, "reference_neutral");
  if (reference_neutral.rows() != source_V.rows()) {
    throw std::invalid_argument(
        "reference_neutral must have the source's vertex count (vertex i corresponds to source "
        "vertex i): expected shape " +
        shape_string(source_V.rows(), 3) + ", got " +
        shape_string(reference_neutral.rows(), reference_neutral.cols()));
  }
  source_ = source_V;
  neutral_ = reference_neutral;
  face_count_ = source_F.rows();
}

DeltaTransfer::DeltaTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                             const VerticesRef& reference_neutral,
                             const Correspondence& correspondence, double falloff_band) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  const Faces& reference_F = correspondence.reference_faces();
  validate_mesh(reference_neutral, reference_F, "reference_neutral",
                "correspondence.reference_faces");
  if (!std::isfinite(falloff_band) || falloff_band < 0.0) {
    throw std::invalid_argument("falloff_band must be finite and >= 0 (0: the default), got " +
                                std::to_string(falloff_band));
  }
  detail::validate_correspondence(correspondence, source_V.rows(), reference_neutral, reference_F);
  source_ = source_V;
  neutral_ = reference_neutral;
  face_count_ = source_F.rows();
  correspondence_ = std::make_shared<const Correspondence>(correspondence);
  falloff_ = detail::map_through(correspondence, source_V, source_F, reference_neutral, falloff_band).falloff;
}

Vertices DeltaTransfer::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices DeltaTransfer::transfer_many(const VerticesRef& references, Index shape_count) const {
  const Index n = source_.rows();
  const Index n_r = neutral_.rows();
  detail::validate_reference_stack(references, shape_count, n_r, "reference_V");
  Vertices out(n * shape_count, 3);
  if (correspondence_) {
    const Similarity& similarity = correspondence_->similarity();
    const Eigen::Matrix3d sR = similarity.scale * similarity.rotation;
    for (Index k = 0; k < shape_count; ++k) {
      const Vertices d = correspondence_->sample(references.middleRows(k * n_r, n_r) - neutral_);
      for (Index i = 0; i < n; ++i) {
        out.row(k * n + i) = source_.row(i) + falloff_(i) * (sR * d.row(i).transpose()).transpose();
      }
    }
    return out;
  }
  for (Index k = 0; k < shape_count; ++k) {
    out.middleRows(k * n, n) = source_ + (references.middleRows(k * n, n) - neutral_);
  }
  return out;
}

}  // namespace blendcore
