#include "blendcore/methods/delta_transfer.hpp"

#include <stdexcept>

#include "blendcore/io/validation.hpp"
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

Vertices DeltaTransfer::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices DeltaTransfer::transfer_many(const VerticesRef& references, Index shape_count) const {
  const Index n = source_.rows();
  detail::validate_reference_stack(references, shape_count, n, "reference_V");
  Vertices out(n * shape_count, 3);
  for (Index k = 0; k < shape_count; ++k) {
    out.middleRows(k * n, n) = source_ + (references.middleRows(k * n, n) - neutral_);
  }
  return out;
}

}  // namespace blendcore
