// blendcore/geometry/rbf_warp.hpp — a radial-basis-function space warp that interpolates landmark
// pairs exactly (Noh & Neumann 2001, "Expression cloning").
//
// Given L landmark positions c_j (the centres, L by 3) and where they should go t_j (L by 3),
//     W(x) = Σ_j w_j φ_j(‖x − c_j‖) + A x + b,       W(c_i) = t_i for every i,
// with the side conditions Σ_j w_j = 0 and Σ_j w_j c_jᵀ = 0, so that the affine part A x + b
// carries all of an affine motion (an affine map of the landmarks is reproduced exactly,
// the identity included: then w = 0). The (L + 4) square system is dense and small; it is
// solved with Eigen's full-pivoting LU, in coordinates centred on the centres' mean and
// scaled by their RMS radius (the warp does not depend on that normalization).
//
// Kernels:
//   multiquadric  φ_j(r) = sqrt(r² + s_j²), s_j = distance from c_j to its nearest other centre
//                 — Noh & Neumann's choice: stiff where landmarks are sparse, local where dense.
//   biharmonic    φ(r) = r, the 3-D polyharmonic spline (minimizes the thin-plate bending
//                 energy ∫‖∇²W‖² in 3-D); no shape parameter.
// Both need L >= 4 centres that are pairwise distinct and not coplanar (the affine part's
// four unknowns per axis must be determined).
#pragma once

#include <string>

#include "blendcore/types.hpp"

namespace blendcore {

enum class RbfKernel {
  multiquadric,
  biharmonic,
};

/// "multiquadric" or "biharmonic"; anything else throws std::invalid_argument naming `kernel`.
RbfKernel parse_rbf_kernel(const std::string& kernel);
/// The name parse_rbf_kernel accepts.
const char* to_string(RbfKernel kernel);

class RbfWarp {
 public:
  /// centers  L by 3 landmark positions (the warp's domain); targets  L by 3 where they go.
  /// Throws std::invalid_argument naming `centers`/`targets` for bad shapes or values, fewer
  /// than 4 centres, coincident or coplanar centres; NumericalError if the solve fails.
  RbfWarp(const VerticesRef& centers, const VerticesRef& targets,
          RbfKernel kernel = RbfKernel::multiquadric);

  /// W(x) for every row of X (q by 3); returns q by 3.
  Vertices apply(const VerticesRef& X) const;
  /// W(x) for one point.
  Eigen::Vector3d apply_point(const Eigen::Vector3d& x) const;

  RbfKernel kernel() const { return kernel_; }
  Index center_count() const { return centers_.rows(); }
  /// The RBF weights w (L by 3), in the normalized coordinates described above.
  const Eigen::MatrixXd& rbf_weights() const { return weights_; }
  /// The affine part: W(x) = (rbf part) + affine_matrix() x + affine_offset().
  Eigen::Matrix3d affine_matrix() const;
  Eigen::Vector3d affine_offset() const;

 private:
  double kernel_value(double r, Index j) const;

  RbfKernel kernel_;
  Eigen::Vector3d mean_ = Eigen::Vector3d::Zero();  // normalization: x' = (x − mean) / scale
  double scale_ = 1.0;
  Eigen::MatrixXd centers_;  // L by 3, normalized
  Eigen::VectorXd shape_;    // s_j (normalized units), multiquadric only
  Eigen::MatrixXd weights_;  // L by 3
  Eigen::MatrixXd affine_;   // 4 by 3: rows [1, x', y', z'] → target (normalized input, real output)
};

}  // namespace blendcore
