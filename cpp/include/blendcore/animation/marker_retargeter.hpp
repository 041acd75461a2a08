// blendcore/animation/marker_retargeter.hpp — facial marker capture to blendshape weights.
//
// A MarkerRetargeter is built once per rig and marker layout: the rig's neutral (n, 3), its k
// targets (full positions, k·n by 3 stacked), and m marker vertices (indices into the rig: the
// vertex each capture marker sits on). `solve` then turns a take of marker positions
// (T frames of m markers, NaN where a marker is missing) into weights (T, k) in [0, 1].
//
// Every frame first has the head's rigid motion removed: the robust rigid fit
// (rigid_head_motion.hpp) of its stable markers onto their rest positions (the rig's marker
// vertices, or the performer's neutral where one is given; deng2006 always has one) gives R, t,
// and the frame is brought into the rest frame by x ↦ Rᵀ(x − t). Stable markers are given by index or chosen
// as the least-moving quarter over the rig's targets (stable_markers.hpp).
//
// Method "least-squares" (the markers sit on a face shaped like the rig): the columns of
// A (3m by k) are the targets' displacements at the marker vertices, b the frame's
// displacement from the rig's marker positions, and each frame minimizes
//     ‖A w − b‖² + λ_t ‖w − w_prev‖² + λ_s Σ_i w_i,   0 ≤ w ≤ 1,
// (bounded_least_squares.hpp; missing markers drop their rows of A and b). With a
// `performer_neutral` (the performer's markers at rest, their face not the rig's) the rest
// positions are the performer's and the rig's marker displacements are carried onto the
// performer by the similarity that best takes the performer's neutral onto the rig's markers
// (Umeyama, rig ≈ c·R0·p + t0): column j's marker i is R0ᵀ d_ij / c. A performer's expression
// is then read as the rig's expression that moves the same markers the same way, relative to
// the face's size and pose, with no key poses needed. λ_t = temporal · s
// and λ_s = sparsity · s with s = trace(AᵀA) / k, the mean squared length of a target's marker
// displacements, so the options mean the same in any unit and for any marker count. λ_t pulls
// towards the previous frame (none at a take's first frame), λ_s is an L1 penalty (weights are
// nonnegative) that keeps shapes the markers barely see at 0. Only when AᵀA is numerically
// singular (eigenvalue ratio below 1e-10: targets the markers cannot tell apart) is a ridge of
// 1e-10 times its largest eigenvalue added, so every frame stays a definite problem.
//
// Smoothing (least-squares): `smoothing` Causal (the default) is the per-frame solve above, the
// pull towards the previous frame. Symmetric solves the take as one problem,
//     Σ_t ‖A_t w_t − b_t‖² + λ_t Σ_{t≥1} ‖w_t − w_{t−1}‖² + λ_s Σ_t Σ_i w_{t,i},   0 ≤ w ≤ 1,
// (A_t, b_t: frame t's present rows) with no lag: a frame is pulled towards both neighbours. The
// head's motion is not re-estimated: it is the causal per-frame pass's (stable-marker fit, the
// Gauss–Newton refinement, outlier rejection), which fixes b_t; then the weights are smoothed at
// that fixed motion. The solve is exact (symmetric_smoothing.hpp: block principal pivoting over
// every weight of a chunk, a block-tridiagonal Cholesky factorization of the free ones, warm-
// started from the causal pass's partition; KKT to 1e-10 relative). Reported: the causal pass's
// head motion, the smoothed weights and their residual.
//
// Method "deng2006" (Deng et al. 2006, for a performer whose face is not the rig's): the frame's
// displacement from the performer's neutral is reduced by PCA and mapped to weights by RBF
// regression learned from key poses (cross_mapping.hpp has the kernel and the solve); the
// weights are clipped to [0, 1]. The performer's neutral is `performer_neutral`, else the key
// pose whose weights are all zero. Missing markers are filled from the PCA basis.
//
// Joint refit (least-squares): stable markers that do move a little with an expression (on
// ICT's face the least-moving tenth of the vertices still moves 0.5–1.5 mm) tilt the rigid fit,
// and a tilt of 0.3° reads as 0.1 of weight. So the stable-marker fit is only the start: then
// `rigid_refinements` Gauss–Newton steps (1 by default; they stop once the step is below 1e-12)
// solve the head's motion and the weights together on all present markers — the frame in the
// rest frame y = Rᵀ(x − t) is moved by a small rotation ω about the rest markers' centroid c and
// a shift τ, y + ω × (y − c) + τ ≈ rest + A w, and (w, ω, τ) are one bounded least squares with
// ω, τ unbounded (six more free unknowns in bounded_least_squares.hpp); R, t take the exact
// rotation of the step. Last, the weights are solved once more at the final R, t, so the reported
// motion is the one the weights were solved with. 0 steps: the stable markers alone. deng2006
// uses the stable-marker fit alone, for its key poses and its frames alike (the regression then
// learns whatever the fit does with an expression).
//
// Outliers (least-squares, with `reject_outliers`, off by default): the joint refit uses every
// marker, so a mislabelled one pulls the head and the weights. After a frame's solve, markers
// whose residual exceeds 5 σ̂
// (σ̂ = 1.4826 · median residual, the MAD scale, floored at 1e-6 of the markers' RMS radius) are
// dropped — the largest first, never below min_markers present — and the frame solved again from
// the stable-marker fit; `rejected` counts them. A mislabelled or knocked-off marker then costs
// nothing beyond its own rows. Off by default because on clean takes the regularizers' own
// residuals, where most markers of a frame are still, can pass the threshold and cost markers.
//
// Missing markers: a frame may lack markers down to `min_markers` present (default ⌈m/2⌉), and
// needs at least 3 of its stable markers; a frame with fewer is an std::invalid_argument naming
// the frame and the counts, raised before any solving.
//
// Determinism: the take is cut into fixed chunks of `chunk_frames` frames (kChunkFrames = 256 by
// default; 0: one chunk), each solved sequentially after re-solving the kWarmupFrames frames
// before it (whose results are dropped) to set up the temporal term and the warm start. The
// symmetric smoother solves a chunk with kSmoothingOverlap frames more on both sides (their
// per-frame pass after its own warm-up), whose results are dropped too. Chunks run in parallel;
// as they do not depend on the thread count, results are bit-identical for every `threads`.
// (Beyond the warm-up or the overlap the temporal term's influence has decayed; at a chunk's
// edge a result differs from one whole-take solve by that remainder, measured in
// docs/animation.md.)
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

/// least-squares' temporal term: towards the previous frame, frame by frame (Causal), or between
/// neighbouring frames over the whole take at once (Symmetric; see above).
enum class Smoothing { Causal, Symmetric };

/// "causal" or "symmetric"; std::invalid_argument naming `smoothing` otherwise.
Smoothing smoothing_from_string(const std::string& name);
std::string to_string(Smoothing smoothing);

struct MarkerRetargeterOptions {
  RetargetMethod method = RetargetMethod::LeastSquares;
  /// least-squares: the temporal term's form; Symmetric with deng2006 is an std::invalid_argument.
  Smoothing smoothing = Smoothing::Causal;
  /// Frames a chunk (chunks run in parallel; results depend on this, never on the thread
  /// count), ≥ 0; 0: the whole take as one chunk (one thread). 256 = kChunkFrames.
  Index chunk_frames = 256;
  /// least-squares: λ_t / s, the pull towards the previous frame's weights (symmetric: between
  /// neighbouring frames), ≥ 0.
  double temporal = 0.003;
  /// least-squares: λ_s / s, the L1 weight on the weights, ≥ 0.
  double sparsity = 0.0003;
  /// Indices into the markers (0 … m−1), at least 3 distinct; empty: the least-moving quarter.
  std::vector<int> stable_markers;
  /// The fewest markers a frame may have present; −1: ⌈m/2⌉. In [1, m].
  int min_markers = -1;
  /// deng2006: the key poses' marker frames (K·m by 3, pose j in rows [j·m, (j+1)·m)) and
  /// their rig weights (K by k, in [0, 1]).
  RowMatrixXd key_frames;
  RowMatrixXd key_weights;
  /// The performer's neutral markers (m by 3). deng2006: empty means the all-zero key pose.
  /// least-squares: empty means the markers sit on the rig's own face (the rest is the rig's).
  RowMatrixXd performer_neutral;
  CrossMappingOptions cross_mapping;
  RigidFitOptions rigid;
  /// least-squares: Gauss–Newton steps of the head's motion solved with the weights, in [0, 100].
  int rigid_refinements = 1;
  /// least-squares: drop markers the frame's fit cannot explain and solve it again (see above).
  bool reject_outliers = false;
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
  /// (T): least-squares, markers present but dropped as outliers (residual above 5 σ̂)
  Eigen::VectorXi rejected;
};

class MarkerRetargeter {
 public:
  static constexpr Index kChunkFrames = 256;
  static constexpr Index kWarmupFrames = 32;
  /// Symmetric smoothing: frames solved on each side of a chunk and dropped. 64: on ICT's rig at
  /// temporal 0.3 a chunked take is 4.6e-4 RMS from one whole-take solve (32: 1.1e-3).
  static constexpr Index kSmoothingOverlap = 64;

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
  Smoothing smoothing() const;
  Index chunk_frames() const;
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
  /// least-squares with a performer_neutral: c of the similarity rig ≈ c·R0·performer + t0 (the
  /// rig's size over the performer's); 1 otherwise.
  double performer_scale() const;

 private:
  struct Impl;
  std::unique_ptr<const Impl> impl_;
};

}  // namespace blendcore
