// blendcore/animation/cross_mapping.hpp — Deng et al. 2006's cross-mapping ("Animating
// blendshape faces by cross-mapping motion capture data"): from a performer's marker motion to
// a rig's blendshape weights, learned from key poses, for a performer whose face is not the rig's.
//
// Learning, from K key poses: marker displacements d_j (3m: marker i's x, y, z at 3i … 3i+2,
// in the performer's neutral frame, from the performer's neutral) paired with rig weights w_j (k).
// 1. PCA of the displacements: their mean μ and the leading principal directions U (3m by p,
//    orthonormal columns) — the fewest that explain `variance_kept` of the key poses' variance
//    about μ (99.9 % by default; at most K − 1). A pose's coefficients are c = Uᵀ(d − μ).
// 2. RBF regression from coefficients to weights: w(c) = Σ_j a_j φ(|c − c_j|) + b₀ + B c, a
//    Gaussian kernel φ(r) = exp(−r² / (2σ²)) with σ the mean distance from a key pose to its
//    nearest other key pose in PCA space, plus an affine part (so the map reproduces any
//    linear relation exactly and extrapolates linearly beyond the key poses). The K·k + (p+1)·k
//    unknowns solve the usual interpolation system
//        [Φ + ρI  P] [a]   [W]
//        [Pᵀ      0] [b] = [0],   Φ_ij = φ(|c_i − c_j|), P = [1 c_j] (K by p+1),
//    with a ridge ρ = `ridge` (1e-6 by default, against Φ's unit diagonal) that keeps it
//    solvable when key poses nearly repeat and smooths the fit slightly (full-pivot LU).
// Mapping a frame: its coefficients are the least-squares fit of U's rows of the present
// coordinates to the present displacements (a missing marker is filled from the PCA basis,
// which is what its coefficients imply), then w(c), clipped to [0, 1].
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

struct CrossMappingOptions {
  double variance_kept = 0.999;  ///< share of the key poses' variance the PCA keeps, in (0, 1]
  double ridge = 1e-6;           ///< ρ, added to the kernel matrix's unit diagonal, ≥ 0
};

class CrossMapping {
 public:
  /// key_displacements (K, 3m), key_weights (K, k); trusted (checked by MarkerRetargeter): finite,
  /// K ≥ 2, weights in [0, 1]. Throws std::invalid_argument when the key poses do not vary.
  CrossMapping(const Eigen::Ref<const RowMatrixXd>& key_displacements,
               const Eigen::Ref<const RowMatrixXd>& key_weights,
               const CrossMappingOptions& options = {});

  Index components() const { return basis_.cols(); }
  Index markers() const { return basis_.rows() / 3; }
  /// σ, the Gaussian's width (units of the displacements).
  double kernel_width() const { return width_; }
  /// The share of the key poses' variance the kept components explain.
  double explained_variance() const { return explained_; }

  /// The PCA coefficients (p) of a displacement `d` (3m; entries of missing markers ignored)
  /// with `present` (m) marking the present markers; returns the RMS over the present markers
  /// of the distance the fit leaves (the displacement's part outside the key poses' span).
  double coefficients(const Eigen::Ref<const Eigen::VectorXd>& d,
                      const std::vector<std::uint8_t>& present, Eigen::VectorXd& out) const;

  /// The displacement (3m) the coefficients stand for, μ + U c (every marker, missing ones too).
  Eigen::VectorXd reconstruct(const Eigen::Ref<const Eigen::VectorXd>& c) const { return mean_ + basis_ * c; }

  /// The rig weights (k) at coefficients c, clipped to [0, 1].
  Eigen::VectorXd weights(const Eigen::Ref<const Eigen::VectorXd>& c) const;

 private:
  Eigen::VectorXd mean_;      // μ (3m)
  Eigen::MatrixXd basis_;     // U (3m, p)
  Eigen::MatrixXd centres_;   // c_j as columns (p, K)
  Eigen::MatrixXd kernel_;    // a (K, k)
  Eigen::MatrixXd affine_;    // [b₀; B] ((p+1), k)
  double width_ = 0.0;
  double explained_ = 0.0;
};

}  // namespace blendcore
