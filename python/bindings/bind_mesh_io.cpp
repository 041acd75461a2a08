// Bindings for blendcore/io/mesh_io.hpp.
#include <pybind11/stl/filesystem.h>

#include <blendcore/io/mesh_io.hpp>

#include "conversions.hpp"
#include "docstrings.hpp"

namespace blendcore::python {

void bind_mesh_io(py::module_& m) {
  m.def(
      "read_mesh",
      [](const std::filesystem::path& path) {
        TriangleMesh mesh;
        {
          py::gil_scoped_release release;
          mesh = read_mesh(path.string());
        }
        Faces F = std::move(mesh.F);
        return py::make_tuple(to_numpy(std::move(mesh.V)),
                              py::array_t<int>({F.rows(), Index(3)}, F.data()));
      },
      py::arg("path"), doc::read_mesh);

  m.def(
      "write_mesh",
      [](const std::filesystem::path& path, const py::handle& V, const py::handle& F) {
        const VerticesView vertices = as_vertices(V, "V");
        const RowMatrixXi faces = as_faces(F, "F");
        py::gil_scoped_release release;
        write_mesh(path.string(), vertices.map, faces);
      },
      py::arg("path"), py::arg("V"), py::arg("F"), doc::write_mesh);
}

}  // namespace blendcore::python
