#include "blendcore/methods/example_based_cloning.hpp"

#include <Eigen/QR>

#include <sstream>
#include <stdexcept>

#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {

struct ExampleBasedCloning::Impl {
  Vertices source;
  Index face_count = 0;
  Vertices reference_neutral;
  Index key_count = 0;
  /// Reference key displacements K_j − n, one column each, flattened row-major (3n_r by k).
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr;
  /// Source key displacements S_j − s, one column each (3n by k).
  Eigen::MatrixXd source_displacements;

  /// α for the validated stack (k by shape_count).
  Eigen::MatrixXd solve_weights(const VerticesRef& references, Index shape_count) const {
    const Index n_r = reference_neutral.rows();
    Eigen::MatrixXd rhs(3 * n_r, shape_count);
    for (Index c = 0; c < shape_count; ++c) {
      for (Index i = 0; i < n_r; ++i) {
        for (int a = 0; a < 3; ++a) {
          rhs(3 * i + a, c) = references(c * n_r + i, a) - reference_neutral(i, a);
        }
      }
    }
    return qr.solve(rhs);
  }
};

namespace {

/// Checks a stack of `count` shapes of `rows` vertices each; names `name`.
void validate_stack(const VerticesRef& stack, Index count, Index rows, const char* name,
                    const char* per_shape) {
  if (stack.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have 3 columns (x, y, z), got shape " +
                                shape_string(stack.rows(), stack.cols()));
  }
  if (stack.rows() != count * rows) {
    std::ostringstream out;
    out << name << " must stack " << count << " shapes of " << per_shape << " " << rows
        << " vertices (" << count * rows << " rows), got " << stack.rows() << " rows";
    throw std::invalid_argument(out.str());
  }
  if (stack.rows() > 0) validate_vertices(stack, name);
}

Eigen::MatrixXd displacement_columns(const VerticesRef& stack, const Vertices& neutral,
                                     Index count) {
  const Index n = neutral.rows();
  Eigen::MatrixXd D(3 * n, count);
  for (Index j = 0; j < count; ++j) {
    for (Index i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) D(3 * i + a, j) = stack(j * n + i, a) - neutral(i, a);
    }
  }
  return D;
}

}  // namespace

ExampleBasedCloning::ExampleBasedCloning(const VerticesRef& source_neutral,
                                         const FacesRef& source_F,
                                         const VerticesRef& source_keys,
                                         const VerticesRef& reference_neutral,
                                         const VerticesRef& reference_keys, Index key_count) {
  validate_mesh(source_neutral, source_F, "source_neutral", "source_F");
  validate_vertices(reference_neutral, "reference_neutral");
  if (key_count < 1) {
    std::ostringstream out;
    out << "source_keys must hold at least one key shape, got " << key_count;
    throw std::invalid_argument(out.str());
  }
  validate_stack(source_keys, key_count, source_neutral.rows(), "source_keys",
                 "source_neutral's");
  validate_stack(reference_keys, key_count, reference_neutral.rows(), "reference_keys",
                 "reference_neutral's");
  if (3 * reference_neutral.rows() < key_count) {
    std::ostringstream out;
    out << "reference_keys: " << key_count << " keys cannot be independent in "
        << 3 * reference_neutral.rows() << " coordinates";
    throw std::invalid_argument(out.str());
  }

  auto impl = std::make_unique<Impl>();
  impl->source = source_neutral;
  impl->face_count = source_F.rows();
  impl->reference_neutral = reference_neutral;
  impl->key_count = key_count;
  const Eigen::MatrixXd D = displacement_columns(reference_keys, impl->reference_neutral, key_count);
  impl->qr.setThreshold(1e-10);
  impl->qr.compute(D);
  if (impl->qr.rank() < key_count) {
    std::ostringstream out;
    out << "reference_keys: the key displacements (key − reference_neutral) are linearly "
           "dependent (rank "
        << impl->qr.rank() << " < " << key_count
        << " keys): a key equals the neutral or combines others, so its weight is undetermined";
    throw std::invalid_argument(out.str());
  }
  impl->source_displacements = displacement_columns(source_keys, impl->source, key_count);
  impl_ = std::move(impl);
}

ExampleBasedCloning::~ExampleBasedCloning() = default;
ExampleBasedCloning::ExampleBasedCloning(ExampleBasedCloning&&) noexcept = default;
ExampleBasedCloning& ExampleBasedCloning::operator=(ExampleBasedCloning&&) noexcept = default;

Eigen::MatrixXd ExampleBasedCloning::weights(const VerticesRef& references,
                                             Index shape_count) const {
  if (shape_count < 0) throw std::invalid_argument("shape_count must be >= 0");
  validate_stack(references, shape_count, impl_->reference_neutral.rows(), "reference_V",
                 "the reference's");
  if (shape_count == 0) return Eigen::MatrixXd(impl_->key_count, 0);
  return impl_->solve_weights(references, shape_count);
}

Vertices ExampleBasedCloning::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices ExampleBasedCloning::transfer_many(const VerticesRef& references,
                                            Index shape_count) const {
  const Eigen::MatrixXd alpha = weights(references, shape_count);
  const Index n = impl_->source.rows();
  const Eigen::MatrixXd displacement = impl_->source_displacements * alpha;  // 3n by count
  Vertices out(n * shape_count, 3);
  for (Index c = 0; c < shape_count; ++c) {
    for (Index i = 0; i < n; ++i) {
      for (int a = 0; a < 3; ++a) {
        out(c * n + i, a) = impl_->source(i, a) + displacement(3 * i + a, c);
      }
    }
  }
  if (!out.allFinite()) throw NumericalError("ExampleBasedCloning: non-finite result");
  return out;
}

std::vector<Vertices> ExampleBasedCloning::transfer_many(
    const std::vector<Eigen::MatrixXd>& references) const {
  validate_shape_list(references, impl_->reference_neutral.rows(), "references");
  std::vector<Vertices> result;
  result.reserve(references.size());
  for (const Eigen::MatrixXd& r : references) result.push_back(transfer(r));
  return result;
}

Index ExampleBasedCloning::vertex_count() const { return impl_->source.rows(); }
Index ExampleBasedCloning::face_count() const { return impl_->face_count; }
Index ExampleBasedCloning::reference_vertex_count() const {
  return impl_->reference_neutral.rows();
}
Index ExampleBasedCloning::key_count() const { return impl_->key_count; }
const Vertices& ExampleBasedCloning::source_vertices() const { return impl_->source; }

}  // namespace blendcore
