#include "blendcore/methods/contact_aware_transfer.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <cmath>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "blendcore/geometry/boundary_loops.hpp"
#include "blendcore/io/validation.hpp"
#include "methods/deformation_system.hpp"

namespace blendcore {

struct ContactAwareTransfer::Impl {
  Vertices source;
  Faces F;
  Vertices neutral;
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
        "same topology): expected " + shape_string(n, 3) + ", got " +
        shape_string(reference_neutral.rows(), reference_neutral.cols()));
  }
  if (reference_F.rows() != source_F.rows() || reference_F != source_F) {
    throw std::invalid_argument(
        "reference_F must equal source_F (ContactAwareTransfer needs the same topology)");
  }
  validate_weight(options.virtual_weight, "virtual_weight");
  validate_weight(options.contact_weight, "contact_weight");
  validate_weight(options.laplacian_weight, "laplacian_weight");
  validate_weight(options.min_virtual_quality, "min_virtual_quality");
  detail::validate_reference_stack(contact_shapes, contact_shape_count, n, "contact_shapes");

  auto impl = std::make_unique<Impl>(n);
  Impl& d = *impl;
  d.source = source_V;
  d.F = source_F;
  d.neutral = reference_neutral;
  d.options = options;
  d.edge_length = mean_edge_length(d.source, d.F);

  // Openings and their virtual triangles.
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
      if (detail::triangle_quality(d.source.row(f(0)), d.source.row(f(1)), d.source.row(f(2))) <
              options.min_virtual_quality ||
          detail::triangle_quality(d.neutral.row(f(0)), d.neutral.row(f(1)),
                                   d.neutral.row(f(2))) < options.min_virtual_quality) {
        continue;
      }
      kept.push_back(f);
    }
  }
  d.virtual_F.resize(static_cast<Index>(kept.size()), 3);
  for (size_t t = 0; t < kept.size(); ++t) d.virtual_F.row(static_cast<Index>(t)) = kept[t];

  // Contacts: per vertex the closest over all contact shapes.
  std::map<int, size_t> best;
  Contacts all;
  for (Index k = 0; k < contact_shape_count; ++k) {
    const Contacts c = find_contacts(d.neutral, d.F, contact_shapes.middleRows(k * n, n),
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
  for (const auto& [vertex, index] : best) {  // sorted by vertex
    d.contacts.vertex.push_back(all.vertex[index]);
    d.contacts.face.push_back(all.face[index]);
    d.contacts.barycentric.push_back(all.barycentric[index]);
    d.contacts.distance.push_back(all.distance[index]);
  }
  for (size_t c = 0; c < d.contacts.size(); ++c) {
    const int i = d.contacts.vertex[c];
    const Eigen::Vector3d on = (d.neutral.row(i) - point_on(d.neutral, d.F, d.contacts.face[c],
                                                            d.contacts.barycentric[c]))
                                   .transpose();
    const Eigen::Vector3d os = (d.source.row(i) - point_on(d.source, d.F, d.contacts.face[c],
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

  // The system: real triangles, virtual triangles, contact rows, Laplacian rows.
  d.real_inverse = rest_inverses(d.neutral, d.F);
  d.system.add_triangles(d.source, d.F, 1.0);
  // A zero weight drops a term entirely: its rows would leave unknowns (fourth vertices)
  // unconstrained or join components that nothing ties together.
  if (options.virtual_weight == 0.0) d.virtual_F.resize(0, 3);
  if (options.contact_weight == 0.0) d.contacts = Contacts{};
  if (options.contact_weight == 0.0) d.contact_map.clear();
  d.virtual_inverse = rest_inverses(d.neutral, d.virtual_F);
  d.virtual_row = d.system.add_triangles(d.source, d.virtual_F, options.virtual_weight);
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
  const Index m = d.F.rows();
  detail::validate_reference_stack(references, shape_count, n, "reference_V");
  if (shape_count == 0) return Vertices(0, 3);
  if (shape_count > detail::kShapesPerSolve) {
    return detail::transfer_in_chunks(references, shape_count, n, n,
                                      [this](const VerticesRef& chunk, Index count) {
                                        return transfer_many(chunk, count);
                                      });
  }

  RowMatrixXd targets = RowMatrixXd::Zero(d.system.row_count(), 3 * shape_count);
  std::vector<Eigen::MatrixXd> centroid_shift(static_cast<size_t>(shape_count));
  for (Index k = 0; k < shape_count; ++k) {
    // Row-major like VerticesRef, so that no call below makes a converted copy of it.
    const Vertices r = references.middleRows(k * n, n);
    Eigen::MatrixXd& shift = centroid_shift[static_cast<size_t>(k)];
    shift.resize(m, 3);
    for (Index f = 0; f < m; ++f) {
      const Eigen::RowVector3i tri = d.F.row(f);
      targets.block(3 * f, 3 * k, 3, 3) =
          detail::deformation_gradient(d.real_inverse[static_cast<size_t>(f)], r, tri)
              .transpose();
      shift.row(f) = ((r.row(tri(0)) + r.row(tri(1)) + r.row(tri(2))) -
                      (d.neutral.row(tri(0)) + d.neutral.row(tri(1)) + d.neutral.row(tri(2)))) /
                     3.0;
    }
    for (Index f = 0; f < d.virtual_F.rows(); ++f) {
      const Eigen::RowVector3i tri = d.virtual_F.row(f);
      targets.block(d.virtual_row + 3 * f, 3 * k, 3, 3) =
          detail::deformation_gradient(d.virtual_inverse[static_cast<size_t>(f)], r, tri)
              .transpose();
    }
    for (size_t c = 0; c < d.contacts.size(); ++c) {
      const Eigen::Vector3d offset =
          (r.row(d.contacts.vertex[c]) -
           point_on(r, d.F, d.contacts.face[c], d.contacts.barycentric[c]))
              .transpose();
      targets.block(d.contact_row + static_cast<Index>(c), 3 * k, 1, 3) =
          (d.contact_map[c] * offset).transpose() / d.edge_length;
    }
    // Laplacian of s + (r − n): the rows ask L x = L s + L (r − n).
    const Vertices goal = d.source + (r - d.neutral);
    const Index laplacian_count = d.system.row_count() - d.laplacian_row;
    d.laplacian_targets(goal, targets.block(d.laplacian_row, 3 * k, laplacian_count, 3));
  }
  RowMatrixXd X = d.system.solve(targets);
  Vertices out(n * shape_count, 3);
  for (Index k = 0; k < shape_count; ++k) {
    auto block = X.middleCols(3 * k, 3);
    detail::shift_components(block, d.source, d.F, centroid_shift[static_cast<size_t>(k)],
                             d.system.component(), d.system.component_count());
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
const ContactAwareOptions& ContactAwareTransfer::options() const { return impl_->options; }
int ContactAwareTransfer::component_count() const { return impl_->system.component_count(); }
Index ContactAwareTransfer::system_size() const { return impl_->system.normal_matrix().rows(); }
Index ContactAwareTransfer::factor_nonzeros() const { return impl_->system.factor_nonzeros(); }

}  // namespace blendcore
