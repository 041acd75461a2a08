// Bindings for blendcore/transfer/gradient_operator.hpp, cdf_table.hpp and transfer_error.hpp: the
// free functions. Sparse results are copied to scipy.sparse (csc) once per call.
#include <pybind11/eigen.h>

#include <blendcore/transfer/cdf_table.hpp>
#include <blendcore/transfer/gradient_operator.hpp>
#include <blendcore/transfer/transfer_error.hpp>

#include "conversions.hpp"
#include "docstrings.hpp"

namespace blendcore::python {

void bind_operators(py::module_& m) {
  m.def(
      "gradient_operator",
      [](const py::handle& V, const py::handle& F) {
        const VerticesView vertices = as_vertices(V, "V");
        const RowMatrixXi faces = as_faces(F, "F");
        SparseMatrix G;
        {
          py::gil_scoped_release release;
          G = gradient_operator(vertices.map, faces);
        }
        return G;
      },
      py::arg("V"), py::arg("F"), doc::gradient_operator);

  m.def(
      "gradient_energy",
      [](const py::handle& V, const py::handle& F, const std::string& weighting) {
        const GradientWeighting w = parse_gradient_weighting(weighting);
        const VerticesView vertices = as_vertices(V, "V");
        const RowMatrixXi faces = as_faces(F, "F");
        SparseMatrix K;
        {
          py::gil_scoped_release release;
          K = gradient_energy(vertices.map, faces, w);
        }
        return K;
      },
      py::arg("V"), py::arg("F"), py::arg("weighting") = "uniform", doc::gradient_energy);

  m.def(
      "face_areas",
      [](const py::handle& V, const py::handle& F) {
        const VerticesView vertices = as_vertices(V, "V");
        const RowMatrixXi faces = as_faces(F, "F");
        py::gil_scoped_release release;
        return Eigen::VectorXd(face_areas(vertices.map, faces));
      },
      py::arg("V"), py::arg("F"), doc::face_areas);

  m.def(
      "cdf_transfer",
      [](const py::handle& source_V, const py::handle& reference_V) {
        const VerticesView source = as_vertices(source_V, "source_V");
        const VerticesView reference = as_vertices(reference_V, "reference_V");
        Vertices f;
        {
          py::gil_scoped_release release;
          f = cdf_transfer(source.map, reference.map);
        }
        return to_numpy(std::move(f));
      },
      py::arg("source_V"), py::arg("reference_V"), doc::cdf_transfer);

  py::class_<CdfTable>(m, "CdfTable", doc::cdf_table)
      .def(py::init([](const py::handle& V) {
             const VerticesView vertices = as_vertices(V, "V");
             py::gil_scoped_release release;
             return CdfTable(vertices.map);
           }),
           py::arg("V"))
      .def_property_readonly("size", &CdfTable::size)
      .def_property_readonly("sorted", [](const CdfTable& t) { return Vertices(t.sorted()); })
      .def_property_readonly("levels", [](const CdfTable& t) { return Vertices(t.levels()); })
      .def("quantile", &CdfTable::quantile, py::arg("axis"), py::arg("u"))
      .def("cdf", &CdfTable::cdf, py::arg("axis"), py::arg("x"))
      .def("__len__", &CdfTable::size);

  py::class_<TransferError>(m, "TransferError", doc::transfer_error_result)
      .def_readonly("total", &TransferError::total)
      .def_readonly("distribution", &TransferError::distribution)
      .def_readonly("gradient", &TransferError::gradient)
      .def("__iter__",
           [](const TransferError& e) {
             return py::iter(py::make_tuple(e.total, e.distribution, e.gradient));
           })
      .def("__len__", [](const TransferError&) { return 3; })
      .def("__getitem__",
           [](const TransferError& e, int i) {
             const double values[3] = {e.total, e.distribution, e.gradient};
             if (i < 0) i += 3;
             if (i < 0 || i > 2) throw py::index_error("TransferError has 3 entries");
             return values[i];
           })
      .def("__repr__", [](const TransferError& e) {
        return "TransferError(total=" + std::to_string(e.total) +
               ", distribution=" + std::to_string(e.distribution) +
               ", gradient=" + std::to_string(e.gradient) + ")";
      });

  m.def(
      "transfer_error",
      [](const py::handle& output_V, const py::handle& reference_V, const py::handle& source_V,
         const py::handle& F, double lam, const std::string& weighting) {
        const GradientWeighting w = parse_gradient_weighting(weighting);
        const VerticesView output = as_vertices(output_V, "output_V");
        const VerticesView reference = as_vertices(reference_V, "reference_V");
        const VerticesView source = as_vertices(source_V, "source_V");
        const RowMatrixXi faces = as_faces(F, "F");
        py::gil_scoped_release release;
        return transfer_error(output.map, reference.map, source.map, faces, lam, w);
      },
      py::arg("output_V"), py::arg("reference_V"), py::arg("source_V"), py::arg("F"),
      py::arg("lam") = 1.0, py::arg("weighting") = "uniform", doc::transfer_error);

  m.def(
      "distribution_error",
      [](const py::handle& output_V, const py::handle& reference_V) {
        const VerticesView output = as_vertices(output_V, "output_V");
        const VerticesView reference = as_vertices(reference_V, "reference_V");
        py::gil_scoped_release release;
        return distribution_error(output.map, reference.map);
      },
      py::arg("output_V"), py::arg("reference_V"), doc::distribution_error);
}

}  // namespace blendcore::python
