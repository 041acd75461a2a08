#include "blendcore/io/mesh_io.hpp"

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>

#include <OpenMesh/Core/System/omstream.hh>

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <atomic>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "blendcore/errors.hpp"
#include "blendcore/io/validation.hpp"
#include "io/mesh_file_check.hpp"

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

/// Reads the whole file (bounded by its actual size, which was just measured).
std::string read_file_bytes(const std::string& path, std::uintmax_t size) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw FileNotFoundError("mesh file " + path + " cannot be opened for reading");
  std::string data(static_cast<size_t>(size), '\0');
  in.read(data.data(), static_cast<std::streamsize>(size));
  data.resize(static_cast<size_t>(in.gcount()));
  return data;
}

/// The exact bytes that were checked, as a file OpenMesh can open by name: an anonymous
/// in-memory file (memfd) reached through a symlink "mesh<ext>" in a private temporary
/// folder (OpenMesh picks the reader by the name's extension). So OpenMesh parses what
/// check_mesh_file accepted even if the original file is replaced meanwhile (an atomic
/// rename by a writer), and an OBJ's `mtllib` is looked up in the empty private folder, so
/// no other file is ever opened. Falls back to the original path where memfd or /proc are
/// unavailable.
class CheckedCopy {
 public:
  CheckedCopy(const std::string& original, const std::string& extension, const std::string& bytes)
      : path_(original) {
    fd_ = ::memfd_create("blendcore-mesh", MFD_CLOEXEC);
    if (fd_ < 0) return;
    size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return;
      done += static_cast<size_t>(n);
    }
    std::error_code ec;
    const std::filesystem::path base = std::filesystem::temp_directory_path(ec);
    if (ec) return;
    std::string pattern = (base / "blendcore-read-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) return;
    folder_ = pattern;
    const std::string link = folder_ + "/mesh" + extension;
    if (::symlink(("/proc/self/fd/" + std::to_string(fd_)).c_str(), link.c_str()) != 0) return;
    if (!std::ifstream(link).good()) {
      ::unlink(link.c_str());
      return;
    }
    link_ = link;
    path_ = link;
  }
  ~CheckedCopy() {
    if (!link_.empty()) ::unlink(link_.c_str());
    if (!folder_.empty()) ::rmdir(folder_.c_str());
    if (fd_ >= 0) ::close(fd_);
  }
  CheckedCopy(const CheckedCopy&) = delete;
  CheckedCopy& operator=(const CheckedCopy&) = delete;
  /// The name to hand to OpenMesh.
  const std::string& path() const { return path_; }

 private:
  int fd_ = -1;
  std::string folder_;
  std::string link_;
  std::string path_;
};

/// OpenMesh's readers and writers are singletons with mutable state, and its omerr/omlog/
/// omout streams are global: one blendcore I/O call at a time goes through OpenMesh.
std::mutex& openmesh_mutex() {
  static std::mutex m;
  return m;
}

/// While alive (and with openmesh_mutex held), everything OpenMesh writes to omerr, omout
/// and omlog goes into text() instead of the process's stderr/stdout, so that it can become
/// part of an exception message rather than noise in a batch log. The streams' buffers are
/// swapped (std::ostream::rdbuf) rather than their targets re-connected: OpenMesh's
/// mostream::disconnect leaks the target it removes.
class CapturedOpenMeshLog {
 public:
  CapturedOpenMeshLog()
      : err_(omerr().rdbuf(&buffer_)), out_(omout().rdbuf(&buffer_)),
        log_(omlog().rdbuf(&buffer_)) {}
  ~CapturedOpenMeshLog() {
    omerr().rdbuf(err_);
    omout().rdbuf(out_);
    omlog().rdbuf(log_);
  }
  CapturedOpenMeshLog(const CapturedOpenMeshLog&) = delete;
  CapturedOpenMeshLog& operator=(const CapturedOpenMeshLog&) = delete;

  /// What OpenMesh said, on one line, shortened; empty if nothing.
  std::string text() const {
    std::string s = buffer_.str();
    for (char& c : s) {
      if (c == '\n' || c == '\r' || c == '\t') c = ' ';
    }
    while (!s.empty() && s.back() == ' ') s.pop_back();
    size_t lead = 0;
    while (lead < s.size() && s[lead] == ' ') ++lead;
    s.erase(0, lead);
    if (s.size() > 400) s = s.substr(0, 400) + "...";
    return s;
  }

 private:
  std::stringbuf buffer_;
  std::streambuf* err_;
  std::streambuf* out_;
  std::streambuf* log_;
};

std::string with_log(const std::string& message, const std::string& log) {
  return log.empty() ? message : message + " (OpenMesh: " + log + ")";
}

/// Writes `bytes` to a new temporary file beside `path` (same folder, so rename is atomic),
/// fsyncs it and renames it over `path`. On any failure the temporary file is removed and
/// MeshFileError names the target and the reason; the target is then untouched.
void write_file_atomically(const std::string& path, const std::string& bytes) {
  // A random token keeps concurrent writers (threads or processes) off each other's files.
  static std::atomic<unsigned> counter{0};
  const std::string token =
      std::to_string(std::random_device{}()) + "-" + std::to_string(counter++);
  const std::filesystem::path target(path);
  const std::filesystem::path temporary =
      target.parent_path() / ("." + target.filename().string() + ".tmp-" + token);
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0) {
    throw MeshFileError("mesh file " + path + " could not be written: " +
                        std::error_code(errno, std::generic_category()).message());
  }
  auto give_up = [&](int error) {
    if (fd >= 0) ::close(fd);
    ::unlink(temporary.c_str());
    throw MeshFileError("mesh file " + path + " could not be written: " +
                        std::error_code(error, std::generic_category()).message());
  };
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) give_up(n < 0 ? errno : EIO);
    done += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) give_up(errno);
  if (::close(fd) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    throw MeshFileError("mesh file " + path + " could not be written: " +
                        std::error_code(error, std::generic_category()).message());
  }
  if (::rename(temporary.c_str(), target.c_str()) != 0) {
    const int error = errno;
    ::unlink(temporary.c_str());
    throw MeshFileError("mesh file " + path + " could not be written: " +
                        std::error_code(error, std::generic_category()).message());
  }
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
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw FileNotFoundError("mesh file " + path + " cannot be read: " + ec.message());
  if (size == 0) throw MeshFileError("mesh file " + path + " is empty");
  if (size > static_cast<std::uintmax_t>(std::numeric_limits<std::streamsize>::max() / 2)) {
    throw MeshFileError("mesh file " + path + " is too large");
  }

  // Structural pre-check of the bytes (bounded counts, no truncation, nothing OpenMesh would
  // misread); see mesh_file_check.hpp. OpenMesh then parses the same file.
  const std::string extension = lowercase_extension(path);
  const std::string bytes = read_file_bytes(path, size);
  const detail::ExpectedCounts expected = detail::check_mesh_file(path, extension, bytes);
  const CheckedCopy checked(path, extension, bytes);
  // OpenMesh's OBJ reader opens every material library by plain concatenation with the
  // folder of the file it reads; a FIFO or device there would block or stream forever.
  const std::string folder = checked.path().substr(0, checked.path().rfind('/') + 1);
  for (const std::string& library : expected.material_libraries) {
    const std::string target = (folder.empty() ? std::string("./") : folder) + library;
    std::error_code status_error;
    const auto status = std::filesystem::status(target, status_error);
    if (!status_error && std::filesystem::exists(status) &&
        !std::filesystem::is_regular_file(status)) {
      throw MeshFileError("mesh file " + path + " is not a valid OBJ file: its material "
                          "library '" + library + "' is not a regular file");
    }
  }

  PolyMesh mesh;
  std::string log;
  {
    std::lock_guard<std::mutex> lock(openmesh_mutex());
    CapturedOpenMeshLog capture;
    OpenMesh::IO::Options options;  // positions and connectivity only: no vertex splitting
    const bool ok = OpenMesh::IO::read_mesh(mesh, checked.path(), options);
    log = capture.text();
    // Messages name the private copy; name the user's file instead.
    for (size_t at = log.find(checked.path()); at != std::string::npos && checked.path() != path;
         at = log.find(checked.path(), at + path.size())) {
      log.replace(at, checked.path().size(), path);
    }
    if (!ok) throw MeshFileError(with_log("mesh file " + path + " could not be parsed as a mesh", log));
  }
  const Index vertex_count = static_cast<Index>(mesh.n_vertices());
  const Index polygon_count = static_cast<Index>(mesh.n_faces());

  // OpenMesh appends copies of the corners of faces it cannot add manifoldly; that would
  // change the vertex order and count, which a blendshape set cannot survive.
  Index nonmanifold_faces = 0;
  for (const auto fh : mesh.faces()) {
    if (mesh.status(fh).fixed_nonmanifold()) ++nonmanifold_faces;
  }
  if (nonmanifold_faces > 0) {
    throw MeshFileError(with_log(
        "mesh file " + path + " has " + std::to_string(nonmanifold_faces) +
            " non-manifold face(s) (e.g. duplicate faces, or more than two faces on an edge); "
            "reading it would duplicate vertices and break the vertex order (repair the mesh "
            "first)",
        log));
  }
  // OpenMesh silently drops faces it cannot add (invalid or repeated indices) and vertex
  // lines it cannot parse: compare with what the file holds.
  if ((expected.vertices >= 0 && expected.vertices != vertex_count) ||
      (expected.polygons >= 0 && expected.polygons != polygon_count)) {
    throw MeshFileError(with_log(
        "mesh file " + path + " has " + std::to_string(expected.vertices) + " vertices and " +
            std::to_string(expected.polygons) + " faces, but only " +
            std::to_string(vertex_count) + " and " + std::to_string(polygon_count) +
            " could be read (malformed vertex lines, or faces with invalid or repeated "
            "indices?)",
        log));
  }
  if (vertex_count == 0) throw MeshFileError(with_log("mesh file " + path + " has no vertices", log));
  if (polygon_count == 0) throw MeshFileError(with_log("mesh file " + path + " has no faces", log));
  if (vertex_count > std::numeric_limits<int>::max()) {
    throw MeshFileError("mesh file " + path + " has too many vertices");
  }

  TriangleMesh out;
  out.V.resize(vertex_count, 3);
  for (const auto vh : mesh.vertices()) {
    const auto& p = mesh.point(vh);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      throw MeshFileError("mesh file " + path + " has a non-finite coordinate at vertex " +
                          std::to_string(vh.idx()));
    }
    out.V.row(vh.idx()) << p[0], p[1], p[2];
  }
  std::vector<int> corners;
  std::vector<Eigen::Vector3i> triangles;
  triangles.reserve(static_cast<size_t>(2 * polygon_count));
  for (const auto fh : mesh.faces()) {
    corners.clear();
    for (const auto vh : mesh.fv_range(fh)) corners.push_back(vh.idx());
    // fv_range starts at the face's halfedge, which add_face sets to the one ending at the
    // polygon's first corner: corners come in file order (tests/cpp/io/test_mesh_io.cpp).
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

  // OpenMesh formats the file in memory (its writers do not report a full disk or a failed
  // write); the bytes then go to a temporary file beside the target that is fsync'ed and
  // renamed over it only once complete, so a failed write never leaves a partial file.
  std::ostringstream formatted(std::ios::out | std::ios::binary);
  {
    std::lock_guard<std::mutex> lock(openmesh_mutex());
    CapturedOpenMeshLog capture;  // add_face and the writers report on omerr
    PolyMesh mesh;
    std::vector<PolyMesh::VertexHandle> handles(static_cast<size_t>(V.rows()));
    for (Index i = 0; i < V.rows(); ++i) {
      handles[static_cast<size_t>(i)] =
          mesh.add_vertex(PolyMesh::Point(V(i, 0), V(i, 1), V(i, 2)));
    }
    for (Index f = 0; f < F.rows(); ++f) {
      const auto fh = mesh.add_face(handles[static_cast<size_t>(F(f, 0))],
                                    handles[static_cast<size_t>(F(f, 1))],
                                    handles[static_cast<size_t>(F(f, 2))]);
      if (!fh.is_valid()) {
        throw std::invalid_argument(with_log(
            "F has a face that cannot be written (non-manifold, duplicate or with repeated "
            "vertices) at face " + std::to_string(f),
            capture.text()));
      }
    }
    OpenMesh::IO::Options options;
    const bool ok =
        OpenMesh::IO::write_mesh(mesh, formatted, lowercase_extension(path), options, 9);
    if (!ok || !formatted) {
      throw MeshFileError(
          with_log("mesh file " + path + " could not be formatted", capture.text()));
    }
  }
  write_file_atomically(path, formatted.str());
}

}  // namespace blendcore
