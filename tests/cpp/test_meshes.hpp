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

/// A regular tetrahedron's surface (4 vertices, 4 faces, closed).
Mesh tetrahedron();

/// The sample face shipped in data/sample (reference neutral), read through read_mesh.
Mesh sample_neutral();

}  // namespace blendcore::test_meshes
