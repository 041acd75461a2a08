// The small rig of the marker-retargeting tests (test_marker_retargeter.cpp,
// test_symmetric_smoothing.cpp): a wavy grid, 6 smooth-bump targets, 40 markers over it.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <vector>

#include "blendcore/types.hpp"
#include "test_meshes.hpp"

namespace blendcore::test_support {

/// A small rig: a wavy 12 by 12 grid whose 6 targets are smooth bumps (each moves its own
/// region, with some overlap; `compact`: nothing beyond a radius of 2.2, so the grid's rim is
/// still, else Gaussian bumps that move every vertex a little), and 40 markers spread over it.
struct Rig {
  Vertices neutral;
  Vertices targets;  // (k·n, 3)
  Index k = 6;
  std::vector<int> markers;
  explicit Rig(bool compact = true) {
    const test_meshes::Mesh grid = test_meshes::grid(12, 12, 10.0, 10.0, 0.5);
    neutral = grid.V;
    const Index n = neutral.rows();
    targets.resize(k * n, 3);
    for (Index j = 0; j < k; ++j) {
      const Eigen::RowVector3d centre(2.0 + 1.2 * j, 3.0 + (j % 3) * 2.0, 0.0);
      const Eigen::RowVector3d direction = Eigen::RowVector3d(std::cos(j), std::sin(j), 1.0).normalized();
      for (Index v = 0; v < n; ++v) {
        Eigen::RowVector3d p = neutral.row(v);
        p(2) = 0.0;
        const double r2 = (p - centre).squaredNorm();
        const double falloff = compact ? std::pow(std::max(0.0, 1.0 - r2 / 4.84), 2) : std::exp(-r2 / 6.0);
        targets.row(j * n + v) = neutral.row(v) + 1.5 * falloff * direction;
      }
    }
    for (int i = 0; i < 40; ++i) markers.push_back((i * 37) % static_cast<int>(n));
  }
  /// Marker positions of weights w, moved by (R, t).
  RowMatrixXd frame(const Eigen::VectorXd& w, const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const {
    const Index n = neutral.rows();
    RowMatrixXd out(static_cast<Index>(markers.size()), 3);
    for (size_t i = 0; i < markers.size(); ++i) {
      Eigen::Vector3d p = neutral.row(markers[i]).transpose();
      for (Index j = 0; j < k; ++j) p += w(j) * (targets.row(j * n + markers[i]) - neutral.row(markers[i])).transpose();
      out.row(static_cast<Index>(i)) = (R * p + t).transpose();
    }
    return out;
  }
  Index m() const { return static_cast<Index>(markers.size()); }
  /// (3m, k): the targets' displacements at the markers, marker i in rows [3i, 3i + 3).
  Eigen::MatrixXd displacements() const {
    const Index n = neutral.rows();
    Eigen::MatrixXd A(3 * m(), k);
    for (Index j = 0; j < k; ++j) {
      for (Index i = 0; i < m(); ++i) {
        const Index v = markers[static_cast<size_t>(i)];
        A.block<3, 1>(3 * i, j) = (targets.row(j * n + v) - neutral.row(v)).transpose();
      }
    }
    return A;
  }
};

}  // namespace blendcore::test_support
