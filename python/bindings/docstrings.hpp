// Python docstrings of blendcore._core, in one place. They say what the C++ headers say
// (cpp/include/blendcore/*.hpp); keep the two in step.
#pragma once

namespace blendcore::python::doc {

inline constexpr const char* read_mesh = R"(read_mesh(path) -> (V, F)

Read a mesh file (OBJ, PLY, OFF or STL, chosen by extension) through OpenMesh.

Returns V, float64 (n, 3), in the file's vertex order, and F, int32 (m, 3): polygons are
triangulated as fans around their first corner, in file order.
Raises FileNotFoundError naming the path if it does not exist, ValueError if it is not a
readable mesh, has no vertices or faces, or has non-manifold faces (which would change
the vertex order).)";

inline constexpr const char* write_mesh = R"(write_mesh(path, V, F)

Write V (n, 3) and F (m, 3) to path (format by extension) atomically: a temporary file
beside the target is renamed over it when complete, so no partial file is ever left.
Coordinates are written with 9 significant digits: OpenMesh 9 holds coordinates in
float32 in every format, so files round-trip to float32 precision (9 digits reproduce
float32 values exactly).)";

inline constexpr const char* gradient_operator = R"(gradient_operator(V, F) -> scipy.sparse.csc_matrix (3m, n)

The per-face gradient operator of the triangle mesh (V, F), rows stacked [Dx; Dy; Dz]:
row f is d/dx on face f, row m+f d/dy, row 2m+f d/dz. Equal to igl.grad(V, F).
Raises ValueError for degenerate (zero-area) triangles.)";

inline constexpr const char* gradient_energy = R"(gradient_energy(V, F, weighting="uniform") -> scipy.sparse.csc_matrix (n, n)

K = Dxᵀ W Dx + Dyᵀ W Dy + Dzᵀ W Dz (the paper's Eq. 7). weighting="uniform" (W = I, the
paper's choice; K scales as 1/length², so λ has units of length²) or "area" (W = face
areas; K equals -igl.cotmatrix(V, F) and is scale invariant).)";

inline constexpr const char* face_areas = R"(face_areas(V, F) -> ndarray (m,)

The area of every triangle (not doubled).)";

inline constexpr const char* cdf_transfer = R"(cdf_transfer(source_V, reference_V) -> ndarray (n, 3)

The distribution transfer of Eq. 4, per axis: f = G⁻¹(P(source_V)) with P the source's
CDF (mid-ranks, (r + 0.5)/n, ties share their mean rank) and G⁻¹ the reference's quantile
function (linear between sorted values). The point counts may differ; with equal counts
and no ties the k-th smallest source coordinate becomes the k-th smallest reference one.)";

inline constexpr const char* cdf_table = R"(CdfTable(V)

The per-axis CDF lookup table of a point set (n, 3): ``sorted`` (each axis ascending),
``levels`` (each point's CDF level per axis), ``quantile(axis, u)`` and ``cdf(axis, x)``.)";

inline constexpr const char* transfer_error = R"(transfer_error(output_V, reference_V, source_V, F, lam=1.0, weighting="uniform") -> TransferError

The paper's metric, Eq. 8: e = e_distribution + lam * e_gradient, unpackable as
``e, e_distribution, e_gradient``. Both terms are divided by the vertex count n:
e_distribution is the mean squared distance between the per-axis sorted coordinates of the
output and the reference (reference quantiles when the counts differ); e_gradient is
||W^(1/2) D (o - s)||² / n with D the source's gradient operator.)";

inline constexpr const char* transfer_error_result = R"(TransferError(total, distribution, gradient)

What transfer_error returns: e = distribution + lam * gradient (Eq. 8). Unpacks like a tuple,
``e, e_distribution, e_gradient = bc.transfer_error(...)``, and indexes as one.)";

inline constexpr const char* distribution_error = R"(distribution_error(output_V, reference_V) -> float

The distribution term of Eq. 8 alone (see transfer_error).)";

inline constexpr const char* solver = R"(StructureAwareTransfer(V, F, lam=1.0, weighting="uniform", ordering="auto")

The paper's method for one source mesh (V, F): everything that depends only on the source
and lam is computed here, once — the source's CDF table, lam*K*s and the LDLᵀ factorization
of I + lam*K (Eigen SimplicialLDLT). Each transfer is then table look-ups and a
back-substitution. Immutable and thread-safe; the GIL is released while it works.
ordering: the factorization's fill-reducing ordering — "amd" (approximate minimum degree),
"metis" (METIS nested dissection: slower to compute, a smaller factor on large meshes, so
faster transfers; only where metis_available()) or "auto" (default: "metis" from 150,000
vertices when available, else "amd"). Every choice gives the same result to rounding; the
property fill_ordering tells which one was used. A bad value raises ValueError.)";

inline constexpr const char* metis_available = R"(metis_available() -> bool

Whether this build of blendcore has METIS (C++ option BLENDCORE_WITH_METIS), i.e. whether
StructureAwareTransfer(..., ordering="metis") works.)";

inline constexpr const char* transfer = R"(transfer(reference_V, reference_neutral=None, method="fast", threads=0) -> ndarray (n, 3)

Transfer one reference blendshape (n_r, 3) — any vertex count, no correspondence needed —
onto the source: solves (I + lam K) o = f + lam K s with f = T_r(s) (Eq. 4). With
reference_neutral (n_r, 3) the relative mode f = s + T_r(s) - T_n(s) is used, so the
neutral itself transfers to the source unchanged.
method="fast" (default: radix-sorted look-ups and a blocked, multi-threaded solve) or
"reference" (a CdfTable per reference and Eigen's per-column SimplicialLDLT solve, the
correctness reference); both give the same result to rounding (~1e-15 relative).
threads: 0 uses every hardware thread, 1 only the calling one (fast path only). On a mesh
of 16,000+ vertices a single blendshape's solve is split over the threads along the
factor's elimination tree (unless the machine is already busy); results are bit-identical
whatever the thread count.)";

inline constexpr const char* transfer_many = R"(transfer_many(references, reference_neutral=None, method="fast", threads=0) -> ndarray (k, n, 3)

transfer() for a stack of k blendshapes (k, n_r, 3) in one multi-column solve.)";

inline constexpr const char* maintain_gradients = R"(maintain_gradients(f) -> ndarray (n, 3)

The gradient-maintenance step alone (Eq. 6) for your own intermediate f (n, 3).)";

}  // namespace blendcore::python::doc
