// Small meshes built in code for the C++ tests.
#pragma once

#include <blendcore/types.hpp>

namespace blendcore::test_meshes {

struct Mesh {
  Vertices V;
  Faces F;
};

/// A (rows+1) by (cols+1) grid of points over [0, width] x [0, height] in the z = 0 plane,
/// each square split into two triangles; `wave` lifts it into z = wave·sin(x)·cos(y).
Mesh grid(int rows, int cols, double width = 1.0, double height = 1.0, double wave = 0.0);

/// A face-like height field over [-1, 1]²: a "nose", two "brows", a "chin", and a bowl, so
/// that no sliding leaves it unchanged (mirror-symmetric in u).
double relief_height(double u, double v);

/// That surface on a rows × cols grid of (u, v) in [-1, 1]²; `bend` adds a smooth change of
/// shape (the "other identity"). uv (if given) gets the parameters of every vertex.
Mesh relief_patch(int rows, int cols, double bend, Eigen::MatrixXd* uv = nullptr);

/// A regular tetrahedron's surface (4 vertices, 4 faces, closed).
Mesh tetrahedron();

/// The sample face shipped in data/sample (reference neutral), read through read_mesh.
Mesh sample_neutral();

}  // namespace blendcore::test_meshes
