// blendcore/animation/marker_retargeter.hpp — facial marker capture to blendshape weights.
//
// A MarkerRetargeter is built once per rig and marker layout: the rig's neutral (n, 3), its k
// targets (full positions, k·n by 3 stacked), and m marker vertices (indices into the rig: the
// vertex each capture marker sits on). `solve` then turns a take of marker positions
// (T frames of m markers, NaN where a marker is missing) into weights (T, k) in [0, 1].
//
// Every frame first has the head's rigid motion removed: the robust rigid fit
// (rigid_head_motion.hpp) of its stable markers onto their rest positions (the rig's marker
// vertices for least-squares, the performer's neutral for deng2006) gives R, t, and the frame
// is brought into the rest frame by x ↦ Rᵀ(x − t). Stable markers are given by index or chosen
// as the least-moving quarter over the rig's targets (stable_markers.hpp).
//
// Method "least-squares" (the markers sit on a face shaped like the rig): the columns of
// A (3m by k) are the targets' displacements at the marker vertices, b the frame's
// displacement from the rig's marker positions, and each frame minimizes
//     ‖A w − b‖² + λ_t ‖w − w_prev‖² + λ_s Σ_i w_i,   0 ≤ w ≤ 1,
// (bounded_least_squares.hpp; missing markers drop their rows of A and b). λ_t = temporal · s
// and λ_s = sparsity · s with s = trace(AᵀA) / k, the mean squared length of a target's marker
// displacements, so the options mean the same in any unit and for any marker count. λ_t pulls
// towards the previous frame (none at a take's first frame), λ_s is an L1 penalty (weights are
// nonnegative) that keeps shapes the markers barely see at 0. Only when AᵀA is numerically
// singular (eigenvalue ratio below 1e-10: targets the markers cannot tell apart) is a ridge of
// 1e-10 times its largest eigenvalue added, so every frame stays a definite problem.
//
// Method "deng2006" (Deng et al. 2006, for a performer whose face is not the rig's): the frame's
// displacement from the performer's neutral is reduced by PCA and mapped to weights by RBF
// regression learned from key poses (cross_mapping.hpp has the kernel and the solve); the
// weights are clipped to [0, 1]. The performer's neutral is `performer_neutral`, else the key
// pose whose weights are all zero. Missing markers are filled from the PCA basis.
//
// Refinement: stable markers that do move a little with an expression (a brow raise reaches
// the forehead) tilt the rigid fit, and that tilt would be read as expression. So after a
// frame's weights are solved, its rigid motion is fitted again, robustly, on all present
// markers against where the model puts them (rest + A w for least-squares, rest + μ + U c for
// deng2006), and the frame solved again; `rigid_refinements` times (1 by default). The fit is
// the same Welsch IRLS; with 0 only the stable markers are used.
//
// Missing markers: a frame may lack markers down to `min_markers` present (default ⌈m/2⌉), and
// needs at least 3 of its stable markers; a frame with fewer is an std::invalid_argument naming
// the frame and the counts, raised before any solving.
//
// Determinism: the take is cut into fixed chunks of kChunkFrames frames, each solved
// sequentially after re-solving the kWarmupFrames frames before it (whose results are dropped)
// to set up the temporal term and the warm start. Chunks run in parallel; as they do not depend
// on the thread count, results are bit-identical for every `threads`. (Beyond a chunk's
// warm-up the temporal term's influence has decayed; at a chunk's start it differs from one
// long sequential solve by that remainder.)
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "blendcore/animation/cross_mapping.hpp"
#include "blendcore/animation/rigid_head_motion.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

enum class RetargetMethod { LeastSquares, Deng2006 };

/// "least-squares" or "deng2006"; std::invalid_argument naming `method` otherwise.
RetargetMethod retarget_method_from_string(const std::string& name);
std::string to_string(RetargetMethod method);

struct MarkerRetargeterOptions {
  RetargetMethod method = RetargetMethod::LeastSquares;
  /// least-squares: λ_t / s, the pull towards the previous frame's weights, ≥ 0.
  double temporal = 0.01;
  /// least-squares: λ_s / s, the L1 weight on the weights, ≥ 0.
  double sparsity = 0.001;
  /// Indices into the markers (0 … m−1), at least 3 distinct; empty: the least-moving quarter.
  std::vector<int> stable_markers;
  /// The fewest markers a frame may have present; −1: ⌈m/2⌉. In [1, m].
  int min_markers = -1;
  /// deng2006: the key poses' marker frames (K·m by 3, pose j in rows [j·m, (j+1)·m)) and
  /// their rig weights (K by k, in [0, 1]).
  RowMatrixXd key_frames;
  RowMatrixXd key_weights;
  /// deng2006: the performer's neutral markers (m by 3); empty: the all-zero key pose.
  RowMatrixXd performer_neutral;
  CrossMappingOptions cross_mapping;
  RigidFitOptions rigid;
  /// Rigid refits on all markers against the model's positions after each frame's solve, ≥ 0.
  int rigid_refinements = 2;
};

/// What solve_detailed returns, one row per frame.
struct MarkerSolution {
  RowMatrixXd weights;           ///< (T, k) in [0, 1]
  RowMatrixXd head_rotation;     ///< (T, 9): R row-major, frame ≈ R · rest + t
  RowMatrixXd head_translation;  ///< (T, 3)
  /// (T): RMS over the present markers of the distance the fit leaves, in rig units:
  /// least-squares |A w − b| per marker, deng2006 the PCA fit's residual.
  Eigen::VectorXd residual;
  Eigen::VectorXi missing;       ///< (T): markers missing (NaN) in the frame
};

class MarkerRetargeter {
 public:
  static constexpr Index kChunkFrames = 256;
  static constexpr Index kWarmupFrames = 32;

  /// neutral (n, 3); targets (k·n, 3) with k = target_count ≥ 1; marker_vertices (m ≥ 4)
  /// distinct indices in [0, n). Everything is checked (std::invalid_argument naming it).
  MarkerRetargeter(const VerticesRef& neutral, const VerticesRef& targets, Index target_count,
                   const std::vector<int>& marker_vertices, MarkerRetargeterOptions options = {});
  ~MarkerRetargeter();
  MarkerRetargeter(MarkerRetargeter&&) noexcept;
  MarkerRetargeter& operator=(MarkerRetargeter&&) noexcept;

  /// frames (T·m, 3), frame t in rows [t·m, (t+1)·m), NaN marks a missing marker; T ≥ 0.
  /// Returns (T, k). threads: 0 = all cores; the result does not depend on it.
  RowMatrixXd solve(const Eigen::Ref<const RowMatrixXd>& frames, Index frame_count,
                    int threads = 0) const;
  MarkerSolution solve_detailed(const Eigen::Ref<const RowMatrixXd>& frames, Index frame_count,
                                int threads = 0) const;

  RetargetMethod method() const;
  Index marker_count() const;
  Index target_count() const;
  const std::vector<int>& marker_vertices() const;
  const std::vector<int>& stable_markers() const;
  int min_markers() const;
  /// s = trace(AᵀA) / k (squared rig units), what temporal and sparsity are relative to.
  double regularizer_scale() const;
  double temporal_weight() const;  ///< λ_t (absolute)
  double sparsity_weight() const;  ///< λ_s (absolute)
  double ridge() const;            ///< the ridge added to AᵀA (0 unless it is singular)
  /// deng2006 only (0 otherwise): PCA components kept, the Gaussian's width σ, key poses.
  Index pca_components() const;
  double kernel_width() const;
  Index key_pose_count() const;
  /// The marker positions the rigid fit is onto: the rig's (least-squares) or the performer's
  /// neutral (deng2006), (m, 3).
  const RowMatrixXd& rest_markers() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
