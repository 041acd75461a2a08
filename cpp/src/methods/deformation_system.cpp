#include "methods/deformation_system.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>

#include "blendcore/io/validation.hpp"

namespace blendcore::detail {

Eigen::Matrix3d triangle_frame(const Eigen::RowVector3d& a, const Eigen::RowVector3d& b,
                               const Eigen::RowVector3d& c) {
  const Eigen::Vector3d e1 = (b - a).transpose();
  const Eigen::Vector3d e2 = (c - a).transpose();
  const Eigen::Vector3d cross = e1.cross(e2);
  const double length = cross.norm();
  Eigen::Matrix3d frame;
  frame.col(0) = e1;
  frame.col(1) = e2;
  // Sumner & Popović, Eq. 1: v4 = v1 + (v2 − v1) × (v3 − v1) / sqrt(|(v2 − v1) × (v3 − v1)|).
  frame.col(2) = length > 0.0 ? Eigen::Vector3d(cross / std::sqrt(length))
                              : Eigen::Vector3d::Zero();
  return frame;
}

double triangle_quality(const Eigen::RowVector3d& a, const Eigen::RowVector3d& b,
                        const Eigen::RowVector3d& c) {
  const double longest =
      std::max({(b - a).squaredNorm(), (c - b).squaredNorm(), (a - c).squaredNorm()});
  if (!(longest > 0.0)) return 0.0;
  return (b - a).cross(c - a).norm() / longest;
}

Eigen::Matrix3d deformation_gradient(const Eigen::Matrix3d& rest_inverse, const VerticesRef& V,
                                     const Eigen::RowVector3i& f) {
  return triangle_frame(V.row(f(0)), V.row(f(1)), V.row(f(2))) * rest_inverse;
}

DeformationSystem::DeformationSystem(Index vertex_count)
    : n_(vertex_count), unknowns_(vertex_count) {}

Index DeformationSystem::add_triangles(const VerticesRef& rest, const Faces& F, double weight) {
  const Index first = rows_;
  for (Index f = 0; f < F.rows(); ++f) {
    const Eigen::Matrix3d W =
        triangle_frame(rest.row(F(f, 0)), rest.row(F(f, 1)), rest.row(F(f, 2))).inverse();
    const Index fourth = unknowns_++;
    for (int b = 0; b < 3; ++b) {
      // T(a, b) = (x2−x1)_a W(0,b) + (x3−x1)_a W(1,b) + (x4−x1)_a W(2,b): the same
      // coefficients for every axis a, so one row serves x, y and z.
      const int row = static_cast<int>(rows_ + 3 * f + b);
      entries_.emplace_back(row, F(f, 0), -(W(0, b) + W(1, b) + W(2, b)));
      entries_.emplace_back(row, F(f, 1), W(0, b));
      entries_.emplace_back(row, F(f, 2), W(1, b));
      entries_.emplace_back(row, static_cast<int>(fourth), W(2, b));
    }
  }
  rows_ += 3 * F.rows();
  row_weight_.resize(static_cast<size_t>(rows_), weight);
  return first;
}

Index DeformationSystem::add_rows(Index row_count,
                                  const std::vector<Eigen::Triplet<double>>& entries,
                                  double weight) {
  const Index first = rows_;
  for (const auto& t : entries) {
    entries_.emplace_back(static_cast<int>(first + t.row()), t.col(), t.value());
  }
  rows_ += row_count;
  row_weight_.resize(static_cast<size_t>(rows_), weight);
  return first;
}

void DeformationSystem::fix_vertices(const std::vector<int>& vertices) {
  fixed_ = vertices;
}

namespace {
int find_root(std::vector<int>& parent, int i) {
  while (parent[static_cast<size_t>(i)] != i) {
    parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
    i = parent[static_cast<size_t>(i)];
  }
  return i;
}
}  // namespace

void DeformationSystem::finalize() {
  SparseMatrix A(rows_, unknowns_);
  A.setFromTriplets(entries_.begin(), entries_.end());
  entries_.clear();
  entries_.shrink_to_fit();
  Eigen::VectorXd w2(rows_);
  for (Index r = 0; r < rows_; ++r) w2(r) = row_weight_[static_cast<size_t>(r)];
  weighted_transpose_ = SparseMatrix(A.transpose()) * w2.asDiagonal();
  const SparseMatrix M = SparseMatrix(weighted_transpose_) * A;

  // Components: unknowns joined by any row (a row couples every unknown it touches).
  std::vector<int> parent(static_cast<size_t>(unknowns_));
  std::iota(parent.begin(), parent.end(), 0);
  const SparseMatrix At = A.transpose();  // column r: the unknowns of row r
  for (Index r = 0; r < At.outerSize(); ++r) {
    int first = -1;
    for (SparseMatrix::InnerIterator it(At, r); it; ++it) {
      if (it.value() == 0.0) continue;
      const int u = find_root(parent, static_cast<int>(it.row()));
      if (first < 0) {
        first = u;
      } else if (u != first) {
        parent[static_cast<size_t>(u)] = first;
      }
    }
  }
  // Components holding a fixed vertex are determined by it: nothing else is pinned there.
  std::vector<std::uint8_t> root_anchored(static_cast<size_t>(unknowns_), 0);
  std::vector<std::uint8_t> is_fixed(static_cast<size_t>(unknowns_), 0);
  for (int v : fixed_) {
    is_fixed[static_cast<size_t>(v)] = 1;
    root_anchored[static_cast<size_t>(find_root(parent, v))] = 1;
  }
  std::vector<int> label(static_cast<size_t>(unknowns_), -1);
  component_.assign(static_cast<size_t>(n_), -1);
  component_anchored_.clear();
  reduced_.assign(static_cast<size_t>(unknowns_), -1);
  component_count_ = 0;
  Index kept = 0;
  // Vertices come first, so each component's pinned unknown is its lowest-index vertex
  // (fourth vertices always share a component with their triangle's corners).
  for (Index u = 0; u < unknowns_; ++u) {
    const int root = find_root(parent, static_cast<int>(u));
    const bool anchored = root_anchored[static_cast<size_t>(root)] != 0;
    if (label[static_cast<size_t>(root)] < 0) {
      label[static_cast<size_t>(root)] = component_count_++;
      component_anchored_.push_back(anchored ? 1 : 0);
      if (!anchored) {
        if (u < n_) component_[static_cast<size_t>(u)] = label[static_cast<size_t>(root)];
        continue;  // u is pinned
      }
    }
    if (is_fixed[static_cast<size_t>(u)]) {  // known: it goes to the right-hand side
      component_[static_cast<size_t>(u)] = label[static_cast<size_t>(root)];
      continue;
    }
    reduced_[static_cast<size_t>(u)] = kept++;
    if (u < n_) component_[static_cast<size_t>(u)] = label[static_cast<size_t>(root)];
  }
  std::vector<Eigen::Triplet<double>> reduced_entries;
  reduced_entries.reserve(static_cast<size_t>(M.nonZeros()));
  for (Index c = 0; c < M.outerSize(); ++c) {
    const Index rc = reduced_[static_cast<size_t>(c)];
    if (rc < 0) continue;
    for (SparseMatrix::InnerIterator it(M, c); it; ++it) {
      const Index rr = reduced_[static_cast<size_t>(it.row())];
      if (rr >= 0) reduced_entries.emplace_back(static_cast<int>(rr), static_cast<int>(rc), it.value());
    }
  }
  // The coupling of the kept unknowns to the fixed vertices, M(kept, fixed).
  std::vector<Eigen::Triplet<double>> coupling_entries;
  for (size_t k = 0; k < fixed_.size(); ++k) {
    for (SparseMatrix::InnerIterator it(M, fixed_[k]); it; ++it) {
      const Index rr = reduced_[static_cast<size_t>(it.row())];
      if (rr >= 0) coupling_entries.emplace_back(static_cast<int>(rr), static_cast<int>(k), it.value());
    }
  }
  coupling_ = SparseMatrix(kept, static_cast<Index>(fixed_.size()));
  coupling_.setFromTriplets(coupling_entries.begin(), coupling_entries.end());
  normal_ = SparseMatrix(kept, kept);
  normal_.setFromTriplets(reduced_entries.begin(), reduced_entries.end());
  if (kept > 0) solver_ = std::make_unique<CholeskySolver>(normal_);
}

RowMatrixXd DeformationSystem::solve(const RowMatrixXd& targets, const RowMatrixXd& fixed) const {
  const RowMatrixXd rhs = weighted_transpose_ * targets;  // unknowns by 3k
  RowMatrixXd reduced_rhs(normal_.rows(), targets.cols());
  for (Index u = 0; u < unknowns_; ++u) {
    const Index r = reduced_[static_cast<size_t>(u)];
    if (r >= 0) reduced_rhs.row(r) = rhs.row(u);
  }
  RowMatrixXd X = RowMatrixXd::Zero(n_, targets.cols());
  if (!fixed_.empty()) {
    reduced_rhs -= coupling_ * fixed;
    for (size_t k = 0; k < fixed_.size(); ++k) X.row(fixed_[k]) = fixed.row(static_cast<Index>(k));
  }
  if (normal_.rows() == 0) return X;
  const RowMatrixXd solution = solver_->solve_rows(reduced_rhs);
  for (Index v = 0; v < n_; ++v) {
    const Index r = reduced_[static_cast<size_t>(v)];
    if (r >= 0) X.row(v) = solution.row(r);
  }
  return X;
}

void fill_triangle_targets(const std::vector<Eigen::Matrix3d>& reference_inverse,
                           const VerticesRef& neutral, const Faces& reference_F,
                           const VerticesRef& r, const std::vector<int>& triangle_map, Index k,
                           RowMatrixXd& targets, Eigen::MatrixXd& shift) {
  const Index m_r = reference_F.rows();
  std::vector<Eigen::Matrix3d> Q(static_cast<size_t>(m_r));
  Eigen::MatrixXd reference_shift(m_r, 3);
  for (Index f = 0; f < m_r; ++f) {
    const Eigen::RowVector3i tri = reference_F.row(f);
    Q[static_cast<size_t>(f)] = deformation_gradient(reference_inverse[static_cast<size_t>(f)], r, tri);
    reference_shift.row(f) = ((r.row(tri(0)) + r.row(tri(1)) + r.row(tri(2))) -
                              (neutral.row(tri(0)) + neutral.row(tri(1)) + neutral.row(tri(2)))) /
                             3.0;
  }
  const Index m = static_cast<Index>(triangle_map.size());
  shift.resize(m, 3);
  for (Index j = 0; j < m; ++j) {
    const int c = triangle_map[static_cast<size_t>(j)];
    if (c < 0) {
      targets.block(3 * j, 3 * k, 3, 3).setIdentity();
      shift.row(j).setZero();
      continue;
    }
    targets.block(3 * j, 3 * k, 3, 3) = Q[static_cast<size_t>(c)].transpose();
    shift.row(j) = reference_shift.row(c);
  }
}

void validate_reference_stack(const VerticesRef& references, Index shape_count,
                              Index rows_per_shape, const char* name) {
  if (references.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have 3 columns (x, y, z), got shape " +
                                shape_string(references.rows(), references.cols()));
  }
  if (shape_count == 0 && references.rows() == 0) return;
  if (shape_count < 1 || references.rows() != shape_count * rows_per_shape) {
    std::ostringstream out;
    out << name << " must hold " << (shape_count < 1 ? 1 : shape_count)
        << " blendshape(s) of the reference's " << rows_per_shape << " vertices ("
        << (shape_count < 1 ? 1 : shape_count) * rows_per_shape << " rows), got shape "
        << shape_string(references.rows(), references.cols());
    throw std::invalid_argument(out.str());
  }
  validate_vertices(references, name);
}

void shift_components(Eigen::Ref<RowMatrixXd> X, const VerticesRef& rest, const Faces& F,
                      const Eigen::MatrixXd& target, const std::vector<int>& component,
                      int component_count, const std::vector<std::uint8_t>* anchored) {
  // Per component: Σ (target − current centroid displacement) and the triangle count.
  Eigen::MatrixXd gap = Eigen::MatrixXd::Zero(component_count, 3);
  Eigen::VectorXd count = Eigen::VectorXd::Zero(component_count);
  Eigen::RowVector3d mean_target = Eigen::RowVector3d::Zero();
  for (Index f = 0; f < F.rows(); ++f) {
    Eigen::RowVector3d current = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) current += X.row(F(f, k)) - rest.row(F(f, k));
    const int c = component[static_cast<size_t>(F(f, 0))];
    gap.row(c) += target.row(f) - current / 3.0;
    count(c) += 1.0;
    mean_target += target.row(f);
  }
  if (F.rows() > 0) mean_target /= static_cast<double>(F.rows());
  Eigen::MatrixXd shift(component_count, 3);
  for (int c = 0; c < component_count; ++c) {
    shift.row(c) = count(c) > 0 ? Eigen::RowVector3d(gap.row(c) / count(c)) : Eigen::RowVector3d::Zero();
  }
  for (Index v = 0; v < X.rows(); ++v) {
    const int c = component[static_cast<size_t>(v)];
    if (anchored != nullptr && (*anchored)[static_cast<size_t>(c)]) continue;
    if (count(c) > 0) {
      X.row(v) += shift.row(c);
    } else {
      // A vertex in no term: it keeps the source position plus the mean displacement.
      X.row(v) = rest.row(v) + mean_target;
    }
  }
}

}  // namespace blendcore::detail
