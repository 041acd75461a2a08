#include "blendcore/methods/deformation_transfer.hpp"

#include <Eigen/LU>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

#include "blendcore/geometry/contact_detection.hpp"

#include "blendcore/io/validation.hpp"
#include "methods/correspondence_mapping.hpp"
#include "methods/deformation_system.hpp"

namespace blendcore {

struct DeformationTransfer::Impl {
  Vertices source;
  /// The positions the system is built on: the source, or the source in the reference frame.
  Vertices rest;
  Faces source_F;
  Vertices neutral;
  Faces reference_F;
  std::vector<int> correspondence;
  /// V⁻¹ of every reference triangle on the neutral (their Eq. 3's rest frame).
  std::vector<Eigen::Matrix3d> reference_inverse;
  std::shared_ptr<const Correspondence> through;  // null: same topology or a triangle map
  std::vector<int> anchors;
  detail::DeformationSystem system;

  explicit Impl(Index n) : system(n) {}

  void set_reference(const VerticesRef& reference_neutral, const FacesRef& reference_F_) {
    neutral = reference_neutral;
    reference_F = reference_F_;
    reference_inverse.resize(static_cast<size_t>(reference_F.rows()));
    for (Index f = 0; f < reference_F.rows(); ++f) {
      reference_inverse[static_cast<size_t>(f)] =
          detail::triangle_frame(neutral.row(reference_F(f, 0)), neutral.row(reference_F(f, 1)),
                                 neutral.row(reference_F(f, 2)))
              .inverse();
    }
  }
};

DeformationTransfer::DeformationTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                                         const VerticesRef& reference_neutral,
                                         const FacesRef& reference_F,
                                         const std::vector<int>& triangle_correspondence) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_mesh(reference_neutral, reference_F, "reference_neutral", "reference_F");
  const Index m = source_F.rows();
  const Index m_r = reference_F.rows();
  std::vector<int> correspondence = triangle_correspondence;
  if (correspondence.empty()) {
    if (m != m_r) {
      std::ostringstream out;
      out << "reference_F must have the source's " << m
          << " triangles when no triangle_correspondence is given, got " << m_r
          << " (pass triangle_correspondence for different triangulations)";
      throw std::invalid_argument(out.str());
    }
    correspondence.resize(static_cast<size_t>(m));
    for (Index j = 0; j < m; ++j) correspondence[static_cast<size_t>(j)] = static_cast<int>(j);
  } else {
    if (static_cast<Index>(correspondence.size()) != m) {
      std::ostringstream out;
      out << "triangle_correspondence must have one entry per source triangle (" << m
          << "), got " << correspondence.size();
      throw std::invalid_argument(out.str());
    }
    for (size_t j = 0; j < correspondence.size(); ++j) {
      if (correspondence[j] < 0 || correspondence[j] >= m_r) {
        std::ostringstream out;
        out << "triangle_correspondence has reference triangle " << correspondence[j]
            << " at source triangle " << j << ", which is out of range [0, " << m_r << ")";
        throw std::invalid_argument(out.str());
      }
    }
  }

  auto impl = std::make_unique<Impl>(source_V.rows());
  impl->source = source_V;
  impl->rest = source_V;
  impl->source_F = source_F;
  impl->set_reference(reference_neutral, reference_F);
  impl->correspondence = std::move(correspondence);
  impl->system.add_triangles(impl->rest, impl->source_F, 1.0);
  impl->system.finalize();
  impl_ = std::move(impl);
}

DeformationTransfer::DeformationTransfer(const VerticesRef& source_V, const FacesRef& source_F,
                                         const VerticesRef& reference_neutral,
                                         const FacesRef& reference_F,
                                         const Correspondence& correspondence,
                                         double falloff_band) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_mesh(reference_neutral, reference_F, "reference_neutral", "reference_F");
  if (!std::isfinite(falloff_band) || falloff_band < 0.0) {
    throw std::invalid_argument("falloff_band must be finite and >= 0 (0: the default), got " +
                                std::to_string(falloff_band));
  }
  detail::validate_correspondence(correspondence, source_V.rows(), reference_neutral, reference_F);
  detail::CorrespondenceMapping mapping =
      detail::map_through(correspondence, source_V, source_F, reference_neutral, falloff_band);
  auto impl = std::make_unique<Impl>(source_V.rows());
  impl->source = source_V;
  impl->rest = std::move(mapping.source_in_reference);
  impl->source_F = source_F;
  impl->set_reference(reference_neutral, reference_F);
  impl->correspondence = std::move(mapping.triangle_map);
  impl->through = std::make_shared<const Correspondence>(correspondence);
  impl->anchors = std::move(mapping.anchors);
  impl->system.add_triangles(impl->rest, impl->source_F, 1.0);
  impl->system.fix_vertices(impl->anchors);
  impl->system.finalize();
  impl_ = std::move(impl);
}

DeformationTransfer::~DeformationTransfer() = default;
DeformationTransfer::DeformationTransfer(DeformationTransfer&&) noexcept = default;
DeformationTransfer& DeformationTransfer::operator=(DeformationTransfer&&) noexcept = default;

Vertices DeformationTransfer::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices DeformationTransfer::transfer_many(const VerticesRef& references,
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

  // Targets: row 3j + b, column 3k + a holds Q_c(j)(a, b) of blendshape k (Q = I where the
  // reference does not cover triangle j); anchors are held at their rest position.
  RowMatrixXd targets(d.system.row_count(), 3 * shape_count);
  RowMatrixXd fixed(static_cast<Index>(d.anchors.size()), 3 * shape_count);
  std::vector<Eigen::MatrixXd> centroid_shift(static_cast<size_t>(shape_count));
  for (Index k = 0; k < shape_count; ++k) {
    detail::fill_triangle_targets(d.reference_inverse, d.neutral, d.reference_F,
                                  references.middleRows(k * n_r, n_r), d.correspondence, k,
                                  targets, centroid_shift[static_cast<size_t>(k)]);
    for (size_t a = 0; a < d.anchors.size(); ++a) {
      fixed.block(static_cast<Index>(a), 3 * k, 1, 3) = d.rest.row(d.anchors[a]);
    }
  }
  RowMatrixXd X = d.system.solve(targets, fixed);
  Vertices out(n * shape_count, 3);
  for (Index k = 0; k < shape_count; ++k) {
    auto block = X.middleCols(3 * k, 3);
    detail::shift_components(block, d.rest, d.source_F, centroid_shift[static_cast<size_t>(k)],
                             d.system.component(), d.system.component_count(),
                             &d.system.component_anchored());
    if (d.through) detail::to_source_in_place(*d.through, block);
    out.middleRows(k * n, n) = block;
  }
  return out;
}

Index DeformationTransfer::vertex_count() const { return impl_->source.rows(); }
Index DeformationTransfer::face_count() const { return impl_->source_F.rows(); }
Index DeformationTransfer::reference_vertex_count() const { return impl_->neutral.rows(); }
const Vertices& DeformationTransfer::source_vertices() const { return impl_->source; }
const std::vector<int>& DeformationTransfer::triangle_correspondence() const {
  return impl_->correspondence;
}
const Correspondence* DeformationTransfer::correspondence() const { return impl_->through.get(); }
const std::vector<int>& DeformationTransfer::anchors() const { return impl_->anchors; }
int DeformationTransfer::component_count() const { return impl_->system.component_count(); }
Index DeformationTransfer::system_size() const { return impl_->system.normal_matrix().rows(); }
Index DeformationTransfer::factor_nonzeros() const { return impl_->system.factor_nonzeros(); }

}  // namespace blendcore
