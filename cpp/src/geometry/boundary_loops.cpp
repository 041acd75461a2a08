#include "blendcore/geometry/boundary_loops.hpp"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <utility>

#include "blendcore/io/validation.hpp"

namespace blendcore {

std::vector<std::vector<int>> boundary_loops(const FacesRef& F, Index vertex_count) {
  validate_faces(F, vertex_count, "F");
  // Count undirected edges; a boundary edge is used once, kept with its triangle's direction.
  std::map<std::pair<int, int>, std::pair<int, std::pair<int, int>>> edges;
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      auto& e = edges[{std::min(a, b), std::max(a, b)}];
      if (e.first++ == 0) e.second = {a, b};
    }
  }
  std::vector<std::vector<int>> outgoing(static_cast<size_t>(vertex_count));
  Index boundary_count = 0;
  for (const auto& [key, e] : edges) {
    if (e.first == 1) {
      outgoing[static_cast<size_t>(e.second.first)].push_back(e.second.second);
      ++boundary_count;
    }
  }
  std::vector<std::vector<int>> loops;
  for (Index start = 0; start < vertex_count; ++start) {
    while (!outgoing[static_cast<size_t>(start)].empty()) {
      std::vector<int> loop;
      int v = static_cast<int>(start);
      while (!outgoing[static_cast<size_t>(v)].empty()) {
        loop.push_back(v);
        const int next = outgoing[static_cast<size_t>(v)].front();
        outgoing[static_cast<size_t>(v)].erase(outgoing[static_cast<size_t>(v)].begin());
        v = next;
      }
      loops.push_back(std::move(loop));
    }
  }
  std::stable_sort(loops.begin(), loops.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return loops;
}

namespace {
double perimeter(const VerticesRef& V, const std::vector<int>& loop) {
  double length = 0.0;
  for (size_t i = 0; i < loop.size(); ++i) {
    length += (V.row(loop[(i + 1) % loop.size()]) - V.row(loop[i])).norm();
  }
  return length;
}
}  // namespace

std::vector<std::vector<int>> find_openings(const VerticesRef& V, const FacesRef& F) {
  validate_vertices(V, "V");
  auto loops = boundary_loops(F, V.rows());
  if (loops.empty()) return loops;
  size_t rim = 0;
  for (size_t i = 1; i < loops.size(); ++i) {
    if (perimeter(V, loops[i]) > perimeter(V, loops[rim])) rim = i;
  }
  loops.erase(loops.begin() + static_cast<std::ptrdiff_t>(rim));
  // A "loop" of one or two vertices is no opening: the boundary of a non-manifold bit (a
  // triangle dangling off an edge, as scans have) walked back on itself.
  loops.erase(std::remove_if(loops.begin(), loops.end(), [](const std::vector<int>& loop) { return loop.size() < 3; }),
              loops.end());
  return loops;
}

Faces span_opening(const VerticesRef& V, const std::vector<int>& loop) {
  const Index L = static_cast<Index>(loop.size());
  if (L < 3) throw std::invalid_argument("an opening must have at least 3 vertices");
  for (int v : loop) {
    if (v < 0 || v >= V.rows()) {
      throw std::invalid_argument("an opening has vertex index " + std::to_string(v) +
                                  ", which is out of range [0, " + std::to_string(V.rows()) +
                                  ")");
    }
  }
  // The corners: the two loop vertices farthest apart.
  Index c0 = 0, c1 = 1;
  double best = -1.0;
  for (Index i = 0; i < L; ++i) {
    for (Index j = i + 1; j < L; ++j) {
      const double d = (V.row(loop[static_cast<size_t>(i)]) - V.row(loop[static_cast<size_t>(j)]))
                           .squaredNorm();
      if (d > best) best = d, c0 = i, c1 = j;
    }
  }
  // Chain A walks forward from c0 to c1, chain B backward; both end at c1.
  std::vector<int> A, B;
  for (Index i = c0;; i = (i + 1) % L) {
    A.push_back(loop[static_cast<size_t>(i)]);
    if (i == c1) break;
  }
  for (Index i = c0;; i = (i + L - 1) % L) {
    B.push_back(loop[static_cast<size_t>(i)]);
    if (i == c1) break;
  }
  auto arc = [&V](const std::vector<int>& chain) {
    std::vector<double> t(chain.size(), 0.0);
    for (size_t i = 1; i < chain.size(); ++i) {
      t[i] = t[i - 1] + (V.row(chain[i]) - V.row(chain[i - 1])).norm();
    }
    for (double& x : t) x /= std::max(t.back(), 1e-300);
    return t;
  };
  const std::vector<double> ta = arc(A), tb = arc(B);
  std::vector<Eigen::RowVector3i> triangles;
  size_t a = 0, b = 0;
  while (a + 1 < A.size() || b + 1 < B.size()) {
    const bool advance_a =
        b + 1 >= B.size() || (a + 1 < A.size() && ta[a + 1] <= tb[b + 1]);
    Eigen::RowVector3i t;
    if (advance_a) {
      t = {A[a], A[a + 1], B[b]};
      ++a;
    } else {
      t = {A[a], B[b + 1], B[b]};
      ++b;
    }
    // At the corners the chains share a vertex; those steps give no triangle.
    if (t(0) != t(1) && t(1) != t(2) && t(0) != t(2)) triangles.push_back(t);
  }
  Faces out(static_cast<Index>(triangles.size()), 3);
  for (size_t i = 0; i < triangles.size(); ++i) out.row(static_cast<Index>(i)) = triangles[i];
  return out;
}

}  // namespace blendcore
