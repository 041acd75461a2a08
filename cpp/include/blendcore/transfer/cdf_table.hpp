// blendcore/transfer/cdf_table.hpp — per-axis CDF lookup tables and the distribution transfer
// T(x) = G⁻¹(P(x)) of the paper's Eq. 2–4.
//
// Each axis is treated on its own (the paper's one-dimensional solution). A CdfTable holds,
// for a point set of n points:
//   * sorted(): the coordinates of each axis sorted ascending (n by 3, columns independent),
//     the discrete quantile function G⁻¹;
//   * levels(): for each point and axis its CDF level P(x) in (0, 1), the discrete CDF.
//
// Conventions (chosen once, used everywhere):
//   * Levels use mid-ranks (Hazen plotting positions): a value of 0-based rank r gets
//     P = (r + 0.5) / n. Tied values share the mean of their ranks, so equal coordinates
//     always map to equal coordinates (T is a function of x, as Eq. 4 requires).
//   * The quantile function interpolates linearly between table entries: level u is read
//     at fractional position u·n − 0.5 of the sorted values, clamped to [0, n − 1]. It never
//     leaves the reference's range and is monotone.
//   * With equal counts and no ties the mapping is exactly the rank mapping: the k-th
//     smallest source coordinate becomes the k-th smallest reference coordinate (position
//     (k + 0.5)·n/n − 0.5 = k). With different counts it is the linear-interpolated
//     quantile mapping; the paper's step inverse inf{p | G(p) ≥ u} is its piecewise-constant
//     cousin.
#pragma once

#include "blendcore/types.hpp"

namespace blendcore {

class CdfTable {
 public:
  /// Builds the table of the n by 3 point set V (n >= 1, finite; checked).
  explicit CdfTable(const VerticesRef& V);

  /// Number of points the table was built from.
  Index size() const { return sorted_.rows(); }

  /// n by 3: each column the point set's coordinates on that axis, ascending.
  const Vertices& sorted() const { return sorted_; }

  /// n by 3: levels()(i, k) = P_k(V(i, k)), the mid-rank CDF level of point i on axis k.
  const Vertices& levels() const { return levels_; }

  /// n by 3: the 0-based mid-rank r of each point per axis (levels() = (r + 0.5) / n).
  const Vertices& mid_ranks() const { return mid_ranks_; }

  /// G⁻¹_k at the level of mid-rank r in a set of `count` points, i.e. quantile(axis,
  /// (r + 0.5) / count), computed as position ((r + 0.5)·n) / count − 0.5 so that equal
  /// counts give exactly the rank-r entry (no rounding through the level).
  double quantile_of_rank(int axis, double mid_rank, Index count) const;

  /// The quantile function G⁻¹_k(u) for u in [0, 1] (clamped), linear between entries.
  double quantile(int axis, double u) const;

  /// The CDF P_k(x) of an arbitrary value x: (count(< x) + count(== x) / 2) / n, which is
  /// levels() for the table's own points.
  double cdf(int axis, double x) const;

  /// G⁻¹ applied to a matrix of levels (any row count, 3 columns): out(i, k) =
  /// quantile(k, levels(i, k)).
  Vertices quantiles(const Vertices& levels) const;

 private:
  double value_at_position(int axis, double position) const;

  Vertices sorted_;
  Vertices levels_;
  Vertices mid_ranks_;
};

/// Eq. 4 for one source and one reference point set: returns f with f(i, k) =
/// G⁻¹_k(P_k(source_V(i, k))), P from source_V and G from reference_V (evaluated through
/// quantile_of_rank, so a set transferred onto itself is returned exactly). The point counts may
/// differ (no correspondence is needed). Shape of source_V.
Vertices cdf_transfer(const VerticesRef& source_V, const VerticesRef& reference_V);

}  // namespace blendcore
