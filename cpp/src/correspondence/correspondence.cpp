// Correspondence and Similarity: the result of a fit, with its checks (see the header).
#include "blendcore/correspondence/correspondence.hpp"

#include <Eigen/LU>

#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include "blendcore/io/validation.hpp"

namespace blendcore {

Vertices Similarity::to_source(const VerticesRef& reference_frame_points) const {
  validate_vertex_shape(reference_frame_points, "reference_frame_points");
  const Eigen::Matrix3d sR = scale * rotation;
  Vertices out(reference_frame_points.rows(), 3);
  for (Index i = 0; i < out.rows(); ++i) {
    out.row(i) = (sR * reference_frame_points.row(i).transpose() + translation).transpose();
  }
  return out;
}

Vertices Similarity::to_reference(const VerticesRef& source_frame_points) const {
  validate_vertex_shape(source_frame_points, "source_frame_points");
  const Eigen::Matrix3d inverse = rotation.transpose() / scale;
  Vertices out(source_frame_points.rows(), 3);
  for (Index i = 0; i < out.rows(); ++i) {
    out.row(i) = (inverse * (source_frame_points.row(i).transpose() - translation)).transpose();
  }
  return out;
}

void validate_similarity(const Similarity& similarity, const char* name) {
  const std::string n(name);
  if (!std::isfinite(similarity.scale) || !(similarity.scale > 0.0)) {
    throw std::invalid_argument(n + ": scale must be finite and > 0, got " +
                                std::to_string(similarity.scale));
  }
  if (!similarity.rotation.allFinite()) {
    throw std::invalid_argument(n + ": rotation must be finite");
  }
  const double orthogonality =
      (similarity.rotation.transpose() * similarity.rotation - Eigen::Matrix3d::Identity()).norm();
  if (orthogonality > 1e-6) {
    throw std::invalid_argument(n + ": rotation must be orthonormal (|RᵀR − I| = " +
                                std::to_string(orthogonality) + ")");
  }
  if (similarity.rotation.determinant() < 0.0) {
    throw std::invalid_argument(n + ": rotation must be a proper rotation (det +1), got a reflection");
  }
  if (!similarity.translation.allFinite()) {
    throw std::invalid_argument(n + ": translation must be finite");
  }
}

Correspondence::Correspondence(std::vector<int> reference_triangles, Vertices barycentric,
                               std::vector<std::uint8_t> covered, Similarity similarity,
                               Vertices fitted_reference, Faces reference_F)
    : reference_triangles_(std::move(reference_triangles)),
      barycentric_(std::move(barycentric)),
      covered_(std::move(covered)),
      similarity_(std::move(similarity)),
      fitted_reference_(std::move(fitted_reference)),
      reference_faces_(std::move(reference_F)) {
  validate_vertices(fitted_reference_, "fitted_reference");
  validate_faces(reference_faces_, fitted_reference_.rows(), "reference_F");
  validate_similarity(similarity_, "similarity");
  const Index n = static_cast<Index>(reference_triangles_.size());
  if (n == 0) throw std::invalid_argument("reference_triangles must not be empty");
  const Index m = reference_faces_.rows();
  for (Index i = 0; i < n; ++i) {
    const int t = reference_triangles_[static_cast<size_t>(i)];
    if (t < 0 || t >= m) {
      throw std::invalid_argument("reference_triangles[" + std::to_string(i) + "] = " +
                                  std::to_string(t) + " is out of range [0, " +
                                  std::to_string(m) + ")");
    }
  }
  if (barycentric_.rows() != n) {
    throw std::invalid_argument("barycentric must have shape " + shape_string(n, 3) + ", got " +
                                shape_string(barycentric_.rows(), barycentric_.cols()));
  }
  for (Index i = 0; i < n; ++i) {
    const auto w = barycentric_.row(i);
    if (!w.allFinite() || w.minCoeff() < -1e-6 || std::abs(w.sum() - 1.0) > 1e-6) {
      throw std::invalid_argument("barycentric row " + std::to_string(i) +
                                  " must be finite, >= 0 and sum to 1, got (" +
                                  std::to_string(w(0)) + ", " + std::to_string(w(1)) + ", " +
                                  std::to_string(w(2)) + ")");
    }
  }
  if (static_cast<Index>(covered_.size()) != n) {
    throw std::invalid_argument("covered must have " + std::to_string(n) +
                                " entries (one per source vertex), got " +
                                std::to_string(covered_.size()));
  }
  for (size_t i = 0; i < covered_.size(); ++i) {
    if (covered_[i] > 1) {
      throw std::invalid_argument("covered[" + std::to_string(i) + "] must be 0 or 1, got " +
                                  std::to_string(int(covered_[i])));
    }
  }
}

Index Correspondence::covered_count() const {
  Index count = 0;
  for (std::uint8_t c : covered_) count += c;
  return count;
}

Vertices Correspondence::sample(const VerticesRef& reference_data) const {
  return sample_many(reference_data, 1);
}

Vertices Correspondence::sample_many(const VerticesRef& stacked, Index count) const {
  const Index nr = reference_vertex_count();
  if (count < 1) throw std::invalid_argument("count must be >= 1, got " + std::to_string(count));
  if (stacked.rows() != count * nr || stacked.cols() != 3) {
    throw std::invalid_argument(
        "reference_data must have shape " + shape_string(count * nr, 3) + " (" +
        std::to_string(count) + " block(s) of the reference's " + std::to_string(nr) +
        " vertices), got " + shape_string(stacked.rows(), stacked.cols()));
  }
  if (!stacked.allFinite()) throw std::invalid_argument("reference_data must be finite");
  const Index n = source_vertex_count();
  Vertices out(count * n, 3);
  for (Index k = 0; k < count; ++k) {
    const Index in_offset = k * nr;
    const Index out_offset = k * n;
    for (Index i = 0; i < n; ++i) {
      const int t = reference_triangles_[static_cast<size_t>(i)];
      const auto f = reference_faces_.row(t);
      out.row(out_offset + i) = barycentric_(i, 0) * stacked.row(in_offset + f(0)) +
                                barycentric_(i, 1) * stacked.row(in_offset + f(1)) +
                                barycentric_(i, 2) * stacked.row(in_offset + f(2));
    }
  }
  return out;
}

}  // namespace blendcore
