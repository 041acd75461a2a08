// Robustness of the core against hostile input (docs/robustness.md): failed factorizations
// are reported, isolated vertices and sliver-heavy meshes solve accurately, malformed files
// end in MeshFileError (never a crash, a hang or unbounded memory), failed writes leave
// nothing behind.
#include <gtest/gtest.h>

#include <blendcore/linalg/cholesky_solver.hpp>
#include <blendcore/errors.hpp>
#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/io/mesh_io.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "test_meshes.hpp"

namespace blendcore {
namespace {

namespace fs = std::filesystem;

SparseMatrix sparse_from_dense(const Eigen::MatrixXd& A) { return A.sparseView(); }

TEST(NumericalHealth, IndefiniteMatrixIsReportedNotHidden) {
  Eigen::MatrixXd A(3, 3);
  A << 2, 0, 0, 0, -1, 0, 0, 0, 3;  // one negative eigenvalue
  EXPECT_THROW(CholeskySolver{sparse_from_dense(A)}, NumericalError);
}

TEST(NumericalHealth, SingularAndNonFiniteMatricesAreReported) {
  EXPECT_THROW(CholeskySolver{sparse_from_dense(Eigen::MatrixXd::Zero(4, 4))}, NumericalError);
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(3, 3);
  A(1, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(CholeskySolver{sparse_from_dense(A)}, NumericalError);
  A(1, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(CholeskySolver{sparse_from_dense(A)}, NumericalError);
  EXPECT_THROW(CholeskySolver{SparseMatrix(3, 2)}, std::invalid_argument);
  EXPECT_THROW(CholeskySolver{SparseMatrix(0, 0)}, std::invalid_argument);
}

TEST(NumericalHealth, SolveRejectsWrongRowCount) {
  const CholeskySolver solver(sparse_from_dense(Eigen::MatrixXd::Identity(3, 3)));
  EXPECT_THROW(solver.solve(Eigen::MatrixXd::Ones(4, 1)), std::invalid_argument);
}

/// Relative residual of Eq. 6, ‖(I + λK) o − (f + λ K s)‖ / ‖f + λ K s‖.
double eq6_residual(const StructureAwareTransfer& solver, const Vertices& V, const Faces& F,
                    double lam, GradientWeighting w, const Vertices& f) {
  const Vertices o = solver.maintain_gradients(f);
  const SparseMatrix K = gradient_energy(V, F, w);
  const Eigen::MatrixXd rhs = f + lam * (K * V);
  const Eigen::MatrixXd lhs = solver.system_matrix() * o;
  return (lhs - rhs).norm() / rhs.norm();
}

/// A grid squashed along y so that every triangle is a sliver of aspect ratio ~`aspect`,
/// plus needles: every other column pushed almost onto its neighbour.
test_meshes::Mesh sliver_grid(double aspect) {
  test_meshes::Mesh mesh = test_meshes::grid(20, 20, 1.0, aspect, 0.05);
  for (Index i = 0; i < mesh.V.rows(); ++i) {
    const double x = mesh.V(i, 0);
    const int column = static_cast<int>(std::lround(x * 20));
    if (column % 2 == 1) mesh.V(i, 0) = x - 0.05 * (1.0 - 1e-4);  // needle columns
  }
  return mesh;
}

class SliverResidual : public ::testing::TestWithParam<std::tuple<double, double, bool>> {};

TEST_P(SliverResidual, Eq6ResidualBelow1e8Relative) {
  const auto [aspect, lam, area] = GetParam();
  const test_meshes::Mesh mesh = sliver_grid(aspect);
  const GradientWeighting w = area ? GradientWeighting::area : GradientWeighting::uniform;
  const StructureAwareTransfer solver(mesh.V, mesh.F, lam, w);
  Vertices f = mesh.V;
  for (Index i = 0; i < f.rows(); ++i) f.row(i) += Eigen::RowVector3d(0.01 * std::sin(i), 0.02 * std::cos(3.0 * i), 0.03);
  EXPECT_LT(eq6_residual(solver, mesh.V, mesh.F, lam, w, f), 1e-8)
      << "aspect " << aspect << " lam " << lam << " area " << area;
}

INSTANTIATE_TEST_SUITE_P(Slivers, SliverResidual,
                         ::testing::Combine(::testing::Values(1.0, 1e-2, 1e-4),
                                            ::testing::Values(1e-3, 1.0, 1e3),
                                            ::testing::Bool()));

TEST(IsolatedVertices, GetIdentityRowsAndTheirIntermediateValue) {
  test_meshes::Mesh mesh = test_meshes::grid(4, 4);
  const Index n = mesh.V.rows();
  Vertices V(n + 2, 3);
  V.topRows(n) = mesh.V;
  V.row(n) << 5, 5, 5;       // unreferenced by any face
  V.row(n + 1) << -3, 2, 1;  // unreferenced by any face
  const StructureAwareTransfer solver(V, mesh.F, 1.0);
  const SparseMatrix& A = solver.system_matrix();
  for (Index i : {n, n + 1}) {
    EXPECT_DOUBLE_EQ(A.coeff(i, i), 1.0);
    EXPECT_DOUBLE_EQ(Eigen::MatrixXd(A).row(i).cwiseAbs().sum(), 1.0);
  }
  Vertices f = V;
  f.row(n) << 7, 8, 9;
  const Vertices o = solver.maintain_gradients(f);
  ASSERT_TRUE(o.allFinite());
  EXPECT_NEAR((o.row(n) - f.row(n)).norm(), 0.0, 1e-12);  // no gradient term: o = f there
  const Vertices t = solver.transfer(V);
  EXPECT_TRUE(t.allFinite());
}

// ---- files -----------------------------------------------------------------------------

class TempDir {
 public:
  TempDir() {
    path_ = fs::temp_directory_path() /
            ("blendcore-robustness-" + std::to_string(reinterpret_cast<std::uintptr_t>(this)) +
             "-" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  std::string write(const std::string& name, const std::string& content) const {
    const std::string p = (path_ / name).string();
    std::ofstream(p, std::ios::binary) << content;
    return p;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

struct BadFile {
  const char* name;
  std::string content;
  const char* message;  // a substring the MeshFileError must contain
};

std::string le32(std::uint32_t v) {
  std::string s(4, '\0');
  for (int i = 0; i < 4; ++i) s[static_cast<size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xff);
  return s;
}

const char* kPlyHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
    "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

std::vector<BadFile> bad_files() {
  return {
      {"huge_vertices.off", "OFF\n1000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "claims 1000000000 vertices"},
      {"huge_faces.off", "OFF\n3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "claims 4000000000 faces"},
      {"overflow.off", "OFF\n1000000000000 1 0\n", "three non-negative integers"},
      {"huge_corners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2000000000 0 1 2\n", "claims 2000000000 corners"},
      {"binary_huge.off", "OFF BINARY\n" + le32(0xffffffffu) + le32(1) + le32(0), "claims 4294967295 vertices"},
      {"truncated.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n", "truncated"},
      {"nan.off", "OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", "non-numeric or non-finite"},
      {"index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "vertex index '3'"},
      {"huge.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\n"
                   "property float y\nproperty float z\nend_header\n", "claims 2000000000 vertex"},
      {"no_end_header.ply", "ply\nformat ascii 1.0\nelement vertex 3\n", "no end_header"},
      {"property_first.ply", "ply\nformat ascii 1.0\nproperty float x\nend_header\n", "property comes before any element"},
      {"truncated.ply", std::string(kPlyHeader) + "0 0 0\n1 0 0\n", "truncated"},
      {"index.ply", std::string(kPlyHeader) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "vertex index '7'"},
      {"garbage.ply", "\x01\x02\x03garbage", "first line must be 'ply'"},
      {"face_slash.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n", "no vertex index"},
      {"index.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "could be read"},
      {"inf.obj", "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n", "could be read"},
      {"empty.obj", "", "is empty"},
      {"truncated.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n", "truncated"},
      {"nan.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex nan 0 0\n"
                  "vertex 0 1 0\nendloop\nendfacet\nendsolid\n", "finite numbers"},
  };
}

TEST(BadFiles, EndInMeshFileErrorNamingTheProblem) {
  const TempDir dir;
  for (const BadFile& bad : bad_files()) {
    const std::string path = dir.write(bad.name, bad.content);
    try {
      read_mesh(path);
      ADD_FAILURE() << bad.name << " was read";
    } catch (const MeshFileError& e) {
      EXPECT_NE(std::string(e.what()).find(bad.message), std::string::npos)
          << bad.name << ": " << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
}

TEST(BadFiles, FuzzerRegressionsStayFixed) {
  const fs::path regressions = fs::path(BLENDCORE_SOURCE_DIR) / "fuzz" / "regressions";
  ASSERT_TRUE(fs::is_directory(regressions));
  for (const auto& entry : fs::directory_iterator(regressions)) {
    try {
      const TriangleMesh m = read_mesh(entry.path().string());
      EXPECT_TRUE(m.V.allFinite());
    } catch (const MeshFileError&) {
    }
  }
}

TEST(Writes, FailedWriteLeavesNoFileBehind) {
  const TempDir dir;
  const test_meshes::Mesh mesh = test_meshes::tetrahedron();
  // The target is a directory: the temporary file is written, the rename fails.
  const fs::path target = dir.path() / "occupied.obj";
  fs::create_directories(target);
  EXPECT_THROW(write_mesh(target.string(), mesh.V, mesh.F), MeshFileError);
  // The folder does not exist: nothing can be created.
  EXPECT_THROW(write_mesh((dir.path() / "missing" / "x.obj").string(), mesh.V, mesh.F),
               MeshFileError);
  // A regular file where the folder should be.
  dir.write("file", "x");
  EXPECT_THROW(write_mesh((dir.path() / "file" / "x.obj").string(), mesh.V, mesh.F),
               MeshFileError);
  std::vector<std::string> left;
  for (const auto& entry : fs::directory_iterator(dir.path())) left.push_back(entry.path().filename().string());
  std::sort(left.begin(), left.end());
  EXPECT_EQ(left, (std::vector<std::string>{"file", "occupied.obj"}));
  EXPECT_TRUE(fs::is_empty(target));
}

TEST(Writes, OverwriteReplacesCompletely) {
  const TempDir dir;
  const test_meshes::Mesh big = test_meshes::grid(10, 10);
  const test_meshes::Mesh small = test_meshes::tetrahedron();
  const std::string path = (dir.path() / "m.off").string();
  write_mesh(path, big.V, big.F);
  write_mesh(path, small.V, small.F);
  const TriangleMesh back = read_mesh(path);
  EXPECT_EQ(back.V.rows(), 4);
  EXPECT_EQ(back.F.rows(), 4);
  size_t files = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator(dir.path())) ++files;
  EXPECT_EQ(files, 1u);
}

}  // namespace
}  // namespace blendcore
