"""Sources for measuring a correspondence fit against the known answer (shared by
benchmarks/bench_correspondence.py and tests/python/test_correspondence.py).

A source is built from an ICT-FaceKit identity (the same topology as the reference neutral,
so vertex k of the identity IS vertex k of the neutral) and then changed the way users meet
faces: remeshed to another topology (pymeshlab's isotropic explicit remeshing, GPL, used here
only to make test data), rotated, scaled to other units, cropped, with shuffled vertices, or
with the rest of the head around it. For every source vertex the TRUE point is recorded
while the source is built: the closest point of the remeshed vertex on the un-remeshed
identity mesh (a triangle and barycentric coordinates of the identity, hence of the
reference); the true point on the reference neutral is that combination of the neutral's
vertices. A fit's correspondence error is |corr.sample(reference_neutral) − truth| on the
reference neutral (ICT is in cm; errors are reported in mm).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Optional

import numpy as np

import blendcore as bc


@dataclass
class Source:
    """A source mesh with its known correspondence to the reference (identity topology)."""

    V: np.ndarray              # (n, 3) in the source's own frame and units
    F: np.ndarray              # (m, 3)
    truth_faces: np.ndarray    # (n,) triangle of the reference (identity) mesh
    truth_barycentric: np.ndarray  # (n, 3)
    #: truth known (False for parts that are not on the reference surface, e.g. extra components)
    known: np.ndarray          # (n,) bool
    #: the similarity that maps the identity's frame (cm) to the source's frame
    scale: float = 1.0
    rotation: np.ndarray = None  # type: ignore[assignment]
    translation: np.ndarray = None  # type: ignore[assignment]
    name: str = ""

    def truth_on(self, reference_V: np.ndarray, reference_F: np.ndarray) -> np.ndarray:
        """The true points of the source vertices on a mesh of the identity's topology."""
        corners = reference_V[reference_F[self.truth_faces]]  # (n, 3, 3)
        return np.einsum("ik,ikj->ij", self.truth_barycentric, corners)


def remesh(V: np.ndarray, F: np.ndarray, relative_edge: float, iterations: int = 6) -> tuple:
    """Isotropic remeshing (pymeshlab) to edges of relative_edge × the mean edge length of (V, F)."""
    import pymeshlab  # test/benchmark-only dependency (GPL), imported where used

    edges = np.concatenate([V[F[:, 0]] - V[F[:, 1]], V[F[:, 1]] - V[F[:, 2]], V[F[:, 2]] - V[F[:, 0]]])
    mean_edge = float(np.linalg.norm(edges, axis=1).mean())
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    ms.meshing_isotropic_explicit_remeshing(iterations=iterations,
                                            targetlen=pymeshlab.PureValue(relative_edge * mean_edge),
                                            featuredeg=60.0)
    m = ms.current_mesh()
    Vs = np.ascontiguousarray(m.vertex_matrix(), dtype=np.float64)
    Fs = np.ascontiguousarray(m.face_matrix(), dtype=np.int64)
    used = np.zeros(len(Vs), bool)
    used[Fs.ravel()] = True
    if not used.all():  # drop unreferenced vertices
        remap = np.cumsum(used) - 1
        Vs, Fs = Vs[used], remap[Fs]
    return Vs, Fs


def identity_source(identity_V: np.ndarray, F: np.ndarray, relative_edge: Optional[float] = 1.0,
                    name: str = "") -> Source:
    """The identity face (identity_V, F: the reference's topology) remeshed to another topology
    (relative_edge × its mean edge length; None keeps its own topology), with the true point
    of every new vertex (its closest point on the identity mesh)."""
    if relative_edge is None:
        Vs, Fs = identity_V.copy(), F.copy()
    else:
        Vs, Fs = remesh(identity_V, F, relative_edge)
    faces, bary, _, _ = bc.closest_points(identity_V, F, Vs)
    return Source(Vs, Fs, np.asarray(faces, np.int64), np.asarray(bary), np.ones(len(Vs), bool),
                  1.0, np.eye(3), np.zeros(3), name)


def transformed(source: Source, rotation: np.ndarray, scale: float, translation: np.ndarray,
                name: str = "") -> Source:
    """The source moved by x ↦ scale · R x + t (its truth unchanged)."""
    V = scale * source.V @ rotation.T + translation
    return replace(source, V=V, scale=scale * source.scale, rotation=rotation @ source.rotation,
                   translation=scale * rotation @ source.translation + translation,
                   name=name or source.name)


def shuffled(source: Source, seed: int = 0, name: str = "") -> Source:
    """The source with its vertices (and faces) in a random order."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(source.V))   # new vertex i is old vertex perm[i]
    inverse = np.empty_like(perm)
    inverse[perm] = np.arange(len(perm))
    F = inverse[source.F][rng.permutation(len(source.F))]
    return replace(source, V=source.V[perm], F=F, truth_faces=source.truth_faces[perm],
                   truth_barycentric=source.truth_barycentric[perm], known=source.known[perm],
                   name=name or source.name)


def cropped(source: Source, keep, name: str = "") -> Source:
    """The source restricted to the faces whose three vertices satisfy keep(V) (a boolean
    function of the (n, 3) positions); unused vertices are dropped."""
    inside = keep(source.V)
    faces = inside[source.F].all(axis=1)
    F = source.F[faces]
    used = np.zeros(len(source.V), bool)
    used[F.ravel()] = True
    remap = np.cumsum(used) - 1
    return replace(source, V=source.V[used], F=remap[F], truth_faces=source.truth_faces[used],
                   truth_barycentric=source.truth_barycentric[used], known=source.known[used],
                   name=name or source.name)


def with_extra(source: Source, extra_V: np.ndarray, extra_F: np.ndarray, name: str = "") -> Source:
    """The source with further components (no known truth): eyeballs, teeth, the rest of a head."""
    n = len(source.V)
    return replace(source, V=np.vstack([source.V, extra_V]), F=np.vstack([source.F, extra_F + n]),
                   truth_faces=np.concatenate([source.truth_faces, np.zeros(len(extra_V), np.int64)]),
                   truth_barycentric=np.vstack([source.truth_barycentric,
                                                np.tile([1.0, 0.0, 0.0], (len(extra_V), 1))]),
                   known=np.concatenate([source.known, np.zeros(len(extra_V), bool)]),
                   name=name or source.name)


def correspondence_error(corr: "bc.Correspondence", source: Source, reference_V: np.ndarray,
                         reference_F: np.ndarray, units_to_mm: float = 10.0) -> dict:
    """Error of a fit against the truth, in mm (ICT is in cm: units_to_mm = 10), over the
    covered source vertices whose truth is known: mean, median, p95, max; and the covered
    fraction of those vertices."""
    sampled = corr.sample(reference_V)
    truth = source.truth_on(reference_V, reference_F)
    error = np.linalg.norm(sampled - truth, axis=1) * units_to_mm
    mask = corr.covered & source.known
    e = error[mask]
    return {
        "mean_mm": float(e.mean()) if len(e) else float("nan"),
        "median_mm": float(np.median(e)) if len(e) else float("nan"),
        "p95_mm": float(np.percentile(e, 95)) if len(e) else float("nan"),
        "max_mm": float(e.max()) if len(e) else float("nan"),
        "covered_fraction": float(mask.sum() / max(source.known.sum(), 1)),
        "error_mm": error,
    }


#: ICT identity weights of the test/benchmark sources: moderate, and a strong one.
IDENTITY_MID = {0: 0.8, 3: -0.6, 7: 0.5, 12: 0.4}
IDENTITY_STRONG = {0: 1.5, 1: -1.0, 2: 0.8, 5: 1.0}


def rotation_about(axis, degrees: float) -> np.ndarray:
    """The rotation matrix by `degrees` about `axis` (Rodrigues)."""
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    t = np.radians(degrees)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def head_source(identity_head_V: np.ndarray, head_F: np.ndarray, face_triangles: int,
                relative_edge: float = 1.0, name: str = "head") -> Source:
    """The whole identity head (all its components: skin, eyeballs, teeth, …) remeshed; the
    truth is known for the vertices whose closest point lies on one of the first
    `face_triangles` triangles (the face region, which the reference is)."""
    Vs, Fs = remesh(identity_head_V, head_F, relative_edge)
    faces, bary, _, dist = bc.closest_points(identity_head_V, head_F, Vs)
    faces = np.asarray(faces, np.int64)
    known = (faces < face_triangles) & (np.asarray(dist) < 1e-3)
    return Source(Vs, Fs, np.where(known, faces, 0), np.asarray(bary), known, 1.0, np.eye(3),
                  np.zeros(3), name)


def standard_sources(neutral_face, face_F, identity_face, identity_head=None, head_F=None,
                     face_triangles: int = 0, densities=(0.8,)) -> list:
    """The sources users meet, from one identity face (its vertices identity_face, the
    reference's topology face_F): remeshed at each relative edge length in `densities`; the
    first of them also rotated 30° and in millimetres, cropped (the chin and neck removed),
    with shuffled vertices; and, given the identity's whole head, the head remeshed."""
    out = []
    base = None
    for d in densities:
        s = identity_source(identity_face, face_F, d, name=f"remeshed {d:g}x")
        out.append(s)
        base = base or s
    R = rotation_about([1.0, 2.0, 0.5], 30.0)
    out.append(transformed(base, R, 10.0, np.array([120.0, -40.0, 300.0]), name="rotated 30°, mm"))
    lowest = neutral_face[:, 1].min()
    height = neutral_face[:, 1].max() - lowest
    cut = lowest + 0.35 * height
    out.append(cropped(base, lambda V: V[:, 1] > cut, name="cropped (no chin, neck)"))
    out.append(shuffled(base, seed=1, name="shuffled vertices"))
    if identity_head is not None:
        out.append(head_source(identity_head, head_F, face_triangles, 1.0, name="full head (56 parts)"))
    return out
