// Internal: the multi-right-hand-side LDLᵀ solve of the fast path (cholesky_solver.hpp).
//
// Eigen's SimplicialLDLT::solve runs the forward and the backward substitution once per
// right-hand-side column, reading the whole factor 2c times for c columns. Here a block of
// `width` right-hand sides is stored row-major (one row per unknown, the row's `width`
// values contiguous) and solved in ONE pass over the factor each way: every nonzero L_ij is
// loaded once and applied to `width` values with vector instructions. The block's rows are
// in the factor's (fill-reducing) order, so no permutation happens inside.
//
// Per column j the operations are those of Eigen's sparse triangular solves, in the same
// order: forward x_i −= L_ij · x_j for the rows i > j of column j, then x_j ← x_j · (1/d_j);
// backward x_j −= Σ_i L_ij · x_i over the same entries (summed in two interleaved partial
// sums by the fixed-width kernels, in one by the any-width ones). Only that summation order
// and the compiler's fusing of multiply-add (in the AVX2/AVX-512 versions chosen at run
// time) change rounding: ~1e-16 relative.
#pragma once

#include <atomic>

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// A view of a unit-lower-triangular factor L (compressed column storage, strictly lower
/// entries only, as Eigen's SimplicialLDLT keeps it) and the inverse of its diagonal D.
struct LdltFactorView {
  Index n = 0;
  const int* outer = nullptr;        // n + 1 column starts
  const int* inner = nullptr;        // row index of each entry (> its column)
  const double* values = nullptr;    // L_ij
  const double* inv_diag = nullptr;  // 1 / d_j, length n
};

/// Solves L D Lᵀ X = B in place; X is n by width, row-major, leading dimension `width`.
void ldlt_solve_block(const LdltFactorView& factor, double* X, Index width);

/// A piece of the forward substitution: column `column` applies its entries
/// [begin, end) (x_i −= L_ij · x_j) and then, if `scale`, x_j ← x_j · (1/d_j).
struct ColumnRange {
  int column;
  int begin;
  int end;
  int scale;
};

/// The forward pieces ranges[0 … count−1] in that order (subtree_schedule.hpp splits one
/// solve into such pieces for several threads).
void ldlt_forward_ranges(const LdltFactorView& factor, double* X, Index width,
                         const ColumnRange* ranges, Index count);
/// Row block `block` of a forward part split by rows (subtree_schedule.hpp): for each range r
/// in order, the entries [split[r·(blocks+1) + block], split[r·(blocks+1) + block + 1]),
/// without scaling. For a range whose owner[r] is another block, first waits until
/// progress[owner[r]] ≥ r (that block has reached r, so x_j is final); publishes its own
/// progress at the ranges it owns and count at the end.
void ldlt_forward_block(const LdltFactorView& factor, double* X, Index width,
                        const ColumnRange* ranges, Index count, const int* split, int blocks,
                        int block, const int* owner, std::atomic<Index>* progress);
/// The backward substitution of the columns ranges[count−1], …, ranges[0] (in that order),
/// each over its whole column: x_j −= Σ_i L_ij · x_i.
void ldlt_backward_columns(const LdltFactorView& factor, double* X, Index width,
                           const ColumnRange* ranges, Index count);

}  // namespace blendcore::detail
