#include "blendcore/methods/contact_aware_transfer.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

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
  /// Source triangle -> reference triangle (-1: not covered, Q = I).
  std::vector<int> triangle_map;
  /// Per source vertex: 1 covered ... 0 far from the covered region.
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
    return through ? through->sample(reference_data) : reference_data;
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
Contacts carry_contacts(const Contacts& on_reference, const Correspondence& correspondence,
                        const Vertices& reference_neutral, const Vertices& source, const Faces& F,
                        double edge_length) {
  const Vertices& fitted = correspondence.fitted_reference();
  const Faces& RF = correspondence.reference_faces();
  const Vertices points = correspondence.sample(reference_neutral);  // source vertices on the reference
  const double reference_edge = mean_edge_length(reference_neutral, RF);
  const TriangleTree tree(source, F);
  const std::vector<std::uint8_t>& covered = correspondence.covered();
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
    const int face = at_point.face;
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
  if (correspondence != nullptr) {
    detail::CorrespondenceMapping mapping =
        detail::map_through(*correspondence, source_V, source_F, reference_neutral, options.falloff_band);
    d.through = std::make_shared<const Correspondence>(*correspondence);
    d.rest = std::move(mapping.source_in_reference);
    d.triangle_map = std::move(mapping.triangle_map);
    d.falloff = std::move(mapping.falloff);
    d.anchors = std::move(mapping.anchors);
    d.sampled_neutral = d.through->sample(d.neutral);
  } else {
    d.rest = d.source;
    d.triangle_map.resize(static_cast<size_t>(source_F.rows()));
    std::iota(d.triangle_map.begin(), d.triangle_map.end(), 0);
    d.falloff = Eigen::VectorXd::Ones(n);
    d.sampled_neutral = d.neutral;
  }
  d.edge_length = mean_edge_length(d.rest, d.F);

  // Openings (the source's own loops) and their virtual triangles.
  d.openings = options.openings ? *options.openings : find_openings(d.source, d.F);
  std::vector<Eigen::RowVector3i> kept;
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
    const Faces spanned = span_opening(d.source, loop);
    for (Index t = 0; t < spanned.rows(); ++t) {
      const auto f = spanned.row(t);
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
    d.contacts = carry_contacts(d.contacts, *d.through, d.neutral, d.source, d.F,
                                mean_edge_length(d.source, d.F));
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
  d.real_inverse = rest_inverses(d.neutral, d.reference_F);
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
    detail::fill_triangle_targets(d.real_inverse, d.neutral, d.reference_F, r, d.triangle_map, k,
                                  targets, centroid_shift[static_cast<size_t>(k)]);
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
const Contacts& ContactAwareTransfer::contacts() const { return impl_->contacts; }
const Correspondence* ContactAwareTransfer::correspondence() const { return impl_->through.get(); }
const std::vector<int>& ContactAwareTransfer::anchors() const { return impl_->anchors; }
const ContactAwareOptions& ContactAwareTransfer::options() const { return impl_->options; }
int ContactAwareTransfer::component_count() const { return impl_->system.component_count(); }
Index ContactAwareTransfer::system_size() const { return impl_->system.normal_matrix().rows(); }
Index ContactAwareTransfer::factor_nonzeros() const { return impl_->system.factor_nonzeros(); }

}  // namespace blendcore
