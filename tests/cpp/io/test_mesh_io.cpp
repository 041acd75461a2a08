#include <blendcore/errors.hpp>
#include <blendcore/io/mesh_io.hpp>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_meshes.hpp"

using namespace blendcore;
namespace fs = std::filesystem;

namespace {

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("blendcore_test_mesh_io_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()));
  fs::create_directories(dir);
  return dir / name;
}

}  // namespace

TEST(MeshIo, RoundTripKeepsOrderForEveryIndexedFormat) {
  auto mesh = test_meshes::grid(3, 4, 1.0, 1.0, 0.3);
  for (const std::string ext : {".obj", ".ply", ".off"}) {
    const fs::path path = scratch("round" + ext);
    write_mesh(path.string(), mesh.V, mesh.F);
    const TriangleMesh back = read_mesh(path.string());
    ASSERT_EQ(back.V.rows(), mesh.V.rows()) << ext;
    EXPECT_EQ(back.F, mesh.F) << ext;
    EXPECT_LT((back.V - mesh.V).cwiseAbs().maxCoeff(), 1e-6) << ext;
    fs::remove(path);
  }
}

TEST(MeshIo, PolygonsAreFanTriangulatedInFileOrder) {
  const fs::path path = scratch("quads.obj");
  std::ofstream(path) << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
                         "f 2 5 6 3\nf 1 2 3 4\n";
  const TriangleMesh mesh = read_mesh(path.string());
  Faces expected(4, 3);
  expected << 1, 4, 5, 1, 5, 2, 0, 1, 2, 0, 2, 3;
  EXPECT_EQ(mesh.F, expected);
  fs::remove(path);
}

TEST(MeshIo, ReadsTheShippedSample) {
  const auto mesh = test_meshes::sample_neutral();
  EXPECT_EQ(mesh.V.rows(), 9409);
  EXPECT_EQ(mesh.F.rows(), 18460);
}

TEST(MeshIo, ErrorsNameThePath) {
  try {
    read_mesh("/no/such/file.obj");
    FAIL() << "no exception";
  } catch (const FileNotFoundError& e) {
    EXPECT_NE(std::string(e.what()).find("/no/such/file.obj"), std::string::npos);
  }
  const fs::path garbage = scratch("garbage.off");
  std::ofstream(garbage) << "this is not a mesh\n";
  EXPECT_THROW(read_mesh(garbage.string()), MeshFileError);
  fs::remove(garbage);
  const auto mesh = test_meshes::grid(1, 1);
  EXPECT_THROW(write_mesh(scratch("mesh.unknown").string(), mesh.V, mesh.F),
               std::invalid_argument);
  EXPECT_THROW(write_mesh("/no/such/dir/mesh.obj", mesh.V, mesh.F), MeshFileError);
}
