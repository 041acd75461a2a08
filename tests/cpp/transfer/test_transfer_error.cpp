#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/transfer/transfer_error.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "test_meshes.hpp"

using namespace blendcore;

TEST(TransferError, ZeroForThePerfectResultAndTranslationKeepsGradients) {
  const auto mesh = test_meshes::grid(4, 4, 1.0, 1.0, 0.3);
  const TransferError zero = transfer_error(mesh.V, mesh.V, mesh.V, mesh.F);
  EXPECT_EQ(zero.total, 0.0);
  Vertices shifted = mesh.V;
  shifted.col(0).array() += 2.0;
  const TransferError e = transfer_error(shifted, mesh.V, mesh.V, mesh.F, 3.0);
  EXPECT_NEAR(e.distribution, 4.0, 1e-12);  // every sorted x off by 2: (2²)·n / n
  EXPECT_LT(e.gradient, 1e-24);
  EXPECT_NEAR(e.total, e.distribution + 3.0 * e.gradient, 1e-15);
}

TEST(TransferError, GradientTermIsTheWeightedNormOfDTimesDisplacement) {
  const auto mesh = test_meshes::grid(3, 5, 1.0, 1.0, 0.3);
  Vertices o = mesh.V;
  for (Index i = 0; i < o.rows(); ++i) o(i, 2) += 0.1 * o(i, 0) * o(i, 0);
  const SparseMatrix G = gradient_operator(mesh.V, mesh.F);
  const Eigen::VectorXd areas = face_areas(mesh.V, mesh.F);
  const Eigen::MatrixXd D = G * (o - mesh.V);
  const Index m = mesh.F.rows();
  double uniform = 0.0, area = 0.0;
  for (Index row = 0; row < 3 * m; ++row) {
    uniform += D.row(row).squaredNorm();
    area += areas(row % m) * D.row(row).squaredNorm();
  }
  const double n = static_cast<double>(mesh.V.rows());
  EXPECT_NEAR(transfer_error(o, mesh.V, mesh.V, mesh.F).gradient, uniform / n, 1e-14);
  EXPECT_NEAR(transfer_error(o, mesh.V, mesh.V, mesh.F, 1.0, GradientWeighting::area).gradient,
              area / n, 1e-14);
}

TEST(TransferError, DistributionTermComparesSortedCoordinates) {
  Vertices o(3, 3), r(3, 3);
  o << 0, 0, 0, 1, 0, 0, 2, 0, 0;
  r << 2, 0, 0, 0, 0, 0, 4, 0, 0;  // sorted: 0, 2, 4 against 0, 1, 2 -> (0 + 1 + 4) / 3
  EXPECT_NEAR(distribution_error(o, r), 5.0 / 3.0, 1e-15);
}

TEST(TransferError, RejectsBadInput) {
  const auto mesh = test_meshes::grid(2, 2);
  EXPECT_THROW(transfer_error(mesh.V.topRows(3), mesh.V, mesh.V, mesh.F), std::invalid_argument);
  EXPECT_THROW(transfer_error(mesh.V, mesh.V, mesh.V, mesh.F, 0.0), std::invalid_argument);
}
