// blendcore/linalg/fill_ordering.hpp — the fill-reducing ordering of a sparse LDLᵀ factorization.
//
// Two orderings, chosen automatically by size:
//   * AMD (approximate minimum degree, Eigen's AMDOrdering): fast to compute, the best choice
//     for small and mid-sized meshes;
//   * METIS nested dissection (METIS_NodeND, optional: the library is built with it when
//     BLENDCORE_WITH_METIS is ON, the default): slower to compute, but on large meshes its
//     factor has far fewer nonzeros, so the factorization and every solve are faster.
//
// Every ordering is returned in one convention, the one CholeskySolver takes: row i of the
// matrix becomes row ordering[i] of the factor (Eigen's PermutationMatrix::indices() of P in
// P A Pᵀ = L D Lᵀ).
#pragma once

#include <string>

#include "blendcore/types.hpp"

namespace blendcore {

/// Which fill-reducing ordering a factorization uses.
enum class FillOrdering {
  automatic,  ///< amd below kMetisMinRows rows, metis from there on (amd without METIS)
  amd,        ///< approximate minimum degree (Eigen)
  metis,      ///< nested dissection (METIS_NodeND); only when metis_available()
};

/// The size from which FillOrdering::automatic picks METIS. Measured on I + λK of triangle
/// meshes (nnz(L) of the LDLᵀ factor; ordering time; Eigen SimplicialLDLT factorization):
///     vertices   AMD                       METIS
///     26.7k      537k,   11 ms,   15.6 ms  534k,   85 ms,   13.9 ms
///     105k       3.25M,  50 ms,   194 ms   2.84M,  393 ms,  98 ms
///     420k       19.5M,  253 ms,  2233 ms  14.2M,  1928 ms, 922 ms
///     1.68M      104.6M, 1550 ms, 24.4 s   69.4M,  9.1 s,   7.8 s
/// The set-up (ordering + factorization) is cheaper with AMD up to a few hundred thousand
/// rows (105k: 244 vs 491 ms; 420k: 2.49 vs 2.85 s) and with METIS beyond (1.68M: 26 vs
/// 17 s); every solve costs time proportional to nnz(L), with METIS 13 % less at 105k, 27 %
/// at 420k and 34 % at 1.68M. From the threshold on METIS's smaller factor pays back its
/// extra set-up over a rig's worth of transfers, and nnz(L) grows close to n log n (420k →
/// 1.68M: ×4.9 for ×4 rows, n log n is ×4.4, AMD ×5.4). METIS's options (niter, ctype,
/// ufactor, compress) barely change its time.
inline constexpr Index kMetisMinRows = 150000;

/// "auto", "amd" or "metis"; anything else throws std::invalid_argument naming `ordering`.
FillOrdering parse_fill_ordering(const std::string& ordering);
/// The name parse_fill_ordering accepts ("auto", "amd" or "metis").
const char* to_string(FillOrdering ordering);

/// Whether this build of blendcore has METIS (BLENDCORE_WITH_METIS at configure time).
bool metis_available();

/// The ordering actually used for an n by n matrix: automatic becomes metis when
/// metis_available() and n >= kMetisMinRows, else amd; amd stays amd. Throws
/// std::invalid_argument if metis is asked for and blendcore was built without METIS.
FillOrdering resolve_fill_ordering(FillOrdering ordering, Index n);

/// The fill-reducing ordering of a symmetric sparsity pattern (both triangles present; the
/// values and the diagonal are ignored; automatic is resolved with n = pattern.rows()).
/// Row i of the matrix becomes row result[i] of the factor. Throws std::invalid_argument if
/// the pattern is not square (or metis is asked for without METIS), NumericalError if METIS
/// fails. Thread-safe and deterministic (calls into METIS, which is neither when called
/// concurrently, are serialized; note that METIS reseeds the C library's rand()).
Eigen::VectorXi fill_ordering(const SparseMatrix& pattern, FillOrdering ordering);

}  // namespace blendcore
