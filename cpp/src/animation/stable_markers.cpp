#include "blendcore/animation/stable_markers.hpp"

#include <algorithm>
#include <numeric>

namespace blendcore {

std::vector<int> least_moving_markers(const Eigen::Ref<const Eigen::VectorXd>& motion) {
  const int m = static_cast<int>(motion.size());
  const int count = std::min(m, std::max(4, (m + 3) / 4));
  std::vector<int> order(static_cast<size_t>(m));
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return motion(a) < motion(b); });
  order.resize(static_cast<size_t>(count));
  std::sort(order.begin(), order.end());
  return order;
}

Eigen::VectorXd marker_motion(const Eigen::Ref<const RowMatrixXd>& neutral,
                              const Eigen::Ref<const RowMatrixXd>& targets, Index target_count,
                              const std::vector<int>& marker_vertices) {
  const Index n = neutral.rows();
  Eigen::VectorXd motion = Eigen::VectorXd::Zero(static_cast<Index>(marker_vertices.size()));
  for (Index j = 0; j < target_count; ++j) {
    for (size_t i = 0; i < marker_vertices.size(); ++i) {
      const Index v = marker_vertices[i];
      const double d = (targets.row(j * n + v) - neutral.row(v)).norm();
      motion(static_cast<Index>(i)) = std::max(motion(static_cast<Index>(i)), d);
    }
  }
  return motion;
}

}  // namespace blendcore
