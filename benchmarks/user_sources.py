"""Sources the way users meet them, each with its exact answers, for benchmarks/paper_tables.py.

A user's head has its own topology (scanned, sculpted, bought), its own pose and units, covers
less or more than the reference, and its vertices come in any order. Every source here is an
identity of the ICT linear model (paper_tables.model_source: same topology as the reference)
turned into such a head:

* **remeshed** by MeshLab's isotropic explicit remeshing (pymeshlab, GPL; an evaluation-only
  dependency) at 0.5×, 1× and 2× the reference's vertex density (target edge length
  ℓ / √density, ℓ the reference's mean edge). Every new vertex is then projected onto the
  identity's surface (bc.closest_points; the remesher's own reprojection leaves ~1e-15), so its
  **true point** is known exactly: a triangle of the reference triangulation and barycentric
  coordinates on it (``true_triangles``, ``true_barycentric``);
* **moved**: rotated (30° or 60°) and rescaled to millimetres (×10) or metres (×0.01), then
  translated: x → s R x + t (``scale``, ``rotation``, ``translation``: the source frame from
  the reference's centimetres);
* **cropped**: only the central face (the vertices whose true point lies within a radius of
  the face's centre; the largest connected piece);
* **shuffled**: vertices and triangles in a random order.

Because the model and every step are linear, the exact answer of the model carries over:
``truth[j]`` is (identity + expression_j − neutral) sampled at the true points and moved, the
same for Pyun's ``keys``; ``landmarks`` are the source vertices nearest to the 68 reference
landmarks' true positions.

Measures (pure numpy, tested in tests/python/test_paper_tables.py): :func:`correspondence_error_mm`
(the distance on the reference between a correspondence's point and the true point, in mm), and
:func:`reference_vertex_on_source` (which source vertex stands for a reference vertex, to carry
the reference's contact pairs over).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Tuple

import numpy as np

CM_TO_MM = 10.0


@dataclass
class UserSource:
    """One source of another topology, pose or extent, with everything the measures need.

    V (n, 3), F (m, 3): the source in its own frame and units. true_triangles (n,) and
    true_barycentric (n, 3): each vertex's exact point on the reference triangulation.
    scale, rotation, translation: source = scale · R · (reference frame, cm) + t. truth (k, n, 3):
    the exact answer for the rig's selected shapes; keys (8, n, 3): Pyun's keys; landmarks (68,):
    source vertices. base: the source this one is a moved copy of (same F, vertex for vertex),
    for equivariance."""

    name: str
    description: str
    V: np.ndarray
    F: np.ndarray
    true_triangles: np.ndarray
    true_barycentric: np.ndarray
    scale: float
    rotation: np.ndarray
    translation: np.ndarray
    truth: np.ndarray
    keys: np.ndarray
    landmarks: np.ndarray
    base: Optional[str] = None
    timing_only: bool = False
    extra: Dict[str, Any] = field(default_factory=dict)

    @property
    def mm_per_unit(self) -> float:
        return CM_TO_MM / self.scale

    def move(self, X: np.ndarray) -> np.ndarray:
        """Reference-frame (cm) points (…, 3) into this source's frame."""
        return self.scale * np.asarray(X) @ self.rotation.T + self.translation


def sample(X: np.ndarray, F: np.ndarray, triangles: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
    """Vertex data X (n_r, 3) or (k, n_r, 3) of a mesh with triangles F, at the points
    (triangles (n,), barycentric (n, 3)): (n, 3) or (k, n, 3)."""
    corners = np.asarray(X)[..., F[triangles], :]            # (…, n, 3 corners, 3)
    return np.einsum("...nkj,nk->...nj", corners, barycentric)


def isotropic_remesh(V: np.ndarray, F: np.ndarray, density: float, iterations: int = 6):
    """pymeshlab's isotropic explicit remeshing of (V, F) at ``density`` × its vertex density
    (target edge ℓ/√density). Returns (vertices projected exactly onto (V, F), triangles,
    true triangle (n,) and barycentric (n, 3) of each vertex on (V, F))."""
    import pymeshlab

    import blendcore as bc

    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    mean_edge = float(np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1).mean())
    meshes = pymeshlab.MeshSet()
    meshes.add_mesh(pymeshlab.Mesh(np.asarray(V, np.float64), np.asarray(F, np.int32)))
    meshes.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PureValue(mean_edge / math.sqrt(density)),
                                                iterations=iterations)
    mesh = meshes.current_mesh()
    W, G = mesh.vertex_matrix().astype(np.float64), mesh.face_matrix().astype(np.int64)
    used = np.zeros(len(W), bool)
    used[G.ravel()] = True
    if not used.all():                       # drop vertices in no triangle
        remap = np.cumsum(used) - 1
        W, G = W[used], remap[G]
    triangles, barycentric, closest, _ = bc.closest_points(V, F, W)
    return closest, G, np.asarray(triangles, np.int64), np.asarray(barycentric, np.float64)


def largest_piece(F: np.ndarray, keep: np.ndarray):
    """Triangles with all corners in ``keep`` (bool, n), their largest connected piece:
    (kept vertex indices (p,), triangles re-indexed into them)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    F = F[keep[F].all(axis=1)]
    n = len(keep)
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]]])
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    used = np.zeros(n, bool)
    used[F.ravel()] = True
    biggest = np.bincount(label[used]).argmax() if used.any() else 0
    vertices = np.flatnonzero(used & (label == biggest))
    remap = np.full(n, -1)
    remap[vertices] = np.arange(len(vertices))
    F = remap[F[(remap[F] >= 0).all(axis=1)]]
    return vertices, F


def distinct_nearest(V: np.ndarray, points: np.ndarray, k: int = 16) -> np.ndarray:
    """For each point, the nearest vertex of V not already taken by an earlier point (landmarks
    must be distinct vertices; on a coarse remesh two landmarks can share a nearest vertex)."""
    from scipy.spatial import cKDTree

    _, candidates = cKDTree(V).query(points, k=min(k, len(V)))
    taken: set = set()
    out = []
    for row in np.atleast_2d(candidates):
        pick = next(int(c) for c in row if int(c) not in taken)
        taken.add(pick)
        out.append(pick)
    return np.asarray(out, np.int64)


def make_user_source(rig, identity, name: str, description: str, density: float, R: np.ndarray, s: float,
                     t: np.ndarray, crop_fraction: Optional[float] = None, shuffle_seed: Optional[int] = None,
                     remeshed: Optional[Tuple] = None, base: Optional[str] = None) -> UserSource:
    """The user-like source built from ``identity`` (a paper_tables.Source of the reference's
    topology): remeshed at ``density`` (or ``remeshed`` = (W, G, triangles, barycentric) reused),
    cropped, shuffled with ``shuffle_seed``, moved
    by x → s R x + t."""
    from paper_tables import EXAMPLE_KEYS

    W, G, tri, bary = remeshed if remeshed is not None else isotropic_remesh(identity.V, identity.F, density)
    if crop_fraction is not None:
        on_reference = sample(rig.neutral, rig.F, tri, bary)
        centre = rig.neutral[rig.landmarks].mean(axis=0)
        distance = np.linalg.norm(on_reference - centre, axis=1)
        vertices, G = largest_piece(G, distance <= np.quantile(distance, crop_fraction))
        W, tri, bary = W[vertices], tri[vertices], bary[vertices]
    if shuffle_seed is not None:
        rng = np.random.default_rng(shuffle_seed)
        order = rng.permutation(len(W))             # new vertex k is old vertex order[k]
        new_index = np.empty_like(order)
        new_index[order] = np.arange(len(order))
        W, tri, bary = W[order], tri[order], bary[order]
        G = new_index[G][rng.permutation(len(G))]
    truth = sample(identity.truth, rig.F, tri, bary)
    keys = np.stack([sample(identity.V + rig.expressions[rig.index(k)] - rig.neutral, rig.F, tri, bary)
                     for k in EXAMPLE_KEYS])
    from scipy.spatial import cKDTree

    landmarks = distinct_nearest(W, identity.V[rig.landmarks])
    move = lambda X: s * np.asarray(X) @ R.T + t  # noqa: E731
    return UserSource(name, description, move(W), G.astype(np.int64), tri, bary, float(s), R, np.asarray(t, float),
                      move(truth), move(keys), np.asarray(landmarks, np.int64), base=base,
                      extra={"remeshed": (W, G, tri, bary), "identity": identity.name})


def make_user_sources(rig, identity_a, identity_b, quick: bool = False) -> List[UserSource]:
    """The user-like sources of the evaluation (documented in docs/evaluation.md)."""
    from paper_tables import rotation_matrix

    I = np.eye(3)
    zero = np.zeros(3)
    R30 = rotation_matrix([0.3, 1.0, 0.2], 30.0)
    R60 = rotation_matrix([1.0, -0.4, 0.3], 60.0)
    one = make_user_source(rig, identity_a, "remesh_1x", "identity_A remeshed at 1x the reference's density", 1.0,
                           I, 1.0, zero)
    rot_mm = make_user_source(rig, identity_a, "remesh_1x_rot30_mm", "remesh_1x rotated 30 deg about (0.3, 1, 0.2), "
                              "in millimetres (x10) and moved", 1.0, R30, 10.0, np.array([20.0, -50.0, 30.0]),
                              remeshed=one.extra["remeshed"], base="remesh_1x")
    crop = make_user_source(rig, identity_b, "cropped_shuffled_mm", "identity_B remeshed at 1x, cropped to the "
                            "central 55 % of its vertices (around the landmarks' centre: no ears, neck or scalp), vertices "
                            "shuffled, rotated 30 deg, mm", 1.0, R30, 10.0, np.array([-5.0, 12.0, 3.0]),
                            crop_fraction=0.55, shuffle_seed=11)
    if quick:
        return [one, rot_mm, crop]
    half = make_user_source(rig, identity_a, "remesh_0.5x", "identity_A remeshed at 0.5x the density", 0.5,
                            I, 1.0, zero)
    two = make_user_source(rig, identity_a, "remesh_2x", "identity_A remeshed at 2x the density", 2.0, I, 1.0, zero)
    rot_m = make_user_source(rig, identity_a, "remesh_1x_rot60_m", "remesh_1x rotated 60 deg about (1, -0.4, 0.3), "
                             "in metres (x0.01) and moved", 1.0, R60, 0.01, np.array([0.1, 1.6, -0.2]),
                             remeshed=one.extra["remeshed"], base="remesh_1x")
    shuffled = make_user_source(rig, identity_b, "remesh_2x_shuffled", "identity_B remeshed at 2x, vertices and "
                                "triangles shuffled", 2.0, I, 1.0, zero, shuffle_seed=5)
    return [half, one, two, rot_mm, rot_m, crop, shuffled]


def timing_sources(rig, identity, densities: Sequence[float] = (2.0, 10.0)) -> List[UserSource]:
    """Sources for the fit-time rows only (no transfer): ``identity`` remeshed at these densities
    (2x: ~20k vertices, 10x: ~100k on the ICT face region)."""
    I, zero = np.eye(3), np.zeros(3)
    out = []
    for d in densities:
        src = make_user_source(rig, identity, f"timing_{d:g}x", f"{identity.name} remeshed at {d:g}x (fit time only)",
                               d, I, 1.0, zero)
        src.timing_only = True
        out.append(src)
    return out


# ----------------------------------------------------------------------------------------------
# correspondences: the exact one (the ceiling) and trimesh's nricp_amberg (the peer)


def exact_correspondence(bc, src: UserSource, rig, identity):
    """A bc.Correspondence from the true points: every vertex covered, the true similarity, the
    identity's surface (moved) as the fitted reference."""
    return bc.Correspondence(src.true_triangles, src.true_barycentric, np.ones(len(src.V), bool), src.scale,
                             src.rotation, src.translation, src.move(identity.V), rig.F)


def nricp_correspondence(bc, src: UserSource, rig, distance_threshold_cm: float = 1.0):
    """trimesh.registration.nricp_amberg (Amberg et al. 2007) of the reference neutral onto the
    source, given the source's true pose (it needs a rough alignment; here the exact one, in the
    reference's frame and units), then each source vertex's closest point on the deformed
    reference. Returns (bc.Correspondence, seconds of the registration)."""
    import trimesh

    back = (src.V - src.translation) @ src.rotation / src.scale          # the source in the reference frame
    start = time.perf_counter()
    deformed = trimesh.registration.nricp_amberg(trimesh.Trimesh(rig.neutral, rig.F, process=False),
                                                 trimesh.Trimesh(back, src.F, process=False),
                                                 distance_threshold=distance_threshold_cm)
    seconds = time.perf_counter() - start
    triangles, barycentric, _, distance = bc.closest_points(np.asarray(deformed), rig.F, back)
    covered = np.asarray(distance) <= distance_threshold_cm
    corr = bc.Correspondence(np.asarray(triangles, np.int64), np.clip(barycentric, 0, None) /
                             np.clip(barycentric, 0, None).sum(axis=1, keepdims=True), covered, src.scale,
                             src.rotation, src.translation, src.move(np.asarray(deformed)), rig.F)
    return corr, seconds


# ----------------------------------------------------------------------------------------------
# measures


def correspondence_error_mm(triangles: np.ndarray, barycentric: np.ndarray, src: UserSource, rig,
                            covered: Optional[np.ndarray] = None) -> Dict[str, float]:
    """Distance on the reference neutral between a correspondence's points and the true points,
    in mm (the reference is in cm): mean, 95th percentile and max over the vertices it covers,
    and the covered fraction."""
    found = sample(rig.neutral, rig.F, np.asarray(triangles), np.asarray(barycentric))
    true = sample(rig.neutral, rig.F, src.true_triangles, src.true_barycentric)
    error = np.linalg.norm(found - true, axis=1) * CM_TO_MM
    mask = np.ones(len(error), bool) if covered is None else np.asarray(covered, bool)
    e = error[mask]
    if len(e) == 0:
        return {"mean": float("nan"), "p95": float("nan"), "max": float("nan"), "covered": 0.0}
    return {"mean": float(e.mean()), "p95": float(np.percentile(e, 95)), "max": float(e.max()),
            "covered": float(mask.mean())}


def reference_vertex_on_source(src: UserSource, rig) -> np.ndarray:
    """(n_r,) for every reference vertex the source vertex whose true point is nearest to it,
    and (n_r,) that distance in mm: how the reference's contact pairs are found on the source."""
    from scipy.spatial import cKDTree

    true = sample(rig.neutral, rig.F, src.true_triangles, src.true_barycentric)
    distance, index = cKDTree(true).query(rig.neutral)
    return np.asarray(index, np.int64), np.asarray(distance) * CM_TO_MM


def relative_errors(outputs: np.ndarray, truth: np.ndarray, source_V: np.ndarray) -> Tuple[np.ndarray, float]:
    """Per-shape relative error ‖o − t‖ / ‖t − s‖ (k,) and the pooled one, as paper_tables.truth_errors."""
    err = ((np.asarray(outputs) - truth) ** 2).sum(axis=(1, 2))
    disp = ((truth - source_V[None]) ** 2).sum(axis=(1, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        per_shape = np.sqrt(err / disp)
    pooled = float(np.sqrt(err.sum() / disp.sum())) if disp.sum() > 0 else float("nan")
    return per_shape, pooled


def gaps_over_truth_mm(output: np.ndarray, truth: np.ndarray, pairs_on_source: np.ndarray,
                       mm_per_unit: float) -> Tuple[float, float]:
    """(mean gap of the output, mean gap of the truth) in mm at the paired source vertices."""
    if len(pairs_on_source) == 0:
        return float("nan"), float("nan")
    g = np.linalg.norm(output[pairs_on_source[:, 0]] - output[pairs_on_source[:, 1]], axis=1).mean()
    t = np.linalg.norm(truth[pairs_on_source[:, 0]] - truth[pairs_on_source[:, 1]], axis=1).mean()
    return float(g * mm_per_unit), float(t * mm_per_unit)
