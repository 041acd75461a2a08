// One binding of `transfer` / `transfer_many` (and the properties every method shares) for
// all the transfer method classes: the paper's StructureAwareTransfer and the baselines.
//
// Each call converts its arrays with the GIL held (naming the argument in any ValueError),
// releases the GIL for the C++ core, and hands the result to NumPy without a copy:
//   transfer(reference_V, *extra)       (n_r, 3)    -> (n, 3)
//   transfer_many(references, *extra)   (k, n_r, 3) -> (k, n, 3)
// A method whose calls take extra Python arguments (the paper's reference_neutral, method and
// threads) describes them with a CallSettings type; PlainCall is the one for methods without.
#pragma once

#include <pybind11/pybind11.h>

#include <blendcore/types.hpp>
#include <utility>

#include "conversions.hpp"

namespace blendcore::python {

/// The CallSettings of a method whose transfer takes only the reference blendshape(s).
struct PlainCall {
  template <typename Method>
  Vertices transfer(const Method& self, const VerticesRef& reference) const {
    return self.transfer(reference);
  }
  template <typename Method>
  Vertices transfer_many(const Method& self, const VerticesRef& references, Index count) const {
    return self.transfer_many(references, count);
  }
};

/// Binds transfer, transfer_many, vertex_count, face_count and source_vertices on `cls`.
/// CallSettings is built from the extra Python arguments (types PyExtra..., named by
/// `extra_args`) with the GIL held, after the reference array is converted; its transfer() and
/// transfer_many() run with the GIL released.
template <typename Method, typename CallSettings = PlainCall, typename... PyExtra,
          typename PyClass, typename... ExtraArgs>
void bind_transfer_methods(PyClass& cls, const char* transfer_doc, const char* transfer_many_doc,
                           ExtraArgs&&... extra_args) {
  cls.def(
         "transfer",
         [](const Method& self, const py::handle& reference_V, PyExtra... extra) {
           const VerticesView reference = as_vertices(reference_V, "reference_V");
           const CallSettings settings{extra...};
           Vertices o;
           {
             py::gil_scoped_release release;
             o = settings.transfer(self, reference.map);
           }
           return to_numpy(std::move(o));
         },
         py::arg("reference_V"), extra_args..., transfer_doc)
      .def(
          "transfer_many",
          [](const Method& self, const py::handle& references, PyExtra... extra) {
            Index count = 0;
            const VerticesView stack = as_vertex_stack(references, "references", count);
            const CallSettings settings{extra...};
            Vertices o;
            {
              py::gil_scoped_release release;
              o = settings.transfer_many(self, stack.map, count);
            }
            return to_numpy_stack(std::move(o), count, self.vertex_count());
          },
          py::arg("references"), extra_args..., transfer_many_doc)
      .def_property_readonly("vertex_count", &Method::vertex_count)
      .def_property_readonly("face_count", &Method::face_count)
      .def_property_readonly("source_vertices",
                             [](const Method& self) { return Vertices(self.source_vertices()); });
}

}  // namespace blendcore::python
