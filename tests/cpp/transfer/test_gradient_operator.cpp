#include <blendcore/transfer/gradient_operator.hpp>
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "test_meshes.hpp"

using namespace blendcore;

namespace {

double cot(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return a.dot(b) / a.cross(b).norm();
}

// The cotangent Laplacian written from its textbook formula, independent of the operator:
// K_ij = -1/2 (cot α_ij + cot β_ij), K_ii = -Σ_j K_ij.
Eigen::MatrixXd cotangent_stiffness(const Vertices& V, const Faces& F) {
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(V.rows(), V.rows());
  for (Index f = 0; f < F.rows(); ++f) {
    for (int corner = 0; corner < 3; ++corner) {
      const int i = F(f, (corner + 1) % 3), j = F(f, (corner + 2) % 3), k = F(f, corner);
      const double w = 0.5 * cot(V.row(i) - V.row(k), V.row(j) - V.row(k));
      K(i, j) -= w;
      K(j, i) -= w;
      K(i, i) += w;
      K(j, j) += w;
    }
  }
  return K;
}

}  // namespace

TEST(GradientOperator, LayoutMatchesIglGrad) {
  const auto mesh = test_meshes::grid(3, 2, 1.0, 1.0, 0.4);
  const SparseMatrix G = gradient_operator(mesh.V, mesh.F);
  EXPECT_EQ(G.rows(), 3 * mesh.F.rows());
  EXPECT_EQ(G.cols(), mesh.V.rows());
  EXPECT_EQ(G.nonZeros(), 9 * mesh.F.rows());
}

TEST(GradientOperator, GradientOfALinearFunctionIsItsTangentialPart) {
  const auto mesh = test_meshes::grid(5, 4, 2.0, 1.0, 0.5);
  const Eigen::Vector3d a(0.3, -1.2, 2.0);
  const Eigen::VectorXd u = mesh.V * a;
  const SparseMatrix G = gradient_operator(mesh.V, mesh.F);
  const Eigen::VectorXd g = G * u;
  const Index m = mesh.F.rows();
  for (Index f = 0; f < m; ++f) {
    const Eigen::Vector3d p0 = mesh.V.row(mesh.F(f, 0)).transpose();
    const Eigen::Vector3d p1 = mesh.V.row(mesh.F(f, 1)).transpose();
    const Eigen::Vector3d p2 = mesh.V.row(mesh.F(f, 2)).transpose();
    const Eigen::Vector3d n = (p1 - p0).cross(p2 - p0).normalized();
    const Eigen::Vector3d expected = a - n.dot(a) * n;
    for (int axis = 0; axis < 3; ++axis) EXPECT_NEAR(g(axis * m + f), expected(axis), 1e-12);
  }
}

TEST(GradientEnergy, UniformIsGTransposeG) {
  const auto mesh = test_meshes::grid(4, 3, 1.0, 1.0, 0.3);
  const SparseMatrix G = gradient_operator(mesh.V, mesh.F);
  const SparseMatrix K = gradient_energy(mesh.V, mesh.F, GradientWeighting::uniform);
  const Eigen::MatrixXd expected = Eigen::MatrixXd(G.transpose() * G);
  EXPECT_LT((Eigen::MatrixXd(K) - expected).norm(), 1e-12 * expected.norm());
}

TEST(GradientEnergy, AreaWeightingIsTheCotangentLaplacian) {
  for (const auto& mesh : {test_meshes::grid(4, 3, 1.0, 2.0, 0.3), test_meshes::tetrahedron()}) {
    const Eigen::MatrixXd K = gradient_energy(mesh.V, mesh.F, GradientWeighting::area);
    const Eigen::MatrixXd expected = cotangent_stiffness(mesh.V, mesh.F);
    EXPECT_LT((K - expected).norm(), 1e-12 * expected.norm());
  }
}

TEST(GradientEnergy, SymmetricKillsConstantsAndScalesAsDocumented) {
  const auto mesh = test_meshes::grid(3, 3, 1.0, 1.0, 0.2);
  for (const auto weighting : {GradientWeighting::uniform, GradientWeighting::area}) {
    const Eigen::MatrixXd K = gradient_energy(mesh.V, mesh.F, weighting);
    EXPECT_LT((K - K.transpose()).norm(), 1e-13);
    EXPECT_LT((K * Eigen::VectorXd::Ones(K.rows())).norm(), 1e-12);
    const Vertices scaled = 7.0 * mesh.V;
    const Eigen::MatrixXd K7 = gradient_energy(scaled, mesh.F, weighting);
    const double factor = weighting == GradientWeighting::uniform ? 1.0 / 49.0 : 1.0;
    EXPECT_LT((K7 - factor * K).norm(), 1e-12 * K.norm());
  }
}

TEST(GradientEnergy, FaceAreas) {
  const auto mesh = test_meshes::grid(2, 5, 5.0, 2.0);  // flat: 20 triangles of area 0.5 each
  const Eigen::VectorXd areas = face_areas(mesh.V, mesh.F);
  ASSERT_EQ(areas.size(), 20);
  for (Index f = 0; f < 20; ++f) EXPECT_NEAR(areas(f), 0.5, 1e-14);
}

TEST(GradientEnergy, WeightingNames) {
  EXPECT_EQ(parse_gradient_weighting("uniform"), GradientWeighting::uniform);
  EXPECT_EQ(parse_gradient_weighting("area"), GradientWeighting::area);
  EXPECT_STREQ(to_string(GradientWeighting::area), "area");
  EXPECT_THROW(parse_gradient_weighting("cotan"), std::invalid_argument);
}
