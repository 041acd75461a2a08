// blendcore/transfer/gradient_operator.hpp — the per-face gradient operator D of a triangle mesh
// (the Dx, Dy, Dz of the paper's Eq. 6–7) and the gradient energy K built from it.
//
// For a piecewise-linear function u (one value per vertex) the gradient on face f is
// constant: ∇u|_f = Σ_j u_j ∇φ_j with ∇φ_j = n̂ × e_j / (2 A_f), e_j the edge opposite
// corner j taken counter-clockwise and n̂ the unit face normal.
#pragma once

#include <string>

#include "blendcore/types.hpp"

namespace blendcore {

/// Gradient operator G, 3m by n, rows stacked [Dx; Dy; Dz]: row f holds ∂/∂x on face f,
/// row m + f ∂/∂y and row 2m + f ∂/∂z. This is the layout (and value) of igl::grad(V, F).
///   V  n by 3 vertex positions;  F  m by 3 triangles (validated; degenerate ones rejected).
SparseMatrix gradient_operator(const VerticesRef& V, const FacesRef& F);

/// Face areas A_f (not doubled), length m.
Eigen::VectorXd face_areas(const VerticesRef& V, const FacesRef& F);

/// How the faces are weighted in the gradient energy K = Dxᵀ W Dx + Dyᵀ W Dy + Dzᵀ W Dz.
enum class GradientWeighting {
  /// W = I, the paper's Eq. 7. K scales as 1/length², so λ carries units of length²:
  /// scaling the mesh by s changes the balance of Eq. 6 as λ → λ/s².
  uniform,
  /// W = diag(A_f): K is the cotangent Laplacian (-igl::cotmatrix), which is invariant to
  /// the mesh's scale, so one λ means the same on a mesh in millimetres and in metres.
  area,
};

/// "uniform" or "area"; anything else throws std::invalid_argument naming `weighting`.
GradientWeighting parse_gradient_weighting(const std::string& weighting);
/// The name parse_gradient_weighting accepts.
const char* to_string(GradientWeighting weighting);

/// The gradient energy K = Gᵀ W G (n by n, symmetric positive semi-definite, K·1 = 0),
/// assembled face by face. With GradientWeighting::area it equals -igl::cotmatrix(V, F).
SparseMatrix gradient_energy(const VerticesRef& V, const FacesRef& F,
                             GradientWeighting weighting = GradientWeighting::uniform);

}  // namespace blendcore
