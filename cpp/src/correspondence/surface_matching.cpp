// Robust closest-point matching onto a target surface (see the header).
#include "blendcore/correspondence/surface_matching.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include "blendcore/io/validation.hpp"
#include "utilities/parallel.hpp"

namespace blendcore {

Vertices face_normals(const VerticesRef& V, const FacesRef& F) {
  Vertices N(F.rows(), 3);
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose();
    const Eigen::Vector3d b = V.row(F(f, 1)).transpose();
    const Eigen::Vector3d c = V.row(F(f, 2)).transpose();
    const Eigen::Vector3d n = (b - a).cross(c - a);
    const double length = n.norm();
    N.row(f) = length > 0.0 ? Eigen::RowVector3d((n / length).transpose()) : Eigen::RowVector3d::Zero();
  }
  return N;
}

Vertices vertex_normals(const VerticesRef& V, const FacesRef& F) {
  Vertices N = Vertices::Zero(V.rows(), 3);
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose();
    const Eigen::Vector3d b = V.row(F(f, 1)).transpose();
    const Eigen::Vector3d c = V.row(F(f, 2)).transpose();
    const Eigen::RowVector3d n = (b - a).cross(c - a).transpose();  // |n| = 2 · area
    if (!n.allFinite()) continue;
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n;
  }
  for (Index i = 0; i < N.rows(); ++i) {
    const double length = N.row(i).norm();
    if (length > 0.0) N.row(i) /= length;
  }
  return N;
}

Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> boundary_edge_flags(
    const FacesRef& F, Index vertex_count) {
  (void)vertex_count;
  // Every (face, corner) half-edge keyed by its undirected edge; sorted, runs of one are boundary.
  std::vector<std::tuple<int, int, int>> edges;  // (min, max, 3·face + corner)
  edges.reserve(static_cast<size_t>(3 * F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, (k + 1) % 3), b = F(f, (k + 2) % 3);
      edges.emplace_back(std::min(a, b), std::max(a, b), static_cast<int>(3 * f + k));
    }
  }
  std::sort(edges.begin(), edges.end());
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> flags =
      Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>::Zero(F.rows(), 3);
  for (size_t i = 0; i < edges.size();) {
    size_t j = i + 1;
    while (j < edges.size() && std::get<0>(edges[j]) == std::get<0>(edges[i]) &&
           std::get<1>(edges[j]) == std::get<1>(edges[i])) {
      ++j;
    }
    if (j - i == 1) {
      const int code = std::get<2>(edges[i]);
      flags(code / 3, code % 3) = 1;
    }
    i = j;
  }
  return flags;
}

std::vector<std::uint8_t> boundary_vertex_flags(const FacesRef& F, Index vertex_count) {
  return boundary_vertex_flags(F, boundary_edge_flags(F, vertex_count), vertex_count);
}

std::vector<std::uint8_t> boundary_vertex_flags(
    const FacesRef& F, const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>& edges,
    Index vertex_count) {
  if (edges.rows() != F.rows()) throw std::invalid_argument("edge_flags must have one row per face");
  std::vector<std::uint8_t> out(static_cast<size_t>(vertex_count), 0);
  for (Index f = 0; f < F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (edges(f, k)) {
        out[static_cast<size_t>(F(f, (k + 1) % 3))] = 1;
        out[static_cast<size_t>(F(f, (k + 2) % 3))] = 1;
      }
    }
  }
  return out;
}

bool on_boundary(const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor>& edge_flags,
                 Index face, const Eigen::Vector3d& barycentric) {
  for (int k = 0; k < 3; ++k) {
    // On the edge opposite corner k.
    if (barycentric(k) == 0.0 && edge_flags(face, k)) return true;
    // At corner k: a boundary vertex if either edge at k in this face is boundary (the
    // vertex may still be boundary through another face; the edge test there catches the
    // usual case, and a corner hit is rare).
    if (barycentric(k) == 1.0 && (edge_flags(face, (k + 1) % 3) || edge_flags(face, (k + 2) % 3))) {
      return true;
    }
  }
  return false;
}

MatchSurface::MatchSurface(const VerticesRef& V, const FacesRef& F)
    : V_(V), F_(F), tree_(V, F) {
  normals_ = vertex_normals(V_, F_);
  boundary_edges_ = boundary_edge_flags(F_, V_.rows());
}

MatchSurface::MatchSurface(const VerticesRef& V, const FacesRef& F,
                           Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 3, Eigen::RowMajor> boundary_edges)
    : V_(V), F_(F), boundary_edges_(std::move(boundary_edges)), tree_(V, F) {
  if (boundary_edges_.rows() != F_.rows()) {
    throw std::invalid_argument("boundary_edges must have one row per face");
  }
  normals_ = vertex_normals(V_, F_);
}

void MatchSurface::refit(const VerticesRef& V) {
  tree_.refit(V);
  V_ = V;
  normals_ = vertex_normals(V_, F_);
}

void MatchSurface::refit(const VerticesRef& V, const VerticesRef& N) {
  if (N.rows() != V.rows() || N.cols() != 3) {
    throw std::invalid_argument("N must have shape " + shape_string(V.rows(), 3) + ", got " +
                                shape_string(N.rows(), N.cols()));
  }
  tree_.refit(V);
  V_ = V;
  normals_ = N;
}

namespace {

/// one(i) for every row i < rows, in chunks of 256 rows over up to `threads` threads, each
/// written to its own slot (the result does not depend on the thread count).
template <class OneRow>
std::vector<SurfaceMatch> each_row(Index rows, int threads, const OneRow& one) {
  std::vector<SurfaceMatch> out(static_cast<size_t>(rows));
  constexpr Index kChunk = 256;
  const Index chunks = (rows + kChunk - 1) / kChunk;
  detail::parallel_tasks(chunks, detail::resolve_thread_count(threads), [&](Index c, int) {
    const Index end = std::min(rows, (c + 1) * kChunk);
    for (Index i = c * kChunk; i < end; ++i) out[static_cast<size_t>(i)] = one(i);
  });
  return out;
}

}  // namespace

SurfaceMatch MatchSurface::match(const Eigen::Vector3d& p, const Eigen::Vector3d& n_p,
                                 double min_cosine, Index hint) const {
  const bool use_normal = n_p.squaredNorm() > 0.5 && min_cosine > -1.0;
  const SurfacePoint s = use_normal ? tree_.closest_point(p, n_p, min_cosine, hint) : tree_.closest_point(p, hint);
  return matched(s, n_p, use_normal, min_cosine);
}

SurfaceMatch MatchSurface::match_within(const Eigen::Vector3d& p, const Eigen::Vector3d& n_p, double min_cosine,
                                        double max_distance) const {
  const bool use_normal = n_p.squaredNorm() > 0.5 && min_cosine > -1.0;
  const SurfacePoint s = tree_.closest_point_within(p, use_normal ? &n_p : nullptr, min_cosine, max_distance);
  if (s.face < 0) {
    SurfaceMatch none;
    none.distance = std::numeric_limits<double>::infinity();
    none.valid = false;
    return none;
  }
  return matched(s, n_p, use_normal, min_cosine);
}

SurfaceMatch MatchSurface::matched(const SurfacePoint& s, const Eigen::Vector3d& n_p, bool use_normal,
                                   double min_cosine) const {
  SurfaceMatch m;
  m.point = s.point;
  m.face = s.face;
  m.barycentric = s.barycentric;
  m.distance = std::sqrt(s.squared_distance);
  Eigen::Vector3d n = Eigen::Vector3d::Zero();
  for (int k = 0; k < 3; ++k) n += s.barycentric(k) * normals_.row(F_(s.face, k)).transpose();
  const double length = n.norm();
  m.normal = length > 0.0 ? Eigen::Vector3d(n / length) : Eigen::Vector3d::Zero();
  m.boundary = on_boundary(boundary_edges_, s.face, s.barycentric);
  m.normal_compatible = !use_normal || m.normal.dot(n_p) >= min_cosine;
  m.valid = !m.boundary && m.normal_compatible;
  return m;
}

std::vector<SurfaceMatch> MatchSurface::match_all(const VerticesRef& P, const VerticesRef& N,
                                                  double min_cosine, int threads,
                                                  const std::vector<Index>& hints) const {
  if (!hints.empty() && static_cast<Index>(hints.size()) != P.rows()) {
    throw std::invalid_argument("hints must be empty or have one entry per row of P (" +
                                std::to_string(P.rows()) + "), got " + std::to_string(hints.size()));
  }
  return each_row(P.rows(), threads, [&](Index i) {
    return match(P.row(i).transpose(), N.row(i).transpose(), min_cosine,
                 hints.empty() ? Index(-1) : hints[static_cast<size_t>(i)]);
  });
}

std::vector<SurfaceMatch> MatchSurface::match_all_within(const VerticesRef& P, const VerticesRef& N,
                                                         double min_cosine, double max_distance, int threads) const {
  return each_row(P.rows(), threads, [&](Index i) {
    return match_within(P.row(i).transpose(), N.row(i).transpose(), min_cosine, max_distance);
  });
}

std::vector<double> robust_weights(const std::vector<SurfaceMatch>& matches, double sigma_factor,
                                   double min_sigma, double trim_factor) {
  std::vector<double> distances;
  distances.reserve(matches.size());
  for (const auto& m : matches) {
    if (m.valid) distances.push_back(m.distance);
  }
  std::vector<double> w(matches.size(), 0.0);
  if (distances.empty()) return w;
  auto middle = distances.begin() + static_cast<std::ptrdiff_t>(distances.size() / 2);
  std::nth_element(distances.begin(), middle, distances.end());
  const double sigma = std::max(sigma_factor * *middle, min_sigma);
  for (size_t i = 0; i < matches.size(); ++i) {
    const auto& m = matches[i];
    if (!m.valid || m.distance > trim_factor * sigma) continue;
    w[i] = std::exp(-m.distance * m.distance / (2.0 * sigma * sigma));
  }
  return w;
}

}  // namespace blendcore
