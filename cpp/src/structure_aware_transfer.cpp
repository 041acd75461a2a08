#include "blendcore/structure_aware_transfer.hpp"

#include <sstream>
#include <stdexcept>

#include "blendcore/cdf_table.hpp"
#include "blendcore/cholesky_solver.hpp"
#include "blendcore/validation.hpp"

namespace blendcore {

struct StructureAwareTransfer::Impl {
  Vertices source;
  Index face_count = 0;
  double lam = 1.0;
  GradientWeighting weighting = GradientWeighting::uniform;
  /// P of Eq. 4 for every source vertex and axis, as mid-ranks: the source's half of the
  /// lookup table.
  Vertices source_ranks;
  /// λ K s, the constant part of Eq. 6's right-hand side.
  Vertices lam_K_source;
  SparseMatrix system;  // I + λK
  std::unique_ptr<CholeskySolver> factor;

  /// Eq. 4 (or the relative form) for one blendshape, written into `out` (n by 3 block).
  template <typename Out>
  void intermediate(const CdfTable& reference, const CdfTable* neutral, Out&& out) const {
    const Index n = source.rows();
    for (Index i = 0; i < n; ++i) {
      for (int axis = 0; axis < 3; ++axis) {
        const double r = source_ranks(i, axis);
        double f = reference.quantile_of_rank(axis, r, n);
        if (neutral != nullptr) f += source(i, axis) - neutral->quantile_of_rank(axis, r, n);
        out(i, axis) = f + lam_K_source(i, axis);
      }
    }
  }

  /// All blendshapes of a validated stack in one multi-column solve; neutral may be null.
  Vertices transfer_stacked(const VerticesRef& references, Index shape_count,
                            const CdfTable* neutral) const {
    const Index n = source.rows();
    if (shape_count == 0) return Vertices(0, 3);
    const Index n_r = references.rows() / shape_count;
    Eigen::MatrixXd rhs(n, 3 * shape_count);
    for (Index k = 0; k < shape_count; ++k) {
      const CdfTable reference(references.middleRows(k * n_r, n_r));
      intermediate(reference, neutral, rhs.middleCols(3 * k, 3));
    }
    const Eigen::MatrixXd x = solve(rhs);
    Vertices out(n * shape_count, 3);
    for (Index k = 0; k < shape_count; ++k) out.middleRows(k * n, n) = x.middleCols(3 * k, 3);
    return out;
  }

  /// Solves (I + λK) X = B for an n by c right-hand side (columns independent).
  Eigen::MatrixXd solve(const Eigen::MatrixXd& rhs) const { return factor->solve(rhs); }
};

namespace {

// A stack of shape_count blendshapes; each is checked on its own so that a bad one is
// named by its index ("references[7] has a non-finite coordinate ...").
void validate_reference_block(const VerticesRef& references, Index shape_count,
                              const char* name) {
  if (references.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have 3 columns (x, y, z), got shape " +
                                shape_string(references.rows(), references.cols()));
  }
  if (shape_count == 0 && references.rows() == 0) return;  // an empty batch
  if (shape_count < 1 || references.rows() < shape_count ||
      references.rows() % shape_count != 0) {
    std::ostringstream out;
    out << name << " must stack shape_count = " << shape_count
        << " blendshapes of equal vertex count (>= 1), got " << references.rows() << " rows";
    throw std::invalid_argument(out.str());
  }
  const Index n_r = references.rows() / shape_count;
  for (Index k = 0; k < shape_count; ++k) {
    const std::string item = std::string(name) + "[" + std::to_string(k) + "]";
    validate_vertices(references.middleRows(k * n_r, n_r), item.c_str());
  }
}

void validate_neutral(const VerticesRef& reference_neutral, Index reference_rows) {
  validate_vertices(reference_neutral, "reference_neutral");
  if (reference_neutral.rows() != reference_rows) {
    std::ostringstream out;
    out << "reference_neutral must have the reference's vertex count " << reference_rows
        << ", got " << reference_neutral.rows();
    throw std::invalid_argument(out.str());
  }
}

}  // namespace

StructureAwareTransfer::StructureAwareTransfer(const VerticesRef& V, const FacesRef& F,
                                               double lam, GradientWeighting weighting) {
  validate_mesh(V, F, "V", "F");
  validate_lambda(lam, "lam");
  auto impl = std::make_unique<Impl>();
  impl->source = V;
  impl->face_count = F.rows();
  impl->lam = lam;
  impl->weighting = weighting;
  impl->source_ranks = CdfTable(V).mid_ranks();

  const Index n = V.rows();
  const SparseMatrix K = gradient_energy(V, F, weighting);
  SparseMatrix identity(n, n);
  identity.setIdentity();
  impl->system = identity + lam * K;
  impl->lam_K_source = lam * (K * impl->source);

  impl->factor = std::make_unique<CholeskySolver>(impl->system);
  impl_ = std::move(impl);
}

StructureAwareTransfer::~StructureAwareTransfer() = default;
StructureAwareTransfer::StructureAwareTransfer(StructureAwareTransfer&&) noexcept = default;
StructureAwareTransfer& StructureAwareTransfer::operator=(StructureAwareTransfer&&) noexcept =
    default;

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V) const {
  validate_vertices(reference_V, "reference_V");
  return impl_->transfer_stacked(reference_V, 1, nullptr);
}

Vertices StructureAwareTransfer::transfer(const VerticesRef& reference_V,
                                          const VerticesRef& reference_neutral) const {
  validate_vertices(reference_V, "reference_V");
  validate_neutral(reference_neutral, reference_V.rows());
  const CdfTable neutral(reference_neutral);
  return impl_->transfer_stacked(reference_V, 1, &neutral);
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references,
                                               Index shape_count) const {
  validate_reference_block(references, shape_count, "references");
  return impl_->transfer_stacked(references, shape_count, nullptr);
}

Vertices StructureAwareTransfer::transfer_many(const VerticesRef& references, Index shape_count,
                                               const VerticesRef& reference_neutral) const {
  validate_reference_block(references, shape_count, "references");
  validate_neutral(reference_neutral, shape_count > 0 ? references.rows() / shape_count
                                                     : reference_neutral.rows());
  const CdfTable neutral(reference_neutral);
  return impl_->transfer_stacked(references, shape_count, &neutral);
}

std::vector<Vertices> StructureAwareTransfer::transfer_many(
    const std::vector<Eigen::MatrixXd>& references) const {
  if (references.empty()) return {};
  const Index n_r = references.front().rows();
  RowMatrixXd stacked(n_r * static_cast<Index>(references.size()), 3);
  for (size_t k = 0; k < references.size(); ++k) {
    const Eigen::MatrixXd& r = references[k];
    if (r.rows() != n_r || r.cols() != 3) {
      throw std::invalid_argument("references[" + std::to_string(k) + "] must have shape " +
                                  shape_string(n_r, 3) + " like references[0], got " +
                                  shape_string(r.rows(), r.cols()));
    }
    stacked.middleRows(static_cast<Index>(k) * n_r, n_r) = r;
  }
  const Vertices out = transfer_many(stacked, static_cast<Index>(references.size()));
  const Index n = impl_->source.rows();
  std::vector<Vertices> result(references.size());
  for (size_t k = 0; k < references.size(); ++k) {
    result[k] = out.middleRows(static_cast<Index>(k) * n, n);
  }
  return result;
}

Vertices StructureAwareTransfer::maintain_gradients(const VerticesRef& f) const {
  validate_vertices(f, "f");
  if (f.rows() != impl_->source.rows()) {
    throw std::invalid_argument("f must have the source's shape " +
                                shape_string(impl_->source.rows(), 3) + ", got " +
                                shape_string(f.rows(), f.cols()));
  }
  const Eigen::MatrixXd rhs = f + impl_->lam_K_source;
  return impl_->solve(rhs);
}

Index StructureAwareTransfer::vertex_count() const { return impl_->source.rows(); }
Index StructureAwareTransfer::face_count() const { return impl_->face_count; }
double StructureAwareTransfer::lam() const { return impl_->lam; }
GradientWeighting StructureAwareTransfer::weighting() const { return impl_->weighting; }
const Vertices& StructureAwareTransfer::source_vertices() const { return impl_->source; }
const SparseMatrix& StructureAwareTransfer::system_matrix() const { return impl_->system; }
Index StructureAwareTransfer::factor_nonzeros() const {
  return impl_->factor->factor_nonzeros();
}

}  // namespace blendcore
