#include "blendcore/methods/contact_aware_transfer.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <sstream>
#include <stdexcept>

#include "blendcore/geometry/boundary_loops.hpp"
#include "blendcore/io/validation.hpp"
#include "blendcore/geometry/closest_point.hpp"
#include "methods/correspondence_mapping.hpp"
#include "methods/deformation_system.hpp"

namespace blendcore {

namespace {
/// A source vertex that samples the reference on a virtual triangle (corners, barycentric).
struct InteriorPoint {
  int vertex;
  Eigen::Vector3i corners;
  Eigen::Vector3d barycentric;
};
}  // namespace

struct ContactAwareTransfer::Impl {
  Vertices source;
  /// The positions the system is built on: the source, or the source in the reference frame.
  Vertices rest;
  Faces F;
  Vertices neutral;
  Faces reference_F;
  /// The reference neutral at the source's vertices: the neutral itself for the same
  /// topology, sample(n_r) through a correspondence.
  Vertices sampled_neutral;
  /// Source triangle -> reference triangle (-1: not covered, Q = I); indices from
  /// reference_F.rows() on are the bridging virtual triangles (rows of target_F beyond
  /// reference_F).
  std::vector<int> triangle_map;
  /// The triangles whose gradients the source's triangles take: reference_F, followed by the
  /// virtual triangles of the reference's openings the source has closed over (if any).
  Faces target_F;
  std::vector<std::vector<int>> closed_openings;  // reference loops the source lacks
  std::vector<int> bridged;                       // source triangles mapped to those
  /// Per bridged triangle: 1 where it takes the gradient of its own corners' points on the
  /// reference (like a virtual triangle of the source's own openings), with that triangle's
  /// rest frame inverted on the sampled neutral; 0: the reference virtual triangle's gradient.
  std::vector<std::uint8_t> bridged_own;
  std::vector<Eigen::Matrix3d> bridged_inverse;
  /// Uncovered source vertices inside a closed-over opening: they sample the reference on its
  /// virtual triangle and count as covered.
  std::vector<InteriorPoint> interior;
  /// Uncovered source triangles near a closed-over opening (a socket behind the lid margin):
  /// they take the gradient from the rest to the Laplacian's goal s + w ⊙ sample(r − n), so they
  /// follow the lids as the falloff fades, instead of keeping their shape (Q = I) against them.
  std::vector<int> socket;
  std::vector<Eigen::Matrix3d> socket_inverse;
  std::vector<std::uint8_t> covered;  // the correspondence's coverage, plus `interior`
  /// Per source vertex: 1 covered ... 0 far from the covered region; the weight of the
  /// reference's motion in the Laplacian's goal.
  Eigen::VectorXd falloff;
  std::vector<int> anchors;
  std::shared_ptr<const Correspondence> through;
  ContactAwareOptions options;
  std::vector<std::vector<int>> openings;
  Faces virtual_F;
  Contacts contacts;
  /// Per contact: σR, the similarity taking the neutral's offset to the source's.
  std::vector<Eigen::Matrix3d> contact_map;
  std::vector<Eigen::Matrix3d> real_inverse, virtual_inverse;  // reference rest frames⁻¹
  std::vector<std::vector<int>> neighbours;                    // uniform Laplacian
  double edge_length = 1.0;
  Index virtual_row = 0, contact_row = 0, laplacian_row = 0;
  detail::DeformationSystem system;

  explicit Impl(Index n) : system(n) {}

  /// A reference-topology array (n_r by 3) at the source's vertices.
  Vertices at_source(const Vertices& reference_data) const {
    if (!through) return reference_data;
    Vertices out = through->sample(reference_data);
    for (const InteriorPoint& p : interior) {
      out.row(p.vertex) = p.barycentric(0) * reference_data.row(p.corners(0)) +
                          p.barycentric(1) * reference_data.row(p.corners(1)) +
                          p.barycentric(2) * reference_data.row(p.corners(2));
    }
    return out;
  }

  /// (L V)_i / ℓ for every vertex with neighbours, as rows of the Laplacian block.
  void laplacian_targets(const Vertices& V, Eigen::Ref<RowMatrixXd> out) const {
    Index row = 0;
    for (size_t i = 0; i < neighbours.size(); ++i) {
      if (neighbours[i].empty()) continue;
      Eigen::RowVector3d mean = Eigen::RowVector3d::Zero();
      for (int j : neighbours[i]) mean += V.row(j);
      mean /= static_cast<double>(neighbours[i].size());
      out.row(row++) = (V.row(static_cast<Index>(i)) - mean) / edge_length;
    }
  }
};

namespace {

void validate_weight(double w, const char* name) {
  if (!std::isfinite(w) || w < 0.0) {
    std::ostringstream out;
    out << name << " must be finite and >= 0, got " << w;
    throw std::invalid_argument(out.str());
  }
}

std::vector<Eigen::Matrix3d> rest_inverses(const Vertices& V, const Faces& F) {
  std::vector<Eigen::Matrix3d> out(static_cast<size_t>(F.rows()));
  for (Index f = 0; f < F.rows(); ++f) {
    out[static_cast<size_t>(f)] =
        detail::triangle_frame(V.row(F(f, 0)), V.row(F(f, 1)), V.row(F(f, 2))).inverse();
  }
  return out;
}

Eigen::RowVector3d point_on(const Vertices& V, const Faces& F, int t,
                            const Eigen::Vector3d& b) {
  return b(0) * V.row(F(t, 0)) + b(1) * V.row(F(t, 1)) + b(2) * V.row(F(t, 2));
}

}  // namespace

namespace {

/// The reference's contacts (found on the reference's own topology) carried onto the source
/// through the correspondence. Each touching reference vertex a goes to the covered source vertex
/// whose point on the reference (sample of the reference neutral) is nearest to a, if within one
/// mean reference edge length; the touched reference point goes to the source surface point
/// under its fitted position, among triangles facing the same way (so a lid maps onto the same
/// lid). Which vertices touch thus depends on the correspondence only, not on the source's
/// coordinates (rounding cannot flip it), and the touched point moves continuously with them.
/// Contacts whose point is farther than one source edge length from the source surface, on a
/// triangle holding the vertex itself, or on uncovered vertices are dropped; each source vertex
/// keeps the reference contact nearest to it. Sorted by source vertex.
/// Source triangles listed in `excluded` (increasing; the triangles bridging an opening) are
/// never touched points: a lid's contact lands on the other lid, not on the triangles between.
/// `points`: the source vertices on the reference (sample of its neutral); `covered`: which
/// source vertices the reference covers.
Contacts carry_contacts(const Contacts& on_reference, const Correspondence& correspondence,
                        const Vertices& reference_neutral, const Vertices& points,
                        const std::vector<std::uint8_t>& covered, const Vertices& source,
                        const Faces& F, double edge_length, const std::vector<int>& excluded) {
  const Vertices& fitted = correspondence.fitted_reference();
  const Faces& RF = correspondence.reference_faces();
  const double reference_edge = mean_edge_length(reference_neutral, RF);
  // The touchable triangles (all of F unless some are excluded) and their indices in F.
  std::vector<int> touchable;
  Faces kept_F;
  if (!excluded.empty()) {
    std::vector<std::uint8_t> skip(static_cast<size_t>(F.rows()), 0);
    for (int f : excluded) skip[static_cast<size_t>(f)] = 1;
    for (Index f = 0; f < F.rows(); ++f) {
      if (!skip[static_cast<size_t>(f)]) touchable.push_back(static_cast<int>(f));
    }
    kept_F.resize(static_cast<Index>(touchable.size()), 3);
    for (size_t j = 0; j < touchable.size(); ++j) {
      kept_F.row(static_cast<Index>(j)) = F.row(touchable[j]);
    }
  }
  const TriangleTree tree(source, excluded.empty() ? F : kept_F);
  std::map<int, std::pair<double, size_t>> best;  // source vertex -> (distance, reference contact)
  for (size_t c = 0; c < on_reference.size(); ++c) {
    const Eigen::RowVector3d a = reference_neutral.row(on_reference.vertex[c]);
    int nearest = -1;
    double nearest_distance = reference_edge;
    for (Index i = 0; i < points.rows(); ++i) {
      if (!covered[static_cast<size_t>(i)]) continue;
      const double d = (points.row(i) - a).norm();
      if (d < nearest_distance) {
        nearest_distance = d;
        nearest = static_cast<int>(i);
      }
    }
    if (nearest < 0) continue;
    auto it = best.find(nearest);
    if (it != best.end() && it->second.first <= nearest_distance) continue;
    best[nearest] = {nearest_distance, c};
  }
  Contacts out;
  for (const auto& [i, chosen] : best) {  // sorted by source vertex
    const size_t c = chosen.second;
    const int t = on_reference.face[c];
    const Eigen::Vector3d& beta = on_reference.barycentric[c];
    const Eigen::RowVector3d f0 = fitted.row(RF(t, 0)), f1 = fitted.row(RF(t, 1)), f2 = fitted.row(RF(t, 2));
    const Eigen::Vector3d p_fitted = (beta(0) * f0 + beta(1) * f1 + beta(2) * f2).transpose();
    Eigen::Vector3d normal = (f1 - f0).cross(f2 - f0).transpose();
    if (normal.norm() > 0.0) normal.normalize();
    const SurfacePoint at_point = tree.closest_point(p_fitted, normal, 0.5);
    if (std::sqrt(at_point.squared_distance) > edge_length) continue;
    const int face = excluded.empty() ? at_point.face : touchable[static_cast<size_t>(at_point.face)];
    if (F(face, 0) == i || F(face, 1) == i || F(face, 2) == i) continue;
    if (!covered[static_cast<size_t>(F(face, 0))] || !covered[static_cast<size_t>(F(face, 1))] ||
        !covered[static_cast<size_t>(F(face, 2))]) {
      continue;
    }
    out.vertex.push_back(i);
    out.face.push_back(face);
    out.barycentric.push_back(at_point.barycentric);
    out.distance.push_back(on_reference.distance[c]);
  }
  return out;
}

/// The reference's openings (find_openings on the neutral) that no opening of the source
/// matches: a source opening matches a reference loop when the centroid of its vertices' points
/// on the reference (`sampled`, n by 3) lies within half the loop's radius of the loop's centroid.
std::vector<std::vector<int>> find_closed_openings(const Vertices& neutral, const Faces& reference_F,
                                                   const std::vector<std::vector<int>>& source_openings,
                                                   const Vertices& sampled) {
  std::vector<Eigen::RowVector3d> source_centres;
  for (const auto& loop : source_openings) {
    Eigen::RowVector3d c = Eigen::RowVector3d::Zero();
    for (int v : loop) c += sampled.row(v);
    source_centres.push_back(c / static_cast<double>(loop.size()));
  }
  std::vector<std::vector<int>> out;
  for (const auto& loop : find_openings(neutral, reference_F)) {
    Eigen::RowVector3d centre = Eigen::RowVector3d::Zero();
    for (int v : loop) centre += neutral.row(v);
    centre /= static_cast<double>(loop.size());
    double radius = 0.0;
    for (int v : loop) radius = std::max(radius, (neutral.row(v) - centre).norm());
    bool matched = false;
    for (const auto& c : source_centres) matched = matched || (c - centre).norm() < 0.5 * radius;
    if (!matched) out.push_back(loop);
  }
  return out;
}

/// Source triangles bridging a closed-over reference opening, and the virtual triangle each
/// takes (an index into `bridge_F`): covered triangles whose corners do not share one reference
/// triangle and whose centroid on the reference (the mean of the corners' points, `sampled`) is
/// closer to a virtual triangle than to the real surface by a margin of a tenth of the
/// reference's mean edge (so a lid triangle at the margin, on the real surface, keeps its own).
std::vector<std::pair<int, int>> bridging_triangles(const Correspondence& correspondence,
                                                    const Faces& F, const Vertices& sampled,
                                                    const std::vector<std::uint8_t>& covered,
                                                    const Vertices& neutral,
                                                    const Faces& reference_F,
                                                    const Faces& bridge_F) {
  std::vector<std::pair<int, int>> out;
  const TriangleTree real(neutral, reference_F), bridge(neutral, bridge_F);
  const double margin = 0.1 * mean_edge_length(neutral, reference_F);
  const std::vector<int>& triangle = correspondence.reference_triangles();
  for (Index f = 0; f < F.rows(); ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    if (!covered[static_cast<size_t>(a)] || !covered[static_cast<size_t>(b)] ||
        !covered[static_cast<size_t>(c)]) {
      continue;
    }
    const int ta = triangle[static_cast<size_t>(a)];
    if (ta == triangle[static_cast<size_t>(b)] && ta == triangle[static_cast<size_t>(c)]) continue;
    const Eigen::Vector3d centroid =
        ((sampled.row(a) + sampled.row(b) + sampled.row(c)) / 3.0).transpose();
    const SurfacePoint on_bridge = bridge.closest_point(centroid);
    const double to_real = std::sqrt(real.closest_point(centroid).squared_distance);
    if (std::sqrt(on_bridge.squared_distance) + margin < to_real) {
      out.emplace_back(static_cast<int>(f), on_bridge.face);
    }
  }
  return out;
}

/// A closed-over reference loop carried onto the source's vertices: each loop vertex to the
/// covered source vertex whose point on the reference (`sampled`) is nearest to it, within one
/// mean reference edge; repeats of the previous vertex are dropped (a coarser source). Empty
/// when fewer than 3 distinct vertices remain or a vertex would come back out of turn (the loop
/// would cross itself).
std::vector<int> carry_loop(const std::vector<int>& loop, const Vertices& neutral,
                            const Vertices& sampled, const std::vector<std::uint8_t>& covered,
                            double reference_edge) {
  std::vector<int> out;
  for (int v : loop) {
    int nearest = -1;
    double best = reference_edge;
    for (Index i = 0; i < sampled.rows(); ++i) {
      if (!covered[static_cast<size_t>(i)]) continue;
      const double d = (sampled.row(i) - neutral.row(v)).norm();
      if (d < best) {
        best = d;
        nearest = static_cast<int>(i);
      }
    }
    if (nearest < 0) continue;
    if (!out.empty() && out.back() == nearest) continue;
    out.push_back(nearest);
  }
  while (out.size() > 1 && out.back() == out.front()) out.pop_back();
  std::set<int> distinct(out.begin(), out.end());
  if (distinct.size() != out.size() || out.size() < 3) return {};
  return out;
}

/// The virtual triangles (on the reference) of the closed-over openings, those of quality at
/// least min_quality on the neutral.
Faces closed_opening_triangles(const Vertices& neutral,
                               const std::vector<std::vector<int>>& loops, double min_quality) {
  std::vector<Eigen::RowVector3i> kept;
  for (const auto& loop : loops) {
    const Faces spanned = span_opening(neutral, loop);
    for (Index t = 0; t < spanned.rows(); ++t) {
      const auto f = spanned.row(t);
      if (detail::triangle_quality(neutral.row(f(0)), neutral.row(f(1)), neutral.row(f(2))) >=
          min_quality) {
        kept.push_back(f);
      }
    }
  }
  Faces out(static_cast<Index>(kept.size()), 3);
  for (size_t t = 0; t < kept.size(); ++t) out.row(static_cast<Index>(t)) = kept[t];
  return out;
}

/// Uncovered source vertices that lie in a closed-over opening: on the fitted reference (source
/// frame), the virtual triangles `bridge_F` are within one mean fitted edge of them and no more
/// than a quarter edge farther than the real surface (a socket surface deeper behind the lid stays uncovered and
/// follows through the falloff). The fit leaves the source's lid and lip margins uncovered
/// where they meet the reference's loops; inside a closed-over opening they are its interior.
/// `depth` (n) is set, on the uncovered vertices within four fitted edges of the virtual
/// triangles (a socket behind the lid margin), to 1 − distance / (4 edges), and to −1 elsewhere:
/// the triangles with a corner there are the socket.
std::vector<InteriorPoint> opening_interior(
    const Correspondence& correspondence, const VerticesRef& source, const Faces& bridge_F,
    Eigen::VectorXd& depth) {
  depth = Eigen::VectorXd::Constant(source.rows(), -1.0);
  std::vector<InteriorPoint> out;
  const Vertices& fitted = correspondence.fitted_reference();
  const Faces& RF = correspondence.reference_faces();
  const TriangleTree real(fitted, RF), bridge(fitted, bridge_F);
  const double reach = mean_edge_length(fitted, RF);
  const std::vector<std::uint8_t>& covered = correspondence.covered();
  for (Index i = 0; i < source.rows(); ++i) {
    if (covered[static_cast<size_t>(i)]) continue;
    const Eigen::Vector3d p = source.row(i).transpose();
    const SurfacePoint on_bridge = bridge.closest_point(p);
    const double to_bridge = std::sqrt(on_bridge.squared_distance);
    if (to_bridge < 4.0 * reach) depth(i) = 1.0 - to_bridge / (4.0 * reach);
    if (to_bridge > reach) continue;
    // At the margin the real surface may be a hair closer (the fit puts the source's margin on
    // the reference's loop): within a quarter edge of it counts as the opening's rim.
    if (to_bridge > std::sqrt(real.closest_point(p).squared_distance) + 0.25 * reach) continue;
    out.push_back({static_cast<int>(i), bridge_F.row(on_bridge.face).transpose(),
                   on_bridge.barycentric});
  }
  return out;
}

/// Per vertex, the closest contact over all `contact_shape_count` shapes of the mesh
/// (neutral, F), sorted by vertex.
Contacts closest_contacts(const Vertices& neutral, const Faces& F, const VerticesRef& contact_shapes,
                          Index contact_shape_count, const ContactAwareOptions& options) {
  const Index n = neutral.rows();
  std::map<int, size_t> best;
  Contacts all;
  for (Index k = 0; k < contact_shape_count; ++k) {
    const Contacts c = find_contacts(neutral, F, contact_shapes.middleRows(k * n, n),
                                     options.contact_distance, options.min_separation);
    for (size_t i = 0; i < c.size(); ++i) {
      auto it = best.find(c.vertex[i]);
      if (it != best.end() && all.distance[it->second] <= c.distance[i]) continue;
      if (it == best.end()) {
        best[c.vertex[i]] = all.size();
        all.vertex.push_back(c.vertex[i]);
        all.face.push_back(c.face[i]);
        all.barycentric.push_back(c.barycentric[i]);
        all.distance.push_back(c.distance[i]);
      } else {
        all.face[it->second] = c.face[i];
        all.barycentric[it->second] = c.barycentric[i];
        all.distance[it->second] = c.distance[i];
      }
    }
  }
  Contacts out;
  for (const auto& [vertex, index] : best) {  // sorted by vertex
    out.vertex.push_back(all.vertex[index]);
    out.face.push_back(all.face[index]);
    out.barycentric.push_back(all.barycentric[index]);
    out.distance.push_back(all.distance[index]);
  }
  return out;
}

}  // namespace

ContactAwareTransfer::ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                                           const VerticesRef& reference_neutral,
                                           const FacesRef& reference_F,
                                           const VerticesRef& contact_shapes,
                                           Index contact_shape_count,
                                           const ContactAwareOptions& options) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_mesh(reference_neutral, reference_F, "reference_neutral", "reference_F");
  const Index n = source_V.rows();
  if (reference_neutral.rows() != n) {
    throw std::invalid_argument(
        "reference_neutral must have the source's vertex count (ContactAwareTransfer needs the "
        "same topology, or a correspondence): expected " + shape_string(n, 3) + ", got " +
        shape_string(reference_neutral.rows(), reference_neutral.cols()));
  }
  if (reference_F.rows() != source_F.rows() || reference_F != source_F) {
    throw std::invalid_argument(
        "reference_F must equal source_F (ContactAwareTransfer needs the same topology, or a "
        "correspondence)");
  }
  build(source_V, source_F, reference_neutral, reference_F, contact_shapes, contact_shape_count,
        nullptr, options);
}

ContactAwareTransfer::ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                                           const VerticesRef& reference_neutral,
                                           const FacesRef& reference_F,
                                           const VerticesRef& contact_shapes,
                                           Index contact_shape_count,
                                           const Correspondence& correspondence,
                                           const ContactAwareOptions& options) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_mesh(reference_neutral, reference_F, "reference_neutral", "reference_F");
  detail::validate_correspondence(correspondence, source_V.rows(), reference_neutral, reference_F);
  build(source_V, source_F, reference_neutral, reference_F, contact_shapes, contact_shape_count,
        &correspondence, options);
}

void ContactAwareTransfer::build(const VerticesRef& source_V, const FacesRef& source_F,
                                 const VerticesRef& reference_neutral, const FacesRef& reference_F,
                                 const VerticesRef& contact_shapes, Index contact_shape_count,
                                 const Correspondence* correspondence,
                                 const ContactAwareOptions& options) {
  const Index n = source_V.rows();
  const Index n_r = reference_neutral.rows();
  validate_weight(options.virtual_weight, "virtual_weight");
  validate_weight(options.contact_weight, "contact_weight");
  validate_weight(options.laplacian_weight, "laplacian_weight");
  validate_weight(options.min_virtual_quality, "min_virtual_quality");
  validate_weight(options.falloff_band, "falloff_band");
  detail::validate_reference_stack(contact_shapes, contact_shape_count, n_r, "contact_shapes");

  auto impl = std::make_unique<Impl>(n);
  Impl& d = *impl;
  d.source = source_V;
  d.F = source_F;
  d.neutral = reference_neutral;
  d.reference_F = reference_F;
  d.options = options;
  // Openings (the source's own loops), checked.
  d.openings = options.openings ? *options.openings : find_openings(d.source, d.F);
  for (size_t o = 0; o < d.openings.size(); ++o) {
    const auto& loop = d.openings[o];
    if (loop.size() < 3) {
      throw std::invalid_argument("openings[" + std::to_string(o) +
                                  "] must have at least 3 vertices, got " +
                                  std::to_string(loop.size()));
    }
    for (int v : loop) {
      if (v < 0 || v >= n) {
        throw std::invalid_argument("openings[" + std::to_string(o) + "] has vertex index " +
                                    std::to_string(v) + ", out of range [0, " +
                                    std::to_string(n) + ")");
      }
    }
  }

  if (correspondence != nullptr) {
    d.through = std::make_shared<const Correspondence>(*correspondence);
    d.sampled_neutral = d.through->sample(d.neutral);
    d.covered = d.through->covered();
    // The reference's openings that the source has closed over (no matching source loop):
    // their virtual triangles, spanned on the reference, are what the source triangles across
    // them take, and uncovered source vertices inside them are their interior (see the header).
    Faces bridge_F(0, 3);
    Eigen::VectorXd depth;
    if (options.bridge_openings) {
      d.closed_openings = find_closed_openings(d.neutral, d.reference_F, d.openings, d.sampled_neutral);
      bridge_F = closed_opening_triangles(d.neutral, d.closed_openings, options.min_virtual_quality);
    }
    if (bridge_F.rows() > 0) {
      d.interior = opening_interior(*d.through, source_V, bridge_F, depth);
      for (const auto& p : d.interior) d.covered[static_cast<size_t>(p.vertex)] = 1;
      d.sampled_neutral = d.at_source(d.neutral);
      // The closed-over loops carried onto the source's vertices are openings too: their
      // virtual triangles (below) close the lids whether the source joins them by triangles
      // or runs them on into a socket.
      const double reference_edge = mean_edge_length(d.neutral, d.reference_F);
      for (const auto& loop : d.closed_openings) {
        std::vector<int> carried =
            carry_loop(loop, d.neutral, d.sampled_neutral, d.covered, reference_edge);
        if (!carried.empty()) d.openings.push_back(std::move(carried));
      }
    }
    detail::CorrespondenceMapping mapping =
        detail::map_through(*correspondence, source_V, source_F, reference_neutral,
                            options.falloff_band, d.interior.empty() ? nullptr : &d.covered);
    d.rest = std::move(mapping.source_in_reference);
    d.triangle_map = std::move(mapping.triangle_map);
    d.falloff = std::move(mapping.falloff);
    d.anchors = std::move(mapping.anchors);
    d.target_F = d.reference_F;
    if (bridge_F.rows() > 0) {
      const Index m_r = d.reference_F.rows();
      for (const auto& [f, t] : bridging_triangles(*d.through, d.F, d.sampled_neutral, d.covered,
                                                   d.neutral, d.reference_F, bridge_F)) {
        d.triangle_map[static_cast<size_t>(f)] = static_cast<int>(m_r) + t;
        d.bridged.push_back(f);
        const Eigen::RowVector3i tri = d.F.row(f);
        const bool own =
            detail::triangle_quality(d.sampled_neutral.row(tri(0)), d.sampled_neutral.row(tri(1)),
                                     d.sampled_neutral.row(tri(2))) >= options.min_virtual_quality;
        d.bridged_own.push_back(own ? 1 : 0);
        d.bridged_inverse.push_back(
            own ? Eigen::Matrix3d(detail::triangle_frame(d.sampled_neutral.row(tri(0)),
                                                         d.sampled_neutral.row(tri(1)),
                                                         d.sampled_neutral.row(tri(2)))
                                      .inverse())
                : Eigen::Matrix3d::Identity());
      }
      d.target_F.resize(m_r + bridge_F.rows(), 3);
      d.target_F << d.reference_F, bridge_F;
      for (Index f = 0; f < d.F.rows(); ++f) {
        if (d.triangle_map[static_cast<size_t>(f)] >= 0) continue;
        const Eigen::RowVector3i tri = d.F.row(f);
        if (depth(tri(0)) < 0.0 && depth(tri(1)) < 0.0 && depth(tri(2)) < 0.0) continue;
        d.socket.push_back(static_cast<int>(f));
        d.socket_inverse.push_back(
            detail::triangle_frame(d.rest.row(tri(0)), d.rest.row(tri(1)), d.rest.row(tri(2)))
                .inverse());
      }
    }
  } else {
    d.rest = d.source;
    d.triangle_map.resize(static_cast<size_t>(source_F.rows()));
    std::iota(d.triangle_map.begin(), d.triangle_map.end(), 0);
    d.falloff = Eigen::VectorXd::Ones(n);
    d.sampled_neutral = d.neutral;
    d.target_F = d.reference_F;
  }
  d.edge_length = mean_edge_length(d.rest, d.F);

  // Virtual triangles of the source's own openings (and of the carried loops: not those that
  // a bridging triangle already is, which would count that triangle twice).
  std::set<std::array<int, 3>> bridging;
  for (int f : d.bridged) {
    std::array<int, 3> key{d.F(f, 0), d.F(f, 1), d.F(f, 2)};
    std::sort(key.begin(), key.end());
    bridging.insert(key);
  }
  std::vector<Eigen::RowVector3i> kept;
  for (size_t o = 0; o < d.openings.size(); ++o) {
    const auto& loop = d.openings[o];
    const Faces spanned = span_opening(d.source, loop);
    for (Index t = 0; t < spanned.rows(); ++t) {
      const auto f = spanned.row(t);
      if (!bridging.empty()) {
        std::array<int, 3> key{f(0), f(1), f(2)};
        std::sort(key.begin(), key.end());
        if (bridging.count(key)) continue;
      }
      if (detail::triangle_quality(d.rest.row(f(0)), d.rest.row(f(1)), d.rest.row(f(2))) <
              options.min_virtual_quality ||
          detail::triangle_quality(d.sampled_neutral.row(f(0)), d.sampled_neutral.row(f(1)),
                                   d.sampled_neutral.row(f(2))) < options.min_virtual_quality) {
        continue;
      }
      if (d.falloff(f(0)) < 1.0 || d.falloff(f(1)) < 1.0 || d.falloff(f(2)) < 1.0) continue;
      kept.push_back(f);
    }
  }
  d.virtual_F.resize(static_cast<Index>(kept.size()), 3);
  for (size_t t = 0; t < kept.size(); ++t) d.virtual_F.row(static_cast<Index>(t)) = kept[t];

  // Contacts: per vertex the closest over all contact shapes, found on the reference's
  // topology and, through a correspondence, carried onto the source.
  d.contacts = closest_contacts(d.neutral, d.reference_F, contact_shapes, contact_shape_count, options);
  if (d.through) {
    d.contacts = carry_contacts(d.contacts, *d.through, d.neutral, d.sampled_neutral, d.covered,
                                d.source, d.F, mean_edge_length(d.source, d.F), d.bridged);
  }
  for (size_t c = 0; c < d.contacts.size(); ++c) {
    const int i = d.contacts.vertex[c];
    const Eigen::Vector3d on = (d.sampled_neutral.row(i) -
                                point_on(d.sampled_neutral, d.F, d.contacts.face[c],
                                         d.contacts.barycentric[c]))
                                   .transpose();
    const Eigen::Vector3d os = (d.rest.row(i) - point_on(d.rest, d.F, d.contacts.face[c],
                                                         d.contacts.barycentric[c]))
                                   .transpose();
    Eigen::Matrix3d map = Eigen::Matrix3d::Identity();
    if (on.norm() > 0.0 && os.norm() > 0.0) {
      map = (os.norm() / on.norm()) *
            Eigen::Quaterniond::FromTwoVectors(on, os).toRotationMatrix();
    } else if (on.norm() > 0.0) {
      map.setZero();
    }
    d.contact_map.push_back(map);
  }

  // Uniform Laplacian neighbourhoods over the mesh edges.
  std::vector<std::set<int>> adjacent(static_cast<size_t>(n));
  for (Index f = 0; f < d.F.rows(); ++f) {
    for (int k = 0; k < 3; ++k) {
      adjacent[static_cast<size_t>(d.F(f, k))].insert(d.F(f, (k + 1) % 3));
      adjacent[static_cast<size_t>(d.F(f, (k + 1) % 3))].insert(d.F(f, k));
    }
  }
  d.neighbours.resize(static_cast<size_t>(n));
  for (Index i = 0; i < n; ++i) {
    d.neighbours[static_cast<size_t>(i)].assign(adjacent[static_cast<size_t>(i)].begin(),
                                                adjacent[static_cast<size_t>(i)].end());
  }

  // The system: real triangles, virtual triangles, contact rows, Laplacian rows, anchors.
  d.real_inverse = rest_inverses(d.neutral, d.target_F);
  d.system.add_triangles(d.rest, d.F, 1.0);
  // A zero weight drops a term entirely: its rows would leave unknowns (fourth vertices)
  // unconstrained or join components that nothing ties together.
  if (options.virtual_weight == 0.0) d.virtual_F.resize(0, 3);
  if (options.contact_weight == 0.0) d.contacts = Contacts{};
  if (options.contact_weight == 0.0) d.contact_map.clear();
  d.virtual_inverse = rest_inverses(d.sampled_neutral, d.virtual_F);
  d.virtual_row = d.system.add_triangles(d.rest, d.virtual_F, options.virtual_weight);
  std::vector<Eigen::Triplet<double>> entries;
  for (size_t c = 0; c < d.contacts.size(); ++c) {
    const int row = static_cast<int>(c);
    entries.emplace_back(row, d.contacts.vertex[c], 1.0 / d.edge_length);
    for (int k = 0; k < 3; ++k) {
      entries.emplace_back(row, d.F(d.contacts.face[c], k),
                           -d.contacts.barycentric[c](k) / d.edge_length);
    }
  }
  d.contact_row = d.system.add_rows(static_cast<Index>(d.contacts.size()), entries,
                                    options.contact_weight);
  entries.clear();
  Index laplacian_rows = 0;
  for (Index i = 0; i < n; ++i) {
    const auto& nb = d.neighbours[static_cast<size_t>(i)];
    if (nb.empty()) continue;
    const int row = static_cast<int>(laplacian_rows++);
    entries.emplace_back(row, static_cast<int>(i), 1.0 / d.edge_length);
    for (int j : nb) {
      entries.emplace_back(row, j, -1.0 / (static_cast<double>(nb.size()) * d.edge_length));
    }
  }
  d.laplacian_row = d.system.add_rows(laplacian_rows, entries, options.laplacian_weight);
  d.system.fix_vertices(d.anchors);
  d.system.finalize();
  impl_ = std::move(impl);
}

ContactAwareTransfer::ContactAwareTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                                           const VerticesRef& reference_neutral,
                                           const FacesRef& reference_F,
                                           const ContactAwareOptions& options)
    : ContactAwareTransfer(source_V, source_F, reference_neutral, reference_F, RowMatrixXd(0, 3),
                           0, options) {}

ContactAwareTransfer::~ContactAwareTransfer() = default;
ContactAwareTransfer::ContactAwareTransfer(ContactAwareTransfer&&) noexcept = default;
ContactAwareTransfer& ContactAwareTransfer::operator=(ContactAwareTransfer&&) noexcept = default;

Vertices ContactAwareTransfer::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices ContactAwareTransfer::transfer_many(const VerticesRef& references,
                                             Index shape_count) const {
  const Impl& d = *impl_;
  const Index n = d.source.rows();
  const Index n_r = d.neutral.rows();
  detail::validate_reference_stack(references, shape_count, n_r, "reference_V");
  if (shape_count == 0) return Vertices(0, 3);
  if (shape_count > detail::kShapesPerSolve) {
    return detail::transfer_in_chunks(references, shape_count, n_r, n,
                                      [this](const VerticesRef& chunk, Index count) {
                                        return transfer_many(chunk, count);
                                      });
  }

  RowMatrixXd targets = RowMatrixXd::Zero(d.system.row_count(), 3 * shape_count);
  std::vector<Eigen::MatrixXd> centroid_shift(static_cast<size_t>(shape_count));
  RowMatrixXd fixed(static_cast<Index>(d.anchors.size()), 3 * shape_count);
  for (Index k = 0; k < shape_count; ++k) {
    // Row-major like VerticesRef, so that no call below makes a converted copy of it.
    const Vertices r = references.middleRows(k * n_r, n_r);
    // The reference blendshape at the source's vertices (itself for the same topology).
    const Vertices rs = d.at_source(r);
    detail::fill_triangle_targets(d.real_inverse, d.neutral, d.target_F, r, d.triangle_map, k,
                                  targets, centroid_shift[static_cast<size_t>(k)]);
    for (size_t b = 0; b < d.bridged.size(); ++b) {
      if (!d.bridged_own[b]) continue;
      const Index f = d.bridged[b];
      targets.block(3 * f, 3 * k, 3, 3) =
          detail::deformation_gradient(d.bridged_inverse[b], rs, d.F.row(f)).transpose();
    }
    for (Index f = 0; f < d.virtual_F.rows(); ++f) {
      const Eigen::RowVector3i tri = d.virtual_F.row(f);
      targets.block(d.virtual_row + 3 * f, 3 * k, 3, 3) =
          detail::deformation_gradient(d.virtual_inverse[static_cast<size_t>(f)], rs, tri)
              .transpose();
    }
    for (size_t c = 0; c < d.contacts.size(); ++c) {
      const Eigen::Vector3d offset =
          (rs.row(d.contacts.vertex[c]) -
           point_on(rs, d.F, d.contacts.face[c], d.contacts.barycentric[c]))
              .transpose();
      targets.block(d.contact_row + static_cast<Index>(c), 3 * k, 1, 3) =
          (d.contact_map[c] * offset).transpose() / d.edge_length;
    }
    // Laplacian of s + w ⊙ (r − n) (at the source's vertices): L x = L s + L (w ⊙ (r − n)).
    const Vertices goal = d.rest + d.falloff.asDiagonal() * (rs - d.sampled_neutral);
    for (size_t j = 0; j < d.socket.size(); ++j) {
      const Index f = d.socket[j];
      targets.block(3 * f, 3 * k, 3, 3) =
          detail::deformation_gradient(d.socket_inverse[j], goal, d.F.row(f)).transpose();
    }
    const Index laplacian_count = d.system.row_count() - d.laplacian_row;
    d.laplacian_targets(goal, targets.block(d.laplacian_row, 3 * k, laplacian_count, 3));
    for (size_t a = 0; a < d.anchors.size(); ++a) {
      fixed.block(static_cast<Index>(a), 3 * k, 1, 3) = d.rest.row(d.anchors[a]);
    }
  }
  RowMatrixXd X = d.system.solve(targets, fixed);
  Vertices out(n * shape_count, 3);
  for (Index k = 0; k < shape_count; ++k) {
    auto block = X.middleCols(3 * k, 3);
    detail::shift_components(block, d.rest, d.F, centroid_shift[static_cast<size_t>(k)],
                             d.system.component(), d.system.component_count(),
                             &d.system.component_anchored());
    if (d.through) detail::to_source_in_place(*d.through, block);
    out.middleRows(k * n, n) = block;
  }
  return out;
}

Index ContactAwareTransfer::vertex_count() const { return impl_->source.rows(); }
Index ContactAwareTransfer::face_count() const { return impl_->F.rows(); }
const Vertices& ContactAwareTransfer::source_vertices() const { return impl_->source; }
const std::vector<std::vector<int>>& ContactAwareTransfer::openings() const {
  return impl_->openings;
}
const Faces& ContactAwareTransfer::virtual_faces() const { return impl_->virtual_F; }
const std::vector<int>& ContactAwareTransfer::bridged_faces() const { return impl_->bridged; }
const std::vector<std::vector<int>>& ContactAwareTransfer::closed_openings() const {
  return impl_->closed_openings;
}
const Contacts& ContactAwareTransfer::contacts() const { return impl_->contacts; }
const Correspondence* ContactAwareTransfer::correspondence() const { return impl_->through.get(); }
const std::vector<int>& ContactAwareTransfer::anchors() const { return impl_->anchors; }
const ContactAwareOptions& ContactAwareTransfer::options() const { return impl_->options; }
int ContactAwareTransfer::component_count() const { return impl_->system.component_count(); }
Index ContactAwareTransfer::system_size() const { return impl_->system.normal_matrix().rows(); }
Index ContactAwareTransfer::factor_nonzeros() const { return impl_->system.factor_nonzeros(); }

}  // namespace blendcore
