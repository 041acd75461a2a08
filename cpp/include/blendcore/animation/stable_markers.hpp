// blendcore/animation/stable_markers.hpp — which markers anchor the rigid fit of the head
// when the user names none: those whose rig vertices move least over the rig's targets.
//
// A marker's motion is the largest displacement of its vertex over the k targets,
// max_j |target_j[v] − neutral[v]|. The stable markers are the least-moving quarter of the m
// markers, and at least 4 (one more than the 3 a rotation needs, so one bad marker can be
// outvoted), at most all of them; ties go to the lower marker index. Returned in increasing
// marker order. On a face the forehead, temples and nose bridge come first.
#pragma once

#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// The least-moving markers. `motion` (m) is each marker's largest displacement over the
/// targets (trusted: finite, ≥ 0). Returns max(4, ⌈m/4⌉) indices (all m if m < 4).
std::vector<int> least_moving_markers(const Eigen::Ref<const Eigen::VectorXd>& motion);

/// Each marker's largest displacement over the targets: neutral (n, 3), targets (k·n, 3) stacked,
/// marker_vertices (m) in [0, n) (trusted).
Eigen::VectorXd marker_motion(const Eigen::Ref<const RowMatrixXd>& neutral,
                              const Eigen::Ref<const RowMatrixXd>& targets, Index target_count,
                              const std::vector<int>& marker_vertices);

}  // namespace blendcore
