// blendcore/animation/bounded_least_squares.hpp — a small dense quadratic program with every
// unknown in [0, 1], the per-frame solve under marker retargeting.
//
//   minimize  ½ wᵀ Q w − cᵀ w   subject to 0 ≤ w_i ≤ 1,
//
// Q (k by k) symmetric positive definite, c (k). Bounded least squares min ‖A w − b‖² is
// Q = AᵀA, c = Aᵀb; a temporal term λ_t ‖w − w_prev‖² adds λ_t to Q's diagonal and λ_t w_prev to
// c, a sparsity term λ_s Σ w_i (an L1 norm on nonnegative weights) subtracts λ_s / 2 from c.
//
// The method: block principal pivoting (Júdice & Pires 1994; Kim & Park 2011 for NNLS) from
// the warm start's partition of the unknowns into free / held at 0 / held at 1: solve the free
// block exactly (Cholesky of Q's free block), and move every unknown that breaks its condition
// (a free one outside [0, 1], a held one whose gradient Q w − c points into the box) to the
// other side at once; when that fails to lower the count of such unknowns three times running,
// only the one of largest index moves (Murty's rule). Frame to frame it takes two or three
// factorizations however many weights near 0 come and go. If it has not settled after 50 steps
// (degenerate cases only) a primal active set (Nocedal & Wright 2006, §16.5) finishes from a
// feasible point: a step that leaves the box stops at the first bound, the held unknowns whose
// gradients point inward are freed, until none does. Either way the answer is the last
// free-block solve, so it does not depend on the start (the warm start from the previous
// frame's partition only makes it come sooner; with `leading_block_of_last`, to rounding). k ≈ 50: the free block is refactorized each
// step (k³/3 flops, microseconds), no updates.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// Where an unknown sits: free, held at 0, or held at 1.
enum class BoxBound : std::uint8_t { Free = 0, Lower = 1, Upper = 2 };

/// The scratch storage of one solve, reused from frame to frame by one thread.
struct BoxQpWorkspace {
  Eigen::MatrixXd free_block;
  Eigen::LLT<Eigen::MatrixXd> factor;
  Eigen::VectorXd rhs, solution, gradient;
  std::vector<Index> free;
  /// The free set `factor` was computed for (the unknowns of its rows, in order).
  std::vector<Index> factored_free;
  /// Set by the caller when the next solve's Q is the leading principal block of the matrix the
  /// last solve factorized, the later unknowns dropped (MarkerRetargeter: the weights alone after
  /// the joint head-and-weights solve). A first free set equal to the factored one without its
  /// unknowns beyond Q's size then takes the factor's leading block (a Cholesky factor's leading
  /// block is the factor of the leading block) instead of a new factorization. Cleared by the
  /// next solve.
  bool leading_block_of_last = false;
};

/// Solves the box QP above. On entry `w` (k) is a feasible start (0 ≤ w ≤ 1) and `bounds` (k)
/// its working set: an unknown marked Lower/Upper must equal 0/1 (an unknown that equals a
/// bound may be marked Free). w = 0 with every bound Lower is always a valid start. On return
/// they hold the minimizer and its working set (the warm start of the next, similar problem).
/// Returns the number of active-set steps. Throws NumericalError if a free block of Q is not
/// positive definite or the steps do not end (a cycle, which rounding alone can cause).
/// Inputs are trusted (sizes agree, Q symmetric); no allocation once `workspace` has grown.
/// Unknowns from index `bounded` on (default: none) have no bounds: they stay Free (the head's
/// rigid-motion update solved with the weights, in MarkerRetargeter).
int solve_unit_box_qp(const Eigen::Ref<const Eigen::MatrixXd>& Q,
                      const Eigen::Ref<const Eigen::VectorXd>& c, Eigen::VectorXd& w,
                      std::vector<BoxBound>& bounds, BoxQpWorkspace& workspace,
                      Index bounded = -1);

/// Checked entry point for one-off use: min ‖A w − b‖² + ridge ‖w‖², 0 ≤ w ≤ 1, from w = 0.
/// A is (rows, k) with k ≥ 1, b (rows), ridge ≥ 0; std::invalid_argument names the argument.
Eigen::VectorXd bounded_least_squares(const Eigen::Ref<const Eigen::MatrixXd>& A,
                                      const Eigen::Ref<const Eigen::VectorXd>& b,
                                      double ridge = 0.0);

}  // namespace blendcore
