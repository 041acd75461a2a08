#include "conversions.hpp"

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/io/validation.hpp>

#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace blendcore::python {
namespace {

std::string shape_of(const py::array& a) {
  std::ostringstream out;
  out << "(";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) out << (d ? ", " : "") << a.shape(d);
  if (a.ndim() == 1) out << ",";
  out << ")";
  return out.str();
}

py::array as_array(const py::handle& obj, const char* name, const char* expected) {
  py::array a = py::array::ensure(obj);
  if (!a) {
    throw std::invalid_argument(std::string(name) + " must be an array of shape " + expected +
                                ", got an object of type " +
                                std::string(py::str(py::type::of(obj).attr("__name__"))));
  }
  return a;
}

void require_kind(const py::array& a, const char* name, const char* kinds, const char* what) {
  const char kind = a.dtype().kind();
  if (std::string(kinds).find(kind) == std::string::npos) {
    throw std::invalid_argument(std::string(name) + " must hold " + what + ", got dtype " +
                                std::string(py::str(a.dtype())));
  }
}

/// Array::ensure(a), or std::invalid_argument naming the argument and NumPy's reason (ensure
/// swallows it: e.g. an overflow to inf reported as an error under warnings-as-errors, or
/// a MemoryError).
template <typename Array>
Array converted(const py::array& a, const char* name, const char* dtype) {
  auto out = Array::ensure(a);
  if (out) return out;
  std::string reason = "NumPy refused the conversion";
  try {
    py::module_::import("numpy").attr("ascontiguousarray")(a, py::arg("dtype") = dtype);
  } catch (py::error_already_set& e) {
    reason = e.what();
    reason = reason.substr(0, reason.find('\n'));
  }
  throw std::invalid_argument(std::string(name) + " could not be converted to " + dtype + ": " +
                              reason);
}

VerticesView view_of(const py::array& a, Index rows, Index cols, const char* name) {
  return VerticesView(converted<VerticesView::Array>(a, name, "float64"), rows, cols);
}

}  // namespace

VerticesView as_vertices(const py::handle& obj, const char* name) {
  py::array a = as_array(obj, name, "(n, 3)");
  require_kind(a, name, "fiu", "real numbers (float or int)");
  if (a.ndim() != 2) {
    throw std::invalid_argument(std::string(name) + " must have shape (n, 3), got " + shape_of(a));
  }
  return view_of(a, a.shape(0), a.shape(1), name);
}

VerticesView as_vertex_stack(const py::handle& obj, const char* name, Index& count) {
  py::array a = as_array(obj, name, "(k, n, 3)");
  require_kind(a, name, "fiu", "real numbers (float or int)");
  if (a.ndim() != 3 || a.shape(2) != 3) {
    throw std::invalid_argument(std::string(name) + " must have shape (k, n, 3), got " +
                                shape_of(a));
  }
  count = a.shape(0);
  return view_of(a, a.shape(0) * a.shape(1), 3, name);
}

RowMatrixXi as_faces(const py::handle& obj, const char* name) {
  py::array a = as_array(obj, name, "(m, 3)");
  require_kind(a, name, "iu", "integer vertex indices");
  if (a.ndim() != 2) {
    throw std::invalid_argument(std::string(name) + " must have shape (m, 3), got " + shape_of(a));
  }
  auto wide = converted<py::array_t<long long, py::array::c_style | py::array::forcecast>>(
      a, name, "int64");
  RowMatrixXi F(a.shape(0), a.shape(1));
  const long long* data = wide.data();
  for (Index i = 0; i < F.size(); ++i) {
    const long long v = data[i];
    if (v < std::numeric_limits<int>::min() || v > std::numeric_limits<int>::max()) {
      std::ostringstream out;
      out << name << " has vertex index " << v << " at face " << i / std::max<Index>(F.cols(), 1)
          << ", which is out of range";
      throw std::invalid_argument(out.str());
    }
    F.data()[i] = static_cast<int>(v);
  }
  return F;
}

py::array to_numpy(Vertices&& V) {
  auto* owned = new Vertices(std::move(V));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<Vertices*>(p); });
  return py::array_t<double>({owned->rows(), Index(3)}, owned->data(), free_when_done);
}

py::array to_numpy_stack(Vertices&& V, Index count, Index n) {
  auto* owned = new Vertices(std::move(V));
  py::capsule free_when_done(owned, [](void* p) { delete static_cast<Vertices*>(p); });
  return py::array_t<double>({count, n, Index(3)}, owned->data(), free_when_done);
}

std::vector<int> as_index_vector(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a) throw std::invalid_argument(std::string(name) + " must be a 1-D array of integer indices");
  if (a.ndim() == 1 && a.size() == 0) return {};
  if (std::string("iu").find(a.dtype().kind()) == std::string::npos) {
    throw std::invalid_argument(std::string(name) + " must be a 1-D array of integer indices, got dtype " +
                                std::string(py::str(a.dtype())));
  }
  if (a.ndim() != 1) {
    throw std::invalid_argument(std::string(name) + " must be a 1-D array of integer indices, got " +
                                std::to_string(a.ndim()) + " dimensions");
  }
  auto wide = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(a);
  std::vector<int> out(static_cast<size_t>(a.shape(0)));
  for (size_t i = 0; i < out.size(); ++i) {
    const long long v = wide.data()[i];
    if (v < 0 || v > std::numeric_limits<int>::max()) {
      throw std::invalid_argument(std::string(name) + "[" + std::to_string(i) + "] = " + std::to_string(v) +
                                  " is out of range (indices are >= 0)");
    }
    out[i] = static_cast<int>(v);
  }
  return out;
}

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

VerticesView as_real_matrix(const py::handle& obj, const char* name) {
  py::array a = as_array(obj, name, "(rows, cols)");
  require_kind(a, name, "fiu", "real numbers (float or int)");
  if (a.ndim() != 2) {
    throw std::invalid_argument(std::string(name) + " must be a 2-D array, got shape " + shape_of(a));
  }
  return view_of(a, a.shape(0), a.shape(1), name);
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

}  // namespace blendcore::python
