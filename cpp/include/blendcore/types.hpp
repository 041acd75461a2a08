// blendcore/types.hpp — the one policy for array types and layout.
//
// Vertices are float64, one row per vertex, (n, 3), row-major so that a C-contiguous
// numpy array maps onto them without a copy. Faces are int32 triangle indices, (m, 3).
// Every public function takes its dense inputs as `Eigen::Ref<const ...>` of the
// dynamic row-major types below: plain Eigen::MatrixXd / Eigen::MatrixXi (column-major)
// are accepted too (Eigen makes one temporary row-major copy), and the shapes are checked
// at run time, so a wrong shape is an std::invalid_argument, never an assertion.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

namespace blendcore {

using Index = Eigen::Index;

/// Dense row-major double matrix, any shape (used for inputs before their shape is checked).
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
/// Dense row-major int matrix, any shape.
using RowMatrixXi = Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// n by 3 vertex positions (x, y, z per row), the type every function returns.
using Vertices = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// m by 3 triangle vertex indices, counter-clockwise seen from outside.
using Faces = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Read-only view of vertex positions; any double matrix binds to it.
using VerticesRef = Eigen::Ref<const RowMatrixXd>;
/// Read-only view of triangle indices; any int matrix binds to it.
using FacesRef = Eigen::Ref<const RowMatrixXi>;

/// Sparse matrices are column-major with int storage indices (Eigen's default, and what
/// scipy.sparse.csc_matrix holds).
using SparseMatrix = Eigen::SparseMatrix<double>;

}  // namespace blendcore
