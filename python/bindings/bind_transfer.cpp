// Bindings for blendcore/transfer/structure_aware_transfer.hpp (and fill_ordering.hpp's
// metis_available). The solver is built (and factorized) and every transfer runs with the
// GIL released, so Python threads can share one solver.
#include <pybind11/eigen.h>

#include <blendcore/linalg/fill_ordering.hpp>
#include <blendcore/transfer/structure_aware_transfer.hpp>
#include <memory>
#include <optional>

#include "bind_transfer_methods.hpp"
#include "conversions.hpp"
#include "docstrings.hpp"

namespace blendcore::python {
namespace {

/// The paper's per-call arguments: the reference neutral (relative mode when given), the
/// solve path ("fast" or "reference") and the thread count.
struct StructureAwareCall {
  StructureAwareCall(const py::object& reference_neutral, const std::string& method, int threads)
      : options{parse_transfer_method(method), threads} {
    if (!reference_neutral.is_none()) {
      neutral.emplace(as_vertices(reference_neutral, "reference_neutral"));
    }
  }
  Vertices transfer(const StructureAwareTransfer& self, const VerticesRef& reference) const {
    return neutral ? self.transfer(reference, neutral->map, options)
                   : self.transfer(reference, options);
  }
  Vertices transfer_many(const StructureAwareTransfer& self, const VerticesRef& references,
                         Index count) const {
    return neutral ? self.transfer_many(references, count, neutral->map, options)
                   : self.transfer_many(references, count, options);
  }
  TransferOptions options;
  std::optional<VerticesView> neutral;
};

}  // namespace

void bind_transfer(py::module_& m) {
  m.def("metis_available", &metis_available, doc::metis_available);
  py::class_<StructureAwareTransfer> solver(m, "StructureAwareTransfer", doc::solver);
  solver.def(py::init([](const py::handle& V, const py::handle& F, double lam,
                       const std::string& weighting, const std::string& ordering) {
             const GradientWeighting w = parse_gradient_weighting(weighting);
             const FillOrdering o = parse_fill_ordering(ordering);
             const VerticesView vertices = as_vertices(V, "V");
             const RowMatrixXi faces = as_faces(F, "F");
             py::gil_scoped_release release;
             return std::make_unique<StructureAwareTransfer>(vertices.map, faces, lam, w, o);
           }),
           py::arg("V"), py::arg("F"), py::arg("lam") = 1.0, py::arg("weighting") = "uniform",
           py::arg("ordering") = "auto");
  bind_transfer_methods<StructureAwareTransfer, StructureAwareCall, const py::object&,
                        const std::string&, int>(
      solver, doc::transfer, doc::transfer_many, py::arg("reference_neutral") = py::none(),
      py::arg("method") = "fast", py::arg("threads") = 0);
  solver.def(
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
      .def_property_readonly("lam", &StructureAwareTransfer::lam)
      .def_property_readonly("weighting",
                             [](const StructureAwareTransfer& self) {
                               return std::string(to_string(self.weighting()));
                             })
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
