// The split solve of one right-hand-side panel (cpp/src/linalg/subtree_schedule.hpp,
// CholeskySolver::solve_permuted with threads, the single-transfer fast path): it must be bit
// for bit the one-thread sweep for every matrix, width and thread count, and the schedule it
// runs must cover every entry of L exactly once. Internal headers are tested here directly.
#include <blendcore/linalg/cholesky_solver.hpp>
#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <gtest/gtest.h>

#include <Eigen/SparseCholesky>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "utilities/parallel.hpp"
#include "linalg/subtree_schedule.hpp"
#include "test_meshes.hpp"

using namespace blendcore;

namespace {

/// Several meshes side by side in one: a forest in the elimination tree.
test_meshes::Mesh components(int count) {
  test_meshes::Mesh out;
  std::vector<test_meshes::Mesh> parts;
  Index vertices = 0, faces = 0;
  for (int k = 0; k < count; ++k) {
    parts.push_back(test_meshes::grid(6 + 3 * k, 5 + 2 * k, 1.0 + k, 1.0, 0.2));
    vertices += parts.back().V.rows();
    faces += parts.back().F.rows();
  }
  out.V.resize(vertices, 3);
  out.F.resize(faces, 3);
  Index v = 0, f = 0;
  for (const auto& p : parts) {
    out.V.middleRows(v, p.V.rows()) = p.V;
    out.V.middleRows(v, p.V.rows()).col(2).array() += 3.0 * static_cast<double>(v);
    out.F.middleRows(f, p.F.rows()) = p.F.array() + static_cast<int>(v);
    v += p.V.rows();
    f += p.F.rows();
  }
  return out;
}

SparseMatrix system_of(const test_meshes::Mesh& mesh) {
  SparseMatrix A(mesh.V.rows(), mesh.V.rows());
  A.setIdentity();
  A += gradient_energy(mesh.V, mesh.F);
  return A;
}

/// A tridiagonal SPD matrix: its elimination tree is one chain, nothing to split.
SparseMatrix chain(Index n) {
  std::vector<Eigen::Triplet<double>> t;
  for (Index i = 0; i < n; ++i) {
    t.emplace_back(i, i, 4.0);
    if (i + 1 < n) {
      t.emplace_back(i + 1, i, -1.0);
      t.emplace_back(i, i + 1, -1.0);
    }
  }
  SparseMatrix A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  return A;
}

std::vector<double> random_block(Index rows, Index width, int seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> d;
  std::vector<double> X(static_cast<size_t>(rows * width));
  for (double& x : X) x = d(rng);
  return X;
}

struct Factor {
  Eigen::SimplicialLDLT<SparseMatrix> ldlt;
  Eigen::VectorXd inv_diag;
  detail::LdltFactorView view;
  explicit Factor(const SparseMatrix& A) : ldlt(A) {
    const SparseMatrix& L = ldlt.matrixL().nestedExpression();
    inv_diag = ldlt.vectorD().cwiseInverse();
    view = detail::LdltFactorView{L.cols(), L.outerIndexPtr(), L.innerIndexPtr(), L.valuePtr(),
                                  inv_diag.data()};
  }
};

/// The split solve by schedules built for 2, 3, 4 and 7 threads (2 to 7 row blocks), each run
/// by teams of 1 to 7 threads (a member then takes several blocks), against the one-thread
/// sweep: memcmp-equal.
/// Returns how many of the four schedules were useful (and so run).
int expect_split_equals_serial(const SparseMatrix& A, const char* what, bool splittable) {
  const Factor f(A);
  int run = 0;
  for (const int built_for : {2, 3, 4, 7}) {
    const detail::SubtreeSchedule s = detail::build_subtree_schedule(f.view, built_for);
    // A small mesh may have too little independent work for more than two threads: those
    // schedules may decline (and come back empty), the two-thread one must not.
    if (built_for == 2 || !splittable) {
      EXPECT_EQ(s.useful(), splittable) << what << ", schedule for " << built_for;
    }
    if (!s.useful()) {
      EXPECT_EQ(s.tasks(), 0);
      continue;
    }
    ++run;
    EXPECT_EQ(s.row_blocks, std::min(built_for, detail::kMaxRowBlocks));
    for (const Index width : {1, 3, 5, 12}) {
      const std::vector<double> B = random_block(f.view.n, width, int(width));
      std::vector<double> serial = B;
      detail::ldlt_solve_block(f.view, serial.data(), width);
      for (const int team : {1, 2, 3, 7}) {
        std::vector<double> split = B;
        detail::run_team(team, [&](detail::Team& t) {
          detail::split_solve(f.view, s, split.data(), width, t);
        });
        EXPECT_EQ(std::memcmp(split.data(), serial.data(), split.size() * sizeof(double)), 0)
            << what << ": width " << width << ", schedule for " << built_for << ", team of "
            << team;
      }
    }
  }
  return run;
}

}  // namespace

TEST(SplitSolve, BitIdenticalToOneThreadOnMeshes) {
  expect_split_equals_serial(system_of(test_meshes::sample_neutral()), "sample face", true);
  // Several components: independent work for 3, 4 (and with 14 of them 7) row blocks too.
  EXPECT_GE(expect_split_equals_serial(system_of(components(7)), "7 components", true), 3);
  EXPECT_EQ(expect_split_equals_serial(system_of(components(14)), "14 components", true), 4);
  expect_split_equals_serial(system_of(test_meshes::grid(40, 37, 1.0, 1.0, 0.3)), "grid", true);
}

TEST(SplitSolve, BitIdenticalOnDegenerateTrees) {
  expect_split_equals_serial(chain(300), "chain", false);  // one path: nothing to split
  SparseMatrix D(50, 50);
  D.setIdentity();
  D *= 2.0;
  expect_split_equals_serial(D, "diagonal", true);  // no entries in L: 50 one-column trees
  // Through the solver: below kSplitMinRows it stays on one thread, and says so.
  const CholeskySolver small(system_of(test_meshes::tetrahedron()));
  EXPECT_FALSE(small.prepare_split_solve(4));
  std::vector<double> X = random_block(small.size(), 3, 1), Y = X;
  small.solve_permuted(X.data(), 3, 4);
  small.solve_permuted(Y.data(), 3);
  EXPECT_EQ(std::memcmp(X.data(), Y.data(), X.size() * sizeof(double)), 0);
}

/// Pins machine_is_busy() for a test (the split path must not depend on the CI's load).
struct PinnedLoad {
  explicit PinnedLoad(bool busy) { detail::busy_override() = busy ? 1 : 0; }
  ~PinnedLoad() { detail::busy_override() = -1; }
};

TEST(SplitSolve, SolverSplitsALargeMeshBitForBit) {
  const PinnedLoad quiet(false);
  const auto mesh = test_meshes::grid(130, 130, 1.0, 1.0, 0.3);  // 17,161 vertices
  const CholeskySolver solver(system_of(mesh));
  ASSERT_GE(solver.size(), CholeskySolver::kSplitMinRows);
  ASSERT_TRUE(solver.prepare_split_solve(2));
  {
    const PinnedLoad busy(true);  // a busy machine: no split, the same answer
    EXPECT_FALSE(solver.prepare_split_solve(2));
    std::vector<double> a = random_block(solver.size(), 3, 3), b = a;
    solver.solve_permuted(a.data(), 3, 2);
    solver.solve_permuted(b.data(), 3);
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
  }
  detail::busy_override() = 0;
  for (const Index width : {3, 12}) {
    const std::vector<double> B = random_block(solver.size(), width, 7);
    std::vector<double> serial = B;
    solver.solve_permuted(serial.data(), width);
    for (const int threads : {2, 3, 5}) {
      std::vector<double> split = B;
      solver.solve_permuted(split.data(), width, threads);
      EXPECT_EQ(std::memcmp(split.data(), serial.data(), split.size() * sizeof(double)), 0)
          << width << " " << threads;
    }
    // solve() with one panel takes the split too: equal to the serial column solve.
    Eigen::MatrixXd Bm(solver.size(), width);
    for (Index i = 0; i < solver.size(); ++i) {
      for (Index c = 0; c < width; ++c) Bm(i, c) = B[static_cast<size_t>(i * width + c)];
    }
    EXPECT_EQ((solver.solve(Bm, 2) - solver.solve(Bm, 1)).cwiseAbs().maxCoeff(), 0.0);
  }
}

TEST(SplitSolve, ScheduleCoversEveryEntryOnce) {
  for (const int threads : {2, 3, 4}) {
    const Factor f(system_of(components(5)));
    const detail::SubtreeSchedule s = detail::build_subtree_schedule(f.view, threads);
    ASSERT_TRUE(s.useful()) << threads;
    const Index n = f.view.n;
    // Forward: each entry of L is applied exactly once (in a task or in the by-rows part),
    // and each column is scaled exactly once.
    std::vector<int> applied(static_cast<size_t>(f.view.outer[n]), 0);
    std::vector<int> scaled(static_cast<size_t>(n), 0), in_task(static_cast<size_t>(n), -1);
    for (Index t = 0; t < s.tasks(); ++t) {
      int previous = -1;
      for (Index k = s.task_start[t]; k < s.task_start[t + 1]; ++k) {
        const detail::ColumnRange& r = s.task_ranges[static_cast<size_t>(k)];
        EXPECT_GT(r.column, previous);  // increasing within a task
        previous = r.column;
        EXPECT_EQ(r.begin, f.view.outer[r.column]);
        for (int p = r.begin; p < r.end; ++p) ++applied[static_cast<size_t>(p)];
        scaled[r.column] += r.scale;
        in_task[r.column] = static_cast<int>(t);
      }
    }
    for (size_t r = 0; r < s.serial_forward.size(); ++r) {
      const detail::ColumnRange& range = s.serial_forward[r];
      if (r > 0) EXPECT_GT(range.column, s.serial_forward[r - 1].column);
      ++scaled[range.column];
      const int* split = s.block_split.data() + r * static_cast<size_t>(s.row_blocks + 1);
      EXPECT_EQ(split[0], range.begin);
      EXPECT_EQ(split[s.row_blocks], range.end);
      for (int b = 0; b < s.row_blocks; ++b) {
        EXPECT_LE(split[b], split[b + 1]);
        for (int p = split[b]; p < split[b + 1]; ++p) ++applied[static_cast<size_t>(p)];
      }
      // A top column is owned by the block that holds its row; deferred tails by none.
      EXPECT_EQ(s.owner[r] >= 0, in_task[range.column] < 0);
    }
    // The by-rows entries land on top rows only, each row always in the same block, and the
    // owner of a top column's range is the block that holds its row.
    std::vector<int> block_of_row(static_cast<size_t>(n), -1);
    for (size_t r = 0; r < s.serial_forward.size(); ++r) {
      const int* split = s.block_split.data() + r * static_cast<size_t>(s.row_blocks + 1);
      for (int b = 0; b < s.row_blocks; ++b) {
        for (int p = split[b]; p < split[b + 1]; ++p) {
          const int row = f.view.inner[p];
          EXPECT_LT(in_task[row], 0) << "entry lands on a subtree row";
          if (block_of_row[row] < 0) block_of_row[row] = b;
          EXPECT_EQ(block_of_row[row], b) << "row " << row << " in two blocks";
        }
      }
    }
    for (size_t r = 0; r < s.serial_forward.size(); ++r) {
      const int column = s.serial_forward[r].column;
      if (s.owner[r] >= 0 && block_of_row[column] >= 0) EXPECT_EQ(s.owner[r], block_of_row[column]);
    }
    for (int a : applied) ASSERT_EQ(a, 1);
    for (int c : scaled) ASSERT_EQ(c, 1);
    // Task entries stay inside their own task (the rows that no other thread writes).
    for (Index t = 0; t < s.tasks(); ++t) {
      for (Index k = s.task_start[t]; k < s.task_start[t + 1]; ++k) {
        const detail::ColumnRange& r = s.task_ranges[static_cast<size_t>(k)];
        for (int p = r.begin; p < r.end; ++p) EXPECT_EQ(in_task[f.view.inner[p]], t);
      }
    }
    // Top columns are exactly the columns outside every task, increasing.
    Index outside = 0;
    for (Index j = 0; j < n; ++j) outside += in_task[j] < 0;
    EXPECT_EQ(static_cast<Index>(s.top_columns.size()), outside);
  }
}

TEST(SplitSolve, SingleTransferIsTheSameForEveryThreadCount) {
  const auto mesh = test_meshes::sample_neutral();
  const StructureAwareTransfer solver(mesh.V, mesh.F, 1.0);
  Vertices reference = mesh.V;
  for (Index i = 0; i < reference.rows(); ++i) reference(i, 2) += 0.3 * std::sin(2.0 * mesh.V(i, 0));
  TransferOptions one;
  one.threads = 1;
  const Vertices expected = solver.transfer(reference, one);
  const Vertices relative_expected = solver.transfer(reference, mesh.V, one);
  for (const int threads : {0, 2, 3, 4}) {
    TransferOptions options;
    options.threads = threads;
    EXPECT_EQ((solver.transfer(reference, options) - expected).cwiseAbs().maxCoeff(), 0.0)
        << threads;
    EXPECT_EQ((solver.transfer(reference, mesh.V, options) - relative_expected).cwiseAbs().maxCoeff(),
              0.0)
        << threads;
    // Batches: panels one per thread, or all threads on each panel in turn (forced with a
    // zero byte limit, as large meshes do): the same values again.
    RowMatrixXd stack(7 * reference.rows(), 3);
    for (Index k = 0; k < 7; ++k) {
      stack.middleRows(k * reference.rows(), reference.rows()) = reference;
      stack.middleRows(k * reference.rows(), reference.rows()).col(0).array() += 0.01 * k;
    }
    TransferOptions serial = one;
    const Vertices batch_expected = solver.transfer_many(stack, 7, serial);
    EXPECT_EQ((batch_expected.topRows(reference.rows()) - expected).cwiseAbs().maxCoeff(), 0.0);
    for (const Index limit : {Index(0), Index(48) << 20}) {
      options.panel_per_thread_bytes = limit;
      EXPECT_EQ((solver.transfer_many(stack, 7, options) - batch_expected).cwiseAbs().maxCoeff(), 0.0)
          << threads << " threads, limit " << limit;
      EXPECT_EQ((solver.transfer_many(stack, 7, mesh.V, options) -
                 solver.transfer_many(stack, 7, mesh.V, serial))
                    .cwiseAbs()
                    .maxCoeff(),
                0.0);
    }
  }
}

TEST(SplitSolve, ConcurrentSingleTransfersOnALargeMeshAgreeWithSerialOnes) {
  const PinnedLoad quiet(false);
  // 17k vertices: above the size where a lone panel is split over a team. Four callers at
  // once, each with its own team, share the lazily built schedule and look-up table.
  const auto mesh = test_meshes::grid(130, 130, 1.0, 1.0, 0.3);
  const StructureAwareTransfer solver(mesh.V, mesh.F, 1.0);
  std::vector<Vertices> references, expected;
  TransferOptions serial;
  serial.threads = 1;
  for (int k = 0; k < 4; ++k) {
    Vertices r = mesh.V;
    r.col(2).array() += 0.05 * (k + 1) * r.col(0).array().sin();
    references.push_back(r);
  }
  for (const Vertices& r : references) expected.push_back(solver.transfer(r, serial));
  std::vector<Vertices> results(4);
  std::vector<std::thread> pool;
  for (int k = 0; k < 4; ++k) {
    pool.emplace_back([&, k] {
      TransferOptions two;
      two.threads = 2;
      for (int repeat = 0; repeat < 3; ++repeat) results[k] = solver.transfer(references[k], two);
    });
  }
  for (auto& t : pool) t.join();
  for (int k = 0; k < 4; ++k) EXPECT_EQ((results[k] - expected[k]).cwiseAbs().maxCoeff(), 0.0) << k;
}

TEST(Team, ATaskThatThrowsStopsTheTeamAndIsRethrown) {
  for (const int threads : {1, 2, 4}) {
    int after = 0;
    EXPECT_THROW(detail::run_team(threads,
                                  [&](detail::Team& team) {
                                    team.for_each(16, [&](Index t, int) {
                                      if (t == 5) throw std::runtime_error("task 5");
                                    });
                                    team.single([&] { ++after; });  // skipped after a failure
                                  }),
                 std::runtime_error);
    EXPECT_EQ(after, 0) << threads;
  }
}

TEST(Team, PhasesSeeEachOthersWrites) {
  std::vector<int> values(1000, 0);
  long total = 0;
  detail::run_team(3, [&](detail::Team& team) {
    team.for_each(1000, [&](Index t, int) { values[static_cast<size_t>(t)] = int(t); });
    team.single([&] {
      for (int v : values) total += v;
    });
    int* shared = team.shared<int>(3, 7);
    team.each_worker([&](int worker) { shared[worker] += worker; });
    team.single([&] { total += shared[0] + shared[1] + shared[2]; });
  });
  EXPECT_EQ(total, 999L * 1000 / 2 + 7 * 3 + 0 + 1 + 2);
}
