// Bindings for blendcore/transfer/structure_aware_transfer.hpp (and fill_ordering.hpp's
// metis_available). The solver is built (and factorized) and every transfer runs with the
// GIL released, so Python threads can share one solver.
#include <pybind11/eigen.h>

#include <blendcore/linalg/fill_ordering.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <memory>
#include <optional>

#include "conversions.hpp"
#include "docstrings.hpp"

namespace blendcore::python {

void bind_transfer(py::module_& m) {
  m.def("metis_available", &metis_available, doc::metis_available);
  py::class_<StructureAwareTransfer>(m, "StructureAwareTransfer", doc::solver)
      .def(py::init([](const py::handle& V, const py::handle& F, double lam,
                       const std::string& weighting, const std::string& ordering) {
             const GradientWeighting w = parse_gradient_weighting(weighting);
             const FillOrdering o = parse_fill_ordering(ordering);
             const VerticesView vertices = as_vertices(V, "V");
             const RowMatrixXi faces = as_faces(F, "F");
             py::gil_scoped_release release;
             return std::make_unique<StructureAwareTransfer>(vertices.map, faces, lam, w, o);
           }),
           py::arg("V"), py::arg("F"), py::arg("lam") = 1.0, py::arg("weighting") = "uniform",
           py::arg("ordering") = "auto")
      .def(
          "transfer",
          [](const StructureAwareTransfer& self, const py::handle& reference_V,
             const py::object& reference_neutral, const std::string& method, int threads) {
            const TransferOptions options{parse_transfer_method(method), threads};
            const VerticesView reference = as_vertices(reference_V, "reference_V");
            Vertices o;
            if (reference_neutral.is_none()) {
              py::gil_scoped_release release;
              o = self.transfer(reference.map, options);
            } else {
              const VerticesView neutral = as_vertices(reference_neutral, "reference_neutral");
              py::gil_scoped_release release;
              o = self.transfer(reference.map, neutral.map, options);
            }
            return to_numpy(std::move(o));
          },
          py::arg("reference_V"), py::arg("reference_neutral") = py::none(),
          py::arg("method") = "fast", py::arg("threads") = 0, doc::transfer)
      .def(
          "transfer_many",
          [](const StructureAwareTransfer& self, const py::handle& references,
             const py::object& reference_neutral, const std::string& method, int threads) {
            const TransferOptions options{parse_transfer_method(method), threads};
            Index count = 0;
            const VerticesView stack = as_vertex_stack(references, "references", count);
            Vertices o;
            if (reference_neutral.is_none()) {
              py::gil_scoped_release release;
              o = self.transfer_many(stack.map, count, options);
            } else {
              const VerticesView neutral = as_vertices(reference_neutral, "reference_neutral");
              py::gil_scoped_release release;
              o = self.transfer_many(stack.map, count, neutral.map, options);
            }
            return to_numpy_stack(std::move(o), count, self.vertex_count());
          },
          py::arg("references"), py::arg("reference_neutral") = py::none(),
          py::arg("method") = "fast", py::arg("threads") = 0, doc::transfer_many)
      .def(
          "maintain_gradients",
          [](const StructureAwareTransfer& self, const py::handle& f) {
            const VerticesView intermediate = as_vertices(f, "f");
            Vertices o;
            {
              py::gil_scoped_release release;
              o = self.maintain_gradients(intermediate.map);
            }
            return to_numpy(std::move(o));
          },
          py::arg("f"), doc::maintain_gradients)
      .def_property_readonly("vertex_count", &StructureAwareTransfer::vertex_count)
      .def_property_readonly("face_count", &StructureAwareTransfer::face_count)
      .def_property_readonly("lam", &StructureAwareTransfer::lam)
      .def_property_readonly("weighting",
                             [](const StructureAwareTransfer& self) {
                               return std::string(to_string(self.weighting()));
                             })
      .def_property_readonly(
          "source_vertices",
          [](const StructureAwareTransfer& self) { return Vertices(self.source_vertices()); })
      .def_property_readonly("factor_nonzeros", &StructureAwareTransfer::factor_nonzeros)
      .def_property_readonly("fill_ordering",
                             [](const StructureAwareTransfer& self) {
                               return std::string(to_string(self.fill_ordering()));
                             })
      .def("system_matrix",
           [](const StructureAwareTransfer& self) { return SparseMatrix(self.system_matrix()); })
      .def("__repr__", [](const StructureAwareTransfer& self) {
        return "StructureAwareTransfer(vertex_count=" + std::to_string(self.vertex_count()) +
               ", face_count=" + std::to_string(self.face_count()) +
               ", lam=" + std::to_string(self.lam()) + ", weighting=\"" +
               to_string(self.weighting()) + "\", fill_ordering=\"" +
               to_string(self.fill_ordering()) + "\")";
      });
}

}  // namespace blendcore::python
