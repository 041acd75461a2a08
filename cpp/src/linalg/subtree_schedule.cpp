#include "linalg/subtree_schedule.hpp"

#include <algorithm>
#include <cstdint>
#include <queue>
#include <utility>

#include "utilities/parallel.hpp"

namespace blendcore::detail {

SubtreeSchedule build_subtree_schedule(const LdltFactorView& f, int threads) {
  SubtreeSchedule out;
  const Index n = f.n;
  const int* outer = f.outer;
  const int* inner = f.inner;
  if (n == 0 || threads < 2) return out;

  // Elimination tree (parent = first row of the column; rows are sorted) and the work of
  // every column (its entries plus the diagonal step) and subtree.
  std::vector<int> parent(static_cast<size_t>(n));
  std::vector<double> work(static_cast<size_t>(n)), subtree(static_cast<size_t>(n));
  for (Index j = 0; j < n; ++j) {
    parent[j] = outer[j + 1] > outer[j] ? inner[outer[j]] : -1;
    work[j] = subtree[j] = 1.0 + (outer[j + 1] - outer[j]);
  }
  for (Index j = 0; j < n; ++j) {  // children come before their parent
    if (parent[j] >= 0) subtree[parent[j]] += subtree[j];
  }
  std::vector<int> child_start(static_cast<size_t>(n + 1), 0), children(static_cast<size_t>(n));
  for (Index j = 0; j < n; ++j) {
    if (parent[j] >= 0) ++child_start[parent[j] + 1];
  }
  for (Index j = 0; j < n; ++j) child_start[j + 1] += child_start[j];
  {
    std::vector<int> at(child_start.begin(), child_start.end() - 1);
    for (Index j = 0; j < n; ++j) {
      if (parent[j] >= 0) children[at[parent[j]]++] = static_cast<int>(j);
    }
  }

  // Split the heaviest candidate subtree until the candidates are fine enough to balance
  // (each at most a 1/(2·threads) share of the subtree work) or the serial part grows large.
  using Candidate = std::pair<double, int>;  // (subtree work, root)
  std::priority_queue<Candidate> heap;
  double total = 0.0;
  for (Index j = 0; j < n; ++j) {
    if (parent[j] < 0) {
      heap.emplace(subtree[j], static_cast<int>(j));
      total += subtree[j];
    }
  }
  double top = 0.0;
  while (!heap.empty()) {
    const double rest = total - top;
    if (heap.top().first * 2.0 * threads <= rest || top > 0.5 * total) break;
    const int c = heap.top().second;
    heap.pop();
    top += work[c];
    for (int p = child_start[c]; p < child_start[c + 1]; ++p) {
      heap.emplace(subtree[children[p]], children[p]);
    }
  }
  if (heap.size() < 2) return out;  // nothing to split: an empty (not useful) schedule

  // Label every column with its task (−1: top). Tasks are numbered by decreasing work.
  std::vector<Candidate> roots;
  while (!heap.empty()) {
    roots.push_back(heap.top());
    heap.pop();
  }
  std::vector<int> label(static_cast<size_t>(n), -1);
  for (size_t t = 0; t < roots.size(); ++t) label[roots[t].second] = static_cast<int>(t);
  for (Index j = n - 1; j >= 0; --j) {
    if (label[j] < 0 && parent[j] >= 0 && label[parent[j]] >= 0) label[j] = label[parent[j]];
  }
  // A column is in a task only if its subtree root was chosen: a top column's label was
  // never set, and labels only flow downwards from chosen roots.
  const Index task_count = static_cast<Index>(roots.size());
  std::vector<Index> count(static_cast<size_t>(task_count + 1), 0);
  for (Index j = 0; j < n; ++j) {
    if (label[j] >= 0) ++count[label[j] + 1];
  }
  for (Index t = 0; t < task_count; ++t) count[t + 1] += count[t];
  out.task_start = count;
  out.task_ranges.resize(static_cast<size_t>(count[task_count]));
  double serial = 0.0;
  std::vector<Index> at(count.begin(), count.end() - 1);
  for (Index j = 0; j < n; ++j) {
    const int t = label[j];
    if (t < 0) {
      out.serial_forward.push_back(ColumnRange{static_cast<int>(j), outer[j], outer[j + 1], 0});
      out.top_columns.push_back(ColumnRange{static_cast<int>(j), outer[j], outer[j + 1], 1});
      serial += work[j];
      continue;
    }
    // Entries with rows above the task's root are deferred to the serial part.
    const int root = roots[static_cast<size_t>(t)].second;
    int end = outer[j + 1];
    while (end > outer[j] && inner[end - 1] > root) --end;
    const bool complete = end == outer[j + 1];
    out.task_ranges[static_cast<size_t>(at[t]++)] =
        ColumnRange{static_cast<int>(j), outer[j], end, complete ? 1 : 0};
    if (!complete) {
      out.serial_forward.push_back(ColumnRange{static_cast<int>(j), end, outer[j + 1], 0});
      serial += outer[j + 1] - end;
    }
  }
  out.serial_share = total > 0.0 ? serial / total : 1.0;
  if (!out.useful()) return SubtreeSchedule{};  // keep no memory for a schedule never run

  // Row blocks of the by-rows part: cut the top rows (by index) where the entries landing
  // on them reach equal shares.
  const int blocks = std::min(threads, kMaxRowBlocks);
  std::vector<double> landing(static_cast<size_t>(n), 0.0);
  double landing_total = 0.0;
  for (const ColumnRange& r : out.serial_forward) {
    for (int p = r.begin; p < r.end; ++p) landing[inner[p]] += 1.0;
    landing_total += r.end - r.begin;
  }
  std::vector<int> first_row(static_cast<size_t>(blocks + 1), static_cast<int>(n));
  first_row[0] = 0;
  {
    double sum = 0.0;
    int b = 1;
    for (Index i = 0; i < n && b < blocks; ++i) {
      sum += landing[i];
      while (b < blocks && sum >= landing_total * b / blocks) first_row[b++] = static_cast<int>(i + 1);
    }
  }
  out.row_blocks = blocks;
  out.block_split.resize(out.serial_forward.size() * static_cast<size_t>(blocks + 1));
  out.owner.resize(out.serial_forward.size());
  for (size_t r = 0; r < out.serial_forward.size(); ++r) {
    const ColumnRange& range = out.serial_forward[r];
    int* split = out.block_split.data() + r * static_cast<size_t>(blocks + 1);
    split[0] = range.begin;
    split[blocks] = range.end;
    for (int b = 1; b < blocks; ++b) {
      split[b] = static_cast<int>(
          std::lower_bound(inner + split[b - 1], inner + range.end, first_row[b]) - inner);
    }
    out.owner[r] = -1;
    if (label[range.column] < 0) {
      const int j = range.column;
      out.owner[r] = static_cast<int>(std::upper_bound(first_row.begin(), first_row.end(), j) -
                                      first_row.begin()) - 1;
    }
  }
  return out;
}

void split_solve(const LdltFactorView& view, const SubtreeSchedule& s, double* X, Index width,
                 Team& team) {
  const Index ranges = static_cast<Index>(s.serial_forward.size());
  std::atomic<Index>* progress = team.shared<std::atomic<Index>>(s.row_blocks, -1);
  team.for_each(s.tasks(), [&](Index t, int) {
    const Index first = s.task_start[static_cast<size_t>(t)];
    ldlt_forward_ranges(view, X, width, s.task_ranges.data() + first,
                        s.task_start[static_cast<size_t>(t + 1)] - first);
  });
  team.each_worker([&](int worker) {
    for (int block = worker; block < s.row_blocks; block += team.size()) {
      ldlt_forward_block(view, X, width, s.serial_forward.data(), ranges, s.block_split.data(),
                         s.row_blocks, block, s.owner.data(), progress);
    }
  });
  team.single([&] {
    for (const ColumnRange& r : s.serial_forward) {
      double* x = X + static_cast<Index>(r.column) * width;
      const double d = view.inv_diag[r.column];
      for (Index c = 0; c < width; ++c) x[c] = d * x[c];
    }
    ldlt_backward_columns(view, X, width, s.top_columns.data(),
                          static_cast<Index>(s.top_columns.size()));
  });
  team.for_each(s.tasks(), [&](Index t, int) {
    const Index first = s.task_start[static_cast<size_t>(t)];
    ldlt_backward_columns(view, X, width, s.task_ranges.data() + first,
                          s.task_start[static_cast<size_t>(t + 1)] - first);
  });
}

}  // namespace blendcore::detail
