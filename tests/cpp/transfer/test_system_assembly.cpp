// The set-up's assembly of I + λK and λKs (cpp/src/transfer/system_assembly.hpp), against Eigen's
// setFromTriplets and sparse product on the same meshes.
#include <blendcore/transfer/gradient_operator.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "transfer/system_assembly.hpp"
#include "test_meshes.hpp"

using namespace blendcore;

namespace {

/// `mesh` with `extra` vertices that no face uses, placed after its own.
test_meshes::Mesh with_isolated_vertices(const test_meshes::Mesh& mesh, Index extra) {
  test_meshes::Mesh out = mesh;
  out.V.conservativeResize(mesh.V.rows() + extra, 3);
  for (Index k = 0; k < extra; ++k) {
    out.V.row(mesh.V.rows() + k) << 2.0 + 0.1 * static_cast<double>(k), -1.0, 0.5;
  }
  return out;
}

/// The compressed structure setFromTriplets gives I + K, columns sorted.
SparseMatrix expected_pattern(const test_meshes::Mesh& mesh) {
  SparseMatrix identity(mesh.V.rows(), mesh.V.rows());
  identity.setIdentity();
  SparseMatrix expected = identity + gradient_energy(mesh.V, mesh.F);
  expected.makeCompressed();
  return expected;
}

void expect_same_structure(const SparseMatrix& A, const SparseMatrix& B) {
  ASSERT_TRUE(A.isCompressed());
  ASSERT_EQ(A.rows(), B.rows());
  ASSERT_EQ(A.nonZeros(), B.nonZeros());
  EXPECT_TRUE(std::equal(A.outerIndexPtr(), A.outerIndexPtr() + A.cols() + 1, B.outerIndexPtr()));
  EXPECT_TRUE(std::equal(A.innerIndexPtr(), A.innerIndexPtr() + A.nonZeros(), B.innerIndexPtr()));
}

test_meshes::Mesh one_triangle() {
  test_meshes::Mesh mesh;
  mesh.V.resize(3, 3);
  mesh.V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  mesh.F.resize(1, 3);
  mesh.F << 0, 1, 2;
  return mesh;
}

}  // namespace

TEST(SystemAssembly, MeshPatternMatchesSetFromTriplets) {
  // Regular and irregular meshes, open and closed, and meshes whose last vertices are in no
  // face (each then holds its diagonal only; the pattern's scratch must not overflow for
  // them: one triangle has the most boundary per face).
  const std::vector<test_meshes::Mesh> meshes = {
      test_meshes::grid(6, 11, 1.0, 1.0, 0.2),
      test_meshes::tetrahedron(),
      test_meshes::sample_neutral(),
      one_triangle(),
      with_isolated_vertices(one_triangle(), 3),
      with_isolated_vertices(one_triangle(), 50),
      with_isolated_vertices(test_meshes::grid(4, 4), 20),
      with_isolated_vertices(test_meshes::grid(1, 30), 200),
  };
  for (size_t k = 0; k < meshes.size(); ++k) {
    SCOPED_TRACE("mesh " + std::to_string(k));
    const auto& mesh = meshes[k];
    expect_same_structure(detail::mesh_pattern(mesh.F, mesh.V.rows()), expected_pattern(mesh));
  }
}

TEST(SystemAssembly, EnergyAndItsProductAreEigens) {
  for (const auto& mesh : {test_meshes::sample_neutral(), test_meshes::grid(9, 7, 1.0, 1.3, 0.4)}) {
    for (const auto weighting : {GradientWeighting::uniform, GradientWeighting::area}) {
      const SparseMatrix pattern = detail::mesh_pattern(mesh.F, mesh.V.rows());
      const SparseMatrix K = detail::assemble_energy(mesh.V, mesh.F, weighting, pattern);
      SparseMatrix expected = gradient_energy(mesh.V, mesh.F, weighting);
      expected.makeCompressed();
      // Bit for bit, structure and values, including the explicit diagonal of isolated rows.
      const SparseMatrix difference = K - expected;
      EXPECT_EQ(Eigen::MatrixXd(difference).cwiseAbs().maxCoeff(), 0.0);

      const Vertices product = detail::product_with_vertices(K, mesh.V);
      const Vertices eigen_product = K * mesh.V;
      const double scale = eigen_product.cwiseAbs().maxCoeff();
#if defined(__FP_FAST_FMA)
      // A target where the compiler may fuse multiply-adds: the two loops may round apart.
      EXPECT_LE((product - eigen_product).cwiseAbs().maxCoeff(), 1e-14 * scale);
#else
      EXPECT_EQ((product - eigen_product).cwiseAbs().maxCoeff(), 0.0);
#endif
      EXPECT_GT(scale, 0.0);
    }
  }
}
