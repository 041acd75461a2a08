// Bindings for correspondence/correspondence.hpp (and, below it, the fit): conversion and
// checks at the edge, the work in C++ with the GIL released.
#include <pybind11/eigen.h>
#include <pybind11/stl.h>

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/io/validation.hpp>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "conversions.hpp"

namespace blendcore::python {
namespace {

/// A 1-D integer array -> int indices (values checked against int's range here, against the
/// mesh by the core).
std::vector<int> as_int_vector(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a || a.ndim() != 1 || std::string("iu").find(a.dtype().kind()) == std::string::npos) {
    throw std::invalid_argument(std::string(name) + " must be a 1-D integer array");
  }
  auto wide = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<int> out(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < out.size(); ++i) {
    const long long v = wide.data()[i];
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
      throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) + "] = " +
                                  std::to_string(v) + " is out of range");
    }
    out[i] = static_cast<int>(v);
  }
  return out;
}

/// A 1-D bool (or 0/1 integer) array -> 0/1 bytes.
std::vector<std::uint8_t> as_flag_vector(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a || a.ndim() != 1 || std::string("biu").find(a.dtype().kind()) == std::string::npos) {
    throw std::invalid_argument(std::string(name) + " must be a 1-D bool array");
  }
  auto wide = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<std::uint8_t> out(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < out.size(); ++i) {
    const long long v = wide.data()[i];
    if (v != 0 && v != 1) {
      throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) +
                                  "] must be 0 or 1 (bool), got " + std::to_string(v));
    }
    out[i] = static_cast<std::uint8_t>(v);
  }
  return out;
}

Vertices as_n_by_3(const py::handle& obj, const char* name) {
  const VerticesView v = as_vertices(obj, name);
  if (v.map.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have shape (n, 3), got " +
                                shape_string(v.map.rows(), v.map.cols()));
  }
  return Vertices(v.map);
}

Faces as_triangles(const py::handle& obj, const char* name) {
  const RowMatrixXi f = as_faces(obj, name);
  if (f.cols() != 3) {
    throw std::invalid_argument(std::string(name) + " must have shape (m, 3), got " +
                                shape_string(f.rows(), f.cols()));
  }
  return Faces(f);
}

Similarity as_similarity(double scale, const py::handle& rotation, const py::handle& translation) {
  Similarity s;
  s.scale = scale;
  const VerticesView r = as_vertices(rotation, "rotation");
  if (r.map.rows() != 3 || r.map.cols() != 3) {
    throw std::invalid_argument("rotation must have shape (3, 3), got " +
                                shape_string(r.map.rows(), r.map.cols()));
  }
  s.rotation = r.map;
  py::array t = py::array::ensure(translation);
  if (!t || t.ndim() != 1 || t.shape(0) != 3 ||
      std::string("fiu").find(t.dtype().kind()) == std::string::npos) {
    throw std::invalid_argument("translation must be a real array of shape (3,)");
  }
  auto td = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(t);
  s.translation = Eigen::Vector3d(td.data()[0], td.data()[1], td.data()[2]);
  validate_similarity(s, "similarity");
  return s;
}

}  // namespace

void bind_correspondence(py::module_& m) {
  py::class_<Correspondence> cls(m, "Correspondence",
                                 "A dense correspondence: for every source vertex a point on the "
                                 "reference surface (see blendcore.Correspondence).");
  cls.def(py::init([](const py::handle& reference_triangles, const py::handle& barycentric,
                      const py::handle& covered, double scale, const py::handle& rotation,
                      const py::handle& translation, const py::handle& fitted_reference,
                      const py::handle& reference_faces) {
            std::vector<int> t = as_int_vector(reference_triangles, "reference_triangles");
            Vertices w = as_n_by_3(barycentric, "barycentric");
            std::vector<std::uint8_t> c = as_flag_vector(covered, "covered");
            Similarity s = as_similarity(scale, rotation, translation);
            Vertices fitted = as_n_by_3(fitted_reference, "fitted_reference");
            Faces f = as_triangles(reference_faces, "reference_faces");
            return Correspondence(std::move(t), std::move(w), std::move(c), s, std::move(fitted),
                                  std::move(f));
          }),
          py::arg("reference_triangles"), py::arg("barycentric"), py::arg("covered"),
          py::arg("scale"), py::arg("rotation"), py::arg("translation"),
          py::arg("fitted_reference"), py::arg("reference_faces"))
      .def(py::init<const Correspondence&>(), py::arg("other"), "A copy of another correspondence.")
      .def_property_readonly("source_vertex_count", &Correspondence::source_vertex_count)
      .def_property_readonly("reference_vertex_count", &Correspondence::reference_vertex_count)
      .def_property_readonly("reference_triangles",
                             [](const Correspondence& self) {
                               const auto& t = self.reference_triangles();
                               py::array_t<std::int64_t> out(static_cast<py::ssize_t>(t.size()));
                               std::copy(t.begin(), t.end(), out.mutable_data());
                               return out;
                             })
      .def_property_readonly("barycentric",
                             [](const Correspondence& self) { return to_numpy(Vertices(self.barycentric())); })
      .def_property_readonly("covered",
                             [](const Correspondence& self) {
                               const auto& c = self.covered();
                               py::array_t<bool> out(static_cast<py::ssize_t>(c.size()));
                               for (size_t i = 0; i < c.size(); ++i) out.mutable_data()[i] = c[i] != 0;
                               return out;
                             })
      .def_property_readonly("scale", [](const Correspondence& self) { return self.similarity().scale; })
      .def_property_readonly("rotation",
                             [](const Correspondence& self) { return Eigen::Matrix3d(self.similarity().rotation); })
      .def_property_readonly("translation",
                             [](const Correspondence& self) { return Eigen::Vector3d(self.similarity().translation); })
      .def_property_readonly("fitted_reference",
                             [](const Correspondence& self) { return to_numpy(Vertices(self.fitted_reference())); })
      .def_property_readonly("reference_faces",
                             [](const Correspondence& self) { return Faces(self.reference_faces()); })
      .def(
          "sample",
          [](const Correspondence& self, const py::handle& X) {
            py::array a = py::array::ensure(X);
            if (a && a.ndim() == 3) {
              Index count = 0;
              const VerticesView stack = as_vertex_stack(X, "X", count);
              if (count < 1) throw std::invalid_argument("X must hold at least one (n_r, 3) block");
              Vertices out;
              {
                py::gil_scoped_release release;
                out = self.sample_many(stack.map, count);
              }
              return to_numpy_stack(std::move(out), count, self.source_vertex_count());
            }
            const VerticesView v = as_vertices(X, "X");
            Vertices out;
            {
              py::gil_scoped_release release;
              out = self.sample(v.map);
            }
            return to_numpy(std::move(out));
          },
          py::arg("X"),
          "sample(X) -> (n, 3) or (k, n, 3): reference-vertex data (n_r, 3) or (k, n_r, 3) at the "
          "source vertices' points.");
}

}  // namespace blendcore::python
