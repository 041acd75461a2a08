// Tests of blendcore/linalg/cholesky_solver.hpp and of every fast path of the transfer
// (structure_aware_transfer.hpp): each must equal the reference path (Eigen's per-column
// SimplicialLDLT solve, a CdfTable per reference) to ~1e-12 relative. Speed is never tested.
#include <blendcore/transfer/cdf_table.hpp>
#include <blendcore/linalg/cholesky_solver.hpp>
#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include "test_meshes.hpp"

using namespace blendcore;

namespace {

SparseMatrix system_of(const test_meshes::Mesh& mesh, double lam, GradientWeighting w) {
  SparseMatrix A(mesh.V.rows(), mesh.V.rows());
  A.setIdentity();
  A += lam * gradient_energy(mesh.V, mesh.F, w);
  return A;
}

template <typename A, typename B>
double relative_difference(const A& a, const B& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

/// A blendshape-like deformation with another vertex count than the source.
Vertices deformed(const Vertices& V, double amount, int seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, 0.02);
  Vertices out = V;
  for (Index i = 0; i < V.rows(); ++i) {
    out(i, 2) += amount * std::sin(3.0 * V(i, 0) + seed) + noise(rng);
    out(i, 0) += 0.5 * amount * V(i, 1) + noise(rng);
  }
  return out;
}

}  // namespace

TEST(CholeskySolver, FastSolveEqualsReferenceForEveryWidthAndThreadCount) {
  const auto mesh = test_meshes::grid(17, 19, 1.0, 1.2, 0.3);
  const CholeskySolver solver(system_of(mesh, 2.0, GradientWeighting::uniform));
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // Widths with a kernel of their own, widths without (5, 7, 50) and panel splits (>24).
  for (const Index c : {1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 24, 25, 48, 50, 159}) {
    Eigen::MatrixXd B(solver.size(), c);
    for (Index i = 0; i < B.size(); ++i) B.data()[i] = u(rng);
    const Eigen::MatrixXd reference = solver.solve_reference(B);
    for (const int threads : {1, 2, 3}) {
      EXPECT_LT(relative_difference(solver.solve(B, threads), reference), 1e-12)
          << c << " columns, " << threads << " threads";
    }
    EXPECT_LT(relative_difference(solver.solve(B), reference), 1e-12);
    const RowMatrixXd rows = solver.solve_rows(B);
    EXPECT_LT(relative_difference(rows, reference), 1e-12) << c << " columns (row-major)";
  }
}

TEST(CholeskySolver, PermutedSolveIsTheLowLevelKernel) {
  const auto mesh = test_meshes::grid(9, 8, 1.0, 1.0, 0.2);
  const CholeskySolver solver(system_of(mesh, 0.5, GradientWeighting::area));
  const Index n = solver.size();
  const Eigen::MatrixXd B = Eigen::MatrixXd::Random(n, 5);
  const Eigen::MatrixXd reference = solver.solve_reference(B);
  const Eigen::VectorXi& perm = solver.permutation();
  std::vector<int> seen(static_cast<size_t>(n), 0);
  for (Index i = 0; i < n; ++i) ++seen[static_cast<size_t>(perm[i])];
  EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int s) { return s == 1; }));
  std::vector<double> X(static_cast<size_t>(n * 5));
  for (Index i = 0; i < n; ++i) {
    for (Index c = 0; c < 5; ++c) X[static_cast<size_t>(perm[i] * 5 + c)] = B(i, c);
  }
  solver.solve_permuted(X.data(), 5);
  Eigen::MatrixXd x(n, 5);
  for (Index i = 0; i < n; ++i) {
    for (Index c = 0; c < 5; ++c) x(i, c) = X[static_cast<size_t>(perm[i] * 5 + c)];
  }
  EXPECT_LT(relative_difference(x, reference), 1e-12);
}

TEST(CholeskySolver, ChecksShapesAndFiniteness) {
  const auto mesh = test_meshes::grid(3, 3);
  const CholeskySolver solver(system_of(mesh, 1.0, GradientWeighting::uniform));
  EXPECT_THROW(solver.solve(Eigen::MatrixXd::Zero(solver.size() + 1, 2)), std::invalid_argument);
  EXPECT_THROW(solver.solve_reference(Eigen::MatrixXd::Zero(3, 1)), std::invalid_argument);
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(solver.size(), 3);
  B(0, 1) = std::numeric_limits<double>::infinity();
  EXPECT_ANY_THROW(solver.solve(B));
  EXPECT_EQ(solver.solve(Eigen::MatrixXd(solver.size(), 0)).cols(), 0);
}

TEST(CdfTable, RadixSortedTableEqualsStdSort) {
  std::mt19937 rng(11);
  std::normal_distribution<double> g(0.0, 3.0);
  for (const bool float32 : {false, true}) {
    Vertices V(2000, 3);
    for (Index i = 0; i < V.rows(); ++i) {
      for (int k = 0; k < 3; ++k) {
        double v = g(rng);
        if (i % 7 == 0) v = std::round(v);           // ties
        if (i % 97 == 0) v = (i % 2) ? 0.0 : -0.0;  // signed zeros
        V(i, k) = float32 ? static_cast<double>(static_cast<float>(v)) : v;
      }
    }
    const CdfTable table(V);
    for (int k = 0; k < 3; ++k) {
      std::vector<double> column;
      for (Index i = 0; i < V.rows(); ++i) column.push_back(V(i, k));
      std::sort(column.begin(), column.end());
      for (Index r = 0; r < V.rows(); ++r) {
        ASSERT_EQ(table.sorted()(r, k), column[static_cast<size_t>(r)]) << r;
      }
      // Mid-ranks: count(<) + (count(==) − 1) / 2.
      for (Index i = 0; i < V.rows(); i += 13) {
        const auto lo = std::lower_bound(column.begin(), column.end(), V(i, k));
        const auto hi = std::upper_bound(column.begin(), column.end(), V(i, k));
        const double mid = static_cast<double>(lo - column.begin()) +
                           0.5 * static_cast<double>(hi - lo - 1);
        ASSERT_EQ(table.mid_ranks()(i, k), mid);
      }
    }
  }
}

TEST(FastTransfer, EqualsReferencePathInEveryMode) {
  const auto mesh = test_meshes::grid(14, 13, 1.0, 1.0, 0.25);
  TransferOptions reference;
  reference.method = TransferMethod::reference;
  for (const auto weighting : {GradientWeighting::uniform, GradientWeighting::area}) {
    const StructureAwareTransfer solver(mesh.V, mesh.F, 1.5, weighting);
    // Reference vertex counts: equal, smaller, larger, and a single vertex.
    for (const auto& other : {mesh, test_meshes::grid(9, 11), test_meshes::grid(20, 21)}) {
      const Index n_r = other.V.rows();
      const Vertices neutral = other.V;
      for (const Index count : {1, 2, 3, 4, 5, 9, 13}) {
        RowMatrixXd stack(n_r * count, 3);
        for (Index k = 0; k < count; ++k) {
          stack.middleRows(k * n_r, n_r) = deformed(other.V, 0.1 * (k + 1), int(k));
        }
        for (const int threads : {0, 1, 2, 5}) {
          TransferOptions fast;
          fast.threads = threads;
          const Vertices a = solver.transfer_many(stack, count, fast);
          const Vertices b = solver.transfer_many(stack, count, reference);
          EXPECT_LT(relative_difference(a, b), 1e-12) << n_r << " " << count << " " << threads;
          const Vertices ar = solver.transfer_many(stack, count, neutral, fast);
          const Vertices br = solver.transfer_many(stack, count, neutral, reference);
          EXPECT_LT(relative_difference(ar, br), 1e-12) << "relative " << n_r << " " << count;
        }
        const Vertices one = solver.transfer(stack.topRows(n_r));
        EXPECT_LT(relative_difference(one, solver.transfer(stack.topRows(n_r), reference)),
                  1e-12);
      }
    }
    const Vertices single = Vertices::Constant(1, 3, 0.25);
    EXPECT_LT(relative_difference(solver.transfer(single), solver.transfer(single, reference)),
              1e-12);
  }
}

TEST(FastTransfer, ConcurrentCallsAgreeWithSerialOnes) {
  const auto mesh = test_meshes::grid(12, 12, 1.0, 1.0, 0.2);
  const StructureAwareTransfer solver(mesh.V, mesh.F, 1.0);
  RowMatrixXd stack(mesh.V.rows() * 6, 3);
  for (Index k = 0; k < 6; ++k) {
    stack.middleRows(k * mesh.V.rows(), mesh.V.rows()) = deformed(mesh.V, 0.05 * k, int(k));
  }
  const Vertices expected = solver.transfer_many(stack, 6);
  std::vector<Vertices> results(4);
  std::vector<std::thread> pool;
  for (int t = 0; t < 4; ++t) {
    pool.emplace_back([&, t] { results[t] = solver.transfer_many(stack, 6); });
  }
  for (auto& th : pool) th.join();
  for (const Vertices& r : results) EXPECT_EQ((r - expected).cwiseAbs().maxCoeff(), 0.0);
}

TEST(FastTransfer, ParsesMethodNames) {
  EXPECT_EQ(parse_transfer_method("fast"), TransferMethod::fast);
  EXPECT_EQ(parse_transfer_method("reference"), TransferMethod::reference);
  EXPECT_THROW(parse_transfer_method("slow"), std::invalid_argument);
  EXPECT_STREQ(to_string(TransferMethod::reference), "reference");
}

TEST(FastTransfer, Float32ExactReferencesTakeTheNarrowSortAndAgree) {
  // Coordinates that are exactly float32 are radix-sorted as 32-bit keys (radix_sort.hpp);
  // mixed columns (one value not float32) take the 64-bit sort. Both must match.
  const auto mesh = test_meshes::grid(10, 11, 1.0, 1.0, 0.3);
  const StructureAwareTransfer solver(mesh.V, mesh.F, 0.7);
  TransferOptions reference;
  reference.method = TransferMethod::reference;
  Vertices r = deformed(test_meshes::grid(9, 9).V, 0.2, 4);
  for (Index i = 0; i < r.size(); ++i) r.data()[i] = static_cast<float>(r.data()[i]);
  r(3, 1) = -0.0;
  EXPECT_LT(relative_difference(solver.transfer(r), solver.transfer(r, reference)), 1e-12);
  r(5, 2) = 0.1;  // not a float32: the z column takes the 64-bit path
  EXPECT_LT(relative_difference(solver.transfer(r), solver.transfer(r, reference)), 1e-12);
}

TEST(FastSetup, SystemMatrixIsIdentityPlusLambdaKExactly) {
  // The constructor assembles K into the mesh's pattern itself (no triplets); it must be
  // gradient_energy's K entry for entry, bit for bit.
  for (const auto weighting : {GradientWeighting::uniform, GradientWeighting::area}) {
    const auto mesh = test_meshes::grid(7, 9, 1.0, 1.3, 0.4);
    const double lam = 0.37;
    const StructureAwareTransfer solver(mesh.V, mesh.F, lam, weighting);
    SparseMatrix identity(mesh.V.rows(), mesh.V.rows());
    identity.setIdentity();
    const SparseMatrix expected = identity + lam * gradient_energy(mesh.V, mesh.F, weighting);
    const Eigen::MatrixXd a = Eigen::MatrixXd(solver.system_matrix());
    const Eigen::MatrixXd b = Eigen::MatrixXd(expected);
    EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0);
  }
}
