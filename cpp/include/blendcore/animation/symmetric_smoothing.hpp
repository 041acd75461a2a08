// blendcore/animation/symmetric_smoothing.hpp — the box QP of N consecutive frames coupled by
// a symmetric temporal term, the "symmetric" smoother under marker retargeting.
//
//   minimize  Σ_t (½ w_tᵀ G_t w_t − c_tᵀ w_t) + (λ/2) Σ_{t≥1} ‖w_t − w_{t−1}‖²
//   subject to 0 ≤ w_{t,i} ≤ 1,            t = 0 … N−1, i = 0 … k−1,
//
// G_t (k by k) symmetric positive semidefinite, c_t (k), λ ≥ 0. Least squares over a take,
// Σ_t ‖A_t w_t − b_t‖² + λ_t Σ_{t≥1} ‖w_t − w_{t−1}‖² + λ_s Σ_t Σ_i w_{t,i}, is twice this with
// G_t = A_tᵀA_t, c_t = A_tᵀb_t − λ_s/2, λ = λ_t. Its Hessian H (kN by kN) is block tridiagonal:
// diagonal blocks G_t + λ·deg_t·I (deg_t = 1 at the ends, 2 inside, 0 when N = 1), off-diagonal
// blocks −λ I. H must be positive definite (every G_t definite, or λ > 0 and the frames' G_t
// together definite).
//
// The method: block principal pivoting (Júdice & Pires 1994; Kim & Park 2011), as in
// bounded_least_squares.hpp but over all kN unknowns at once. From the given partition of the
// unknowns into free / held at 0 / held at 1, the free unknowns are solved exactly from
// H_FF z_F = c_F − H_FU z_U by a block-tridiagonal Cholesky factorization (block Thomas: frame by
// frame, L_t L_tᵀ = S_t − X_tᵀX_t with X_t = L_{t−1}⁻¹ B_tᵀ, B_t the −λ coupling of frame t's
// free unknowns with frame t−1's, then one forward and one backward substitution; k³ flops a
// frame at most, no fill beyond the blocks). Every unknown that breaks its condition (a free one
// outside [0, 1], a held one whose gradient H z − c points into the box by more than the
// tolerance below) changes sides at once; when that fails to lower the count of such unknowns
// kFullExchangeTries = 3 times running, only the one of largest index changes (Murty's rule,
// which ends for a positive definite H). The answer is the last free-block solve: it satisfies
// the KKT conditions — free unknowns in [0, 1] exactly, gradient 0 there up to rounding, and at
// a held unknown a gradient pointing out of the box or inward by at most
//     kGradientTolerance · (1 + max |c| + max H_ii),   kGradientTolerance = 1e-10,
// a tolerance above the rounding of the block solve (whose relative error is about the
// condition number of H times 1e-16) so that rounding does not make it flip an unknown forever.
// The start (a warm start: the causal per-frame solution's partition) only makes it come sooner.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "blendcore/animation/bounded_least_squares.hpp"
#include "blendcore/types.hpp"

namespace blendcore {

/// Scratch storage of one chain solve, reused by one thread from chunk to chunk.
struct SmoothingWorkspace {
  std::vector<std::vector<Index>> free;  // per frame: the free unknowns
  std::vector<Eigen::MatrixXd> factor;   // per frame (k by k): L_t in its f_t by f_t corner
  std::vector<Eigen::MatrixXd> coupling; // per frame (k by k): X_t in its f_{t−1} by f_t corner
  std::vector<Eigen::VectorXd> forward;  // per frame (k): y_t in its first f_t entries
  Eigen::MatrixXd solution, gradient;    // (k, N)
  Eigen::VectorXd diagonal, backward, step;
  std::vector<BoxBound> partition;
  std::vector<BoxBound> solved;          // the partition the factors above are of
};

/// What a chain solve did.
struct SmoothingReport {
  int steps = 0;          ///< block-principal-pivoting steps (factorizations of H_FF)
  double kkt_violation = 0.0;  ///< the largest inward gradient at a held unknown (≤ tolerance)
  double tolerance = 0.0;      ///< the tolerance it was held to
};

/// Solves the chain box QP above. G: N pointers to k-by-k matrices (frames may share one; the
/// lower triangle and diagonal are read), c (k, N) a column per frame, lambda ≥ 0. On entry
/// `bounds` (k·N, frame t's unknowns at [t·k, (t+1)·k)) is the starting partition (any; the
/// causal solution's is a good one); on return `w` (k, N) holds the minimizer and `bounds` its
/// partition. Inputs are trusted (sizes agree); throws NumericalError if a free block of H is not
/// positive definite or the steps do not end within 50 + 20·k·N.
SmoothingReport solve_smoothing_qp(const std::vector<const Eigen::MatrixXd*>& G,
                                   const Eigen::Ref<const Eigen::MatrixXd>& c, double lambda,
                                   Eigen::MatrixXd& w, std::vector<BoxBound>& bounds,
                                   SmoothingWorkspace& workspace);

}  // namespace blendcore
