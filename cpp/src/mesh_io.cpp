#include "blendcore/mesh_io.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include "blendcore/errors.hpp"
#include "blendcore/validation.hpp"

namespace blendcore {
namespace {

// Double-precision points so nothing is rounded on our side of OpenMesh.
struct DoubleTraits : public OpenMesh::DefaultTraits {
  typedef OpenMesh::Vec3d Point;
  typedef OpenMesh::Vec3d Normal;
  VertexAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
};
using PolyMesh = OpenMesh::PolyMesh_ArrayKernelT<DoubleTraits>;

std::string lowercase_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

void require_supported_extension(const std::string& path) {
  const std::string ext = lowercase_extension(path);
  if (ext != ".obj" && ext != ".ply" && ext != ".off" && ext != ".stl") {
    throw std::invalid_argument("mesh file " + path + " has unsupported extension \"" + ext +
                                "\" (supported: .obj, .ply, .off, .stl)");
  }
}

// OBJ only: the `v` and `f` line counts, to prove OpenMesh kept every vertex and face.
struct ObjCounts {
  Index vertices = 0;
  Index faces = 0;
};

ObjCounts count_obj_elements(const std::string& path) {
  std::ifstream in(path);
  ObjCounts counts;
  std::string line;
  while (std::getline(in, line)) {
    size_t i = line.find_first_not_of(" \t");
    if (i == std::string::npos || i + 1 >= line.size()) continue;
    const char next = line[i + 1];
    if (next != ' ' && next != '\t') continue;
    if (line[i] == 'v') ++counts.vertices;
    if (line[i] == 'f') ++counts.faces;
  }
  return counts;
}

}  // namespace

TriangleMesh read_mesh(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw FileNotFoundError("mesh file " + path + " does not exist or is not a regular file");
  }
  if (!std::ifstream(path).good()) {
    throw FileNotFoundError("mesh file " + path + " cannot be opened for reading");
  }
  require_supported_extension(path);

  PolyMesh mesh;
  OpenMesh::IO::Options options;  // positions and connectivity only: no vertex splitting
  if (!OpenMesh::IO::read_mesh(mesh, path, options)) {
    throw MeshFileError("mesh file " + path + " could not be parsed as a mesh");
  }
  const Index vertex_count = static_cast<Index>(mesh.n_vertices());
  const Index polygon_count = static_cast<Index>(mesh.n_faces());
  if (vertex_count == 0) throw MeshFileError("mesh file " + path + " has no vertices");
  if (polygon_count == 0) throw MeshFileError("mesh file " + path + " has no faces");

  // OpenMesh appends copies of the corners of faces it cannot add manifoldly; that would
  // change the vertex order and count, which a blendshape set cannot survive.
  Index nonmanifold_faces = 0;
  for (const auto fh : mesh.faces()) {
    if (mesh.status(fh).fixed_nonmanifold()) ++nonmanifold_faces;
  }
  if (nonmanifold_faces > 0) {
    throw MeshFileError("mesh file " + path + " has " + std::to_string(nonmanifold_faces) +
                        " non-manifold face(s); reading it would duplicate vertices and "
                        "break the vertex order (repair the mesh first)");
  }
  if (lowercase_extension(path) == ".obj") {
    const ObjCounts counts = count_obj_elements(path);
    if (counts.vertices != vertex_count || counts.faces != polygon_count) {
      throw MeshFileError("mesh file " + path + " has " + std::to_string(counts.vertices) +
                          " vertices and " + std::to_string(counts.faces) +
                          " faces, but only " + std::to_string(vertex_count) + " and " +
                          std::to_string(polygon_count) +
                          " could be read (faces with invalid or repeated indices?)");
    }
  }

  TriangleMesh out;
  out.V.resize(vertex_count, 3);
  for (const auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    out.V.row(vh.idx()) << p[0], p[1], p[2];
  }
  std::vector<int> corners;
  std::vector<Eigen::Vector3i> triangles;
  triangles.reserve(static_cast<size_t>(2 * polygon_count));
  for (const auto fh : mesh.faces()) {
    corners.clear();
    for (const auto vh : mesh.fv_range(fh)) corners.push_back(vh.idx());
    // fv_range starts at the face's halfedge, which add_face sets to the one ending at the
    // polygon's first corner: corners come in file order (tests/cpp/test_mesh_io.cpp).
    for (size_t k = 1; k + 1 < corners.size(); ++k) {
      triangles.emplace_back(corners[0], corners[k], corners[k + 1]);
    }
  }
  out.F.resize(static_cast<Index>(triangles.size()), 3);
  for (size_t t = 0; t < triangles.size(); ++t) {
    out.F.row(static_cast<Index>(t)) = triangles[t].transpose();
  }
  return out;
}

void write_mesh(const std::string& path, const VerticesRef& V, const FacesRef& F) {
  validate_vertices(V, "V");
  validate_faces(F, V.rows(), "F");
  require_supported_extension(path);

  PolyMesh mesh;
  std::vector<PolyMesh::VertexHandle> handles(static_cast<size_t>(V.rows()));
  for (Index i = 0; i < V.rows(); ++i) {
    handles[static_cast<size_t>(i)] = mesh.add_vertex(PolyMesh::Point(V(i, 0), V(i, 1), V(i, 2)));
  }
  for (Index f = 0; f < F.rows(); ++f) {
    const auto fh = mesh.add_face(handles[static_cast<size_t>(F(f, 0))],
                                  handles[static_cast<size_t>(F(f, 1))],
                                  handles[static_cast<size_t>(F(f, 2))]);
    if (!fh.is_valid()) {
      throw std::invalid_argument("F has a face that cannot be written (non-manifold or "
                                  "repeated vertices) at face " + std::to_string(f));
    }
  }

  // Temporary file beside the target, with the same extension so OpenMesh picks the format.
  // A random token keeps concurrent writers (threads or processes) off each other's files.
  static std::atomic<unsigned> counter{0};
  const std::string token = std::to_string(std::random_device{}()) + "-" + std::to_string(counter++);
  const std::filesystem::path target(path);
  const std::filesystem::path temporary =
      target.parent_path() / ("." + target.stem().string() + ".tmp-" + token +
                              target.extension().string());
  OpenMesh::IO::Options options;
  if (!OpenMesh::IO::write_mesh(mesh, temporary.string(), options, 17)) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw MeshFileError("mesh file " + path + " could not be written");
  }
  std::error_code ec;
  std::filesystem::rename(temporary, target, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw MeshFileError("mesh file " + path + " could not be written: " + ec.message());
  }
}

}  // namespace blendcore
