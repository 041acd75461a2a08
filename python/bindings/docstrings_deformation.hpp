// Python docstrings of the baseline transfers DeltaTransfer, DeformationTransfer (Sumner &
// Popović 2004) and ContactAwareTransfer (Saito 2013) and their helpers. They say what the
// C++ headers say (delta_transfer.hpp, deformation_transfer.hpp, contact_aware_transfer.hpp,
// boundary_loops.hpp, contact_detection.hpp); keep them in step.
#pragma once

namespace blendcore::python::doc {

inline constexpr const char* delta_transfer = R"(DeltaTransfer(source_V, source_F, reference_neutral)

The trivial baseline: copy the reference's displacements, o = s + (r - n).
source_V (n, 3), source_F (m, 3); reference_neutral (n, 3) in the source's vertex order.
Exact for a linear face model (ICT-FaceKit), blind to scale, rotation and shape otherwise.
transfer(reference_V) -> (n, 3); transfer_many(references (k, n, 3)) -> (k, n, 3).
Immutable and thread-safe; the GIL is released while it works.)";

inline constexpr const char* deformation_transfer =
    R"(DeformationTransfer(source_V, source_F, reference_neutral, reference_F, triangle_correspondence=None)

Sumner & Popović 2004. For every reference triangle the deformation gradient
Q = Ṽ V⁻¹ from the reference neutral to the blendshape is taken with the normal-offset fourth
vertex v4 = v1 + (v2-v1)×(v3-v1)/sqrt(|(v2-v1)×(v3-v1)|); the output vertices (and one free
fourth vertex per source triangle) minimize Σ_j ||T_j - Q_c(j)||_F² (unweighted, their Eq. 5).
The normal matrix depends only on the source: it is factorized once here
(blendcore's CholeskySolver) and every transfer is one multi-column back-substitution.

Translation (left free by the energy): each connected component of the source is shifted so
that the mean displacement of its triangles' centroids equals the mean displacement of the
corresponding reference triangles' centroids. Self-transfer (source = reference neutral)
therefore reproduces the reference exactly, and the neutral transfers to the source unchanged.

triangle_correspondence: None for the same triangulation (triangle j <-> triangle j), or an
integer array (m,) giving each source triangle's reference triangle (different topologies).
transfer(reference_V (n_r, 3)) -> (n, 3); transfer_many(references (k, n_r, 3)) -> (k, n, 3).
Immutable and thread-safe; the GIL is released while it works.)";

inline constexpr const char* contact_aware_transfer =
    R"(ContactAwareTransfer(source_V, source_F, reference_neutral, reference_F, openings=None, contact_shapes=None, virtual_weight=1.0, contact_weight=10.0, laplacian_weight=0.1, contact_distance=0.0, min_separation=0.0, min_virtual_quality=0.01)

Saito 2013: deformation transfer (as DeformationTransfer, same translation fix) plus
- virtual triangles spanning the openings: each opening loop (default: every boundary loop of
  the source but the longest, i.e. eyes and mouth; or pass `openings`, a list of vertex-index
  loops) is cut at its corners and zipped upper chain to lower chain; their deformation
  gradients are transferred like real triangles' with weight virtual_weight;
- contact rows, weight contact_weight: contacts (vertex i touching point p of a triangle)
  found by find_contacts in `contact_shapes` (k, n, 3) — e.g. eyeBlink_L/R and mouthClose,
  where lids and lips meet in front of the loops — ask x_i - p(x) = σR (r_i - p(r)), with σR
  the similarity taking the neutral's offset to the source's: 0 where the reference touches;
- a Laplacian smoothness term, weight laplacian_weight: ||L(x - s) - L(r - n)||² with L the
  source's uniform graph Laplacian.
Contact and Laplacian rows are divided by the mean edge length (dimensionless weights). The
source and the reference must share their topology (same vertex count, reference_F equal to
source_F). The matrix is factorized once; transfer / transfer_many as DeformationTransfer.
Properties: openings, virtual_faces, contacts (vertex, face, barycentric, distance).)";

inline constexpr const char* boundary_loops = R"(boundary_loops(F, vertex_count) -> list of int32 arrays

The boundary loops of the triangle mesh F, each an ordered vertex list, longest first.)";

inline constexpr const char* find_openings = R"(find_openings(V, F) -> list of int32 arrays

Every boundary loop of (V, F) except the one with the longest perimeter (the outer rim):
for the ICT face region, both eyes and the mouth.)";

inline constexpr const char* span_opening = R"(span_opening(V, loop) -> int32 (k, 3)

Virtual triangles spanning one opening: the loop is cut at its two vertices farthest apart
into two chains, zipped together by normalized arc length on V.)";

inline constexpr const char* find_contacts =
    R"(find_contacts(neutral, F, blendshape, contact_distance=0.0, min_separation=0.0) -> (vertex, face, barycentric, distance)

Contacts of a blendshape: vertex i and a point on triangle t (barycentric, (k, 3)) that the
blendshape brings within contact_distance although they are at least min_separation apart on
the neutral; triangles containing i are skipped, each vertex keeps its closest contact.
0 selects the defaults 0.1 and 0.5 times the neutral's mean edge length.)";

inline constexpr const char* contact_gaps =
    R"(contact_gaps(V, F, vertex, face, barycentric) -> ndarray (k,)

|V_i - Σ_k β_k V(F(t, k))| for each contact: the gap a result leaves where a blendshape touched.)";

constexpr const char* method_transfer =
    "transfer(reference_V) -> ndarray (n, 3): one reference blendshape onto the source.";
constexpr const char* method_transfer_many =
    "transfer_many(references) -> ndarray (k, n, 3): transfer() for a stack (k, n_r, 3), one "
    "multi-column solve.";

}  // namespace blendcore::python::doc
