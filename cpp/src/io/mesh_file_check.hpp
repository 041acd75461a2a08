// mesh_file_check.hpp (private) — structural checks of a mesh file's bytes before OpenMesh
// parses them.
//
// OpenMesh 9's readers trust their input: an OFF or PLY header that claims 10^12 vertices makes
// them reserve that much memory; a PLY header without `end_header` loops forever, growing
// memory; a `property` before any `element` dereferences an empty vector; a face that claims
// 2^31 corners pushes that many handles; a truncated file is padded with zeros or stale values
// instead of being reported. These checks walk the file exactly the way OpenMesh's reader for
// the format will (same tokens, same byte offsets) and reject, with a message naming the file
// and the problem, anything the reader would misread, so that what OpenMesh is handed is
// bounded by the file's size and fully present. They are deliberately stricter than OpenMesh:
// a file they accept is read completely and faithfully.
#pragma once

#include <string>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore::detail {

/// What a checked file promises, for the after-read comparison in read_mesh. -1: unknown
/// (STL merges vertices and drops degenerate facets, so its counts are not compared).
struct ExpectedCounts {
  Index vertices = -1;
  Index polygons = -1;
  /// OBJ: the `mtllib` names as OpenMesh will open them (relative to the file's folder),
  /// for read_mesh to check before OpenMesh opens them.
  std::vector<std::string> material_libraries;
};

/// Checks `data`, the whole content of the mesh file `path` whose lower-case extension is
/// `extension` (".obj", ".off", ".ply" or ".stl"). Throws MeshFileError naming `path` and the
/// first problem found (truncation, absurd counts, malformed or unsupported structure,
/// non-numeric or non-finite coordinates, out-of-range indices). O(file size), no allocation
/// beyond a few small strings.
ExpectedCounts check_mesh_file(const std::string& path, const std::string& extension,
                               const std::string& data);

}  // namespace blendcore::detail
