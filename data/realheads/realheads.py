"""The development set of real heads (issue 20): faces the reference's model (ICT-FaceKit) never
produced, built deterministically at run time from the committed files in this folder.

    sys.path.insert(0, "data/realheads"); import realheads
    head = realheads.build("mh-head")            # a Head: vertices, triangles, measurement points
    for name in realheads.HEAD_NAMES: ...        # every head of the set (realheads.QUICK_NAMES: not the dense one)

Every head is a :class:`Head`: vertices (n, 3) float64 in the head's own unit, triangles (m, 3)
int32 (counter-clockwise seen from outside, except where a variant says otherwise), the unit
(``mm_per_unit``), the head's own up and forward directions, and its measurement points carried to
its own vertex indices: three (upper, lower) lid pairs per eye, three (upper, lower) inner-lip
pairs, the nose tip; for multi-part heads a ``skin`` mask.

Eyes are named from the character's side: ``left`` is the eye that the reference's
``eyeBlink_L`` closes (at +x on the reference, whose face looks down +z with y up). A mirrored
variant keeps every index but swaps the two names, because its eyes swap sides.

Sources (see README.md here): MakeHuman's base mesh and macro targets (CC0), MediaPipe's canonical
face (Apache-2.0). The low-poly head needs pymeshlab (GPL-3.0, test-data only) at run time; the
rest needs numpy alone.
"""

from __future__ import annotations

import functools
import lzma
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

HERE = Path(__file__).resolve().parent
MAKEHUMAN_OBJ = HERE / "makehuman" / "base.obj.xz"
MAKEHUMAN_TARGETS = HERE / "makehuman" / "targets"
MEDIAPIPE_OBJ = HERE / "mediapipe" / "canonical_face_model.obj"
REFERENCE_NEUTRAL = HERE.parent / "sample" / "reference" / "neutral.obj"

# --- measurement points on the sources (0-based vertex indices into each file's vertex list) --------
#: MakeHuman base.obj (group ``body``), from the notes that came with the sources: (upper, lower) lid
#: pairs across each eye, inner-lip pairs across the mouth; the nose tip is the most forward body
#: vertex on the midline above the lips (found from the geometry, see README.md here).
MAKEHUMAN_POINTS = {
    "right": ((6, 4859), (1, 4861), (6763, 4862)),          # at -x: the character's right eye
    "left": ((13359, 11480), (6785, 11479), (6790, 11477)),  # at +x
    "lips": ((472, 517), (520, 523), (7228, 7264)),
    "nose_tip": 297,
}
#: MediaPipe canonical_face_model.obj, MediaPipe Face Mesh's landmark numbering; nose tip: its most
#: forward vertex (landmark 4).
MEDIAPIPE_POINTS = {
    "right": ((159, 145), (158, 153), (160, 144)),
    "left": ((386, 374), (385, 380), (387, 373)),
    "lips": ((13, 14), (82, 87), (312, 317)),
    "nose_tip": 4,
}
#: The reference (data/sample/reference/neutral.obj, ICT-FaceKit's face region). Lids: Multi-PIE
#: landmarks 37/41 and 38/40 (right eye), 44/46 and 43/47 (left eye) of data/ict/landmarks.txt,
#: and between them the upper-rim vertex nearest the two landmarks' mean x, paired with the
#: lower-rim vertex it meets in eyeBlink_R/L. Lips: inner-lip landmarks 61/67, 62/66, 63/65.
#: Nose tip: the most forward vertex on the midline (landmark 30, vertex 4857, is 3.2 mm below it).
#: Face size: the distance between the two eyes' lid centroids. See README.md here.
REFERENCE_POINTS = {
    "right": ((1542, 1511), (1539, 1514), (1537, 1518)),
    "left": ((3756, 3725), (3753, 3728), (3751, 3732)),
    "lips": ((5711, 5966), (5533, 5517), (6216, 6470)),
    "nose_tip": 4841,
}

MAKEHUMAN_MM_PER_UNIT = 100.0   # decimetres
MEDIAPIPE_MM_PER_UNIT = 10.0    # centimetres
REFERENCE_MM_PER_UNIT = 10.0    # centimetres (ICT-FaceKit)
HELPER_GROUPS = ("helper-l-eye", "helper-r-eye", "helper-upper-teeth", "helper-lower-teeth", "helper-tongue",
                 "helper-l-eyelashes-1", "helper-l-eyelashes-2", "helper-r-eyelashes-1", "helper-r-eyelashes-2")
#: y (decimetres) below which the MakeHuman head is cut off: under the neck, above the shoulders
NECK_CUT_Y = 5.75
CHARACTERS = ("african-female-old", "asian-male-young", "caucasian-male-old", "african-male-child")
VARIANTS = ("micrometres", "metres", "z-up", "facing-minus-z", "mirrored")
LOW_POLY_VERTICES = 2800
DENSE_SEED = 20


@dataclass(frozen=True)
class Head:
    """One head of the development set.

    vertices (n, 3) float64 and triangles (m, 3) int32 in the head's own unit and frame;
    ``mm_per_unit`` its unit; ``up`` / ``forward`` unit vectors of its own frame (the face looks
    along ``forward``); ``lids`` maps "left" / "right" (the character's) to (3, 2) (upper, lower)
    vertex pairs, ``lips`` (3, 2) (upper, lower) inner-lip pairs, ``nose_tip`` a vertex; ``skin``
    (n,) bool (False on eyes, teeth, tongue, lashes of a multi-part head); ``base`` and
    ``transform`` for a pose/units variant: ``vertices == base.vertices @ transform.T`` exactly as
    computed.
    """

    name: str
    kind: str
    description: str
    vertices: np.ndarray
    triangles: np.ndarray
    mm_per_unit: float
    lids: Dict[str, np.ndarray]
    lips: np.ndarray
    nose_tip: int
    skin: np.ndarray
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))
    forward: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    source: str = ""
    licence: str = ""
    base: Optional[str] = None
    transform: Optional[np.ndarray] = None

    @property
    def vertex_count(self) -> int:
        return len(self.vertices)


# --- reading the sources ---------------------------------------------------------------------------
def _text(path: Path) -> str:
    if path.suffix == ".xz":
        with lzma.open(path, "rt", encoding="utf-8") as f:
            return f.read()
    return path.read_text(encoding="utf-8")


def read_obj_groups(path: Path) -> Tuple[np.ndarray, Dict[str, List[List[int]]]]:
    """Vertices (n, 3) of an OBJ (plain or .xz) and its polygons by group (0-based vertex indices;
    ``vt`` and ``vn`` references dropped). Polygons before any ``g`` line are in group ""."""
    vertices: List[List[float]] = []
    groups: Dict[str, List[List[int]]] = {}
    group = ""
    for line in _text(Path(path)).splitlines():
        if line.startswith("v "):
            vertices.append([float(t) for t in line.split()[1:4]])
        elif line.startswith("g "):
            group = line[2:].strip()
        elif line.startswith("f "):
            groups.setdefault(group, []).append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
    return np.array(vertices, dtype=np.float64), groups


def triangulate(polygons: Sequence[Sequence[int]]) -> np.ndarray:
    """Fan triangles (m, 3) int32 of polygons, each keeping its winding."""
    out = [(p[0], p[k], p[k + 1]) for p in polygons for k in range(1, len(p) - 1)]
    return np.array(out, dtype=np.int32).reshape(-1, 3)


@functools.lru_cache(maxsize=None)
def makehuman_base() -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
    """MakeHuman's base mesh: vertices (19158, 3) in decimetres (read-only) and each group's
    triangles (quads split into two) into that one vertex list."""
    V, groups = read_obj_groups(MAKEHUMAN_OBJ)
    V.setflags(write=False)
    return V, {name: triangulate(polys) for name, polys in groups.items()}


def read_target(name: str) -> Tuple[np.ndarray, np.ndarray]:
    """A MakeHuman macro target: vertex indices (k,) and offsets (k, 3) in decimetres."""
    if name not in CHARACTERS:
        raise ValueError(f"name must be one of {', '.join(CHARACTERS)}, got {name!r}")
    rows = [line.split() for line in _text(MAKEHUMAN_TARGETS / f"{name}.target.xz").splitlines()
            if line.strip() and not line.lstrip().startswith("#")]
    table = np.array(rows, dtype=np.float64)
    return table[:, 0].astype(np.int64), table[:, 1:4]


# --- mesh surgery ----------------------------------------------------------------------------------
def compact(V: np.ndarray, F: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vertices F uses, in their original order: (V', F', old_to_new) with -1 for dropped ones."""
    used = np.zeros(len(V), dtype=bool)
    used[F.ravel()] = True
    old_to_new = np.full(len(V), -1, dtype=np.int64)
    old_to_new[used] = np.arange(int(used.sum()))
    return V[used].copy(), old_to_new[F].astype(np.int32), old_to_new


def triangle_components(F: np.ndarray) -> np.ndarray:
    """A component label per triangle (triangles sharing a vertex are connected)."""
    parent = np.arange(int(F.max()) + 1)

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in F:
        ra, rb, rc = root(a), root(b), root(c)
        parent[rb] = ra
        parent[root(rc)] = ra
    return np.array([root(a) for a in F[:, 0]])


def largest_component(F: np.ndarray) -> np.ndarray:
    labels = triangle_components(F)
    values, counts = np.unique(labels, return_counts=True)
    return F[labels == values[np.argmax(counts)]]


def _points(table: dict, old_to_new: Optional[np.ndarray] = None):
    def carry(i):
        i = np.asarray(i, dtype=np.int64)
        out = i if old_to_new is None else old_to_new[i]
        if np.any(out < 0):
            raise RuntimeError("a measurement point was cut away")  # a bug in this module, not bad input
        return out
    lids = {eye: carry(table[eye]) for eye in ("left", "right")}
    return lids, carry(table["lips"]), int(carry(table["nose_tip"]))


_MH = dict(source="MakeHuman base.obj (makehumancommunity/makehuman @ a8bc2d5)", licence="CC0-1.0")


def _makehuman(name: str, kind: str, description: str, V: np.ndarray, F: np.ndarray,
               skin_vertices: Optional[np.ndarray] = None) -> Head:
    """A head cut from MakeHuman's vertex list V (decimetres) with triangles F (base indices)."""
    Vc, Fc, old_to_new = compact(V, F)
    lids, lips, nose = _points(MAKEHUMAN_POINTS, old_to_new)
    skin = np.ones(len(Vc), dtype=bool)
    if skin_vertices is not None:
        skin[:] = False
        kept = old_to_new[skin_vertices]
        skin[kept[kept >= 0]] = True
    return Head(name, kind, description, Vc, Fc, MAKEHUMAN_MM_PER_UNIT, lids, lips, nose, skin, **_MH)


def _helpers() -> np.ndarray:
    _, groups = makehuman_base()
    return np.concatenate([groups[g] for g in HELPER_GROUPS])


def head_triangles() -> np.ndarray:
    """The body's triangles (base.obj indices) above NECK_CUT_Y, the piece with the head. Decided
    on the base mesh, so every character of the same topology is cut the same."""
    base_V, groups = makehuman_base()
    body = groups["body"]
    keep = body[(base_V[body, 1] > NECK_CUT_Y).all(axis=1)]
    return largest_component(keep)


def makehuman_body(with_parts: bool) -> Head:
    V, groups = makehuman_base()
    body = groups["body"]
    if not with_parts:
        return _makehuman("mh-body", "makehuman whole body", "MakeHuman's whole body, skin only (group body)",
                          V, body)
    return _makehuman("mh-body-parts", "makehuman whole body + parts",
                      "MakeHuman's whole body with eyes, teeth, tongue and lashes as separate components",
                      V, np.concatenate([body, _helpers()]), skin_vertices=np.unique(body))


def makehuman_head(with_parts: bool = False, V: Optional[np.ndarray] = None, name: str = "mh-head",
                   kind: str = "makehuman head", description: str = "") -> Head:
    base_V, _ = makehuman_base()
    V = base_V if V is None else V
    head = head_triangles()
    if not with_parts:
        return _makehuman(name, kind, description or "MakeHuman's head: skull, ears, neck, cut above the shoulders",
                          V, head)
    return _makehuman("mh-head-parts", "makehuman head + parts",
                      "MakeHuman's head with eyes, teeth, tongue and lashes as separate components",
                      V, np.concatenate([head, _helpers()]), skin_vertices=np.unique(head))


def makehuman_face_mask() -> Head:
    """The front of the face inside an ellipse around the eyes, nose and mouth: brows to chin,
    the outer lid points plus 1.5 cm; narrower than the reference's face region (which runs
    from ear to ear and up the forehead)."""
    V, groups = makehuman_base()
    head = head_triangles()
    nose = V[MAKEHUMAN_POINTS["nose_tip"]]
    eyes = V[np.array(MAKEHUMAN_POINTS["left"] + MAKEHUMAN_POINTS["right"]).ravel()]
    lips = V[np.array(MAKEHUMAN_POINTS["lips"]).ravel()]
    centre_y = 0.5 * (eyes[:, 1].mean() + lips[:, 1].mean())
    half_width = 0.5 * (eyes[:, 0].max() - eyes[:, 0].min()) + 0.15     # decimetres
    half_height = 0.5 * (eyes[:, 1].mean() - lips[:, 1].mean()) + 0.45
    P = V[head]
    inside = ((P[..., 0] / half_width) ** 2 + ((P[..., 1] - centre_y) / half_height) ** 2 < 1.0) \
        & (P[..., 2] > nose[2] - 0.55)
    mask = largest_component(head[inside.all(axis=1)])
    return _makehuman("mh-face-mask", "makehuman face mask", "the front of MakeHuman's face: brows to chin, "
                      "narrower than the reference's face region", V, mask)


def makehuman_character(character: str, weight: float = 1.0) -> Head:
    """MakeHuman's head with a macro target: base + weight * target (MakeHuman's sliders)."""
    if not (isinstance(weight, (int, float)) and 0.0 <= float(weight) <= 1.0):
        raise ValueError(f"weight must be a number in [0, 1], got {weight!r}")
    index, offsets = read_target(character)
    base_V, _ = makehuman_base()
    V = base_V.copy()
    V[index] += float(weight) * offsets
    return makehuman_head(V=V, name=f"mh-{character}", kind="makehuman macro character",
                          description=f"MakeHuman's head + {weight:g} x the {character} macro target")


def _nearest_vertices(V: np.ndarray, points: np.ndarray) -> np.ndarray:
    d = ((V[None, :, :] - points[:, None, :]) ** 2).sum(axis=2)
    return np.argmin(d, axis=1)


def makehuman_low_poly() -> Head:
    """MakeHuman's head decimated to about LOW_POLY_VERTICES vertices (MeshLab's quadric edge
    collapse through pymeshlab, deterministic), the measurement vertices kept where they are (the
    faces around them are left out of the collapse), carried by position."""
    import pymeshlab

    head = makehuman_head()
    V, F = head.vertices, head.triangles
    protected = np.concatenate([head.lids["left"].ravel(), head.lids["right"].ravel(), head.lips.ravel(),
                                [head.nose_tip]])
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F,
                               f_scalar_array=(~np.isin(F, protected).any(axis=1)).astype(np.float64)))
    ms.compute_selection_by_condition_per_face(condselect="fq > 0.5")
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=2 * LOW_POLY_VERTICES, selected=True,
                                                preservetopology=True, preserveboundary=True, qualitythr=0.5,
                                                planarquadric=True, autoclean=True)
    m = ms.current_mesh()
    Vd = np.array(m.vertex_matrix(), dtype=np.float64)
    Fd = np.array(m.face_matrix(), dtype=np.int32)
    Vd, Fd, _ = compact(Vd, Fd)
    new = _nearest_vertices(Vd, V[protected])
    carried = dict(zip(protected.tolist(), new.tolist()))
    lids = {eye: np.vectorize(carried.get)(pairs) for eye, pairs in head.lids.items()}
    return Head("mh-low-poly", "low-poly game head", f"MakeHuman's head decimated to {len(Vd)} vertices "
                "(quadric edge collapse)", Vd, Fd, MAKEHUMAN_MM_PER_UNIT, lids,
                np.vectorize(carried.get)(head.lips), carried[head.nose_tip], np.ones(len(Vd), bool), **_MH)


# --- the dense scan --------------------------------------------------------------------------------
def loop_subdivide(V: np.ndarray, F: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """One step of Loop subdivision (Loop 1987, Warren's weights): each triangle into four; the
    old vertices keep their indices (first n), edge points follow. Boundary edges and vertices use
    the boundary (curve) rules; edges of more than two triangles take their midpoint."""
    n = len(V)
    half = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])         # corner k's edge, k=0,1,2
    opposite = np.concatenate([F[:, 2], F[:, 0], F[:, 1]])
    key = np.sort(half, axis=1)
    edges, edge_of, count = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    edge_of = edge_of.ravel()
    e = len(edges)
    opp_sum = np.zeros((e, 3))
    np.add.at(opp_sum, edge_of, V[opposite])
    mid = 0.5 * (V[edges[:, 0]] + V[edges[:, 1]])
    interior = count == 2
    odd = mid.copy()
    odd[interior] = 0.375 * (V[edges[interior, 0]] + V[edges[interior, 1]]) + 0.125 * opp_sum[interior]

    valence = np.bincount(edges.ravel(), minlength=n).astype(np.float64)
    neighbour_sum = np.zeros((n, 3))
    np.add.at(neighbour_sum, edges[:, 0], V[edges[:, 1]])
    np.add.at(neighbour_sum, edges[:, 1], V[edges[:, 0]])
    beta = np.where(valence > 3, 3.0 / (8.0 * np.maximum(valence, 1)), 3.0 / 16.0)
    even = (1.0 - valence * beta)[:, None] * V + beta[:, None] * neighbour_sum
    boundary_edges = edges[count == 1]
    on_boundary = np.zeros(n, dtype=bool)
    on_boundary[boundary_edges.ravel()] = True
    boundary_sum = np.zeros((n, 3))
    np.add.at(boundary_sum, boundary_edges[:, 0], V[boundary_edges[:, 1]])
    np.add.at(boundary_sum, boundary_edges[:, 1], V[boundary_edges[:, 0]])
    even[on_boundary] = 0.75 * V[on_boundary] + 0.125 * boundary_sum[on_boundary]
    non_manifold = np.zeros(n, dtype=bool)
    non_manifold[edges[count > 2].ravel()] = True
    even[non_manifold] = V[non_manifold]

    m = len(F)
    ab, bc, ca = (n + edge_of[k * m:(k + 1) * m] for k in range(3))
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    F_new = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1), np.stack([c, ca, bc], 1),
                            np.stack([ab, bc, ca], 1)]).astype(np.int32)
    return np.concatenate([even, odd]), F_new


def makehuman_dense(steps: int = 3) -> Head:
    """A dense scan or sculpt: MakeHuman's head (with its neck open), Loop-subdivided ``steps`` times
    (the original vertices keep their indices), Gaussian noise of 0.1 mm along each axis, five
    small holes (3 mm across) at random places at least 25 mm from every measurement point, one
    triangle added on an interior edge and hanging from it (the edge then has three triangles), and
    a tiny separate shard of two triangles 2 mm above the skull. Seeded (DENSE_SEED): the same head every time."""
    head = makehuman_head()
    V, F = head.vertices, head.triangles
    for _ in range(steps):
        V, F = loop_subdivide(V, F)
    rng = np.random.default_rng(DENSE_SEED)
    unit = MAKEHUMAN_MM_PER_UNIT
    V = V + rng.normal(scale=0.1 / unit, size=V.shape)
    points = np.concatenate([head.lids["left"].ravel(), head.lids["right"].ravel(), head.lips.ravel(),
                             [head.nose_tip]])
    # holes: triangles within 1.5 mm of a seed vertex, seeds at least 25 mm from every measurement point
    far = np.ones(len(V), dtype=bool)
    for p in V[points]:
        far &= np.linalg.norm(V - p, axis=1) > 25.0 / unit
    seeds = rng.choice(np.flatnonzero(far), size=5, replace=False)
    near_seed = np.zeros(len(V), dtype=bool)
    for s in seeds:
        near_seed |= np.linalg.norm(V - V[s], axis=1) < 1.5 / unit
    F = F[~near_seed[F].any(axis=1)]
    # a dangling duplicate: a new triangle on an existing interior edge -> that edge has three triangles
    a, b, c = F[len(F) // 3]
    tip = V[c] + (V[c] - 0.5 * (V[a] + V[b]))            # the triangle folded outwards over edge (a, b)
    V = np.concatenate([V, tip[None]])
    F = np.concatenate([F, [[b, a, len(V) - 1]]])
    # a shard: two triangles 2 mm above the top of the skull
    top = V[int(np.argmax(V[:, 1]))] + np.array([0.0, 2.0 / unit, 0.0])
    shard = top + np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1]]) * (1.0 / unit)
    first = len(V)
    V = np.concatenate([V, shard])
    F = np.concatenate([F, first + np.array([[0, 2, 1], [1, 2, 3]])]).astype(np.int32)
    V, F, old_to_new = compact(V, F)
    lids = {eye: old_to_new[p] for eye, p in head.lids.items()}
    return Head("mh-dense-scan", "dense scan/sculpt", f"MakeHuman's head Loop-subdivided {steps}x ({len(V)} "
                "vertices), 0.1 mm noise, 5 small holes, open neck, a dangling non-manifold triangle, a "
                "separate shard", V, F, unit, lids, old_to_new[head.lips], int(old_to_new[head.nose_tip]),
                np.ones(len(V), bool), **_MH)


def mediapipe_face() -> Head:
    V, groups = read_obj_groups(MEDIAPIPE_OBJ)
    F = triangulate([p for polys in groups.values() for p in polys])
    lids, lips, nose = _points(MEDIAPIPE_POINTS)
    return Head("mediapipe-face", "mediapipe canonical face", "MediaPipe Face Mesh's canonical face: 468 "
                "vertices, eyes and mouth triangulated over", V, F, MEDIAPIPE_MM_PER_UNIT, lids, lips, nose,
                np.ones(len(V), bool), source="MediaPipe canonical_face_model.obj (google/mediapipe via "
                "jim-jiang-github/mediapipe @ 0242147)", licence="Apache-2.0")


# --- pose and units variants -----------------------------------------------------------------------
def variant(head: Head, kind: str) -> Head:
    """``head`` in another unit or pose, the same vertices and triangles (so the same measurement
    indices): ``micrometres`` / ``metres`` (scaled), ``z-up`` (turned 90 deg about x: y -> z, so it
    faces -y), ``facing-minus-z`` (turned 180 deg about y), ``mirrored`` (x -> -x, the triangles kept as
    they are, so their normals point inwards, as a file of the other handedness reads; the eyes swap
    names). ``vertices == head.vertices @ transform.T``."""
    if not isinstance(head, Head):
        raise ValueError(f"head must be a realheads.Head, got {type(head).__name__}")
    if kind not in VARIANTS:
        raise ValueError(f"kind must be one of {', '.join(VARIANTS)}, got {kind!r}")
    mm = head.mm_per_unit
    lids = dict(head.lids)
    if kind == "micrometres":
        T, mm = np.eye(3) * (mm / 1e-3), 1e-3
    elif kind == "metres":
        T, mm = np.eye(3) * (mm / 1e3), 1e3
    elif kind == "z-up":
        T = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    elif kind == "facing-minus-z":
        T = np.array([[-1.0, 0, 0], [0, 1, 0], [0, 0, -1]])
    else:
        T = np.diag([-1.0, 1.0, 1.0])
        lids = {"left": head.lids["right"], "right": head.lids["left"]}
    R = T / np.abs(np.linalg.det(T)) ** (1.0 / 3.0)
    return replace(head, name=f"{head.name}-{kind}", kind=f"variant: {kind}",
                   description=f"{head.name} {kind.replace('-', ' ')}", vertices=head.vertices @ T.T,
                   mm_per_unit=mm, lids=lids, up=R @ head.up, forward=R @ head.forward, base=head.name,
                   transform=T)


# --- the set ---------------------------------------------------------------------------------------
_BUILDERS = {
    "mh-body": lambda: makehuman_body(False),
    "mh-body-parts": lambda: makehuman_body(True),
    "mh-head": lambda: makehuman_head(False),
    "mh-head-parts": lambda: makehuman_head(True),
    "mh-face-mask": makehuman_face_mask,
    **{f"mh-{c}": functools.partial(makehuman_character, c) for c in CHARACTERS},
    "mh-low-poly": makehuman_low_poly,
    "mh-dense-scan": makehuman_dense,
    "mediapipe-face": mediapipe_face,
    **{f"mh-head-{v}": functools.partial(lambda v: variant(build("mh-head"), v), v) for v in VARIANTS},
}
#: every head of the development set, in the benchmark's order
HEAD_NAMES: Tuple[str, ...] = tuple(_BUILDERS)
#: the set without the dense scan (the benchmark's --quick)
QUICK_NAMES: Tuple[str, ...] = tuple(n for n in HEAD_NAMES if n != "mh-dense-scan")


@functools.lru_cache(maxsize=4)
def build(name: str) -> Head:
    """The head called ``name`` (one of HEAD_NAMES), built from the committed files (cached: the
    arrays are shared, do not write into them)."""
    if name not in _BUILDERS:
        raise ValueError(f"name must be one of {', '.join(HEAD_NAMES)}, got {name!r}")
    head = _BUILDERS[name]()
    for a in (head.vertices, head.triangles, head.skin, head.lips, *head.lids.values()):
        a.setflags(write=False)
    return head


def reference_points() -> Tuple[Dict[str, np.ndarray], np.ndarray, int]:
    """(lids, lips, nose_tip) on the reference neutral, like a Head's."""
    return _points(REFERENCE_POINTS)


def write_obj(name: str, path: Path) -> None:
    """Writes the head called ``name`` as an OBJ (its own unit and frame; a comment names its
    source and licence), atomically: the demo's MakeHuman head is made this way."""
    head = build(name)
    path = Path(path)
    lines = [f"# {head.name}: {head.description}", f"# from {head.source} ({head.licence}); unit: {head.mm_per_unit:g} mm"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in head.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in head.triangles]
    partial = path.with_name(path.name + ".partial")
    partial.write_text("\n".join(lines) + "\n")
    partial.replace(path)


if __name__ == "__main__":  # python data/realheads/realheads.py NAME OUT.obj
    if len(sys.argv) != 3:
        raise SystemExit("usage: python data/realheads/realheads.py NAME OUT.obj (NAME one of " + ", ".join(HEAD_NAMES) + ")")
    write_obj(sys.argv[1], Path(sys.argv[2]))
