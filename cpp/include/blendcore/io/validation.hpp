// blendcore/io/validation.hpp — checks run at the boundary of every public function.
//
// Each check throws std::invalid_argument with a message that names the argument
// (`name`) and says what is wrong, e.g. "V must have shape (n, 3), got (120, 2)".
// Inside the core the data is trusted once these have passed.
#pragma once

#include <string>
#include <vector>

#include "blendcore/types.hpp"

namespace blendcore {

/// V must be n by 3 with n >= 1 and every coordinate finite.
void validate_vertices(const VerticesRef& V, const char* name);
/// Only the shape half of validate_vertices (n by 3, n >= 1), for callers that find
/// non-finite values in a sweep of their own (the fast transfer path's sorts).
void validate_vertex_shape(const VerticesRef& V, const char* name);

/// F must be m by 3 with m >= 1 and every index in [0, vertex_count).
void validate_faces(const FacesRef& F, Index vertex_count, const char* name);

/// No triangle of (V, F) may be degenerate: its double area must exceed
/// 1e-12 times the square of its longest edge (a height below 1e-12 of the longest edge
/// would make the gradient operator's entries non-finite or meaningless).
void validate_nondegenerate(const VerticesRef& V, const FacesRef& F, const char* faces_name);

/// The full mesh check: validate_vertices, validate_faces, validate_nondegenerate.
void validate_mesh(const VerticesRef& V, const FacesRef& F, const char* vertices_name,
                   const char* faces_name);

/// A list of blendshapes (the std::vector overloads of every transfer_many): each must be
/// expected_rows by 3, or, with expected_rows < 0, have as many rows as the first. The bad one
/// is named by its index, e.g. "references[3] must have shape (9409, 3), got (9409, 2)".
void validate_shape_list(const std::vector<Eigen::MatrixXd>& shapes, Index expected_rows,
                         const char* name);

/// lam must be finite and > 0.
void validate_lambda(double lam, const char* name);

/// "(rows, cols)" for messages.
std::string shape_string(Index rows, Index cols);

}  // namespace blendcore
