#include <blendcore/transfer/cdf_table.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <gtest/gtest.h>

#include <limits>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "expect_invalid.hpp"

#include "test_meshes.hpp"

using namespace blendcore;

namespace {

Vertices bulge(const Vertices& V, double amount) {
  Vertices out = V;
  for (Index i = 0; i < V.rows(); ++i) {
    out(i, 2) += amount * std::exp(-8.0 * ((V(i, 0) - 0.5) * (V(i, 0) - 0.5) +
                                           (V(i, 1) - 0.5) * (V(i, 1) - 0.5)));
  }
  return out;
}

}  // namespace

TEST(StructureAwareTransfer, SolvesEquationSix) {
  const auto mesh = test_meshes::grid(8, 9, 1.0, 1.0, 0.3);
  const Vertices reference = bulge(test_meshes::grid(7, 6).V, 0.4);  // other vertex count
  for (const auto weighting : {GradientWeighting::uniform, GradientWeighting::area}) {
    for (const double lam : {0.2, 1.0, 30.0}) {
      const StructureAwareTransfer solver(mesh.V, mesh.F, lam, weighting);
      const Vertices o = solver.transfer(reference);
      const SparseMatrix K = gradient_energy(mesh.V, mesh.F, weighting);
      const Vertices f = cdf_transfer(mesh.V, reference);
      SparseMatrix A(mesh.V.rows(), mesh.V.rows());
      A.setIdentity();
      A += lam * K;
      const Eigen::MatrixXd rhs = f + lam * (K * mesh.V);
      const Eigen::MatrixXd residual = A * o - rhs;
      EXPECT_LT(residual.norm(), 1e-12 * rhs.norm()) << "lam " << lam;
    }
  }
}

TEST(StructureAwareTransfer, NeutralReturnsSourceInRelativeMode) {
  const auto mesh = test_meshes::grid(6, 6, 1.0, 1.0, 0.2);
  const Vertices neutral = test_meshes::grid(5, 7).V;
  const StructureAwareTransfer solver(mesh.V, mesh.F);
  EXPECT_LT((solver.transfer(neutral, neutral) - mesh.V).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((solver.transfer(mesh.V) - mesh.V).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(StructureAwareTransfer, ManyEqualsOneByOneAndAcceptsPlainEigen) {
  const auto mesh = test_meshes::grid(5, 5, 1.0, 1.0, 0.2);
  const Eigen::MatrixXd V = mesh.V;  // column-major inputs work too
  const Eigen::MatrixXi F = mesh.F;
  const StructureAwareTransfer solver(V, F, 2.0, GradientWeighting::area);
  std::vector<Eigen::MatrixXd> references;
  for (int k = 0; k < 4; ++k) references.push_back(bulge(mesh.V, 0.1 * (k + 1)));
  const std::vector<Vertices> many = solver.transfer_many(references);
  ASSERT_EQ(many.size(), 4u);
  for (size_t k = 0; k < 4; ++k) {
    const Eigen::MatrixXd one = solver.transfer(references[k]);
    EXPECT_LT((many[k] - one).cwiseAbs().maxCoeff(), 1e-13);
  }
  EXPECT_EQ(solver.vertex_count(), V.rows());
  EXPECT_EQ(solver.face_count(), F.rows());
  EXPECT_EQ(solver.lam(), 2.0);
  EXPECT_EQ(solver.weighting(), GradientWeighting::area);
  EXPECT_GT(solver.factor_nonzeros(), 0);
}

TEST(StructureAwareTransfer, ConcurrentTransfersAreIdentical) {
  const auto mesh = test_meshes::grid(20, 20, 1.0, 1.0, 0.2);
  const StructureAwareTransfer solver(mesh.V, mesh.F);
  std::vector<Vertices> references, serial;
  for (int k = 0; k < 8; ++k) {
    references.push_back(bulge(mesh.V, 0.05 * k));
    serial.push_back(solver.transfer(references.back(), mesh.V));
  }
  std::vector<Vertices> parallel(8);
  std::vector<std::thread> threads;
  for (int k = 0; k < 8; ++k) {
    threads.emplace_back([&, k] { parallel[k] = solver.transfer(references[k], mesh.V); });
  }
  for (auto& t : threads) t.join();
  for (int k = 0; k < 8; ++k) EXPECT_EQ((parallel[k] - serial[k]).cwiseAbs().maxCoeff(), 0.0);
}

TEST(StructureAwareTransfer, RejectsBadInput) {
  const auto mesh = test_meshes::grid(3, 3);
  EXPECT_THROW(StructureAwareTransfer(mesh.V, mesh.F, 0.0), std::invalid_argument);
  EXPECT_THROW(StructureAwareTransfer(mesh.V, mesh.F, -1.0), std::invalid_argument);
  EXPECT_THROW(StructureAwareTransfer(mesh.V.leftCols(2), mesh.F), std::invalid_argument);
  const StructureAwareTransfer solver(mesh.V, mesh.F);
  EXPECT_THROW(solver.transfer(Eigen::MatrixXd::Zero(5, 2)), std::invalid_argument);
  EXPECT_THROW(solver.transfer(mesh.V, mesh.V.topRows(3)), std::invalid_argument);
  EXPECT_THROW(solver.transfer_many(mesh.V, 3), std::invalid_argument);  // 16 rows, 3 shapes
  EXPECT_THROW(solver.maintain_gradients(mesh.V.topRows(4)), std::invalid_argument);
}

// The fast path finds inf and NaN in the sweep that builds its sort keys (radix_sort.hpp)
// rather than in a validation pass of its own; every way through it must still name the
// blendshape, vertex and axis: float32-exact columns (32-bit keys) and others (64-bit), one
// thread and several, panels per thread and a team (forced by panel_per_thread_bytes = 0),
// single transfers and batches, absolute and relative mode, and the reference path.
TEST(StructureAwareTransfer, NamesNonFiniteReferencesOnEveryPath) {
  using test_support::expect_invalid;
  const double bad_values[] = {std::numeric_limits<double>::quiet_NaN(),
                               std::numeric_limits<double>::infinity(),
                               -std::numeric_limits<double>::infinity()};
  for (const bool large : {false, true}) {  // 16 vertices; 17,161 (a lone panel's team path)
    const auto mesh = large ? test_meshes::grid(130, 130, 1.0, 1.0, 0.3) : test_meshes::grid(3, 3);
    const StructureAwareTransfer solver(mesh.V, mesh.F);
    const Index n = mesh.V.rows();
    for (const bool float32 : {false, true}) {
      Vertices shape = bulge(mesh.V, 0.1);
      if (float32) shape = shape.cast<float>().cast<double>();
      for (const double bad : bad_values) {
        const Index vertex = n - 1 - n / 3;
        Vertices broken = shape;
        broken(vertex, 1) = bad;
        RowMatrixXd stack(3 * n, 3);
        stack << shape, shape, broken;
        const std::string where =
            "has a non-finite coordinate (" + [&] {
              std::ostringstream v;
              v << bad;
              return v.str();
            }() + ") at vertex " + std::to_string(vertex) + ", axis 1";
        for (const TransferMethod method : {TransferMethod::fast, TransferMethod::reference}) {
          for (const int threads : {1, 2}) {
            for (const Index panel_bytes : {Index(48) << 20, Index(0)}) {
              TransferOptions options;
              options.method = method;
              options.threads = threads;
              options.panel_per_thread_bytes = panel_bytes;
              SCOPED_TRACE(std::string(to_string(method)) + " threads " + std::to_string(threads) +
                           " n " + std::to_string(n) + (float32 ? " float32" : " float64") +
                           " panel bytes " + std::to_string(panel_bytes));
              expect_invalid([&] { solver.transfer(broken, options); }, "reference_V " + where);
              expect_invalid([&] { solver.transfer(broken, shape, options); },
                             "reference_V " + where);
              expect_invalid([&] { solver.transfer_many(stack, 3, options); },
                             "references[2] " + where);
              expect_invalid([&] { solver.transfer_many(stack, 3, shape, options); },
                             "references[2] " + where);
            }
          }
        }
      }
    }
    // The same references without the bad value go through on the fast path.
    EXPECT_NO_THROW(solver.transfer(bulge(mesh.V, 0.1)));
  }
}
