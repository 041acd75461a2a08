// Internal: fill_ordering for callers that build their pattern symmetric themselves (the
// structure-aware transfer's mesh pattern), which skips the O(nnz log d) symmetry check.
#pragma once

#include "blendcore/linalg/fill_ordering.hpp"

namespace blendcore::detail {

/// As blendcore::fill_ordering; known_symmetric promises both triangles are present.
Eigen::VectorXi fill_ordering(const SparseMatrix& pattern, FillOrdering ordering,
                              bool known_symmetric);

}  // namespace blendcore::detail
