#include "blendcore/transfer/cdf_table.hpp"

#include <cmath>
#include <cstdint>
#include <vector>

#include "blendcore/io/validation.hpp"
#include "transfer/quantile.hpp"
#include "utilities/radix_sort.hpp"

namespace blendcore {

CdfTable::CdfTable(const VerticesRef& V) {
  validate_vertices(V, "V");
  const Index n = V.rows();
  sorted_.resize(n, 3);
  levels_.resize(n, 3);
  mid_ranks_.resize(n, 3);
  std::vector<std::int32_t> order(static_cast<size_t>(n));
  std::vector<double> column(static_cast<size_t>(n));
  detail::RadixScratch scratch;
  for (int axis = 0; axis < 3; ++axis) {
    // A radix sort (radix_sort.hpp) gives the same sorted values as std::sort; the order of
    // equal values may differ, which the mid-ranks below do not see.
    // V was validated above, so the sort's own finiteness report is not needed.
    (void)detail::radix_sort_order(V.data() + axis * V.colStride(), n, V.rowStride(),
                                   column.data(), order.data(), scratch);
    for (Index r = 0; r < n; ++r) sorted_(r, axis) = column[static_cast<size_t>(r)];
    // Walk runs of equal values; every member of a run gets the run's mean rank.
    Index start = 0;
    while (start < n) {
      Index end = start;
      while (end + 1 < n &&
             column[static_cast<size_t>(end + 1)] == column[static_cast<size_t>(start)]) {
        ++end;
      }
      const double mid_rank = 0.5 * static_cast<double>(start + end);
      const double level = (mid_rank + 0.5) / static_cast<double>(n);
      for (Index r = start; r <= end; ++r) {
        const Index i = order[static_cast<size_t>(r)];
        mid_ranks_(i, axis) = mid_rank;
        levels_(i, axis) = level;
      }
      start = end + 1;
    }
  }
}

double CdfTable::quantile(int axis, double u) const {
  return value_at_position(axis, u * static_cast<double>(sorted_.rows()) - 0.5);
}

double CdfTable::quantile_of_rank(int axis, double mid_rank, Index count) const {
  return value_at_position(axis, detail::position_of_rank(mid_rank, sorted_.rows(), count));
}

double CdfTable::value_at_position(int axis, double position) const {
  return detail::value_at_position(sorted_.data() + axis, sorted_.rows(), 3, position);
}

double CdfTable::cdf(int axis, double x) const {
  // Binary searches on the sorted column: how many values are < x and <= x.
  const Index n = sorted_.rows();
  auto lower = [&](bool inclusive) {
    Index lo = 0, hi = n;
    while (lo < hi) {
      const Index mid = lo + (hi - lo) / 2;
      const double v = sorted_(mid, axis);
      if (inclusive ? (v <= x) : (v < x)) lo = mid + 1; else hi = mid;
    }
    return lo;
  };
  const Index less = lower(false);
  const Index less_equal = lower(true);
  return (static_cast<double>(less) + 0.5 * static_cast<double>(less_equal - less)) /
         static_cast<double>(n);
}

Vertices CdfTable::quantiles(const Vertices& levels) const {
  Vertices out(levels.rows(), 3);
  for (Index i = 0; i < levels.rows(); ++i) {
    for (int axis = 0; axis < 3; ++axis) out(i, axis) = quantile(axis, levels(i, axis));
  }
  return out;
}

Vertices cdf_transfer(const VerticesRef& source_V, const VerticesRef& reference_V) {
  validate_vertices(source_V, "source_V");
  validate_vertices(reference_V, "reference_V");
  const CdfTable source(source_V);
  const CdfTable reference(reference_V);
  Vertices f(source_V.rows(), 3);
  for (Index i = 0; i < f.rows(); ++i) {
    for (int axis = 0; axis < 3; ++axis) {
      f(i, axis) = reference.quantile_of_rank(axis, source.mid_ranks()(i, axis), source.size());
    }
  }
  return f;
}

}  // namespace blendcore
