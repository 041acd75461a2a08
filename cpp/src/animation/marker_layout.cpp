#include "blendcore/animation/marker_layout.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <sstream>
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
                                       const VerticesRef& targets, Index target_count, int count,
                                       const MarkerLayoutOptions& options) {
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
  if (!(std::isfinite(options.noise) && options.noise > 0.0)) {
    std::ostringstream out;
    out << "noise must be a finite length > 0 (the capture's noise per coordinate, in the rig's units), got "
        << options.noise;
    throw std::invalid_argument(out.str());
  }
  if (!(std::isfinite(options.spacing) && options.spacing >= 0.0)) {
    std::ostringstream out;
    out << "spacing must be a finite length >= 0 (in the rig's units), got " << options.spacing;
    throw std::invalid_argument(out.str());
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
  // motion: a vertex's largest displacement over the targets
  std::vector<double> motion(static_cast<size_t>(n), 0.0);
  double largest = 0.0;
  for (Index j = 0; j < target_count; ++j) {
    for (int v : candidates) {
      const double length = (targets.row(j * n + v) - neutral.row(v)).norm();
      motion[static_cast<size_t>(v)] = std::max(motion[static_cast<size_t>(v)], length);
      largest = std::max(largest, length);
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
  // 4. the moving markers, one at a time: the candidate at least `spacing` from every marker so
  // far whose three rows most lower trace((AᵀA/σ² + I/v)⁻¹), the summed posterior variance of
  // the weights (A: the targets' displacements at the chosen markers). By Woodbury, adding a
  // vertex with rows G (3 × k, divided by σ) to the precision P lowers the trace by
  // trace(G C² Gᵀ (I + G C Gᵀ)⁻¹) with C = P⁻¹; all candidates' G C are one product.
  const double sigma = options.noise;
  const Index k = target_count;
  const Index N = static_cast<Index>(candidates.size());
  Eigen::MatrixXd G(3 * N, k);  // the candidates' rows, over σ
  for (Index c = 0; c < N; ++c) {
    const int v = candidates[static_cast<size_t>(c)];
    for (Index j = 0; j < k; ++j) G.block<3, 1>(3 * c, j) = (targets.row(j * n + v) - neutral.row(v)).transpose() / sigma;
  }
  Eigen::MatrixXd precision = Eigen::MatrixXd::Identity(k, k) / kPriorWeightVariance;
  const auto add_rows = [&](const Eigen::MatrixXd& rows) { precision.noalias() += rows.transpose() * rows; };
  for (int v : chosen) {
    Eigen::MatrixXd rows(3, k);
    for (Index j = 0; j < k; ++j) rows.col(j) = (targets.row(j * n + v) - neutral.row(v)).transpose() / sigma;
    add_rows(rows);
  }
  while (static_cast<int>(chosen.size()) < count) {
    const Eigen::LLT<Eigen::MatrixXd> factor(precision);
    const Eigen::MatrixXd C = factor.solve(Eigen::MatrixXd::Identity(k, k));
    const Eigen::MatrixXd GC = G * C;  // (3N, k)
    Index best = -1;
    double best_gain = -1.0;
    for (Index c = 0; c < N; ++c) {
      if (nearest[static_cast<size_t>(candidates[static_cast<size_t>(c)])] < options.spacing) continue;
      const auto gc = GC.middleRows<3>(3 * c);
      const Eigen::Matrix3d S = Eigen::Matrix3d::Identity() + gc * G.middleRows<3>(3 * c).transpose();
      const double gain = (gc * gc.transpose()).cwiseProduct(S.inverse()).sum();
      if (gain > best_gain) best_gain = gain, best = c;
    }
    if (best < 0) {
      std::ostringstream out;
      out << "count = " << count << ": only " << chosen.size() << " markers fit " << options.spacing
          << " apart (spacing) on the vertices off the mesh's boundary; lower spacing or count";
      throw std::invalid_argument(out.str());
    }
    const int at = candidates[static_cast<size_t>(best)];
    chosen.push_back(at);
    add_rows(G.middleRows(3 * best, 3));
    for (Index v = 0; v < n; ++v) {
      nearest[static_cast<size_t>(v)] = std::min(nearest[static_cast<size_t>(v)], (neutral.row(v) - neutral.row(at)).norm());
    }
    nearest[static_cast<size_t>(at)] = 0.0;
  }
  return chosen;
}

}  // namespace blendcore
