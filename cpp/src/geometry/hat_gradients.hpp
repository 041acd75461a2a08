// Internal: the per-face gradients of the three hat (barycentric) functions, shared by the
// gradient operator and the gradient energy so both are built from one formula.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore::detail {

struct FaceGradients {
  /// Row j: ∇φ_j on this face (corner j of the triangle).
  Eigen::Matrix3d hat;
  /// Face area A_f.
  double area;
};

/// One entry per face of F. Inputs must already be validated (non-degenerate).
std::vector<FaceGradients> hat_gradients(const VerticesRef& V, const FacesRef& F);

}  // namespace blendcore::detail
