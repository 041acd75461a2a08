#include "blendcore/cdf_table.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "blendcore/validation.hpp"

namespace blendcore {

CdfTable::CdfTable(const VerticesRef& V) {
  validate_vertices(V, "V");
  const Index n = V.rows();
  sorted_.resize(n, 3);
  levels_.resize(n, 3);
  mid_ranks_.resize(n, 3);
  std::vector<Index> order(static_cast<size_t>(n));
  for (int axis = 0; axis < 3; ++axis) {
    std::iota(order.begin(), order.end(), Index(0));
    std::sort(order.begin(), order.end(),
              [&](Index a, Index b) { return V(a, axis) < V(b, axis); });
    for (Index r = 0; r < n; ++r) sorted_(r, axis) = V(order[r], axis);
    // Walk runs of equal values; every member of a run gets the run's mean rank.
    Index start = 0;
    while (start < n) {
      Index end = start;
      while (end + 1 < n && sorted_(end + 1, axis) == sorted_(start, axis)) ++end;
      const double mid_rank = 0.5 * static_cast<double>(start + end);
      const double level = (mid_rank + 0.5) / static_cast<double>(n);
      for (Index r = start; r <= end; ++r) {
        mid_ranks_(order[r], axis) = mid_rank;
        levels_(order[r], axis) = level;
      }
      start = end + 1;
    }
  }
}

double CdfTable::quantile(int axis, double u) const {
  return value_at_position(axis, u * static_cast<double>(sorted_.rows()) - 0.5);
}

double CdfTable::quantile_of_rank(int axis, double mid_rank, Index count) const {
  const double n = static_cast<double>(sorted_.rows());
  return value_at_position(axis, ((mid_rank + 0.5) * n) / static_cast<double>(count) - 0.5);
}

double CdfTable::value_at_position(int axis, double position) const {
  const Index n = sorted_.rows();
  if (!(position > 0.0)) return sorted_(0, axis);  // also maps NaN to the minimum
  if (position >= static_cast<double>(n - 1)) return sorted_(n - 1, axis);
  const Index below = static_cast<Index>(position);
  const double t = position - static_cast<double>(below);
  const double a = sorted_(below, axis);
  const double b = sorted_(below + 1, axis);
  return a + t * (b - a);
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
