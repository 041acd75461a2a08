#include "blendcore/geometry/contact_shapes.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "blendcore/io/validation.hpp"
#include "utilities/parallel.hpp"

namespace blendcore {

namespace {

/// Connected component of every vertex of (n, F), by union-find over the triangles' edges
/// (the smallest vertex index of a component names it, so the labels do not depend on order).
std::vector<Index> vertex_components(Index n, const FacesRef& F) {
  std::vector<Index> parent(static_cast<size_t>(n));
  std::iota(parent.begin(), parent.end(), Index{0});
  auto find = [&parent](Index v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (Index t = 0; t < F.rows(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const Index a = find(F(t, k)), b = find(F(t, (k + 1) % 3));
      if (a != b) parent[std::max(a, b)] = std::min(a, b);
    }
  }
  for (Index v = 0; v < n; ++v) parent[v] = find(v);
  return parent;
}

using Cell = std::array<long long, 3>;

/// Pairs i < j of one component with |t_i − t_j| ≤ close and |n_i − n_j| ≥ apart, through a
/// grid of cell `close`: a pair within `close` lies in the same or a neighbouring cell. Cells
/// are found by sorting (exact keys, no hash collisions that could count a pair twice).
Index count_pairs(const VerticesRef& neutral, const VerticesRef& target, Index first_row,
                  const std::vector<Index>& component, double close, double apart) {
  const Index n = neutral.rows();
  std::vector<Cell> cell(static_cast<size_t>(n));
  for (Index i = 0; i < n; ++i) {
    for (int a = 0; a < 3; ++a) {
      cell[i][a] = static_cast<long long>(std::floor(target(first_row + i, a) / close));
    }
  }
  std::vector<Index> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), Index{0});
  std::sort(order.begin(), order.end(), [&cell](Index a, Index b) {
    return cell[a] != cell[b] ? cell[a] < cell[b] : a < b;
  });
  const double close2 = close * close, apart2 = apart * apart;
  Index pairs = 0;
  for (Index i = 0; i < n; ++i) {
    for (long long dx = -1; dx <= 1; ++dx) {
      for (long long dy = -1; dy <= 1; ++dy) {
        for (long long dz = -1; dz <= 1; ++dz) {
          const Cell key{cell[i][0] + dx, cell[i][1] + dy, cell[i][2] + dz};
          auto lo = std::lower_bound(order.begin(), order.end(), key,
                                     [&cell](Index v, const Cell& c) { return cell[v] < c; });
          for (auto it = lo; it != order.end() && cell[*it] == key; ++it) {
            const Index j = *it;
            if (j <= i || component[j] != component[i]) continue;
            if ((target.row(first_row + i) - target.row(first_row + j)).squaredNorm() > close2) continue;
            if ((neutral.row(i) - neutral.row(j)).squaredNorm() < apart2) continue;
            ++pairs;
          }
        }
      }
    }
  }
  return pairs;
}

}  // namespace

std::vector<Index> contact_pair_counts(const VerticesRef& neutral, const FacesRef& F,
                                       const VerticesRef& targets, Index target_count,
                                       double close, double apart, int threads) {
  validate_vertices(neutral, "neutral");
  validate_faces(F, neutral.rows(), "F");
  const Index n = neutral.rows();
  if (target_count < 0 || targets.cols() != 3 || targets.rows() != target_count * n) {
    throw std::invalid_argument("targets must be " + std::to_string(target_count) + " targets of the neutral's " +
                                shape_string(n, 3) + " stacked, " + shape_string(target_count * n, 3) +
                                ", got " + shape_string(targets.rows(), targets.cols()));
  }
  if (!(close > 0.0 && apart > close && std::isfinite(apart))) {
    std::ostringstream out;
    out << "close and apart must satisfy 0 < close < apart < inf, got close = " << close
        << ", apart = " << apart;
    throw std::invalid_argument(out.str());
  }
  for (Index k = 0; k < target_count; ++k) {
    if (!targets.middleRows(k * n, n).allFinite()) {
      throw std::invalid_argument("targets[" + std::to_string(k) + "] has non-finite coordinates");
    }
  }
  // Cell coordinates must fit a long long: a mesh 1e15 cells across is not a face.
  const double extent = std::max(neutral.cwiseAbs().maxCoeff(), targets.size() ? targets.cwiseAbs().maxCoeff() : 0.0);
  if (extent / close > 1e15) {
    std::ostringstream out;
    out << "close = " << close << " is too small for coordinates up to " << extent
        << " (more than 1e15 contact distances across)";
    throw std::invalid_argument(out.str());
  }
  const std::vector<Index> component = vertex_components(n, F);
  std::vector<Index> counts(static_cast<size_t>(target_count), 0);
  detail::parallel_tasks(target_count, detail::resolve_thread_count(threads), [&](Index k, int) {
    counts[static_cast<size_t>(k)] = count_pairs(neutral, targets, k * n, component, close, apart);
  });
  return counts;
}

}  // namespace blendcore
