// Tests of blendcore/linalg/fill_ordering.hpp: the names, the automatic choice, and that each
// ordering is a permutation in CholeskySolver's convention (row i of A is row ordering[i] of
// the factor) that reduces fill — a METIS ordering applied the wrong way round (METIS's perm
// instead of its iperm) fills in like a random one, which these tests catch.
#include <blendcore/linalg/cholesky_solver.hpp>
#include <blendcore/linalg/fill_ordering.hpp>
#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <gtest/gtest.h>

#include <Eigen/OrderingMethods>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <numeric>
#include <random>
#include <thread>
#include <vector>

#include "expect_invalid.hpp"
#include "test_meshes.hpp"

using namespace blendcore;
using blendcore::test_support::expect_invalid;

namespace {

SparseMatrix system_of(const test_meshes::Mesh& mesh, double lam) {
  SparseMatrix A(mesh.V.rows(), mesh.V.rows());
  A.setIdentity();
  A += lam * gradient_energy(mesh.V, mesh.F, GradientWeighting::uniform);
  return A;
}

bool is_permutation(const Eigen::VectorXi& p, Index n) {
  if (p.size() != n) return false;
  std::vector<char> seen(static_cast<size_t>(n), 0);
  for (Index i = 0; i < n; ++i) {
    if (p[i] < 0 || p[i] >= n || seen[static_cast<size_t>(p[i])]) return false;
    seen[static_cast<size_t>(p[i])] = 1;
  }
  return true;
}

Eigen::VectorXi inverse(const Eigen::VectorXi& p) {
  Eigen::VectorXi q(p.size());
  for (Index i = 0; i < p.size(); ++i) q[p[i]] = static_cast<int>(i);
  return q;
}

/// nnz of the strictly lower factor L of P A Pᵀ (row i of A is row ordering[i]), counted
/// symbolically along the elimination tree — no numeric factorization, so a bad ordering's
/// tens of millions of nonzeros cost only their count.
Index symbolic_factor_nonzeros(const SparseMatrix& pattern, const Eigen::VectorXi& ordering) {
  const Index n = pattern.rows();
  std::vector<std::vector<int>> above(static_cast<size_t>(n));  // column k: rows i < k
  for (Index c = 0; c < n; ++c) {
    for (SparseMatrix::InnerIterator it(pattern, c); it; ++it) {
      const int i = ordering[it.row()], k = ordering[c];
      if (i < k) above[static_cast<size_t>(k)].push_back(i);
    }
  }
  std::vector<int> parent(static_cast<size_t>(n), -1), flag(static_cast<size_t>(n), -1);
  Index total = 0;
  for (Index k = 0; k < n; ++k) {
    flag[static_cast<size_t>(k)] = static_cast<int>(k);
    for (int i : above[static_cast<size_t>(k)]) {
      // L(k, j) is nonzero for every j on the tree path from i up to the first node marked k.
      for (; flag[static_cast<size_t>(i)] != k; i = parent[static_cast<size_t>(i)]) {
        if (parent[static_cast<size_t>(i)] == -1) parent[static_cast<size_t>(i)] = static_cast<int>(k);
        ++total;
        flag[static_cast<size_t>(i)] = static_cast<int>(k);
      }
    }
  }
  return total;
}

SparseMatrix diagonal(Index n) {
  SparseMatrix D(n, n);
  D.setIdentity();
  for (Index i = 0; i < n; ++i) D.coeffRef(i, i) = 1.0 + static_cast<double>(i);
  return D;
}

template <typename A, typename B>
double relative_difference(const A& a, const B& b) {
  return (a - b).norm() / std::max(b.norm(), 1e-300);
}

}  // namespace

TEST(FillOrdering, NamesRoundTripAndBadNamesAreRejected) {
  for (const FillOrdering o : {FillOrdering::automatic, FillOrdering::amd, FillOrdering::metis}) {
    EXPECT_EQ(parse_fill_ordering(to_string(o)), o);
  }
  EXPECT_STREQ(to_string(FillOrdering::automatic), "auto");
  EXPECT_STREQ(to_string(FillOrdering::amd), "amd");
  EXPECT_STREQ(to_string(FillOrdering::metis), "metis");
  for (const char* bad : {"", "AMD", "automatic", "nested", "metis "}) {
    expect_invalid([&] { parse_fill_ordering(bad); }, "ordering must be");
    expect_invalid([&] { parse_fill_ordering(bad); }, "\"auto\", \"amd\" or \"metis\"");
  }
}

TEST(FillOrdering, MetisAvailabilityMatchesTheBuild) {
  // BLENDCORE_TEST_WITH_METIS is the configure-time BLENDCORE_WITH_METIS (tests/cpp).
  EXPECT_EQ(metis_available(), static_cast<bool>(BLENDCORE_TEST_WITH_METIS));
}

TEST(FillOrdering, AutomaticSwitchesToMetisAtTheThreshold) {
  EXPECT_EQ(kMetisMinRows, 150000);
  for (const Index n : {Index(1), Index(1000), kMetisMinRows - 1, kMetisMinRows, Index(10'000'000)}) {
    EXPECT_EQ(resolve_fill_ordering(FillOrdering::amd, n), FillOrdering::amd);
    const FillOrdering expected =
        metis_available() && n >= kMetisMinRows ? FillOrdering::metis : FillOrdering::amd;
    EXPECT_EQ(resolve_fill_ordering(FillOrdering::automatic, n), expected) << n;
    if (metis_available()) {
      EXPECT_EQ(resolve_fill_ordering(FillOrdering::metis, n), FillOrdering::metis);
    } else {
      expect_invalid([&] { resolve_fill_ordering(FillOrdering::metis, n); },
                     "built without METIS");
    }
  }
}

TEST(FillOrdering, AutomaticOrderingOfASmallPatternIsAmd) {
  const auto mesh = test_meshes::grid(12, 10, 1.0, 1.0, 0.2);
  const SparseMatrix A = system_of(mesh, 1.0);
  EXPECT_EQ(fill_ordering(A, FillOrdering::automatic), CholeskySolver::amd_ordering(A));
  EXPECT_EQ(fill_ordering(A, FillOrdering::amd), CholeskySolver::amd_ordering(A));
}

TEST(FillOrdering, AmdOfASymmetricPatternIsEigensAmdOrdering) {
  // A symmetric pattern skips Eigen's Aᵀ + A; the ordering must be exactly Eigen's.
  for (const auto& mesh : {test_meshes::sample_neutral(), test_meshes::grid(23, 17, 1.0, 1.0, 0.3)}) {
    const SparseMatrix A = system_of(mesh, 1.0);
    Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> Pinv;
    Eigen::AMDOrdering<int> amd;
    amd(A, Pinv);
    const Eigen::PermutationMatrix<Eigen::Dynamic, Eigen::Dynamic, int> P = Pinv.inverse();
    const Eigen::VectorXi expected = P.indices();
    EXPECT_TRUE((fill_ordering(A, FillOrdering::amd).array() == expected.array()).all());
    // An asymmetric pattern (lower triangle only) still gets a valid AMD ordering.
    const SparseMatrix lower = A.triangularView<Eigen::Lower>();
    EXPECT_TRUE(is_permutation(fill_ordering(lower, FillOrdering::amd), A.rows()));
    EXPECT_TRUE((fill_ordering(lower, FillOrdering::amd).array() == expected.array()).all());
  }
}

TEST(FillOrdering, RejectsNonSquarePatterns) {
  expect_invalid([] { fill_ordering(SparseMatrix(3, 4), FillOrdering::amd); },
                 "pattern must be square");
  expect_invalid([] { fill_ordering(SparseMatrix(3, 4), FillOrdering::automatic); },
                 "pattern must be square");
  EXPECT_EQ(fill_ordering(SparseMatrix(0, 0), FillOrdering::amd).size(), 0);
}

// ---- METIS -------------------------------------------------------------------------------

class Metis : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!metis_available()) {
      // Without METIS asking for it is an error, never a silent fallback to AMD.
      expect_invalid([] { fill_ordering(diagonal(3), FillOrdering::metis); },
                     "built without METIS");
      expect_invalid([] { const CholeskySolver solver(diagonal(3), FillOrdering::metis); },
                     "built without METIS");
      GTEST_SKIP() << "blendcore was built without METIS (BLENDCORE_WITH_METIS=OFF)";
    }
  }
};

TEST_F(Metis, OrderingIsAPermutation) {
  for (const auto& mesh : {test_meshes::grid(1, 1), test_meshes::tetrahedron(),
                           test_meshes::grid(17, 23, 1.0, 1.3, 0.2), test_meshes::sample_neutral()}) {
    const SparseMatrix A = system_of(mesh, 1.0);
    const Eigen::VectorXi p = fill_ordering(A, FillOrdering::metis);
    EXPECT_TRUE(is_permutation(p, A.rows())) << A.rows() << " rows";
  }
}

TEST_F(Metis, SampleFaceFillIsLikeAmdAndFarBelowARandomOrdering) {
  const auto mesh = test_meshes::sample_neutral();  // 9,409 vertices
  const SparseMatrix A = system_of(mesh, 1.0);
  const Index n = A.rows();
  const Eigen::VectorXi metis = fill_ordering(A, FillOrdering::metis);
  const Eigen::VectorXi amd = fill_ordering(A, FillOrdering::amd);
  ASSERT_TRUE(is_permutation(metis, n));

  // The symbolic count is what Eigen's factorization allocates.
  const CholeskySolver with_metis(A, metis);
  const Index nnz_metis = with_metis.factor_nonzeros();
  EXPECT_EQ(symbolic_factor_nonzeros(A, metis), nnz_metis);
  const Index nnz_amd = CholeskySolver(A, amd).factor_nonzeros();
  EXPECT_EQ(symbolic_factor_nonzeros(A, amd), nnz_amd);

  std::vector<int> shuffled(static_cast<size_t>(n));
  std::iota(shuffled.begin(), shuffled.end(), 0);
  std::shuffle(shuffled.begin(), shuffled.end(), std::mt19937(7));
  const Index nnz_random =
      symbolic_factor_nonzeros(A, Eigen::Map<const Eigen::VectorXi>(shuffled.data(), n));
  const Index nnz_natural =
      symbolic_factor_nonzeros(A, Eigen::VectorXi::LinSpaced(n, 0, static_cast<int>(n) - 1));
  const Index nnz_inverted = symbolic_factor_nonzeros(A, inverse(metis));  // METIS's perm
  RecordProperty("nnz_metis", static_cast<int>(nnz_metis));
  RecordProperty("nnz_amd", static_cast<int>(nnz_amd));
  std::cout << "nnz(L) on the sample face: metis " << nnz_metis << ", amd " << nnz_amd
            << ", natural " << nnz_natural << ", random " << nnz_random
            << ", metis inverted " << nnz_inverted << "\n";

  // Nested dissection on a 9k-vertex surface (measured: METIS 215k, AMD 214.5k, the mesh's
  // own vertex order 1.44M, random 10.1M, METIS's ordering inverted 6.5M): within a factor
  // 1.5 of AMD either way, at least the pattern's own lower triangle, and a small fraction
  // of the others.
  const Index lower = (A.nonZeros() - n) / 2;
  EXPECT_GE(nnz_metis, lower);
  EXPECT_LT(nnz_metis, 3 * nnz_amd / 2);
  EXPECT_GT(nnz_metis, 2 * nnz_amd / 3);
  EXPECT_LT(20 * nnz_metis, nnz_random);
  EXPECT_LT(3 * nnz_metis, nnz_natural);
  EXPECT_LT(10 * nnz_metis, nnz_inverted);  // the convention: iperm, not perm
}

TEST_F(Metis, SolverWithMetisEqualsSolverWithAmd) {
  const auto mesh = test_meshes::sample_neutral();
  const SparseMatrix A = system_of(mesh, 2.0);
  const CholeskySolver metis(A, FillOrdering::metis);
  const CholeskySolver amd(A, FillOrdering::amd);
  EXPECT_EQ(metis.permutation(), fill_ordering(SparseMatrix(A), FillOrdering::metis));
  EXPECT_EQ(amd.permutation(), CholeskySolver::amd_ordering(A));
  EXPECT_NE(metis.permutation(), amd.permutation());
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::MatrixXd B(A.rows(), 7);
  for (Index i = 0; i < B.size(); ++i) B.data()[i] = u(rng);
  const Eigen::MatrixXd x_amd = amd.solve(B);
  const Eigen::MatrixXd x_metis = metis.solve(B);
  EXPECT_LT(relative_difference(x_metis, x_amd), 1e-12);
  EXPECT_LT(relative_difference(metis.solve_reference(B), x_amd), 1e-12);
  EXPECT_LT(relative_difference(A * x_metis, B), 1e-12);  // and it is the solution
}

TEST_F(Metis, DegenerateGraphsGetTheIdentity) {
  // 1 by 1, and diagonal matrices (no edges at all): METIS is not called.
  for (const Index n : {1, 2, 5}) {
    const SparseMatrix D = diagonal(n);
    const Eigen::VectorXi p = fill_ordering(D, FillOrdering::metis);
    EXPECT_EQ(p, Eigen::VectorXi::LinSpaced(n, 0, static_cast<int>(n) - 1));
    const CholeskySolver solver(D, FillOrdering::metis);
    const Eigen::VectorXd b = Eigen::VectorXd::LinSpaced(n, 1.0, 2.0);
    const Eigen::VectorXd x = solver.solve(Eigen::MatrixXd(b));
    for (Index i = 0; i < n; ++i) EXPECT_DOUBLE_EQ(x[i], b[i] / (1.0 + static_cast<double>(i)));
  }
  EXPECT_EQ(fill_ordering(SparseMatrix(0, 0), FillOrdering::metis).size(), 0);
}

TEST_F(Metis, SmallAndDisconnectedGraphs) {
  // One edge; a path; two disjoint grids; a grid plus isolated vertices; a pattern with only
  // its lower triangle (symmetrized inside).
  std::vector<SparseMatrix> patterns;
  {
    SparseMatrix A(2, 2);
    A.insert(0, 0) = 2; A.insert(1, 0) = -1; A.insert(0, 1) = -1; A.insert(1, 1) = 2;
    patterns.push_back(A);
  }
  {
    const Index n = 9;
    SparseMatrix A(n, n);
    for (Index i = 0; i < n; ++i) {
      A.insert(i, i) = 3;
      if (i + 1 < n) { A.insert(i + 1, i) = -1; A.insert(i, i + 1) = -1; }
    }
    patterns.push_back(A);
  }
  const SparseMatrix G = system_of(test_meshes::grid(6, 5), 1.0);
  {
    const Index m = G.rows();
    SparseMatrix A(2 * m + 3, 2 * m + 3);
    std::vector<Eigen::Triplet<double>> t;
    for (Index c = 0; c < m; ++c) {
      for (SparseMatrix::InnerIterator it(G, c); it; ++it) {
        t.emplace_back(static_cast<int>(it.row()), static_cast<int>(c), it.value());
        t.emplace_back(static_cast<int>(it.row() + m + 3), static_cast<int>(c + m + 3), it.value());
      }
    }
    for (Index i = m; i < m + 3; ++i) t.emplace_back(static_cast<int>(i), static_cast<int>(i), 1.0);
    A.setFromTriplets(t.begin(), t.end());
    patterns.push_back(A);
  }
  for (const SparseMatrix& A : patterns) {
    const Eigen::VectorXi p = fill_ordering(A, FillOrdering::metis);
    ASSERT_TRUE(is_permutation(p, A.rows())) << A.rows() << " rows";
    const CholeskySolver metis(A, FillOrdering::metis), amd(A, FillOrdering::amd);
    const Eigen::MatrixXd B = Eigen::MatrixXd::Random(A.rows(), 3);
    EXPECT_LT(relative_difference(metis.solve(B), amd.solve(B)), 1e-12) << A.rows() << " rows";
  }
  const SparseMatrix lower = G.triangularView<Eigen::Lower>();
  EXPECT_EQ(fill_ordering(lower, FillOrdering::metis), fill_ordering(G, FillOrdering::metis));
}

TEST_F(Metis, ConcurrentCallsGiveTheSameOrdering) {
  const SparseMatrix A = system_of(test_meshes::grid(40, 37, 1.0, 1.0, 0.3), 1.0);
  const Eigen::VectorXi serial = fill_ordering(A, FillOrdering::metis);
  std::vector<Eigen::VectorXi> results(4);
  std::vector<std::thread> threads;
  for (size_t t = 0; t < results.size(); ++t) {
    threads.emplace_back([&, t] { results[t] = fill_ordering(A, FillOrdering::metis); });
  }
  for (auto& t : threads) t.join();
  for (const auto& r : results) EXPECT_EQ(r, serial);
}

TEST_F(Metis, StructureAwareTransferWithMetisEqualsAmd) {
  const auto mesh = test_meshes::sample_neutral();
  const StructureAwareTransfer amd(mesh.V, mesh.F, 1.0, GradientWeighting::uniform,
                                   FillOrdering::amd);
  const StructureAwareTransfer metis(mesh.V, mesh.F, 1.0, GradientWeighting::uniform,
                                     FillOrdering::metis);
  const StructureAwareTransfer automatic(mesh.V, mesh.F, 1.0);
  EXPECT_EQ(amd.fill_ordering(), FillOrdering::amd);
  EXPECT_EQ(metis.fill_ordering(), FillOrdering::metis);
  EXPECT_EQ(automatic.fill_ordering(), FillOrdering::amd);  // 9,409 < kMetisMinRows
  EXPECT_EQ(automatic.factor_nonzeros(), amd.factor_nonzeros());
  EXPECT_NE(metis.factor_nonzeros(), amd.factor_nonzeros());
  Vertices reference = mesh.V;
  for (Index i = 0; i < reference.rows(); ++i) {
    reference(i, 1) += 0.3 * std::sin(reference(i, 0));
    reference(i, 2) *= 1.1;
  }
  for (const TransferMethod method : {TransferMethod::fast, TransferMethod::reference}) {
    const TransferOptions options{method, 0};
    const Vertices a = amd.transfer(reference, mesh.V, options);
    const Vertices m = metis.transfer(reference, mesh.V, options);
    EXPECT_LT(relative_difference(m, a), 1e-12) << to_string(method);
    EXPECT_LT(relative_difference(metis.transfer(reference, options),
                                  amd.transfer(reference, options)), 1e-12);
  }
}
