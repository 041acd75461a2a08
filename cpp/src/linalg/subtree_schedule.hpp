// Internal: how one LDLᵀ solve is split over several threads (the fast path of a single
// right-hand-side panel, e.g. one blendshape; see triangular_solve.hpp).
//
// Column j of L only touches rows that are ancestors of j in the elimination tree (parent(j)
// is the first row index of column j). Disjoint subtrees therefore never touch each other's
// rows: the forward substitution of each subtree, and later its backward substitution, can
// run on a thread of its own. What is left — the "top" of the tree, the columns above the
// chosen subtrees (with a nested-dissection ordering: the big separators) — runs on one
// thread in between:
//
//   forward, parallel   every subtree column j applies its entries whose rows lie inside its
//                       own subtree (rows ≤ the subtree's root; the rows of a column are
//                       sorted, so these come first) and, if that was all, its 1/d_j scaling;
//   forward, by rows    in increasing column order: the deferred entries (rows above the
//                       root) of subtree columns and the whole top columns. The top rows are
//                       cut into one block per thread and each thread applies only the entries
//                       that land in its block, walking the same list; a thread that needs a
//                       top column's x_j owned by a lower block waits until that block's
//                       thread has got there (lower blocks never wait for higher ones). The
//                       1/d_j scalings of these columns follow once all threads are through;
//   backward, serial    the top columns, decreasing;
//   backward, parallel  every subtree, decreasing.
//
// Every row receives exactly the updates of the one-thread sweep, in the same order, and
// every backward column sums the same entries in the same order: the result is bit for bit
// the serial solve's, whatever the number of threads or the split.
#pragma once

#include <vector>

#include "blendcore/types.hpp"
#include "linalg/triangular_solve.hpp"

namespace blendcore::detail {

struct SubtreeSchedule {
  /// Forward ranges of the subtrees, task after task (each task's columns increasing);
  /// task t owns task_ranges[task_start[t] … task_start[t+1]). Tasks are sorted by
  /// decreasing work, so handing them out in order is a longest-first schedule.
  std::vector<ColumnRange> task_ranges;
  std::vector<Index> task_start{0};
  /// The by-rows forward part, columns increasing: deferred tails and top columns (all
  /// with scale 0; their scalings come after it).
  std::vector<ColumnRange> serial_forward;
  /// Its split into row blocks: block b applies the entries
  /// [block_split[r·(row_blocks+1) + b], block_split[r·(row_blocks+1) + b + 1]) of range r.
  int row_blocks = 1;
  std::vector<int> block_split;
  /// For a top column's range, the block that owns row `column` (and so x_j); −1 for a
  /// deferred tail (its x_j is final before this part starts).
  std::vector<int> owner;
  /// The top columns (whole), increasing; the serial backward part walks them backwards.
  std::vector<ColumnRange> top_columns;
  /// Share of the forward work (entries + columns) outside the subtrees, 0 … 1.
  double serial_share = 1.0;

  Index tasks() const { return static_cast<Index>(task_start.size()) - 1; }
  /// True when splitting is worth it: at least two tasks and a small serial part.
  bool useful() const { return tasks() >= 2 && serial_share < 0.5; }
};

/// Row blocks of the by-rows part at most (each block walks every range of that part, so
/// more blocks cost more than they save).
constexpr int kMaxRowBlocks = 8;

/// Chooses subtrees for `threads` threads: starting from the roots, the heaviest candidate
/// subtree is split (its root moves to the top, its children become candidates) until each
/// candidate holds at most 1/(2·threads) of the subtree work or the top holds half of all
/// work; the top rows get min(threads, kMaxRowBlocks) row blocks. A schedule that is not
/// useful() comes back empty.
SubtreeSchedule build_subtree_schedule(const LdltFactorView& factor, int threads);

class Team;

/// Solves L D Lᵀ X = B in place (X n by width, row-major) by the schedule, as one step of a
/// team (parallel.hpp) that every member calls; any team size works (a member takes several
/// row blocks, lowest first, when the team is smaller than the schedule's block count). The
/// schedule must be useful(). Bit for bit ldlt_solve_block.
void split_solve(const LdltFactorView& factor, const SubtreeSchedule& schedule, double* X,
                 Index width, Team& team);

}  // namespace blendcore::detail
