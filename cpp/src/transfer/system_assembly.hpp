// Internal: the set-up's assembly of Eq. 6's system matrix I + λK for a source mesh, and of
// λKs, straight into the mesh's sparsity pattern (no triplet list). The structure-aware
// transfer builds the pattern first, hands it to the fill-reducing ordering on a second
// thread, and assembles the values into it meanwhile.
#pragma once

#include "blendcore/transfer/gradient_operator.hpp"
#include "blendcore/types.hpp"

namespace blendcore::detail {

/// The sparsity pattern of I + λK (values 1) for n vertices and triangles F (validated):
/// the diagonal and both directions of every edge of F, compressed, columns sorted — the
/// structure setFromTriplets gives I + λ·gradient_energy. Vertices in no face get their
/// diagonal only.
SparseMatrix mesh_pattern(const FacesRef& F, Index n);

/// K = Σ_f w_f ∇φ ∇φᵀ in `pattern` (mesh_pattern of F), bit for bit gradient_energy(V, F,
/// weighting): per entry the face contributions are summed in face order from the first,
/// as setFromTriplets sums them.
SparseMatrix assemble_energy(const VerticesRef& V, const FacesRef& F,
                             GradientWeighting weighting, const SparseMatrix& pattern);

/// K s for an n by n K in compressed-column form and s n by 3, accumulated as Eigen's K * s
/// accumulates it (row i sums K(i, j) s_j column after column, from zero), so the same
/// numbers wherever the compiler does not fuse the multiply-adds differently (no FMA
/// contraction: the portable x86-64 build).
Vertices product_with_vertices(const SparseMatrix& K, const VerticesRef& s);

/// I + λK in the mesh pattern, entry for entry as identity + lam * K computes it, and (if
/// lam_K_source is not null) λKs as lam * (K * s) into it.
SparseMatrix system_matrix_of(const VerticesRef& V, const FacesRef& F, double lam,
                              GradientWeighting weighting, const SparseMatrix& pattern,
                              Vertices* lam_K_source);

}  // namespace blendcore::detail
