// Python docstrings of the baseline transfers DeltaTransfer, DeformationTransfer (Sumner &
// Popović 2004) and ContactAwareTransfer (Saito 2013) and their helpers. They say what the
// C++ headers say (delta_transfer.hpp, deformation_transfer.hpp, contact_aware_transfer.hpp,
// boundary_loops.hpp, contact_detection.hpp); keep them in step.
#pragma once

namespace blendcore::python::doc {

inline constexpr const char* delta_transfer = R"(DeltaTransfer(source_V, source_F, reference_neutral, *, correspondence=None, falloff_band=0.0)

The trivial baseline: copy the reference's displacements, o = s + (r - n).
source_V (n, 3), source_F (m, 3); reference_neutral (n, 3) in the source's vertex order.
Exact for a linear face model (ICT-FaceKit), blind to scale, rotation and shape otherwise.

correspondence (a blendcore.Correspondence fitted from this source to this reference): any
topology, pose and units. reference_neutral is then (n_r, 3); the displacement is evaluated at
every source vertex's point on the reference, d = sample(r - n), faded out where the reference
does not cover the source (w: 1 covered, smoothly to 0 within falloff_band source units; 0 picks
a tenth of the fitted reference's size) and mapped by the similarity: o = s + scale R (w d).
transfer(reference_V (n_r, 3)) -> (n, 3); transfer_many(references (k, n_r, 3)) -> (k, n, 3).
Immutable and thread-safe; the GIL is released while it works.)";

inline constexpr const char* deformation_transfer =
    R"(DeformationTransfer(source_V, source_F, reference_neutral, reference_F, triangle_correspondence=None, *, correspondence=None, falloff_band=0.0)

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

correspondence (a blendcore.Correspondence fitted from this source to this reference; not
with triangle_correspondence): any topology, pose and units. The work is done in the
reference's frame (the source mapped by the inverse similarity, the result mapped back, so
rotating or scaling the source rotates or scales the result); each source triangle takes the
gradient of the reference triangle under its centroid on the fitted reference; triangles the
reference does not cover keep their shape, and source vertices farther than falloff_band (source
units; 0: a tenth of the fitted reference's size) from the covered region are held at rest
(`anchors`), so motion fades smoothly to zero there.
transfer(reference_V (n_r, 3)) -> (n, 3); transfer_many(references (k, n_r, 3)) -> (k, n, 3).
Immutable and thread-safe; the GIL is released while it works.)";

inline constexpr const char* contact_aware_transfer =
    R"(ContactAwareTransfer(source_V, source_F, reference_neutral, reference_F, openings=None, contact_shapes=None, virtual_weight=1.0, contact_weight=10.0, laplacian_weight=0.1, contact_distance=0.0, min_separation=0.0, min_virtual_quality=0.01, correspondence=None, falloff_band=0.0, bridge_openings=True)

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
source and the reference share their topology (same vertex count, reference_F equal to
source_F), or correspondence is given (a blendcore.Correspondence fitted from this source to
this reference): then the work is done in the reference's frame as in DeformationTransfer,
real triangles take the reference triangle under their centroid, the openings are the
source's own loops and their virtual triangles follow the corresponding reference points,
contacts are found on the reference (contact_shapes (k, n_r, 3)) and carried onto the source
through the fitted reference, and motion fades to zero beyond falloff_band of the covered
region. A source without the reference's eye or mouth holes (lids or lips joined by
triangles): with bridge_openings, the reference's own openings that no source opening matches
are zipped into virtual triangles on the reference, the source triangles across them take
their gradients (so they collapse as the reference's opening closes) and contacts are carried
onto the other source triangles only. The matrix is factorized once; transfer / transfer_many
as DeformationTransfer. Properties: openings, virtual_faces, contacts (vertex, face,
barycentric, distance; on the source), anchors, bridged_faces, closed_openings.)";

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

inline constexpr const char* contact_pair_counts =
    R"(contact_pair_counts(neutral, F, targets, close, apart, threads=0) -> ndarray (k,) int64

For every target (targets (k, n, 3), full positions): the vertex pairs i < j of one connected
component of (neutral, F) that the target brings within `close` of each other although the
neutral holds them at least `apart` apart -- the lids of a blink, the lips of mouthClose.
Distances in the rig's units; 0 < close < apart. Exact and deterministic; targets counted in
parallel (threads 0: all cores).)";

inline constexpr const char* contact_gaps =
    R"(contact_gaps(V, F, vertex, face, barycentric) -> ndarray (k,)

|V_i - Σ_k β_k V(F(t, k))| for each contact: the gap a result leaves where a blendshape touched.)";

inline constexpr const char* distance_to_covered =
    R"(distance_to_covered(V, F, covered) -> ndarray (n,)

The shortest-path distance along the mesh's edges (in the mesh's units) from every vertex to
the nearest vertex with covered[i] true; inf where none is reachable.)";

inline constexpr const char* coverage_falloff =
    R"(coverage_falloff(V, F, covered, band) -> ndarray (n,)

The weight that fades a transferred motion out where a correspondence does not cover the
source: w = t²(3 − 2t), t = clip(1 − d / band, 0, 1), d = distance_to_covered(V, F, covered).
1 on the covered region, 0 from distance band on (and on components it does not reach), with
zero slope at both ends. band > 0, in the mesh's units.)";

constexpr const char* method_transfer =
    "transfer(reference_V) -> ndarray (n, 3): one reference blendshape onto the source.";
constexpr const char* method_transfer_many =
    "transfer_many(references) -> ndarray (k, n, 3): transfer() for a stack (k, n_r, 3), one "
    "multi-column solve.";

}  // namespace blendcore::python::doc
