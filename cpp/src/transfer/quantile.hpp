// Internal: the quantile function G⁻¹ of cdf_table.hpp on a sorted column, shared by
// CdfTable (the reference path) and the fast transfer path so that both compute every
// intermediate value with the same operations in the same order (bit-identical results).
#pragma once

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// The fractional table position of mid-rank r of a set of `count` points in a table of n
/// values: ((r + 0.5)·n) / count − 0.5 (CdfTable::quantile_of_rank).
inline double position_of_rank(double mid_rank, Index n, Index count) {
  return ((mid_rank + 0.5) * static_cast<double>(n)) / static_cast<double>(count) - 0.5;
}

/// sorted[0], sorted[stride], … are n >= 1 ascending values, read at a fractional position,
/// clamped to [0, n − 1], linear between entries (NaN → the minimum).
inline double value_at_position(const double* sorted, Index n, Index stride, double position) {
  if (!(position > 0.0)) return sorted[0];
  if (position >= static_cast<double>(n - 1)) return sorted[(n - 1) * stride];
  const Index below = static_cast<Index>(position);
  const double t = position - static_cast<double>(below);
  const double a = sorted[below * stride];
  const double b = sorted[(below + 1) * stride];
  return a + t * (b - a);
}

}  // namespace blendcore::detail
