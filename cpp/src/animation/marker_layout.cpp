#include "blendcore/animation/marker_layout.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "blendcore/geometry/boundary_loops.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {
namespace {

/// Farthest-point sampling: adds `count` vertices from `pool` to `chosen`, each the pool vertex
/// with the largest score(v) · distance to the chosen ones (distance ∞ while none is chosen:
/// then the largest score, i.e. `first`). `nearest` holds each vertex's distance to `chosen`.
template <typename Score>
void farthest_points(const VerticesRef& V, const std::vector<int>& pool, int count, Score&& score,
                     std::vector<int>& chosen, std::vector<double>& nearest) {
  for (int added = 0; added < count; ++added) {
    int best = -1;
    double best_value = -1.0;
    for (int v : pool) {
      if (nearest[static_cast<size_t>(v)] == 0.0) continue;  // chosen already
      const double value = score(v) * std::min(nearest[static_cast<size_t>(v)], std::numeric_limits<double>::max());
      if (value > best_value) best_value = value, best = v;
    }
    if (best < 0) return;
    chosen.push_back(best);
    for (Index v = 0; v < V.rows(); ++v) {
      const double d = (V.row(v) - V.row(best)).norm();
      nearest[static_cast<size_t>(v)] = std::min(nearest[static_cast<size_t>(v)], d);
    }
    nearest[static_cast<size_t>(best)] = 0.0;
  }
}

}  // namespace

std::vector<int> propose_marker_layout(const VerticesRef& neutral, const FacesRef& faces,
                                       const VerticesRef& targets, Index target_count, int count) {
  validate_vertices(neutral, "neutral");
  const Index n = neutral.rows();
  validate_faces(faces, n, "faces");
  if (target_count < 1) {
    throw std::invalid_argument("targets: a rig without targets (k = 0); the layout follows the targets' motion");
  }
  if (targets.cols() != 3 || targets.rows() != target_count * n) {
    throw std::invalid_argument("targets must have shape (k, " + std::to_string(n) + ", 3) (the neutral's vertex count)");
  }
  for (Index j = 0; j < target_count; ++j) {
    const std::string name = "targets[" + std::to_string(j) + "]";
    validate_vertices(targets.middleRows(j * n, n), name.c_str());
  }
  if (count < 5) {
    throw std::invalid_argument("count must be at least 5 (4 stable markers and one more), got " + std::to_string(count));
  }
  std::vector<char> used(static_cast<size_t>(n), 0);
  for (Index f = 0; f < faces.rows(); ++f) {
    for (int c = 0; c < 3; ++c) used[static_cast<size_t>(faces(f, c))] = 1;
  }
  for (const auto& loop : boundary_loops(faces, n)) {
    for (int v : loop) used[static_cast<size_t>(v)] = 0;
  }
  std::vector<int> candidates;
  for (Index v = 0; v < n; ++v) {
    if (used[static_cast<size_t>(v)]) candidates.push_back(static_cast<int>(v));
  }
  if (static_cast<Index>(candidates.size()) < count) {
    throw std::invalid_argument("count = " + std::to_string(count) + " is more than the " +
                                std::to_string(candidates.size()) + " vertices off the mesh's boundary");
  }
  // motion: the largest displacement over the targets; relative: the largest over the targets
  // of the displacement divided by that target's own largest (1 where some target moves most)
  std::vector<double> motion(static_cast<size_t>(n), 0.0), relative(static_cast<size_t>(n), 0.0);
  std::vector<double> length(static_cast<size_t>(n));
  double largest = 0.0;
  for (Index j = 0; j < target_count; ++j) {
    double peak = 0.0;
    for (int v : candidates) {
      length[static_cast<size_t>(v)] = (targets.row(j * n + v) - neutral.row(v)).norm();
      peak = std::max(peak, length[static_cast<size_t>(v)]);
    }
    largest = std::max(largest, peak);
    for (int v : candidates) {
      motion[static_cast<size_t>(v)] = std::max(motion[static_cast<size_t>(v)], length[static_cast<size_t>(v)]);
      if (peak > 0.0) relative[static_cast<size_t>(v)] = std::max(relative[static_cast<size_t>(v)], length[static_cast<size_t>(v)] / peak);
    }
  }
  if (!(largest > 0.0)) {
    throw std::invalid_argument("targets: no target moves any vertex off the boundary (nothing to place markers on)");
  }
  // 3. the stable markers over the least-moving tenth
  std::vector<int> by_motion = candidates;
  std::stable_sort(by_motion.begin(), by_motion.end(),
                   [&](int a, int b) { return motion[static_cast<size_t>(a)] < motion[static_cast<size_t>(b)]; });
  const int stable = std::max(4, count / 6);
  const size_t pool_size = std::max<size_t>(static_cast<size_t>(stable), by_motion.size() / 10);
  std::vector<int> pool(by_motion.begin(), by_motion.begin() + static_cast<std::ptrdiff_t>(pool_size));
  std::sort(pool.begin(), pool.end());
  std::vector<int> chosen;
  std::vector<double> nearest(static_cast<size_t>(n), std::numeric_limits<double>::infinity());
  const int least = by_motion.front();
  // the least-moving candidate first (its score is the only finite one), then spread
  farthest_points(neutral, pool, 1, [&](int v) { return v == least ? 1.0 : 0.0; }, chosen, nearest);
  farthest_points(neutral, pool, stable - 1, [](int) { return 1.0; }, chosen, nearest);
  // 4a. every target seen: a target none of whose markers moves by half its own largest
  // displacement gets a marker at its most-moving candidate (in target order, while any are left)
  const auto moved = [&](Index j, int v) { return (targets.row(j * n + v) - neutral.row(v)).norm(); };
  for (Index j = 0; j < target_count && static_cast<int>(chosen.size()) < count; ++j) {
    double peak = 0.0;
    int at = -1;
    for (int v : candidates) {
      const double d = moved(j, v);
      if (d > peak) peak = d, at = v;
    }
    if (at < 0) continue;
    bool seen = false;
    for (int v : chosen) seen |= moved(j, v) >= 0.5 * peak;
    if (seen || nearest[static_cast<size_t>(at)] == 0.0) continue;
    chosen.push_back(at);
    for (Index v = 0; v < neutral.rows(); ++v) {
      nearest[static_cast<size_t>(v)] = std::min(nearest[static_cast<size_t>(v)], (neutral.row(v) - neutral.row(at)).norm());
    }
    nearest[static_cast<size_t>(at)] = 0.0;
  }
  // 4b. the moving markers
  farthest_points(neutral, candidates, count - static_cast<int>(chosen.size()),
                  [&](int v) { return relative[static_cast<size_t>(v)]; }, chosen, nearest);
  if (static_cast<int>(chosen.size()) < count) {
    throw std::invalid_argument("count = " + std::to_string(count) + ": only " + std::to_string(chosen.size()) +
                                " vertices move (or are stable) enough to take a marker");
  }
  return chosen;
}

}  // namespace blendcore
