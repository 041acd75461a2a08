// blendcore/animation/rigid_head_motion.hpp — the head's rigid motion in a frame of marker
// capture, from the markers that do not move with the expression (forehead, nose bridge).
//
// The model is observed_i ≈ R rest_i + t (R a proper rotation, no scale): `rest` are the stable
// markers' positions on the neutral face, `observed` the same markers in one frame. A frame is
// brought back into the rest frame by x ↦ Rᵀ (x − t).
//
// The fit is robust: iteratively reweighted least squares with Welsch weights
// w_i = exp(−(r_i / c)²), c = 2.985 σ̂ (Welsch's constant for 95 % efficiency under Gaussian
// noise), σ̂ = 1.4826 · median r_i (the MAD scale of the residuals r_i = |R rest_i + t − observed_i|,
// kept above 1e-9 of the rest markers' RMS radius so an exact fit stays defined). Each step is
// the closed-form weighted Kabsch/Umeyama rotation (SVD of the weighted cross-covariance, the
// sign of the smallest singular direction fixed so det R = +1). It starts from the unweighted
// fit and stops when R and t change by less than 1e-8 (relative) or after `iterations` steps.
// A few markers that move (an expression reaching the forehead) or are mislabelled therefore
// get weights near 0 and do not spoil the fit. Markers whose observed row holds a NaN are
// missing and skipped.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

struct RigidMotion {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  /// RMS over the markers used of |R rest_i + t − observed_i| (units of the input).
  double residual_rms = 0.0;
  /// Markers present (no NaN) and used.
  int markers_used = 0;
};

struct RigidFitOptions {
  int iterations = 30;  ///< IRLS steps at most
  /// Welsch's c in units of the MAD scale σ̂; infinity gives the plain least-squares fit.
  double welsch_constant = 2.985;
};

/// The fewest stable markers a rigid fit takes (three non-collinear points fix a rotation).
constexpr int kMinRigidMarkers = 3;

/// The weighted least-squares rigid motion (no scale) with observed ≈ R rest + t over the rows
/// with weight > 0 (weights (s) ≥ 0; rows with a NaN must have weight 0). Closed form.
RigidMotion weighted_rigid_fit(const Eigen::Ref<const RowMatrixXd>& rest,
                               const Eigen::Ref<const RowMatrixXd>& observed,
                               const Eigen::Ref<const Eigen::VectorXd>& weights);

/// The robust fit above (header comment) of one frame's stable markers: rest and observed are
/// (s, 3); rows of observed with a NaN are missing. Throws std::invalid_argument when fewer
/// than kMinRigidMarkers are present (the message names `what`, e.g. "frames[12]").
RigidMotion fit_rigid_motion(const Eigen::Ref<const RowMatrixXd>& rest,
                             const Eigen::Ref<const RowMatrixXd>& observed,
                             const RigidFitOptions& options = {}, const char* what = "observed");

/// The head's motion over a take: frames is (T·m, 3), frame t in rows [t·m, (t+1)·m);
/// `stable` indexes the markers (0 … m−1) the fit uses, `rest` (m, 3) all markers at rest.
/// Returns one motion per frame; a frame with fewer than kMinRigidMarkers stable markers present
/// is an std::invalid_argument naming the frame.
std::vector<RigidMotion> fit_rigid_head_motion(const Eigen::Ref<const RowMatrixXd>& rest,
                                               const Eigen::Ref<const RowMatrixXd>& frames,
                                               Index frame_count, const std::vector<int>& stable,
                                               const RigidFitOptions& options = {});

}  // namespace blendcore
