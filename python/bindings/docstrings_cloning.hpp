// Python docstrings for the cloning baselines (expression_cloning.hpp,
// example_based_cloning.hpp, rbf_warp.hpp, closest_point.hpp). They say what those C++
// headers say; keep the two in step.
#pragma once

namespace blendcore::python::doc {

inline constexpr const char* rbf_warp = R"(RbfWarp(centers, targets, kernel="multiquadric")

A radial-basis-function warp that maps the landmarks ``centers`` (L, 3) exactly onto
``targets`` (L, 3) (Noh & Neumann 2001):
W(x) = sum_j w_j phi_j(|x - c_j|) + A x + b, with sum_j w_j = 0 and sum_j w_j c_j = 0, so any
affine map of the landmarks (the identity included) is reproduced exactly.

kernel="multiquadric": phi_j(r) = sqrt(r^2 + s_j^2), s_j the distance from c_j to its
nearest other centre (Noh & Neumann's choice); kernel="biharmonic": phi(r) = r.
Needs L >= 4 distinct, non-coplanar centres; raises ValueError otherwise.

``apply(X)`` warps the rows of X (q, 3); ``affine_matrix``/``affine_offset`` give A and b.)";

inline constexpr const char* rbf_apply = R"(apply(X) -> ndarray (q, 3)

W(x) for every row of X (q, 3).)";

inline constexpr const char* closest_points = R"(closest_points(V, F, P) -> (faces, barycentrics, points, distances)

Closest points of the query points P (q, 3) on the triangle mesh (V, F), through an AABB tree
(built in O(m log m), O(log m) per query). Returns faces (q,) int64, the triangle each
closest point lies on; barycentrics (q, 3), its coordinates w.r.t. F[face] (>= 0, sum 1);
points (q, 3); distances (q,), Euclidean.)";

inline constexpr const char* expression_cloning = R"(ExpressionCloning(source_V, source_F, reference_neutral, reference_F, source_landmarks, reference_landmarks, kernel="multiquadric", adjustment_rings=4, projection_min_cosine=0.0)

Noh & Neumann 2001, "Expression cloning", for one source mesh and one reference rig; the two
meshes may have different topologies and vertex counts. Built once:

1. warp: an RBF warp (see RbfWarp; ``kernel``) maps the reference landmarks exactly onto
   the source landmarks and is applied to the whole reference neutral;
2. dense correspondence: each source vertex is projected onto the warped reference surface
   (closest point on its triangles, AABB tree), giving a reference triangle and barycentric
   coordinates; only triangles whose normal n_f has n_f . n_i >= projection_min_cosine (n_i
   the source vertex normal; default 0, within 90 degrees; -1 allows all) are candidates, so
   the upper lip does not project onto the lower lip;
3. motion-vector adjustment, per source vertex, M_i = sigma_i R_i: R_i is the rotation
   (orthogonal Procrustes) that maps the reference neutral's local frame — its one-ring
   image and normal at the corresponding point — onto the source's one-ring edges and
   normal; sigma_i = sqrt(source one-ring area / area of its image on the reference
   neutral), the local size ratio (the global ratio where the image degenerates, clamped
   to [1/4, 4] times it). Both are widened ``adjustment_rings`` times (default 4) by
   averaging their sums over each vertex's one-ring, which averages out projection noise.

``transfer(r)`` is then a gather: o_i = s_i + M_i sum_c beta_ic (r - n)[F_r[face_i, c]].
The neutral transfers to the source exactly; with source = reference neutral (same
landmarks) the warp is the identity and the result is r to ~1e-10.

source_landmarks, reference_landmarks: L >= 4 vertex indices each (same L, in range, no
duplicates); landmark j of the source corresponds to landmark j of the reference. Bad input
raises ValueError naming the argument. Immutable and thread-safe; the GIL is released.)";

inline constexpr const char* cloning_transfer = R"(transfer(reference_V) -> ndarray (n, 3)

Transfer one reference blendshape (n_r, 3), in the reference neutral's vertex order, onto the
source.)";

inline constexpr const char* cloning_transfer_many = R"(transfer_many(references) -> ndarray (k, n, 3)

transfer() for a stack of k reference blendshapes (k, n_r, 3).)";

inline constexpr const char* example_based_cloning = R"(ExampleBasedCloning(source_neutral, source_F, source_keys, reference_neutral, reference_keys)

Pyun et al. 2003, "An example-based approach for facial expression cloning": the artist
supplies k key shapes for the source, source_keys (k, n, 3), matching the reference key
shapes reference_keys (k, n_r, 3). A reference blendshape r is

1. parametrized by the reference keys: alpha = argmin |sum_j alpha_j (K_j - n) - (r - n)|^2,
   its least-squares coordinates in the key displacements (a column-pivoting QR of the
   3n_r x k key matrix, computed once);
2. rebuilt with the same weights on the source: o = s + sum_j alpha_j (S_j - s).

Pyun et al. blend the target keys with cardinal basis functions (linear part + RBF) over a
parameter space in which key j sits at its own parameters; with the keys' displacement
coordinates as parameters (key j at e_j, the neutral at 0) the linear part already
interpolates every key, the RBF correction is zero, and the cardinal weights are alpha.

Reproducing reference key j returns source key j (to solver precision), the neutral returns
the source, and r outside the span of the keys is replaced by its projection onto it. The
meshes need no common topology. Raises ValueError naming the argument for bad shapes or
values and for linearly dependent reference keys. Immutable and thread-safe; the GIL is
released.)";

inline constexpr const char* example_weights = R"(weights(reference_V) -> ndarray (k,)

The key weights alpha of step 1 for one reference blendshape (n_r, 3).)";

}  // namespace blendcore::python::doc
