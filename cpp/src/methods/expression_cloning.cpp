#include "blendcore/methods/expression_cloning.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "blendcore/geometry/closest_point.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {

using TransformRows = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;

struct ExpressionCloning::Impl {
  Vertices source;
  Index face_count = 0;
  Vertices reference_neutral;
  Index landmark_count = 0;
  int adjustment_rings = 0;
  double projection_min_cosine = 0.0;
  std::unique_ptr<RbfWarp> warp;
  Vertices warped;
  Eigen::VectorXi faces;       // reference triangle per source vertex
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> corners;  // its reference vertices
  Vertices barycentric;        // n by 3
  Eigen::VectorXd distances;   // n
  TransformRows transforms;    // n by 9, M_i row-major
  Eigen::VectorXd scales;      // n

  /// o = s + M (Σ β (r − n)) for one blendshape, written into `out` (n by 3 block).
  template <typename In, typename Out>
  void gather(const In& reference, Out&& out) const {
    const Index n = source.rows();
    for (Index i = 0; i < n; ++i) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      for (int c = 0; c < 3; ++c) {
        const Index j = corners(i, c);
        d += barycentric(i, c) * (reference.row(j) - reference_neutral.row(j)).transpose();
      }
      const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> M(
          transforms.row(i).data());
      out.row(i) = source.row(i) + (M * d).transpose();
    }
  }
};

namespace {

void validate_landmarks(const std::vector<Index>& landmarks, Index vertex_count,
                        const char* name) {
  std::unordered_map<Index, size_t> seen;
  for (size_t j = 0; j < landmarks.size(); ++j) {
    const Index v = landmarks[j];
    if (v < 0 || v >= vertex_count) {
      std::ostringstream out;
      out << name << "[" << j << "] = " << v << " is out of range [0, " << vertex_count << ")";
      throw std::invalid_argument(out.str());
    }
    const auto [it, inserted] = seen.emplace(v, j);
    if (!inserted) {
      std::ostringstream out;
      out << name << " has vertex " << v << " twice (at " << it->second << " and " << j
          << "): every landmark must be a distinct vertex";
      throw std::invalid_argument(out.str());
    }
  }
}

/// Area-weighted vertex normals (unit; zero where a vertex has no faces).
Vertices vertex_normals(const Vertices& V, const FacesRef& F) {
  Vertices N = Vertices::Zero(V.rows(), 3);
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::RowVector3d a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Eigen::RowVector3d doubled_area_normal = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += doubled_area_normal;
  }
  for (Index i = 0; i < N.rows(); ++i) {
    const double length = N.row(i).norm();
    if (length > 0.0) N.row(i) /= length;
  }
  return N;
}

double triangle_area(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                     const Eigen::Vector3d& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

/// The rotation R minimizing Σ ‖R a_k − b_k‖² for H = Σ a_k b_kᵀ (Kabsch, det R = +1).
Eigen::Matrix3d kabsch(const Eigen::Matrix3d& H) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d V = svd.matrixV();
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (V * U.transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return V * D * U.transpose();
}

}  // namespace

ExpressionCloning::ExpressionCloning(const VerticesRef& source_V, const FacesRef& source_F,
                                     const VerticesRef& reference_neutral,
                                     const FacesRef& reference_F,
                                     const std::vector<Index>& source_landmarks,
                                     const std::vector<Index>& reference_landmarks,
                                     RbfKernel kernel, int adjustment_rings,
                                     double projection_min_cosine) {
  validate_mesh(source_V, source_F, "source_V", "source_F");
  validate_mesh(reference_neutral, reference_F, "reference_neutral", "reference_F");
  if (source_landmarks.size() != reference_landmarks.size()) {
    std::ostringstream out;
    out << "source_landmarks and reference_landmarks must have the same length, got "
        << source_landmarks.size() << " and " << reference_landmarks.size();
    throw std::invalid_argument(out.str());
  }
  if (source_landmarks.size() < 4) {
    std::ostringstream out;
    out << "source_landmarks must hold at least 4 landmarks (the RBF warp's affine part has 4 "
           "unknowns per axis), got "
        << source_landmarks.size();
    throw std::invalid_argument(out.str());
  }
  validate_landmarks(source_landmarks, source_V.rows(), "source_landmarks");
  validate_landmarks(reference_landmarks, reference_neutral.rows(), "reference_landmarks");
  if (!(projection_min_cosine >= -1.0 && projection_min_cosine <= 1.0)) {
    throw std::invalid_argument("projection_min_cosine must be in [-1, 1], got " +
                                std::to_string(projection_min_cosine));
  }
  if (adjustment_rings < 0 || adjustment_rings > 64) {
    throw std::invalid_argument("adjustment_rings must be in [0, 64], got " +
                                std::to_string(adjustment_rings));
  }

  auto impl = std::make_unique<Impl>();
  impl->source = source_V;
  impl->face_count = source_F.rows();
  impl->reference_neutral = reference_neutral;
  const Index L = static_cast<Index>(source_landmarks.size());
  impl->landmark_count = L;
  impl->adjustment_rings = adjustment_rings;
  impl->projection_min_cosine = projection_min_cosine;
  const Vertices& s = impl->source;
  const Vertices& ref = impl->reference_neutral;
  const Index n = s.rows();

  // 1. The warp: reference landmarks → source landmarks.
  Vertices centers(L, 3), targets(L, 3);
  for (Index j = 0; j < L; ++j) {
    centers.row(j) = ref.row(reference_landmarks[static_cast<size_t>(j)]);
    targets.row(j) = s.row(source_landmarks[static_cast<size_t>(j)]);
  }
  try {
    impl->warp = std::make_unique<RbfWarp>(centers, targets, kernel);
  } catch (const std::invalid_argument& e) {
    // The warp's domain is the reference landmarks: name the caller's argument.
    std::string message = e.what();
    if (message.rfind("centers", 0) == 0) message = message.substr(7);
    throw std::invalid_argument("reference_landmarks (their positions on reference_neutral)" +
                                message);
  }
  impl->warped = impl->warp->apply(ref);

  // 2. Dense correspondence: project every source vertex onto the warped reference.
  const TriangleTree tree(impl->warped, reference_F);
  const Vertices source_normals = vertex_normals(s, source_F);
  std::vector<SurfacePoint> projections(static_cast<size_t>(n));
  for (Index i = 0; i < n; ++i) {
    // Only triangles facing the source vertex's way: keeps the upper lip on the upper lip.
    projections[static_cast<size_t>(i)] = tree.closest_point(
        s.row(i).transpose(), source_normals.row(i).transpose(), projection_min_cosine);
  }
  impl->faces.resize(n);
  impl->corners.resize(n, 3);
  impl->barycentric.resize(n, 3);
  impl->distances.resize(n);
  Vertices image(n, 3);         // the corresponding points on the (unwarped) reference neutral
  Vertices image_normal(n, 3);  // and the reference's interpolated normal there
  const Vertices reference_normals = vertex_normals(ref, reference_F);
  for (Index i = 0; i < n; ++i) {
    const SurfacePoint& p = projections[static_cast<size_t>(i)];
    impl->faces(i) = static_cast<int>(p.face);
    impl->barycentric.row(i) = p.barycentric.transpose();
    impl->distances(i) = std::sqrt(p.squared_distance);
    Eigen::RowVector3d x = Eigen::RowVector3d::Zero(), normal = Eigen::RowVector3d::Zero();
    for (int c = 0; c < 3; ++c) {
      const int j = reference_F(p.face, c);
      impl->corners(i, c) = j;
      x += p.barycentric(c) * ref.row(j);
      normal += p.barycentric(c) * reference_normals.row(j);
    }
    image.row(i) = x;
    const double length = normal.norm();
    image_normal.row(i) = length > 0.0 ? Eigen::RowVector3d(normal / length) : normal;
  }

  // 3. Motion-vector adjustment: per-vertex rotation (Procrustes on matched one-rings and
  // normals) and scale (area ratio of the matched one-rings).
  std::vector<Eigen::Matrix3d> H(static_cast<size_t>(n), Eigen::Matrix3d::Zero());
  std::vector<double> edge_weight(static_cast<size_t>(n), 0.0);
  Eigen::VectorXd source_area = Eigen::VectorXd::Zero(n), image_area = Eigen::VectorXd::Zero(n);
  double total_source_area = 0.0, total_image_area = 0.0;
  for (Index f = 0; f < source_F.rows(); ++f) {
    const double a_s = triangle_area(s.row(source_F(f, 0)), s.row(source_F(f, 1)),
                                     s.row(source_F(f, 2)));
    const double a_r = triangle_area(image.row(source_F(f, 0)), image.row(source_F(f, 1)),
                                     image.row(source_F(f, 2)));
    total_source_area += a_s;
    total_image_area += a_r;
    for (int c = 0; c < 3; ++c) {
      const int i = source_F(f, c);
      source_area(i) += a_s;
      image_area(i) += a_r;
      // Each one-ring edge is met twice in a closed fan, once on a border: weight 1/2.
      for (int other = 1; other <= 2; ++other) {
        const int k = source_F(f, (c + other) % 3);
        const Eigen::Vector3d a = (image.row(k) - image.row(i)).transpose();
        const Eigen::Vector3d b = (s.row(k) - s.row(i)).transpose();
        H[static_cast<size_t>(i)] += 0.5 * a * b.transpose();
        edge_weight[static_cast<size_t>(i)] += 0.5 * a.norm() * b.norm();
      }
    }
  }
  const double global_scale =
      total_image_area > 0.0 ? std::sqrt(total_source_area / total_image_area) : 1.0;

  // The rotation of the warp's affine part (polar decomposition).
  const Eigen::Matrix3d affine = impl->warp->affine_matrix();
  const Eigen::Matrix3d warp_rotation = kabsch(affine.transpose());

  std::vector<int> vertex_degree(static_cast<size_t>(n), 0);
  for (Index f = 0; f < source_F.rows(); ++f)
    for (int c = 0; c < 3; ++c) ++vertex_degree[static_cast<size_t>(source_F(f, c))];
  for (Index i = 0; i < n; ++i) {
    const size_t u = static_cast<size_t>(i);
    double weight = edge_weight[u] / std::max(vertex_degree[u], 1);
    if (!(weight > 0.0)) weight = 1.0;
    H[u] += weight * image_normal.row(i).transpose() * source_normals.row(i);
    H[u] += 1e-3 * weight * warp_rotation.transpose();
  }

  // Widen the patches: each pass replaces the Procrustes sums and the areas of a vertex by
  // their mean over its closed one-ring, so after `adjustment_rings` passes they gather a
  // (weighted) k-ring. Sums of pairs stay sums of pairs, so this is still one Procrustes
  // problem and one area ratio per vertex, over a patch large enough to average out the
  // projection's noise.
  if (adjustment_rings > 0) {
    std::vector<std::vector<int>> neighbours(static_cast<size_t>(n));
    for (Index f = 0; f < source_F.rows(); ++f) {
      for (int c = 0; c < 3; ++c) {
        const int i = source_F(f, c), k = source_F(f, (c + 1) % 3);
        neighbours[static_cast<size_t>(i)].push_back(k);
        neighbours[static_cast<size_t>(k)].push_back(i);
      }
    }
    for (auto& list : neighbours) {
      std::sort(list.begin(), list.end());
      list.erase(std::unique(list.begin(), list.end()), list.end());
    }
    for (int pass = 0; pass < adjustment_rings; ++pass) {
      std::vector<Eigen::Matrix3d> H_next = H;
      Eigen::VectorXd source_next = source_area, image_next = image_area;
      for (Index i = 0; i < n; ++i) {
        const size_t u = static_cast<size_t>(i);
        for (const int k : neighbours[u]) {
          H_next[u] += H[static_cast<size_t>(k)];
          source_next(i) += source_area(k);
          image_next(i) += image_area(k);
        }
        const double count = 1.0 + static_cast<double>(neighbours[u].size());
        H_next[u] /= count;
        source_next(i) /= count;
        image_next(i) /= count;
      }
      H.swap(H_next);
      source_area.swap(source_next);
      image_area.swap(image_next);
    }
  }

  impl->transforms.resize(n, 9);
  impl->scales.resize(n);
  for (Index i = 0; i < n; ++i) {
    const Eigen::Matrix3d R = kabsch(H[static_cast<size_t>(i)]);
    double sigma = global_scale;
    if (image_area(i) > 1e-6 * source_area(i) / (global_scale * global_scale)) {
      sigma = std::sqrt(source_area(i) / image_area(i));
    }
    sigma = std::clamp(sigma, 0.25 * global_scale, 4.0 * global_scale);
    impl->scales(i) = sigma;
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(impl->transforms.row(i).data()) =
        sigma * R;
  }
  impl_ = std::move(impl);
}

ExpressionCloning::~ExpressionCloning() = default;
ExpressionCloning::ExpressionCloning(ExpressionCloning&&) noexcept = default;
ExpressionCloning& ExpressionCloning::operator=(ExpressionCloning&&) noexcept = default;

Vertices ExpressionCloning::transfer(const VerticesRef& reference_V) const {
  return transfer_many(reference_V, 1);
}

Vertices ExpressionCloning::transfer_many(const VerticesRef& references,
                                          Index shape_count) const {
  const Index n_r = impl_->reference_neutral.rows();
  const Index n = impl_->source.rows();
  if (references.cols() != 3) {
    throw std::invalid_argument("reference_V must have 3 columns (x, y, z), got shape " +
                                shape_string(references.rows(), references.cols()));
  }
  if (shape_count == 0 && references.rows() == 0) return Vertices(0, 3);
  if (shape_count < 1 || references.rows() != shape_count * n_r) {
    std::ostringstream out;
    out << "reference_V must stack shape_count = " << shape_count
        << " blendshapes of the reference's " << n_r << " vertices, got " << references.rows()
        << " rows";
    throw std::invalid_argument(out.str());
  }
  validate_vertices(references, "reference_V");
  Vertices out(n * shape_count, 3);
  for (Index k = 0; k < shape_count; ++k) {
    impl_->gather(references.middleRows(k * n_r, n_r), out.middleRows(k * n, n));
  }
  return out;
}

std::vector<Vertices> ExpressionCloning::transfer_many(
    const std::vector<Eigen::MatrixXd>& references) const {
  validate_shape_list(references, impl_->reference_neutral.rows(), "references");
  std::vector<Vertices> result;
  result.reserve(references.size());
  for (const Eigen::MatrixXd& r : references) result.push_back(transfer(r));
  return result;
}

Index ExpressionCloning::vertex_count() const { return impl_->source.rows(); }
Index ExpressionCloning::face_count() const { return impl_->face_count; }
Index ExpressionCloning::reference_vertex_count() const {
  return impl_->reference_neutral.rows();
}
Index ExpressionCloning::landmark_count() const { return impl_->landmark_count; }
int ExpressionCloning::adjustment_rings() const { return impl_->adjustment_rings; }
double ExpressionCloning::projection_min_cosine() const {
  return impl_->projection_min_cosine;
}
RbfKernel ExpressionCloning::kernel() const { return impl_->warp->kernel(); }
const Vertices& ExpressionCloning::source_vertices() const { return impl_->source; }
const Vertices& ExpressionCloning::warped_reference() const { return impl_->warped; }
const RbfWarp& ExpressionCloning::warp() const { return *impl_->warp; }
const Eigen::VectorXi& ExpressionCloning::correspondence_faces() const { return impl_->faces; }
const Vertices& ExpressionCloning::correspondence_barycentrics() const {
  return impl_->barycentric;
}
const Eigen::VectorXd& ExpressionCloning::projection_distances() const {
  return impl_->distances;
}
const TransformRows& ExpressionCloning::local_transforms() const { return impl_->transforms; }
const Eigen::VectorXd& ExpressionCloning::local_scales() const { return impl_->scales; }

}  // namespace blendcore
