#include "blendcore/geometry/coverage_falloff.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "blendcore/io/validation.hpp"

namespace blendcore {

namespace {

void validate_covered(const std::vector<std::uint8_t>& covered, Index n) {
  if (static_cast<Index>(covered.size()) != n) {
    std::ostringstream out;
    out << "covered must have one entry per vertex (" << n << "), got " << covered.size();
    throw std::invalid_argument(out.str());
  }
}

}  // namespace

Eigen::VectorXd distance_to_covered(const VerticesRef& V, const FacesRef& F,
                                    const std::vector<std::uint8_t>& covered) {
  validate_vertices(V, "V");
  validate_faces(F, V.rows(), "F");
  const Index n = V.rows();
  validate_covered(covered, n);
  // Adjacency in compressed rows: each triangle edge both ways (duplicates are harmless here).
  std::vector<Index> start(static_cast<size_t>(n) + 1, 0);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) start[static_cast<size_t>(F(f, k)) + 1] += 2;
  }
  for (Index i = 0; i < n; ++i) start[static_cast<size_t>(i) + 1] += start[static_cast<size_t>(i)];
  std::vector<int> neighbour(static_cast<size_t>(start.back()));
  std::vector<Index> fill(start.begin(), start.end() - 1);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k);
      neighbour[static_cast<size_t>(fill[static_cast<size_t>(a)]++)] = F(f, (k + 1) % 3);
      neighbour[static_cast<size_t>(fill[static_cast<size_t>(a)]++)] = F(f, (k + 2) % 3);
    }
  }
  // Multi-source Dijkstra from the covered vertices. Ties pop in vertex order, so the result
  // does not depend on anything but the input.
  const double infinity = std::numeric_limits<double>::infinity();
  Eigen::VectorXd distance = Eigen::VectorXd::Constant(n, infinity);
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  for (Index i = 0; i < n; ++i) {
    if (covered[static_cast<size_t>(i)]) {
      distance(i) = 0.0;
      queue.emplace(0.0, static_cast<int>(i));
    }
  }
  while (!queue.empty()) {
    const auto [d, i] = queue.top();
    queue.pop();
    if (d > distance(i)) continue;
    for (Index e = start[static_cast<size_t>(i)]; e < start[static_cast<size_t>(i) + 1]; ++e) {
      const int j = neighbour[static_cast<size_t>(e)];
      const double candidate = d + (V.row(i) - V.row(j)).norm();
      if (candidate < distance(j)) {
        distance(j) = candidate;
        queue.emplace(candidate, j);
      }
    }
  }
  return distance;
}

Eigen::VectorXd coverage_falloff(const VerticesRef& V, const FacesRef& F,
                                 const std::vector<std::uint8_t>& covered, double band) {
  if (!std::isfinite(band) || band <= 0.0) {
    std::ostringstream out;
    out << "band must be finite and > 0 (a distance in the mesh's units), got " << band;
    throw std::invalid_argument(out.str());
  }
  const Eigen::VectorXd distance = distance_to_covered(V, F, covered);
  Eigen::VectorXd w(distance.size());
  for (Index i = 0; i < distance.size(); ++i) {
    const double t = std::clamp(1.0 - distance(i) / band, 0.0, 1.0);
    w(i) = t * t * (3.0 - 2.0 * t);
  }
  return w;
}

}  // namespace blendcore
