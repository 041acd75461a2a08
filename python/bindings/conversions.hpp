// NumPy <-> Eigen conversions for the bindings: checked once at the edge, then handed to the
// C++ core as zero-copy views where the layout allows (C-contiguous float64 vertices).
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <blendcore/correspondence/correspondence.hpp>
#include <blendcore/types.hpp>
#include <cstdint>
#include <vector>

namespace blendcore::python {

namespace py = pybind11;

/// An (n, 3)-like float64 view of a Python array; keeps the converted array alive.
struct VerticesView {
  using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
  VerticesView(Array owner, Index rows, Index cols)
      : array(std::move(owner)), map(array.data(), rows, cols) {}
  Array array;  // owner of the data; declared first so it outlives nothing it backs
  Eigen::Map<const RowMatrixXd> map;
};

/// Converts any real-valued array-like with ndim == 2 (dtype float or int) to float64,
/// without a copy when it already is C-contiguous float64. Shapes other than (n, 3) pass
/// through to the core, which names the problem. Raises ValueError naming `name` for
/// other dtypes or ndim.
VerticesView as_vertices(const py::handle& obj, const char* name);

/// A stack of k blendshapes, (k, n_r, 3), viewed as (k·n_r, 3); returns k in `count`.
VerticesView as_vertex_stack(const py::handle& obj, const char* name, Index& count);

/// Converts an integer array-like with ndim == 2 to int32 triangle indices. Raises
/// ValueError naming `name` for a non-integer dtype or indices that do not fit in int32.
RowMatrixXi as_faces(const py::handle& obj, const char* name);

/// A 1-D integer array of indices (vertices, triangles, landmarks, loops) -> int. An empty
/// list of any dtype is empty; otherwise ValueError naming `name` for another dtype or ndim,
/// and naming the entry for a negative index or one beyond int's range (the core checks the
/// upper bound against its mesh).
std::vector<int> as_index_vector(const py::handle& obj, const char* name);

/// A 1-D bool (or 0/1 integer) array -> 0/1 bytes; ValueError naming `name` (and the entry)
/// for another dtype, ndim or value.
std::vector<std::uint8_t> as_flag_vector(const py::handle& obj, const char* name);

/// Any real 2-D array-like (rows, cols) as a float64 view (no copy when already C-contiguous
/// float64); ValueError naming `name` for another dtype or ndim. Values are not checked.
VerticesView as_real_matrix(const py::handle& obj, const char* name);

/// An integer (m, 3) array of triangles; ValueError naming `name` for another shape.
Faces as_triangles(const py::handle& obj, const char* name);

/// A similarity (scale, rotation (3, 3), translation (3,)), checked (validate_similarity);
/// ValueError naming the part that is wrong.
Similarity as_similarity(double scale, const py::handle& rotation, const py::handle& translation);

/// Hands a result to NumPy without copying: (n, 3) float64.
py::array to_numpy(Vertices&& V);
/// Hands a stacked result (k·n, 3) to NumPy as (k, n, 3) without copying.
py::array to_numpy_stack(Vertices&& V, Index count, Index n);

}  // namespace blendcore::python
