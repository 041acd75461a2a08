#include "blendcore/animation/cross_mapping.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace blendcore {

CrossMapping::CrossMapping(const Eigen::Ref<const RowMatrixXd>& key_displacements,
                           const Eigen::Ref<const RowMatrixXd>& key_weights,
                           const CrossMappingOptions& options) {
  const Index K = key_displacements.rows();
  const Index dims = key_displacements.cols();
  mean_ = key_displacements.colwise().mean().transpose();
  const Eigen::MatrixXd centred = key_displacements.rowwise() - mean_.transpose();
  // PCA through the K by K Gram matrix (K ≪ 3m): its eigenvectors v give the principal
  // directions U = Xᵀ v / √λ.
  const Eigen::MatrixXd gram = centred * centred.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(gram);
  const Eigen::VectorXd values = eigen.eigenvalues().reverse().cwiseMax(0.0);
  const double total = values.sum();
  const double scale = key_displacements.cwiseAbs().maxCoeff();
  if (!(total > 1e-24 * std::max(1.0, scale * scale) * static_cast<double>(K * dims))) {
    throw std::invalid_argument(
        "key_poses: the key poses' marker displacements do not vary (all poses alike after the "
        "head's motion is removed); deng2006 needs key poses of different expressions");
  }
  Index p = 0;
  double kept = 0.0;
  while (p < K - 1 && p < dims && kept < options.variance_kept * total && values(p) > 1e-12 * values(0)) {
    kept += values(p);
    ++p;
  }
  p = std::max<Index>(p, 1);
  explained_ = kept / total;
  basis_.resize(dims, p);
  for (Index j = 0; j < p; ++j) {
    const Eigen::VectorXd v = eigen.eigenvectors().col(K - 1 - j);
    basis_.col(j) = centred.transpose() * v / std::sqrt(values(j));
  }
  centres_ = basis_.transpose() * centred.transpose();  // (p, K)

  // σ: the mean distance from each key pose to its nearest other one.
  double sum = 0.0;
  Index counted = 0;
  for (Index i = 0; i < K; ++i) {
    double nearest = std::numeric_limits<double>::infinity();
    for (Index j = 0; j < K; ++j) {
      if (j != i) nearest = std::min(nearest, (centres_.col(i) - centres_.col(j)).norm());
    }
    if (nearest > 0.0) sum += nearest, ++counted;
  }
  width_ = counted > 0 ? sum / static_cast<double>(counted) : 1.0;

  const Index k = key_weights.cols();
  const Index size = K + p + 1;
  Eigen::MatrixXd system = Eigen::MatrixXd::Zero(size, size);
  for (Index i = 0; i < K; ++i) {
    for (Index j = 0; j < K; ++j) {
      const double r = (centres_.col(i) - centres_.col(j)).norm() / width_;
      system(i, j) = std::exp(-0.5 * r * r);
    }
    system(i, i) += options.ridge;
    system(i, K) = system(K, i) = 1.0;
    for (Index d = 0; d < p; ++d) system(i, K + 1 + d) = system(K + 1 + d, i) = centres_(d, i);
  }
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(size, k);
  rhs.topRows(K) = key_weights;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(system);
  const Eigen::MatrixXd solution = lu.solve(rhs);
  if (!solution.allFinite() || lu.rank() < size) {
    throw std::invalid_argument(
        "key_poses: the RBF system of the key poses is singular (key poses repeat in PCA space); "
        "give key poses of different expressions");
  }
  kernel_ = solution.topRows(K);
  affine_ = solution.bottomRows(p + 1);
}

double CrossMapping::coefficients(const Eigen::Ref<const Eigen::VectorXd>& d,
                                  const std::vector<std::uint8_t>& present,
                                  Eigen::VectorXd& out) const {
  const Index m = markers();
  const Index p = components();
  Index present_count = 0;
  for (Index i = 0; i < m; ++i) present_count += present[static_cast<size_t>(i)] != 0;
  double squared = 0.0;
  if (present_count == m) {
    const Eigen::VectorXd centred = d - mean_;
    out = basis_.transpose() * centred;
    squared = (centred - basis_ * out).squaredNorm();
  } else {
    // least squares on the present rows: (U_Pᵀ U_P) c = U_Pᵀ (d_P − μ_P)
    Eigen::MatrixXd normal = Eigen::MatrixXd::Zero(p, p);
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(p);
    for (Index i = 0; i < m; ++i) {
      if (!present[static_cast<size_t>(i)]) continue;
      const auto rows = basis_.middleRows(3 * i, 3);
      normal.noalias() += rows.transpose() * rows;
      rhs.noalias() += rows.transpose() * (d.segment<3>(3 * i) - mean_.segment<3>(3 * i));
    }
    // U's columns are orthonormal over all rows; a tiny ridge keeps the few-rows case defined.
    normal.diagonal().array() += 1e-10;
    out = normal.ldlt().solve(rhs);
    for (Index i = 0; i < m; ++i) {
      if (!present[static_cast<size_t>(i)]) continue;
      squared += (d.segment<3>(3 * i) - mean_.segment<3>(3 * i) - basis_.middleRows(3 * i, 3) * out)
                     .squaredNorm();
    }
  }
  return std::sqrt(squared / static_cast<double>(std::max<Index>(present_count, 1)));
}

Eigen::VectorXd CrossMapping::weights(const Eigen::Ref<const Eigen::VectorXd>& c) const {
  const Index K = centres_.cols();
  Eigen::VectorXd phi(K);
  for (Index j = 0; j < K; ++j) {
    const double r = (c - centres_.col(j)).norm() / width_;
    phi(j) = std::exp(-0.5 * r * r);
  }
  Eigen::VectorXd w = kernel_.transpose() * phi + affine_.row(0).transpose() +
                      affine_.bottomRows(affine_.rows() - 1).transpose() * c;
  return w.cwiseMax(0.0).cwiseMin(1.0);
}

}  // namespace blendcore
