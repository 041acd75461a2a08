// libFuzzer target for blendcore::read_mesh, the project's one entry point to OpenMesh's
// readers. Built once per format (BLENDCORE_FUZZ_EXTENSION = ".obj", ".ply", ".off", ".stl"):
// each input is written to a private temporary file with that extension and read back.
//
// A finding is anything but a clean result or one of the documented exceptions: a crash or
// sanitizer report, an uncaught exception (std::bad_alloc included: memory must stay bounded
// by the file's size), a hang (-timeout), memory beyond -rss_limit_mb, or a "successful" read
// that breaks read_mesh's contract (non-finite coordinates, indices out of range, no faces).
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <blendcore/errors.hpp>
#include <blendcore/io/mesh_io.hpp>

#ifndef BLENDCORE_FUZZ_EXTENSION
#error "define BLENDCORE_FUZZ_EXTENSION, e.g. \".obj\""
#endif

namespace {

const std::string& scratch_path() {
  static const std::string path = [] {
    const char* dir = std::getenv("TMPDIR");
    return std::string(dir != nullptr && *dir != '\0' ? dir : "/tmp") + "/blendcore-fuzz-" +
           std::to_string(::getpid()) + BLENDCORE_FUZZ_EXTENSION;
  }();
  return path;
}

[[noreturn]] void contract_broken(const char* what) {
  std::fprintf(stderr, "read_mesh broke its contract: %s\n", what);
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string& path = scratch_path();
  {
    std::FILE* out = std::fopen(path.c_str(), "wb");
    if (out == nullptr) return 0;
    if (size > 0) std::fwrite(data, 1, size, out);
    std::fclose(out);
  }
  try {
    const blendcore::TriangleMesh mesh = blendcore::read_mesh(path);
    if (mesh.V.rows() < 1 || mesh.F.rows() < 1) contract_broken("empty mesh returned");
    if (!mesh.V.allFinite()) contract_broken("non-finite coordinate returned");
    if (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= mesh.V.rows()) {
      contract_broken("face index out of range returned");
    }
  } catch (const blendcore::MeshFileError&) {
    // the documented outcome for a file that is not a readable mesh
  } catch (const blendcore::FileNotFoundError&) {
    contract_broken("FileNotFoundError for a file that exists");
  }
  // Anything else (std::bad_alloc, std::length_error, ...) escapes and aborts: a finding.
  std::remove(path.c_str());
  return 0;
}
