// blendcore/animation/bounded_least_squares.hpp — a small dense quadratic program with every
// unknown in [0, 1], the per-frame solve under marker retargeting.
//
//   minimize  ½ wᵀ Q w − cᵀ w   subject to 0 ≤ w_i ≤ 1,
//
// Q (k by k) symmetric positive definite, c (k). Bounded least squares min ‖A w − b‖² is
// Q = AᵀA, c = Aᵀb; a temporal term λ_t ‖w − w_prev‖² adds λ_t to Q's diagonal and λ_t w_prev to
// c, a sparsity term λ_s Σ w_i (an L1 norm on nonnegative weights) subtracts λ_s / 2 from c.
//
// The method is a primal active set (Nocedal & Wright 2006, §16.5, with bounds as the
// constraints): a working set of unknowns held at a bound, the others ("free") solved exactly
// from the Cholesky factor of Q's free block; a step that leaves the box stops at the first
// bound it meets and holds that unknown there; at a point that solves its free block, the
// bound unknowns whose gradients want to leave their bounds are freed, until none does (the
// KKT conditions). It ends after finitely many steps at the exact minimizer, and the answer is
// always the last free-block solve, so it does not depend on the start (the warm start from
// the previous frame's working set only makes it come sooner). k ≈ 50: the free block is
// refactorized each step (k³/3 flops, microseconds), no updates.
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
