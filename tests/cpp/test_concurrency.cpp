// Thread safety of the immutable solver: 8 threads share one StructureAwareTransfer and
// transfer concurrently; every result must be bit-identical to the serial run. Also the
// mesh readers and writers, which serialize their use of OpenMesh internally. Run under
// ThreadSanitizer by scripts/checks/70-sanitizers.sh.
#include <gtest/gtest.h>

#include <blendcore/io/mesh_io.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>

#include <atomic>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "test_meshes.hpp"

namespace blendcore {
namespace {

constexpr int kThreads = 8;

bool bit_identical(const Vertices& a, const Vertices& b) {
  return a.rows() == b.rows() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * static_cast<size_t>(a.size())) == 0;
}

/// Deterministic pseudo-random reference shapes of `n` points (no correspondence needed).
std::vector<Vertices> references(int count, Index n) {
  std::vector<Vertices> out;
  std::uint64_t state = 12345;
  auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / static_cast<double>(1ULL << 53);
  };
  for (int k = 0; k < count; ++k) {
    Vertices r(n, 3);
    for (Index i = 0; i < n; ++i) {
      r.row(i) << next() * (1.0 + 0.1 * k), next(), 0.2 * next() - 0.1;
    }
    out.push_back(r);
  }
  return out;
}

TEST(Concurrency, SharedSolverTransfersAreBitIdenticalToSerial) {
  const test_meshes::Mesh mesh = test_meshes::grid(24, 24, 1.0, 1.0, 0.3);
  const StructureAwareTransfer solver(mesh.V, mesh.F, 0.5);
  const std::vector<Vertices> refs = references(12, 300);
  const Vertices neutral = references(1, 300).front();

  std::vector<Vertices> serial, serial_relative;
  for (const Vertices& r : refs) {
    serial.push_back(solver.transfer(r));
    serial_relative.push_back(solver.transfer(r, neutral));
  }
  RowMatrixXd stacked(300 * static_cast<Index>(refs.size()), 3);
  for (size_t k = 0; k < refs.size(); ++k) stacked.middleRows(300 * static_cast<Index>(k), 300) = refs[k];
  const Vertices serial_many = solver.transfer_many(stacked, static_cast<Index>(refs.size()));

  std::atomic<int> mismatches{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 3; ++round) {
        for (size_t j = 0; j < refs.size(); ++j) {
          const size_t k = (j + static_cast<size_t>(t)) % refs.size();  // different orders
          if (!bit_identical(solver.transfer(refs[k]), serial[k])) ++mismatches;
          if (!bit_identical(solver.transfer(refs[k], neutral), serial_relative[k])) ++mismatches;
        }
        if (!bit_identical(solver.transfer_many(stacked, static_cast<Index>(refs.size())),
                           serial_many)) {
          ++mismatches;
        }
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(mismatches.load(), 0);
}

TEST(Concurrency, ReadersAndWritersInParallel) {
  const std::string sample = std::string(BLENDCORE_SOURCE_DIR) + "/data/sample/reference/";
  const std::vector<std::string> names = {"neutral", "jawOpen", "eyeBlink_L", "mouthSmile_L"};
  std::vector<TriangleMesh> serial;
  for (const std::string& name : names) serial.push_back(read_mesh(sample + name + ".obj"));

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("blendcore-concurrency-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
       "-" + std::to_string(reinterpret_cast<std::uintptr_t>(&serial)));
  std::filesystem::create_directories(dir);
  std::atomic<int> mismatches{0};
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (size_t j = 0; j < names.size(); ++j) {
        const size_t k = (j + static_cast<size_t>(t)) % names.size();
        const TriangleMesh m = read_mesh(sample + names[k] + ".obj");
        if (!bit_identical(m.V, serial[k].V) || m.F != serial[k].F) ++mismatches;
        const std::string out = (dir / ("t" + std::to_string(t) + "-" + names[k] + ".ply")).string();
        write_mesh(out, m.V, m.F);
        const TriangleMesh back = read_mesh(out);
        if (back.F != m.F || !back.V.isApprox(m.V, 1e-6)) ++mismatches;
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(mismatches.load(), 0);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace blendcore
