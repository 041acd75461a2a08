// blendcore._core — the compiled half of the Python package. Each bind_*.cpp binds one
// header of cpp/include/blendcore; this file only assembles them and maps exceptions.
#include <pybind11/pybind11.h>

#include <blendcore/errors.hpp>

namespace py = pybind11;

namespace blendcore::python {
void bind_mesh_io(py::module_& m);
void bind_operators(py::module_& m);
void bind_transfer(py::module_& m);
void bind_expression_cloning(py::module_& m);
void bind_deformation_transfer(py::module_& m);
void bind_correspondence(py::module_& m);
void bind_animation(py::module_& m);
void bind_parts(py::module_& m);
}  // namespace blendcore::python

PYBIND11_MODULE(_core, m) {
  m.doc() = "blendcore's C++ core (use the blendcore package, not this module)";
  // std::invalid_argument (and MeshFileError, derived from it) -> ValueError: pybind11's default.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const blendcore::FileNotFoundError& e) {
      PyErr_SetString(PyExc_FileNotFoundError, e.what());
    } catch (const blendcore::NumericalError& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });
  blendcore::python::bind_mesh_io(m);
  blendcore::python::bind_operators(m);
  blendcore::python::bind_transfer(m);
  blendcore::python::bind_expression_cloning(m);
  blendcore::python::bind_deformation_transfer(m);
  blendcore::python::bind_correspondence(m);
  blendcore::python::bind_animation(m);
  blendcore::python::bind_parts(m);
  m.attr("__version__") = BLENDCORE_VERSION_INFO;
}
