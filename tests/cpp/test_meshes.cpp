#include "test_meshes.hpp"

#include <blendcore/io/mesh_io.hpp>
#include <cmath>

namespace blendcore::test_meshes {

Mesh grid(int rows, int cols, double width, double height, double wave) {
  Mesh mesh;
  mesh.V.resize((rows + 1) * (cols + 1), 3);
  for (int i = 0; i <= rows; ++i) {
    for (int j = 0; j <= cols; ++j) {
      const double x = width * j / cols;
      const double y = height * i / rows;
      mesh.V.row(i * (cols + 1) + j) << x, y, wave * std::sin(3.0 * x) * std::cos(2.0 * y);
    }
  }
  mesh.F.resize(2 * rows * cols, 3);
  int f = 0;
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      const int a = i * (cols + 1) + j, b = a + 1, c = a + cols + 1, d = c + 1;
      mesh.F.row(f++) << a, b, d;
      mesh.F.row(f++) << a, d, c;
    }
  }
  return mesh;
}

double relief_height(double u, double v) {
  return 0.35 * std::exp(-(u * u + v * v) / 0.05) + 0.15 * std::exp(-((u - 0.45) * (u - 0.45) + (v - 0.4) * (v - 0.4)) / 0.03) +
         0.15 * std::exp(-((u + 0.45) * (u + 0.45) + (v - 0.4) * (v - 0.4)) / 0.03) +
         0.2 * std::exp(-(u * u + (v + 0.7) * (v + 0.7)) / 0.04) - 0.3 * (u * u + 0.5 * v * v);
}

Mesh relief_patch(int rows, int cols, double bend, Eigen::MatrixXd* uv) {
  Mesh m = grid(rows, cols, 2.0, 2.0);
  if (uv) uv->resize(m.V.rows(), 2);
  for (Index i = 0; i < m.V.rows(); ++i) {
    const double u = m.V(i, 0) - 1.0, v = m.V(i, 1) - 1.0;
    m.V.row(i) << u, v, relief_height(u, v) + bend * (0.2 * u * u - 0.1 * v);
    if (uv) uv->row(i) << u, v;
  }
  return m;
}

Mesh tetrahedron() {
  Mesh mesh;
  mesh.V.resize(4, 3);
  mesh.V << 1, 1, 1, 1, -1, -1, -1, 1, -1, -1, -1, 1;
  mesh.F.resize(4, 3);
  mesh.F << 0, 1, 2, 0, 3, 1, 0, 2, 3, 1, 3, 2;
  return mesh;
}

Mesh sample_neutral() {
  const TriangleMesh m = read_mesh(std::string(BLENDCORE_SOURCE_DIR) + "/data/sample/reference/neutral.obj");
  return Mesh{m.V, m.F};
}

}  // namespace blendcore::test_meshes
