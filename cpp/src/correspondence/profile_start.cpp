// Starting similarities from the two meshes' midline profiles (see the header).
#include "blendcore/correspondence/profile_start.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include "blendcore/correspondence/surface_matching.hpp"
#include "utilities/parallel.hpp"

namespace blendcore {
namespace {

constexpr double kCap = 0.05;           // truncation of the profile distance (fraction of the profile's size)
constexpr double kNormalCosine = 0.3;   // 2D normals within ~73°

/// A mesh's section by a plane, in the plane's 2D coordinates (u, v) = (x·e1, x·e2), with the
/// cut triangles' normals projected into the plane.
struct Section {
  std::vector<Eigen::Vector2d> points;
  std::vector<Eigen::Vector2d> normals;
};

Section plane_section(const VerticesRef& V, const FacesRef& F, const Eigen::Vector3d& n, double d,
                      const Eigen::Vector3d& e1, const Eigen::Vector3d& e2, double spacing) {
  const Vertices N = face_normals(V, F);
  std::vector<double> side(static_cast<size_t>(V.rows()));
  for (Index i = 0; i < V.rows(); ++i) side[static_cast<size_t>(i)] = n.dot(V.row(i).transpose()) - d;
  Section s;
  for (Index f = 0; f < F.rows(); ++f) {
    Eigen::Vector3d ends[2];
    int found = 0;
    for (int k = 0; k < 3 && found < 2; ++k) {
      const Index i = F(f, k), j = F(f, (k + 1) % 3);
      const double a = side[static_cast<size_t>(i)], b = side[static_cast<size_t>(j)];
      if ((a >= 0.0) == (b >= 0.0)) continue;  // a vertex on the plane counts as in front
      const double w = a / (a - b);
      ends[found++] = V.row(i).transpose() + w * (V.row(j) - V.row(i)).transpose();
    }
    if (found != 2) continue;
    Eigen::Vector2d normal(N.row(f).dot(e1), N.row(f).dot(e2));
    if (!(normal.norm() > 1e-12)) continue;  // a triangle lying in the plane
    normal.normalize();
    const double length = (ends[1] - ends[0]).norm();
    const int pieces = std::max(1, static_cast<int>(std::ceil(length / spacing)));
    for (int q = 0; q < pieces; ++q) {
      const Eigen::Vector3d x = ends[0] + (q + 0.5) / pieces * (ends[1] - ends[0]);
      s.points.emplace_back(x.dot(e1), x.dot(e2));
      s.normals.push_back(normal);
    }
  }
  return s;
}

/// Two unit vectors completing n to a right-handed frame (n, e1, e2); e1 along `hint` where
/// it is not parallel to n.
void plane_frame(const Eigen::Vector3d& n, const Eigen::Vector3d& hint, Eigen::Vector3d& e1, Eigen::Vector3d& e2) {
  e1 = hint - hint.dot(n) * n;
  if (!(e1.norm() > 1e-6)) {
    Eigen::Index smallest = 0;
    n.cwiseAbs().minCoeff(&smallest);
    e1 = Eigen::Vector3d::Unit(smallest) - n(smallest) * n;
  }
  e1.normalize();
  e2 = n.cross(e1);
}

/// A grid cell's key: its two coordinates' 32 bits side by side (shifted as unsigned).
std::uint64_t cell_key(int x, int y) {
  return (static_cast<std::uint64_t>(static_cast<std::uint32_t>(x)) << 32) | static_cast<std::uint32_t>(y);
}

/// The source section's points bucketed on a square grid of cell `cell`, for the truncated
/// nearest-point queries of one scale.
class SectionGrid {
 public:
  SectionGrid(const Section& s, double cell) : s_(s), cell_(cell) {
    for (size_t i = 0; i < s.points.size(); ++i) cells_[key(cell_of(s.points[i]))].push_back(static_cast<int>(i));
  }
  /// Distance to the nearest compatible point within `cap` (the cap when there is none).
  double distance(const Eigen::Vector2d& p, const Eigen::Vector2d& normal, double cap) const {
    const Eigen::Vector2i c = cell_of(p);
    double best = cap * cap;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        const auto it = cells_.find(key(Eigen::Vector2i(c.x() + dx, c.y() + dy)));
        if (it == cells_.end()) continue;
        for (int i : it->second) {
          const double d2 = (s_.points[static_cast<size_t>(i)] - p).squaredNorm();
          if (d2 < best && s_.normals[static_cast<size_t>(i)].dot(normal) > kNormalCosine) best = d2;
        }
      }
    }
    return std::sqrt(best);
  }

 private:
  Eigen::Vector2i cell_of(const Eigen::Vector2d& p) const {
    return Eigen::Vector2i(static_cast<int>(std::floor(p.x() / cell_)), static_cast<int>(std::floor(p.y() / cell_)));
  }
  static std::uint64_t key(const Eigen::Vector2i& c) { return cell_key(c.x(), c.y()); }
  const Section& s_;
  double cell_;
  std::unordered_map<std::uint64_t, std::vector<int>> cells_;
};

struct Placement {
  double score = 0.0;
  double scale = 1.0;
  double angle = 0.0;
  int mirror = 1;            // +1: the reference's in-plane coordinates as they are, −1: v mirrored
  Eigen::Vector2d translation = Eigen::Vector2d::Zero();
  std::int64_t order = 0;    // in the search (ties)
};

constexpr size_t kKeptPerScale = 200;  // placements of one scale kept for the final ranking

Eigen::Matrix2d in_plane(double angle, int mirror) {
  Eigen::Matrix2d Q;
  Q << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  if (mirror < 0) Q.col(1) *= -1.0;
  return Q;
}

double extent(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const auto& p : points) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  return points.empty() ? 0.0 : (hi - lo).norm();
}

double mean_edge(const VerticesRef& V, const FacesRef& F) {
  double total = 0.0;
  for (Index f = 0; f < F.rows(); ++f) total += (V.row(F(f, 0)) - V.row(F(f, 1))).norm();
  return F.rows() > 0 ? total / static_cast<double>(F.rows()) : 0.0;
}

}  // namespace

std::vector<Similarity> profile_start_candidates(const VerticesRef& reference_V, const FacesRef& reference_F,
                                                 const SymmetryPlane& reference_plane,
                                                 const VerticesRef& source_V, const FacesRef& source_F,
                                                 const SymmetryPlane& source_plane,
                                                 const ProfileStartOptions& options) {
  // The reference's frame: its plane's normal, and in the plane "forward" (its mean normal: a
  // face region looks one way) and "up" completing the right-handed frame (n_r, u_r, f_r).
  const Eigen::Vector3d n_r = reference_plane.normal;
  Eigen::Vector3d forward = Eigen::Vector3d::Zero();
  for (Index f = 0; f < reference_F.rows(); ++f) {
    const Eigen::Vector3d a = reference_V.row(reference_F(f, 0)).transpose(),
                          b = reference_V.row(reference_F(f, 1)).transpose(),
                          c = reference_V.row(reference_F(f, 2)).transpose();
    forward += (b - a).cross(c - a);  // area-weighted normal
  }
  Eigen::Vector3d u_r, f_r;
  plane_frame(n_r, forward, f_r, u_r);  // f_r along the forward direction, u_r = n_r × f_r
  u_r = f_r.cross(n_r);                 // (n_r, u_r, f_r) right-handed
  const double h_r = mean_edge(reference_V, reference_F);
  Section reference = plane_section(reference_V, reference_F, n_r, reference_plane.offset, u_r, f_r, h_r / 3.0);
  if (reference.points.size() < 10) return {};
  // the nose tip: the section's point furthest forward (v = x·f_r); the core around it
  size_t nose = 0;
  for (size_t i = 0; i < reference.points.size(); ++i) {
    if (reference.points[i].y() > reference.points[nose].y()) nose = i;
  }
  const Eigen::Vector2d tip = reference.points[nose];
  const double reference_size = extent(reference.points);
  Section core;
  for (size_t i = 0; i < reference.points.size(); ++i) {
    if ((reference.points[i] - tip).norm() < options.profile_radius * reference_size) {
      core.points.push_back(reference.points[i] - tip);  // the nose tip at the origin
      core.normals.push_back(reference.normals[i]);
    }
  }
  // spread the core's points evenly along its order (the section's triangle order)
  Section profile;
  const size_t want = static_cast<size_t>(std::max(options.profile_points, 8));
  for (size_t k = 0; k < std::min(want, core.points.size()); ++k) {
    const size_t i = (k * core.points.size()) / std::min(want, core.points.size());
    profile.points.push_back(core.points[i]);
    profile.normals.push_back(core.normals[i]);
  }
  const double profile_size = extent(core.points);
  if (!(profile_size > 0.0)) return {};

  // The source's section, in its plane's coordinates (e1 along its largest in-plane spread).
  const Eigen::Vector3d n_s = source_plane.normal;
  Eigen::Vector3d e1, e2;
  {
    Eigen::Vector3d centroid = source_V.colwise().mean().transpose();
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    for (Index i = 0; i < source_V.rows(); ++i) {
      Eigen::Vector3d x = source_V.row(i).transpose() - centroid;
      x -= x.dot(n_s) * n_s;
      C += x * x.transpose();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
    plane_frame(n_s, eig.eigenvectors().col(2), e1, e2);
  }
  Eigen::Vector3d lo = source_V.colwise().minCoeff().transpose(), hi = source_V.colwise().maxCoeff().transpose();
  const double spacing = std::min(0.5 * mean_edge(source_V, source_F), (hi - lo).norm() / 800.0);
  const Section source = plane_section(source_V, source_F, n_s, source_plane.offset, e1, e2, spacing);
  if (source.points.size() < 10) return {};
  const double source_size = extent(source.points);

  // The 2D search, one scale a task.
  const int angles = std::max(1, static_cast<int>(std::lround(360.0 / options.angle_step)));
  std::vector<std::vector<Placement>> found(options.scales.size());
  detail::parallel_tasks(static_cast<Index>(options.scales.size()), detail::resolve_thread_count(options.threads),
                         [&](Index k, int) {
    const double scale = source_size / profile_size * options.scales[static_cast<size_t>(k)];
    const double cap = kCap * scale * profile_size;
    const SectionGrid grid(source, cap);
    // positions of the nose tip: section points at least a tenth of the scaled profile apart
    std::vector<Eigen::Vector2d> positions;
    {
      const double apart = 0.1 * scale * profile_size;
      std::unordered_map<std::uint64_t, std::vector<Eigen::Vector2d>> taken;
      auto key = [apart](const Eigen::Vector2d& p, int dx, int dy) {
        return cell_key(static_cast<int>(std::floor(p.x() / apart)) + dx, static_cast<int>(std::floor(p.y() / apart)) + dy);
      };
      for (const auto& p : source.points) {
        bool near = false;
        for (int dx = -1; dx <= 1 && !near; ++dx) {
          for (int dy = -1; dy <= 1 && !near; ++dy) {
            const auto it = taken.find(key(p, dx, dy));
            if (it == taken.end()) continue;
            for (const auto& q : it->second) near = near || (q - p).norm() < apart;
          }
        }
        if (!near) {
          positions.push_back(p);
          taken[key(p, 0, 0)].push_back(p);
        }
      }
    }
    // The best `kKeptPerScale` of this scale in a max-heap. A placement's score is a mean of
    // non-negative terms, so once its partial sum passes the heap's worst it cannot enter:
    // stopping there changes nothing that is kept (the pruning is exact).
    auto worse = [](const Placement& x, const Placement& y) {
      return x.score < y.score || (x.score == y.score && x.order < y.order);
    };
    std::vector<Placement> heap;
    std::vector<Eigen::Vector2d> X(profile.points.size()), XN(profile.points.size());
    const double unit = 1.0 / (scale * profile_size);
    const double count = static_cast<double>(X.size());
    std::int64_t order = 0;
    for (int mirror : {1, -1}) {
      for (int a = 0; a < angles; ++a) {
        const double angle = a * 2.0 * M_PI / angles;
        const Eigen::Matrix2d Q = in_plane(angle, mirror);
        for (size_t i = 0; i < profile.points.size(); ++i) {
          X[i] = scale * (Q * profile.points[i]);
          XN[i] = Q * profile.normals[i];
        }
        for (const auto& position : positions) {
          const double bound = heap.size() < kKeptPerScale ? std::numeric_limits<double>::infinity()
                                                           : heap.front().score * count;
          double total = 0.0;
          for (size_t i = 0; i < X.size() && total <= bound; ++i) {
            total += grid.distance(X[i] + position, XN[i], cap) * unit;
          }
          Placement p;
          p.score = total / count;
          p.scale = scale;
          p.angle = angle;
          p.mirror = mirror;
          p.translation = position;
          p.order = order++;
          if (heap.size() < kKeptPerScale) {
            heap.push_back(p);
            std::push_heap(heap.begin(), heap.end(), worse);
          } else if (worse(p, heap.front())) {
            std::pop_heap(heap.begin(), heap.end(), worse);
            heap.back() = p;
            std::push_heap(heap.begin(), heap.end(), worse);
          }
        }
      }
    }
    std::sort(heap.begin(), heap.end(), worse);
    found[static_cast<size_t>(k)] = std::move(heap);
  });
  std::vector<Placement> all;
  for (const auto& f : found) all.insert(all.end(), f.begin(), f.end());
  std::stable_sort(all.begin(), all.end(), [](const Placement& x, const Placement& y) { return x.score < y.score; });  // ties: scale order, then search order
  // distinct placements: another rotation (25°), scale (25 %), or position (0.15 of the profile)
  std::vector<Placement> chosen;
  for (const Placement& p : all) {
    if (static_cast<int>(chosen.size()) >= options.count) break;
    bool distinct = true;
    for (const Placement& q : chosen) {
      double turn = std::abs(p.angle - q.angle);
      turn = std::min(turn, 2.0 * M_PI - turn);
      const bool same = p.mirror == q.mirror && turn < 25.0 * M_PI / 180.0 &&
                        std::max(p.scale / q.scale, q.scale / p.scale) < 1.25 &&
                        (p.translation - q.translation).norm() < 0.15 * std::min(p.scale, q.scale) * profile_size;
      if (same) {
        distinct = false;
        break;
      }
    }
    if (distinct) chosen.push_back(p);
  }
  // In 3D: the reference point r has plane coordinates (x, u, v) = (n_r·r − d_r, u_r·r, f_r·r);
  // the profile's (u, v) were shifted by the nose tip. The source point is
  //   d_s n_s + σ s x n_s + E (s Q ((u, v) − tip) + t),   E = [e1 e2], σ = det Q,
  // so R = σ n_s n_rᵀ + E Q [u_r f_r]ᵀ (a proper rotation) and
  //   T = (d_s − σ s d_r) n_s + E (t − s Q tip).
  Eigen::Matrix<double, 3, 2> E, B;
  E.col(0) = e1;
  E.col(1) = e2;
  B.col(0) = u_r;
  B.col(1) = f_r;
  std::vector<Similarity> result;
  for (const Placement& p : chosen) {
    const Eigen::Matrix2d Q = in_plane(p.angle, p.mirror);
    const double sigma = Q.determinant() > 0 ? 1.0 : -1.0;
    Similarity s;
    s.scale = p.scale;
    s.rotation = sigma * n_s * n_r.transpose() + E * Q * B.transpose();
    s.translation = (source_plane.offset - sigma * p.scale * reference_plane.offset) * n_s +
                    E * (p.translation - p.scale * (Q * tip));
    result.push_back(s);
  }
  return result;
}

}  // namespace blendcore
