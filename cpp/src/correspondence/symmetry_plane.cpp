// The mirror plane of a mesh (see the header).
#include "blendcore/correspondence/symmetry_plane.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "blendcore/correspondence/similarity_alignment.hpp"
#include "blendcore/correspondence/surface_matching.hpp"

namespace blendcore {
namespace {

constexpr double kCap = 0.1;  // truncation of the reflection distance (fraction of the radius)

struct Samples {
  Vertices points;
  Vertices normals;
};

/// `count` triangle centroids spread by area (stratified along the cumulative area).
Samples area_samples(const VerticesRef& V, const FacesRef& F, int count) {
  const Vertices N = face_normals(V, F);
  std::vector<double> cumulative(static_cast<size_t>(F.rows()));
  double total = 0.0;
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Vector3d a = V.row(F(f, 0)).transpose(), b = V.row(F(f, 1)).transpose(),
                          c = V.row(F(f, 2)).transpose();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative[static_cast<size_t>(f)] = total;
  }
  Samples s;
  s.points.resize(count, 3);
  s.normals.resize(count, 3);
  for (int k = 0; k < count; ++k) {
    const double at = (k + 0.5) / count * total;
    const auto it = std::lower_bound(cumulative.begin(), cumulative.end(), at);
    const Index f = std::min<Index>(static_cast<Index>(it - cumulative.begin()), F.rows() - 1);
    s.points.row(k) = (V.row(F(f, 0)) + V.row(F(f, 1)) + V.row(F(f, 2))) / 3.0;
    s.normals.row(k) = N.row(f);
  }
  return s;
}

struct Reflection {
  double score = 0.0;
  std::vector<SurfaceMatch> matches;
};

/// The reflection of the samples in the plane n·x = d and its score. ranking: only the score is
/// wanted, and a sample whose reflection lands farther than the cap from the surface counts the
/// cap whatever its match is, so the search stops there (the same score; the candidates far
/// from any mirror plane, whose reflections land far off, are the costly queries otherwise).
Reflection reflect(const Samples& s, const MatchSurface& surface, const Eigen::Vector3d& n, double d,
                   double radius, int threads, bool ranking = false) {
  Vertices P = s.points, N = s.normals;
  for (Index i = 0; i < P.rows(); ++i) {
    const Eigen::Vector3d p = s.points.row(i).transpose(), q = s.normals.row(i).transpose();
    P.row(i) = (p - 2.0 * (n.dot(p) - d) * n).transpose();
    N.row(i) = (q - 2.0 * n.dot(q) * n).transpose();
  }
  Reflection r;
  // (the search reaches a hair past the cap, so a match it leaves out is one whose term is
  // the cap exactly, also after rounding: the ranking is the full search's to the bit)
  r.matches = ranking ? surface.match_all_within(P, N, 0.5, kCap * radius * (1.0 + 1e-9), threads)
                      : surface.match_all(P, N, 0.5, threads);
  double total = 0.0;
  for (const auto& m : r.matches) total += m.valid ? std::min(m.distance / radius, kCap) : kCap;
  r.score = total / static_cast<double>(r.matches.size());
  return r;
}

}  // namespace

SymmetryPlane find_symmetry_plane(const VerticesRef& V, const FacesRef& F, const SymmetryOptions& options) {
  const MeshMoments moments = mesh_moments(V, F);
  const MatchSurface surface(V, F);
  return find_symmetry_plane(surface, moments, options);
}

SymmetryPlane find_symmetry_plane(const MatchSurface& surface, const MeshMoments& moments,
                                  const SymmetryOptions& options) {
  const Samples s = area_samples(surface.vertices(), surface.faces(), std::max(options.samples, 16));
  const double radius = moments.rms_radius;
  std::vector<Eigen::Vector3d> directions;
  for (int k = 0; k < 3; ++k) directions.push_back(moments.axes.col(k));
  const int count = std::max(options.direction_count, 0);
  for (int k = 0; k < count; ++k) {  // a Fibonacci spiral over the half sphere z ≥ 0
    const double t = (k + 0.5) / count;
    const double polar = std::acos(1.0 - t), azimuth = M_PI * (1.0 + std::sqrt(5.0)) * (k + 0.5);
    directions.emplace_back(std::cos(azimuth) * std::sin(polar), std::sin(azimuth) * std::sin(polar), std::cos(polar));
  }
  std::vector<std::pair<double, size_t>> ranked;
  for (size_t k = 0; k < directions.size(); ++k) {
    const Eigen::Vector3d& n = directions[k];
    ranked.emplace_back(reflect(s, surface, n, n.dot(moments.centroid), radius, options.threads, true).score, k);
  }
  std::sort(ranked.begin(), ranked.end());
  SymmetryPlane best;
  best.score = std::numeric_limits<double>::infinity();
  const size_t refined = std::min<size_t>(ranked.size(), static_cast<size_t>(std::max(options.refined, 1)));
  for (size_t c = 0; c < refined; ++c) {
    Eigen::Vector3d n = directions[ranked[c].second];
    double d = n.dot(moments.centroid);
    for (int it = 0; it < options.iterations; ++it) {
      const Reflection r = reflect(s, surface, n, d, radius, options.threads);
      std::vector<double> distances;
      for (const auto& m : r.matches) {
        if (m.valid) distances.push_back(m.distance);
      }
      if (distances.size() < 20) break;
      std::vector<double> sorted = distances;
      const size_t keep = static_cast<size_t>(0.7 * static_cast<double>(sorted.size()));
      std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(keep), sorted.end());
      const double threshold = sorted[keep];
      // the reflection of p lands on q, p's mirror partner on the surface: p − q runs along
      // the normal and (p + q)/2 lies on the plane
      Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
      int used = 0;
      for (Index i = 0; i < s.points.rows(); ++i) {
        const SurfaceMatch& m = r.matches[static_cast<size_t>(i)];
        if (!m.valid || m.distance > threshold) continue;
        const Eigen::Vector3d chord = s.points.row(i).transpose() - m.point;
        scatter += chord * chord.transpose();
        ++used;
      }
      if (used < 10) break;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
      Eigen::Vector3d next = eig.eigenvectors().col(2);
      // chords of pairs across the plane dominate; pairs that are their own mirror add nothing
      if (!(eig.eigenvalues()(2) > 0.0)) break;
      if (next.dot(n) < 0.0) next = -next;
      // the offset of the new plane through the chords' midpoints
      double new_offset = 0.0;
      for (Index i = 0; i < s.points.rows(); ++i) {
        const SurfaceMatch& m = r.matches[static_cast<size_t>(i)];
        if (!m.valid || m.distance > threshold) continue;
        new_offset += next.dot(0.5 * (s.points.row(i).transpose() + m.point));
      }
      n = next;
      d = new_offset / used;
    }
    const double score = reflect(s, surface, n, d, radius, options.threads).score;
    if (score < best.score) {
      best.normal = n;
      best.offset = d;
      best.score = score;
    }
  }
  // a canonical sign: the normal's largest component positive (the plane does not change)
  Eigen::Index largest = 0;
  best.normal.cwiseAbs().maxCoeff(&largest);
  if (best.normal(largest) < 0.0) {
    best.normal = -best.normal;
    best.offset = -best.offset;
  }
  return best;
}

}  // namespace blendcore
