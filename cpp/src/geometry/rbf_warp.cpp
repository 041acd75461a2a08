#include "blendcore/geometry/rbf_warp.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"

namespace blendcore {

RbfKernel parse_rbf_kernel(const std::string& kernel) {
  if (kernel == "multiquadric") return RbfKernel::multiquadric;
  if (kernel == "biharmonic") return RbfKernel::biharmonic;
  throw std::invalid_argument("kernel must be \"multiquadric\" or \"biharmonic\", got \"" +
                              kernel + "\"");
}

const char* to_string(RbfKernel kernel) {
  return kernel == RbfKernel::biharmonic ? "biharmonic" : "multiquadric";
}

double RbfWarp::kernel_value(double r, Index j) const {
  if (kernel_ == RbfKernel::biharmonic) return r;
  return std::sqrt(r * r + shape_(j) * shape_(j));
}

RbfWarp::RbfWarp(const VerticesRef& centers, const VerticesRef& targets, RbfKernel kernel)
    : kernel_(kernel) {
  validate_vertices(centers, "centers");
  validate_vertices(targets, "targets");
  const Index L = centers.rows();
  if (targets.rows() != L) {
    std::ostringstream out;
    out << "targets must have one row per centre (" << L << "), got " << targets.rows();
    throw std::invalid_argument(out.str());
  }
  if (L < 4) {
    std::ostringstream out;
    out << "centers must hold at least 4 landmarks (the affine part of the warp has 4 "
           "unknowns per axis), got "
        << L;
    throw std::invalid_argument(out.str());
  }
  mean_ = centers.colwise().mean().transpose();
  Eigen::MatrixXd centred = centers.rowwise() - mean_.transpose();
  scale_ = std::sqrt(centred.squaredNorm() / static_cast<double>(L));
  if (!(scale_ > 0.0)) throw std::invalid_argument("centers must not all coincide");
  centers_ = centred / scale_;

  // Affine independence: the centred landmarks must span 3-D.
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(centers_);
  const Eigen::Vector3d sigma = svd.singularValues();
  if (!(sigma(2) > 1e-8 * sigma(0))) {
    throw std::invalid_argument(
        "centers must not be coplanar (or collinear): the affine part of the warp is "
        "undetermined; give landmarks that span all three dimensions");
  }

  // Nearest-neighbour distances: coincident landmarks make the system singular, and they are
  // the multiquadric's shape parameters s_j.
  shape_.resize(L);
  for (Index i = 0; i < L; ++i) {
    double nearest = std::numeric_limits<double>::infinity();
    Index nearest_index = -1;
    for (Index j = 0; j < L; ++j) {
      const double d = (centers_.row(i) - centers_.row(j)).norm();
      if (j != i && d < nearest) {
        nearest = d;
        nearest_index = j;
      }
    }
    if (!(nearest > 1e-9)) {
      std::ostringstream out;
      out << "centers has two landmarks at the same position (" << i << " and " << nearest_index
          << ", distance " << nearest * scale_ << "): every landmark must be a distinct point";
      throw std::invalid_argument(out.str());
    }
    shape_(i) = nearest;
  }

  // [Φ P; Pᵀ 0] [w; a] = [t; 0] with Φ_ij = φ_j(‖c_i − c_j‖), P = [1 c].
  Eigen::MatrixXd system = Eigen::MatrixXd::Zero(L + 4, L + 4);
  for (Index i = 0; i < L; ++i) {
    for (Index j = 0; j < L; ++j) {
      system(i, j) = kernel_value((centers_.row(i) - centers_.row(j)).norm(), j);
    }
    system(i, L) = 1.0;
    system(L, i) = 1.0;
    for (int k = 0; k < 3; ++k) {
      system(i, L + 1 + k) = centers_(i, k);
      system(L + 1 + k, i) = centers_(i, k);
    }
  }
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(L + 4, 3);
  rhs.topRows(L) = targets;
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(system);
  if (!lu.isInvertible()) {
    throw NumericalError("RbfWarp: the interpolation system is singular");
  }
  const Eigen::MatrixXd solution = lu.solve(rhs);
  const double residual = (system * solution - rhs).norm();
  if (!solution.allFinite() || !(residual <= 1e-8 * std::max(1.0, rhs.norm()))) {
    std::ostringstream out;
    out << "RbfWarp: the interpolation system is ill-conditioned (residual " << residual << ")";
    throw NumericalError(out.str());
  }
  weights_ = solution.topRows(L);
  affine_ = solution.bottomRows(4);
}

Eigen::Vector3d RbfWarp::apply_point(const Eigen::Vector3d& x) const {
  const Eigen::RowVector3d y = ((x - mean_) / scale_).transpose();
  Eigen::RowVector3d out = affine_.row(0) + y * affine_.bottomRows(3);
  for (Index j = 0; j < centers_.rows(); ++j) {
    out += kernel_value((y - centers_.row(j)).norm(), j) * weights_.row(j);
  }
  return out.transpose();
}

Vertices RbfWarp::apply(const VerticesRef& X) const {
  if (X.cols() != 3) {
    throw std::invalid_argument("X must have shape (q, 3), got " +
                                shape_string(X.rows(), X.cols()));
  }
  if (X.rows() > 0) validate_vertices(X, "X");
  Vertices out(X.rows(), 3);
  for (Index i = 0; i < X.rows(); ++i) out.row(i) = apply_point(X.row(i).transpose()).transpose();
  return out;
}

Eigen::Matrix3d RbfWarp::affine_matrix() const {
  // out = a0 + ((x − mean)/scale) A'  ⇒  matrix acting on column x is A'ᵀ / scale.
  return affine_.bottomRows(3).transpose() / scale_;
}

Eigen::Vector3d RbfWarp::affine_offset() const {
  return affine_.row(0).transpose() - affine_matrix() * mean_;
}

}  // namespace blendcore
