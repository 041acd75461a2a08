// blendcore/io/mesh_io.hpp — reading and writing triangle meshes through OpenMesh.
//
// Formats: OBJ, PLY, OFF, STL (chosen by the file's extension). Vertex order is kept
// exactly as in the file (blendshape sets depend on it). Polygons are triangulated on
// read as fans around their first corner: the polygon (v0, v1, ..., vk) becomes
// (v0, v1, v2), (v0, v2, v3), ..., in file order.
//
// Precision: OpenMesh 9's readers and writers hold coordinates in single precision (float32)
// in every format, PLY double properties included. Coordinates come back as float64, but a
// file round-trips to float32 precision (relative 6e-8: under a micron on a face in cm).
// For blendshape rigs in double precision keep the arrays (or use the rig formats of the
// Python package, which are float32 by their specifications too).
#pragma once

#include <string>

#include "blendcore/types.hpp"

namespace blendcore {

struct TriangleMesh {
  Vertices V;  ///< n by 3
  Faces F;     ///< m by 3, triangulated
};

/// Reads a mesh file. Throws FileNotFoundError when the file does not exist or cannot be
/// opened, MeshFileError (an std::invalid_argument) when it is not a readable mesh, has no
/// vertices or faces, or when OpenMesh would have to change its vertices (non-manifold
/// faces), each message naming the path.
///
/// Hostile files are safe: the bytes are first checked the way OpenMesh's reader will walk
/// them (absurd header counts, truncation, malformed structure, non-finite coordinates and
/// out-of-range indices are MeshFileErrors, so memory stays bounded by the file's size), then
/// OpenMesh parses a private in-memory copy of exactly those bytes; its messages are captured
/// into the exception instead of going to stderr. Safe to call from several threads (OpenMesh
/// itself runs under one process-wide lock). See docs/robustness.md.
TriangleMesh read_mesh(const std::string& path);

/// Writes V (n by 3) and F (m by 3) to `path` (format by extension), atomically: the data
/// is formatted in memory, written to a temporary file beside the target, fsync'ed and
/// renamed over it only once complete, so a failed write never leaves a partial or
/// temporary file and the target is untouched. Coordinates are written with 9 significant
/// digits, which reproduce OpenMesh's float32 values exactly (more digits would only print
/// float32 rounding noise). Throws std::invalid_argument for bad arrays or an unknown extension,
/// MeshFileError when the file cannot be written.
void write_mesh(const std::string& path, const VerticesRef& V, const FacesRef& F);

}  // namespace blendcore
