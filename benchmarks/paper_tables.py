#!/usr/bin/env python3
"""Reproduce the comparison of Mousas & Anagnostopoulos (section 4, Tables 1-2, Figure 5) on
ICT-FaceKit data, with further measures the paper does not report.

    python benchmarks/paper_tables.py                  # full run: all sources, 53 shapes, all methods
    python benchmarks/paper_tables.py --quick --output /tmp/pt    # CI: narrow face, 5 shapes, 4 sources

Reference rig: the ICT-FaceKit face region (9,409 vertices) with its 53 expressions.
Sources (all built from the linear model, so each has an exact answer, see make_sources):
the neutral itself, two identities, an exaggerated identity, a rotated + rescaled copy and a
remeshed copy. Methods come from a registry (METHODS): a method whose class is not in this
build of blendcore is reported as "not available", one that cannot work on a source (e.g.
same-topology methods on the remeshed face) as "not applicable", and one that raises as
"failed" with the error -- never skipped silently.

Tables 8-11 add sources as users meet them (benchmarks/user_sources.py: remeshed at 0.5-2x
the density with pymeshlab, rotated and in mm or m, cropped, shuffled, each with the true point
of every vertex) and run the methods through three correspondences in the same run: the
automatic one (bc.fit_correspondence), the exact one (the ceiling) and trimesh's nricp_amberg
(the peer; full run only) -- benchmarks/user_evaluation.py. --no-user-sources skips them.

Writes to --output (default benchmarks/results/): tables.md, table*.csv, per_shape.csv,
machine.txt and two Figure-5-style images, figure5.png (error heat maps) and
figure5_shapes.png (plain shading), or at --figure PATH; --docs docs/evaluation.md also
refreshes that page's generated block. The committed results come from

    python benchmarks/paper_tables.py --figure docs/images/figure5.png --docs docs/evaluation.md
"""

from __future__ import annotations

import argparse
import csv
import inspect
import math
import os
import platform
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "data" / "ict"))
import ict_facekit  # noqa: E402  (the repository's ICT-FaceKit subset, data/ict)

DEFAULT_OUTPUT = REPO / "benchmarks" / "results"

FACE_VERTICES, FACE_POLYGONS = 9409, 9230        # ICT "full face area"
NARROW_VERTICES, NARROW_POLYGONS = 6706, 6560    # ICT "narrow face area" (--quick)

#: the 68 Multi-PIE landmarks of the ICT-FaceKit README (vertex indices, all in the narrow area)
LANDMARKS = np.array([
    1225, 1888, 1052, 367, 1719, 1722, 2199, 1447, 966, 3661, 4390, 3927, 3924, 2608, 3272, 4088,
    3443, 268, 493, 1914, 2044, 1401, 3615, 4240, 4114, 2734, 2509, 978, 4527, 4942, 4857, 1140,
    2075, 1147, 4269, 3360, 1507, 1542, 1537, 1528, 1518, 1511, 3742, 3751, 3756, 3721, 3725, 3732,
    5708, 5695, 2081, 0, 4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841, 5702, 5711, 5533, 6216,
    6207, 6470, 5517, 5966], dtype=np.int64)

#: Pyun et al. need key shapes sculpted for the source. We give them the exact linear-model
#: answer for these 8 expressions (what a careful artist would sculpt); the contact shapes
#: (eyeBlink_L/R, mouthClose) are deliberately not keys.
EXAMPLE_KEYS = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "mouthPucker", "mouthFunnel",
                "browInnerUp_L", "browInnerUp_R", "cheekPuff_L")

CONTACT_SHAPES = ("eyeBlink_L", "eyeBlink_R", "mouthClose")
CONTACT_CLOSE_CM = 0.08     # a pair is in contact in the target when closer than 0.8 mm ...
CONTACT_APART_CM = 0.2      # ... and at least 2 mm apart in the neutral
QUICK_SHAPES = ("jawOpen", "mouthSmile_L", "eyeBlink_L", "eyeBlink_R", "mouthClose")
FIGURE_SHAPES = ("jawOpen", "mouthLeft", "eyeBlink_L", "mouthClose")
LAM = 1.0                   # the paper's lambda for Eq. 8 (and every structure-aware solve)


# ----------------------------------------------------------------------------------------------
# data


def triangulate(polygons: np.ndarray) -> np.ndarray:
    """Fan-triangulate ICT polygons (-1 marks a triangle's missing 4th corner), in order:
    quad (a, b, c, d) becomes (a, b, c), (a, c, d) -- as blendcore.read_mesh does."""
    quads = polygons[:, 3] >= 0
    rows = np.arange(len(polygons)) + np.concatenate([[0], np.cumsum(quads)[:-1]])
    out = np.empty((len(polygons) + int(quads.sum()), 3), dtype=np.int64)
    out[rows] = polygons[:, [0, 1, 2]]
    out[rows[quads] + 1] = polygons[quads][:, [0, 2, 3]]
    return out


@dataclass
class Rig:
    """The reference rig: neutral (n, 3), triangles, the expressions (all 53, full positions)
    and which of them are transferred (``selected``)."""

    neutral: np.ndarray
    F: np.ndarray
    polygons: np.ndarray
    names: List[str]
    expressions: np.ndarray
    identities: np.ndarray
    landmarks: np.ndarray
    selected: List[int]

    @property
    def shapes(self) -> np.ndarray:
        return self.expressions[self.selected]

    @property
    def shape_names(self) -> List[str]:
        return [self.names[i] for i in self.selected]

    def index(self, name: str) -> int:
        return self.names.index(name)


def load_rig(data: Optional[Path] = None, quick: bool = False) -> Rig:
    """The ICT face region (the narrow face area with --quick) as the reference rig.

    data: None for the repository's subset (data/ict: every array the sources use, identity
    modes 0-19), or the full ICT-FaceKit folder (ict_facekit.npz, 100 identity modes); the
    sources built from either are the same."""
    z = ict_facekit.load(data)
    nv, npoly = (NARROW_VERTICES, NARROW_POLYGONS) if quick else (FACE_VERTICES, FACE_POLYGONS)
    polygons = z["polygons"][:npoly].astype(np.int64)
    names = [str(n) for n in z["expression_names"]]
    selected = [names.index(n) for n in QUICK_SHAPES] if quick else list(range(len(names)))
    return Rig(neutral=z["neutral"][:nv].astype(np.float64), F=triangulate(polygons), polygons=polygons,
               names=names, expressions=z["expressions"][:, :nv].astype(np.float64),
               identities=z["identities"][:, :nv].astype(np.float64), landmarks=LANDMARKS.copy(),
               selected=selected)


@dataclass
class Source:
    """A source face and everything the measures need about it.

    truth: (k, n, 3) the exact answer of the linear model for the selected shapes; keys: the
    same for EXAMPLE_KEYS (Pyun's source key shapes); ref_vertex: for reference vertex i, the
    source vertex at the same place (contact pairs); scale: source units per reference unit;
    triangle_map: for each source triangle the reference triangle it lies in (remeshed only);
    base/rotation/translation: the similarity that made it from source ``base``.
    """

    name: str
    description: str
    V: np.ndarray
    F: np.ndarray
    truth: np.ndarray
    keys: np.ndarray
    landmarks: np.ndarray
    ref_vertex: np.ndarray
    same_topology: bool = True
    scale: float = 1.0
    triangle_map: Optional[np.ndarray] = None
    base: Optional[str] = None
    rotation: Optional[np.ndarray] = None
    translation: Optional[np.ndarray] = None


def identity_weights(seed: int, modes: int = 20) -> np.ndarray:
    """N(0, 1) weights on the first ``modes`` identity modes (with all 100 a few triangles flip)."""
    return np.random.default_rng(seed).standard_normal(modes)


def model_source(rig: Rig, name: str, description: str, weights: Optional[np.ndarray]) -> Source:
    """neutral + sum_i w_i (identity_i - neutral); truth_j = source + (expression_j - neutral)."""
    V = rig.neutral.copy()
    if weights is not None:
        V += np.tensordot(weights, rig.identities[: len(weights)] - rig.neutral, axes=1)
    keys = np.stack([V + rig.expressions[rig.index(k)] - rig.neutral for k in EXAMPLE_KEYS])
    truth = V + (rig.shapes - rig.neutral)
    n = len(V)
    return Source(name, description, V, rig.F.copy(), truth, keys, rig.landmarks.copy(), np.arange(n))


def rotation_matrix(axis, degrees: float) -> np.ndarray:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    a = math.radians(degrees)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def similar_source(base: Source, name: str, description: str, R: np.ndarray, s: float,
                   t: np.ndarray) -> Source:
    """x -> s R x + t applied to the source, its truth and its keys."""
    move = lambda X: s * X @ R.T + t  # noqa: E731
    return Source(name, description, move(base.V), base.F.copy(), move(base.truth), move(base.keys),
                  base.landmarks.copy(), base.ref_vertex.copy(), base.same_topology, base.scale * s,
                  base.triangle_map, base=base.name, rotation=R, translation=t)


def split_quads(V: np.ndarray, polygons: np.ndarray):
    """Remesh: every quad (a, b, c, d) gets a centre vertex m (the mean of its corners, appended
    after the original vertices) and becomes (a, b, m), (b, c, m), (c, d, m), (d, a, m).

    Returns (S, F, triangle_map): S (n + q, n) sparse averaging matrix with new V = S @ V
    (linear, so it maps the linear model's truth exactly), the new triangles, and for each new
    triangle the fan triangle of triangulate() it lies in ((a, b, c) or (a, c, d)).
    """
    import scipy.sparse as sp

    n = len(V)
    quads = np.flatnonzero(polygons[:, 3] >= 0)
    tris = np.flatnonzero(polygons[:, 3] < 0)
    q = len(quads)
    rows = np.concatenate([np.arange(n), np.repeat(n + np.arange(q), 4)])
    cols = np.concatenate([np.arange(n), polygons[quads].ravel()])
    vals = np.concatenate([np.ones(n), np.full(4 * q, 0.25)])
    S = sp.csr_matrix((vals, (rows, cols)), shape=(n + q, n))
    # fan-triangle index of each polygon's first triangle, as in triangulate()
    is_quad = polygons[:, 3] >= 0
    first = np.arange(len(polygons)) + np.concatenate([[0], np.cumsum(is_quad)[:-1]])
    faces, tmap = [], []
    a, b, c, d = (polygons[quads, i] for i in range(4))
    m = n + np.arange(q)
    for tri, which in (((a, b, m), 0), ((b, c, m), 0), ((c, d, m), 1), ((d, a, m), 1)):
        faces.append(np.column_stack(tri))
        tmap.append(first[quads] + which)
    faces.append(polygons[tris, :3])
    tmap.append(first[tris])
    # interleave so that the four triangles of a quad are adjacent in the face list
    F = np.stack(faces[:4], axis=1).reshape(-1, 3)
    T = np.stack(tmap[:4], axis=1).reshape(-1)
    F = np.concatenate([F, faces[4]]).astype(np.int64)
    T = np.concatenate([T, tmap[4]]).astype(np.int64)
    return S, F, T


def remeshed_source(rig: Rig, base: Source, name: str, description: str) -> Source:
    S, F, T = split_quads(base.V, rig.polygons)
    apply = lambda X: np.stack([S @ x for x in X])  # noqa: E731
    return Source(name, description, S @ base.V, F, apply(base.truth), apply(base.keys),
                  base.landmarks.copy(), np.arange(len(base.V)), same_topology=False,
                  scale=base.scale, triangle_map=T, base=None)


def make_sources(rig: Rig, quick: bool = False) -> List[Source]:
    """The sources of the evaluation (documented in docs/evaluation.md)."""
    wa, wb = identity_weights(1), identity_weights(6)
    neutral = model_source(rig, "neutral", "the reference neutral itself (self-transfer)", None)
    a = model_source(rig, "identity_A", "neutral + N(0,1) weights (seed 1) on identity modes 0-19", wa)
    b = model_source(rig, "identity_B", "neutral + N(0,1) weights (seed 6) on identity modes 0-19", wb)
    x = model_source(rig, "exaggerated", "identity_A with its weights doubled (2 sigma caricature)", 2 * wa)
    R = rotation_matrix([0.3, 1.0, 0.2], 30.0)
    rot = similar_source(a, "rotated_scaled", "identity_A rotated 30 deg about (0.3, 1, 0.2), scaled x10 "
                         "(cm -> mm) and moved", R, 10.0, np.array([20.0, -50.0, 30.0]))
    remesh = remeshed_source(rig, a, "remeshed", "identity_A with every quad split into 4 triangles "
                             "around a centre vertex (new topology, ~2x vertices)")
    if quick:
        return [neutral, a, rot, remesh]
    return [neutral, a, b, x, rot, remesh]


# ----------------------------------------------------------------------------------------------
# the methods


class NotApplicable(Exception):
    """The method cannot work on this source (reason in the message)."""


class NotAvailable(Exception):
    """The method's class is not in this build of blendcore."""


@dataclass
class Method:
    """One registry entry: ``build(bc, source, rig)`` returns an object with ``transfer(r)``
    and ``transfer_many(R)`` (or raises NotApplicable); ``class_name`` is what it needs from bc."""

    name: str
    class_name: str
    citation: str
    build: Callable[[Any, Source, Rig], Any]
    short: str = ""
    yardstick: bool = False     # not a method: the exact answer or the unchanged source


class Bound:
    """transfer / transfer_many as two plain functions."""

    def __init__(self, one: Callable[[np.ndarray], np.ndarray], many: Callable[[np.ndarray], np.ndarray]):
        self.transfer = one
        self.transfer_many = many


def parameters(callable_: Any) -> List[str]:
    """Parameter names of a Python callable or a pybind11 constructor (from its docstring)."""
    try:
        return [p for p in inspect.signature(callable_).parameters if p != "self"]
    except (TypeError, ValueError):
        pass
    doc = getattr(callable_, "__init__", callable_).__doc__ or ""
    names: List[str] = []
    for m in re.finditer(r"__init__\(self[^,)]*(.*?)\) -> None", doc):
        names += re.findall(r"(\w+):", m.group(1))
    return names


def _correspondence_keyword(cls: Any) -> Optional[str]:
    for p in parameters(cls):
        if "correspond" in p or "triangle_map" in p:
            return p
    return None


def _wrap(obj: Any) -> Bound:
    many = getattr(obj, "transfer_many", None)
    if many is None:
        return Bound(obj.transfer, lambda R: np.stack([obj.transfer(r) for r in R]))
    return Bound(obj.transfer, lambda R: np.asarray(many(R)))


def _structure_aware(mode: str, weighting: str):
    def build(bc, src: Source, rig: Rig) -> Bound:
        solver = bc.StructureAwareTransfer(src.V, src.F, lam=LAM, weighting=weighting)
        n = rig.neutral if mode == "relative" else None
        return Bound(lambda r: solver.transfer(r, reference_neutral=n),
                     lambda R: solver.transfer_many(R, reference_neutral=n))
    return build


#: automatic correspondences fitted so far, by id of the source's vertex array (a source is fitted once)
_FITTED: Dict[int, Any] = {}


def automatic_correspondence(bc, V: np.ndarray, F: np.ndarray, rig: Rig):
    """bc.fit_correspondence of the reference neutral onto (V, F), fitted once per source array
    and cached; NotAvailable when this build has no fit_correspondence."""
    if not hasattr(bc, "fit_correspondence"):
        raise NotAvailable("bc.fit_correspondence is not in this build of blendcore")
    key = id(V)
    if key not in _FITTED:
        _FITTED[key] = (V, bc.fit_correspondence(V, F, rig.neutral, rig.F))
    return _FITTED[key][1]


def _same_topology_or_map(bc, cls_name: str, src: Source, rig: Rig):
    """Extra keyword arguments for a same-topology method on this source: none on the reference's
    topology; else the automatic correspondence when the class takes one (``correspondence``),
    else the source's triangle map (``triangle_correspondence``); NotApplicable otherwise."""
    if src.same_topology and len(src.V) == len(rig.neutral):
        return {}
    names = parameters(getattr(bc, cls_name))
    if "correspondence" in names and hasattr(bc, "fit_correspondence"):
        return {"correspondence": automatic_correspondence(bc, src.V, src.F, rig)}
    key = next((p for p in names if ("correspond" in p or "triangle_map" in p) and p != "correspondence"), None)
    if key is None or src.triangle_map is None:
        raise NotApplicable(f"needs the reference topology and bc.{cls_name} takes no triangle correspondence")
    return {key: src.triangle_map}


def _delta(bc, src: Source, rig: Rig) -> Bound:
    if not (src.same_topology and len(src.V) == len(rig.neutral)):
        if "correspondence" not in parameters(bc.DeltaTransfer) or not hasattr(bc, "fit_correspondence"):
            raise NotApplicable("copies per-vertex displacements: needs the reference topology")
        return _wrap(bc.DeltaTransfer(src.V, src.F, rig.neutral,
                                      correspondence=automatic_correspondence(bc, src.V, src.F, rig)))
    return _wrap(bc.DeltaTransfer(src.V, src.F, rig.neutral))


def _deformation(bc, src: Source, rig: Rig) -> Bound:
    extra = _same_topology_or_map(bc, "DeformationTransfer", src, rig)
    return _wrap(bc.DeformationTransfer(src.V, src.F, rig.neutral, rig.F, **extra))


def _contact_aware(bc, src: Source, rig: Rig) -> Bound:
    extra = _same_topology_or_map(bc, "ContactAwareTransfer", src, rig)
    if "contact_shapes" in parameters(bc.ContactAwareTransfer):
        # Saito detects the contacts in the reference's closing shapes: found in the rig as
        # `blendcore transfer` finds them (blendcore.contact_shapes)
        extra["contact_shapes"] = np.stack([rig.expressions[rig.index(c)] for c in rig_contact_shapes(rig)])
    return _wrap(bc.ContactAwareTransfer(src.V, src.F, rig.neutral, rig.F, **extra))


def rig_contact_shapes(rig: Rig) -> List[str]:
    """The rig's contact shapes as the command line finds them (all 53 expressions searched)."""
    from blendcore.contact_shapes import find_contact_shapes

    key = ("contact_shapes", len(rig.neutral))
    if key not in _FITTED:
        _FITTED[key] = find_contact_shapes(rig.neutral, rig.F, rig.expressions, rig.names).names  # type: ignore
    return _FITTED[key]  # type: ignore


def _expression_cloning(bc, src: Source, rig: Rig) -> Bound:
    return _wrap(bc.ExpressionCloning(src.V, src.F, rig.neutral, rig.F, src.landmarks, rig.landmarks))


def _example_based(bc, src: Source, rig: Rig) -> Bound:
    reference_keys = np.stack([rig.expressions[rig.index(k)] for k in EXAMPLE_KEYS])
    return _wrap(bc.ExampleBasedCloning(src.V, src.F, src.keys, rig.neutral, reference_keys))


METHODS: Sequence[Method] = (
    Method("structure-aware, absolute, uniform", "StructureAwareTransfer",
           "the paper as written: f = T_r(s), W = I", _structure_aware("absolute", "uniform"), "SA abs/uni"),
    Method("structure-aware, absolute, area", "StructureAwareTransfer",
           "the paper with area (cotangent) weighting", _structure_aware("absolute", "area"), "SA abs/area"),
    Method("structure-aware, relative, uniform", "StructureAwareTransfer",
           "f = s + T_r(s) - T_n(s), W = I", _structure_aware("relative", "uniform"), "SA rel/uni"),
    Method("structure-aware, relative, area", "StructureAwareTransfer",
           "f = s + T_r(s) - T_n(s), area weighting", _structure_aware("relative", "area"), "SA rel/area"),
    Method("delta transfer", "DeltaTransfer", "s + (r - n)", _delta, "delta"),
    Method("deformation transfer", "DeformationTransfer", "Sumner & Popovic 2004", _deformation, "DT"),
    Method("contact-aware transfer", "ContactAwareTransfer", "Saito 2013", _contact_aware, "Saito"),
    Method("expression cloning", "ExpressionCloning", "Noh & Neumann 2001", _expression_cloning, "EC"),
    Method("example-based cloning", "ExampleBasedCloning", "Pyun et al. 2003 (8 keys)", _example_based, "Pyun"),
)


def _lookup(rig: Rig, values: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """r -> values[j] for the selected reference blendshape r = rig.shapes[j]."""
    shapes = rig.shapes

    def one(r):
        for j, x in enumerate(shapes):
            if np.array_equal(x, r):
                return values[j].copy()
        raise ValueError("not one of the rig's blendshapes")
    return one


def _truth(bc, src: Source, rig: Rig) -> Bound:
    one = _lookup(rig, src.truth)
    return Bound(one, lambda R: np.stack([one(r) for r in R]))


def _unchanged(bc, src: Source, rig: Rig) -> Bound:
    return Bound(lambda r: src.V.copy(), lambda R: np.repeat(src.V[None], len(R), axis=0))


#: yardsticks scored like methods (Tables 1, 3-6) but not timed: what the measures give for the
#: exact answer of the linear model and for doing nothing at all
YARDSTICKS: Sequence[Method] = (
    Method("(exact answer: linear-model truth)", "", "source + (expression - neutral)", _truth, "truth", True),
    Method("(do nothing: output = source)", "", "o = s", _unchanged, "o = s", True),
)


def build_method(bc, method: Method, src: Source, rig: Rig) -> Bound:
    """NotAvailable when bc lacks the class; NotApplicable from the factory; else the method."""
    if method.class_name and not hasattr(bc, method.class_name):
        raise NotAvailable(f"bc.{method.class_name} is not in this build of blendcore")
    return method.build(bc, src, rig)


# ----------------------------------------------------------------------------------------------
# measures (pure numpy; tests/python/test_paper_tables.py checks them on hand-made cases)


def mean_sigma(values) -> tuple:
    """(mean, population standard deviation) of the finite values; (nan, nan) when none."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std())


def truth_errors(outputs: np.ndarray, truth: np.ndarray, source_V: np.ndarray):
    """Error against the linear model's exact answer.

    Returns (per-shape RMS vertex error (k,), per-shape RMS displacement of the truth (k,),
    pooled relative RMS = sqrt(sum ||o - t||^2 / sum ||t - s||^2) over all shapes).
    The relative RMS is 0 for the exact answer and 1 for an output that does not move.
    """
    outputs, truth = np.asarray(outputs, np.float64), np.asarray(truth, np.float64)
    err2 = ((outputs - truth) ** 2).sum(axis=2)          # (k, n)
    disp2 = ((truth - source_V[None]) ** 2).sum(axis=2)
    rms = np.sqrt(err2.mean(axis=1))
    disp = np.sqrt(disp2.mean(axis=1))
    total = disp2.sum()
    rel = float(np.sqrt(err2.sum() / total)) if total > 0 else float("nan")
    return rms, disp, rel


def contact_pairs(neutral: np.ndarray, target: np.ndarray, close: float = CONTACT_CLOSE_CM,
                  apart: float = CONTACT_APART_CM) -> np.ndarray:
    """(p, 2) vertex pairs (i < j) that the target brings within ``close`` although they are
    at least ``apart`` from each other in the neutral: the lids / lips the reference closes."""
    from scipy.spatial import cKDTree

    pairs = np.array(sorted(cKDTree(target).query_pairs(close)), dtype=np.int64).reshape(-1, 2)
    if len(pairs) == 0:
        return pairs
    d = np.linalg.norm(neutral[pairs[:, 0]] - neutral[pairs[:, 1]], axis=1)
    return pairs[d >= apart]


def contact_gap(V: np.ndarray, pairs: np.ndarray) -> tuple:
    """(mean, max) distance between the paired vertices of V; (nan, nan) with no pairs."""
    if len(pairs) == 0:
        return float("nan"), float("nan")
    d = np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1)
    return float(d.mean()), float(d.max())


def equivariance_error(out_moved: np.ndarray, out_base: np.ndarray, base_V: np.ndarray,
                       R: np.ndarray, s: float, t: np.ndarray) -> float:
    """How much transferring onto the moved source x -> sRx + t differs from moving the result:
    sqrt(sum ||M(sRs+t) - (sR M(s) + t)||^2 / sum ||sR (M(s) - s)||^2) over all shapes.
    0 for a method that commutes with rotation, scaling and translation; relative to the
    size of the transferred motion (in the moved frame)."""
    expected = s * np.asarray(out_base) @ R.T + t
    motion = s * (np.asarray(out_base) - base_V[None]) @ R.T
    den = float((motion ** 2).sum())
    if den == 0:
        return float("nan")
    return float(np.sqrt(((np.asarray(out_moved) - expected) ** 2).sum() / den))


# ----------------------------------------------------------------------------------------------
# running


@dataclass
class Result:
    """One (source, method) run."""

    source: str
    method: str
    status: str = "ok"                       # ok | not available | not applicable | failed
    reason: str = ""
    setup_s: float = float("nan")
    times: List[float] = field(default_factory=list)
    batch_s: float = float("nan")
    batch_mismatch: float = float("nan")
    e: List[float] = field(default_factory=list)
    e_dist: List[float] = field(default_factory=list)
    e_grad: List[float] = field(default_factory=list)
    truth_rms_mm: List[float] = field(default_factory=list)
    truth_rel: float = float("nan")
    gaps: Dict[str, tuple] = field(default_factory=dict)
    equivariance: float = float("nan")


SLOW_CALL_S = 0.05   # calls slower than this are not repeated for timing


def run_one(bc, method: Method, src: Source, rig: Rig, contacts: Dict[str, np.ndarray], keep: bool,
            repeats: int = 1, time_single: bool = True):
    """Build the method for the source (timed), transfer all selected shapes as one batch
    (timed) and measure. With ``time_single`` (the timed sources) the batch is timed as the
    best of ``repeats`` runs and every shape is also transferred by its own ``transfer`` call,
    timed as the best of ``repeats`` calls -- against noise from other processes; calls over
    SLOW_CALL_S per shape are not repeated -- and the two results are checked to agree.
    Returns (Result, outputs or None)."""
    res = Result(src.name, method.name)
    try:
        start = time.perf_counter()
        runner = build_method(bc, method, src, rig)
        res.setup_s = time.perf_counter() - start
    except NotAvailable as exc:
        res.status, res.reason = "not available", str(exc)
        return res, None
    except NotApplicable as exc:
        res.status, res.reason = "not applicable", str(exc)
        return res, None
    except Exception as exc:  # a real failure is a result too
        res.status, res.reason = "failed", f"{type(exc).__name__}: {exc}"
        return res, None
    shapes = rig.shapes
    try:
        best = float("inf")
        for attempt in range(max(1, repeats)):   # the batch, best of `repeats` when it is fast
            start = time.perf_counter()
            outputs = np.asarray(runner.transfer_many(shapes), dtype=np.float64)
            best = min(best, time.perf_counter() - start)
            if best > SLOW_CALL_S * len(shapes) or not time_single:
                break
        res.batch_s = best / len(shapes)
        if outputs.shape != (len(shapes),) + src.V.shape:
            raise ValueError(f"transfer_many returned shape {outputs.shape}")
        if time_single:
            single = np.empty_like(outputs)
            for j, r in enumerate(shapes):
                best = float("inf")
                for attempt in range(max(1, repeats)):
                    start = time.perf_counter()
                    single[j] = runner.transfer(r)
                    best = min(best, time.perf_counter() - start)
                    if best > SLOW_CALL_S:
                        break
                res.times.append(best)
            res.batch_mismatch = float(np.abs(single - outputs).max() / np.abs(src.V).max())
    except Exception as exc:
        res.status, res.reason = "failed", f"{type(exc).__name__}: {exc}"
        return res, None
    if not np.all(np.isfinite(outputs)):
        res.status, res.reason = "failed", "non-finite output"
        return res, None
    for j, r in enumerate(shapes):
        err = bc.transfer_error(outputs[j], r, src.V, src.F, lam=LAM, weighting="uniform")
        res.e.append(err.total)
        res.e_dist.append(err.distribution)
        res.e_grad.append(err.gradient)
    rms, _, res.truth_rel = truth_errors(outputs, src.truth, src.V)
    res.truth_rms_mm = list(rms * 10.0 / src.scale)
    names = rig.shape_names
    for name, pairs in contacts.items():
        if name in names:
            p = src.ref_vertex[pairs]
            g = contact_gap(outputs[names.index(name)], p)
            res.gaps[name] = (g[0] * 10.0 / src.scale, g[1] * 10.0 / src.scale)
    return res, (outputs if keep else None)


def evaluate(bc, rig: Rig, sources: Sequence[Source], methods: Sequence[Method] = tuple(METHODS) + tuple(YARDSTICKS),
             keep: Sequence[str] = (), log=print, repeats: int = 1,
             timed: Sequence[str] = ("identity_A", "remeshed")):
    """Run every method on every source; single calls are timed on the ``timed`` sources only.
    Returns (results, kept outputs {(source, method): (k, n, 3)}, contact pairs)."""
    contacts = {name: contact_pairs(rig.neutral, rig.expressions[rig.index(name)]) for name in CONTACT_SHAPES}
    moved = {s.name: s for s in sources if s.base is not None}
    by_name = {s.name: s for s in sources}
    need = set(keep) | set(moved) | {s.base for s in moved.values()}
    results: List[Result] = []
    kept: Dict[tuple, np.ndarray] = {}
    for src in sources:
        for method in methods:
            res, out = run_one(bc, method, src, rig, contacts, keep=src.name in need,
                               repeats=repeats, time_single=src.name in timed and not method.yardstick)
            results.append(res)
            if out is not None:
                kept[(src.name, method.name)] = out
            note = res.reason if res.status != "ok" else (
                f"e={np.mean(res.e):.4g} truth={res.truth_rel:.3g} setup={res.setup_s:.3f}s "
                f"batch t={res.batch_s * 1e3:.1f}ms/shape")
            log(f"  {src.name:15s} {method.name:36s} {res.status:15s} {note}")
    for res in results:
        src = by_name[res.source]
        if src.base is None or res.status != "ok":
            continue
        a, b = kept.get((src.name, res.method)), kept.get((src.base, res.method))
        if a is not None and b is not None:
            base = by_name[src.base]
            res.equivariance = equivariance_error(a, b, base.V, src.rotation, src.scale / base.scale,
                                                  src.translation)
    for key in list(kept):
        if key[0] not in keep:
            del kept[key]
    return results, kept, contacts


def user_source_tables(bc, rig: Rig, sources: Sequence[Source], csvs: Dict[str, Any], quick: bool, peer: bool,
                       timing: bool, log=print) -> str:
    """Tables 8-11 (benchmarks/user_evaluation.py) on the user-like sources made from identity_A
    and identity_B (benchmarks/user_sources.py); adds their CSV files to ``csvs`` and returns the
    markdown."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import user_evaluation as ue
    import user_sources as us

    by = {s.name: s for s in sources}
    a = by.get("identity_A") or model_source(rig, "identity_A", "", identity_weights(1))
    b = by.get("identity_B") or model_source(rig, "identity_B", "", identity_weights(6))
    start = time.perf_counter()
    user = us.make_user_sources(rig, a, b, quick=quick)
    if timing:
        user += us.timing_sources(rig, a)
    log(f"user-like sources built in {time.perf_counter() - start:.1f} s: "
        + ", ".join(f"{u.name} ({len(u.V)} v)" for u in user))
    identities = {u.name: (a if u.extra["identity"] == a.name else b) for u in user}
    contact_shapes = rig_contact_shapes(rig)
    pairs = {name: contact_pairs(rig.neutral, rig.expressions[rig.index(name)]) for name in CONTACT_SHAPES}
    fits, results = ue.evaluate_user_sources(bc, rig, user, identities, contact_shapes, pairs, peer=peer, log=log)
    times = []
    if timing and hasattr(bc, "fit_correspondence"):
        for u in user:
            if u.timing_only:
                row = {"source": u.name, "vertices": len(u.V), "status": "ok"}
                try:
                    row.update(ue.fit_in_subprocess(u.V, u.F, rig))
                except Exception as exc:
                    row["status"] = f"failed: {exc}"
                times.append(row)
                log(f"  fit time {u.name}: {row}")
    text, more = ue.user_tables(fits, results, user, contact_shapes, {k: len(v) for k, v in pairs.items()}, times)
    csvs.update(more)
    return text


def lambda_sweep(bc, rig: Rig, src: Source, lams: Sequence[float] = (0.01, 0.1, 1.0, 10.0, 100.0)):
    """The structure-aware method (relative mode) on one source for several λ: rows of
    (weighting, λ, mean Eq. 8 e at the paper's λ = 1, truth relative RMS). λ = 0 is the
    distribution transfer alone (f, no gradient step)."""
    shapes = rig.shapes
    f = np.stack([src.V + bc.cdf_transfer(src.V, r) - bc.cdf_transfer(src.V, rig.neutral) for r in shapes])
    rows = []

    def add(weighting, lam, outputs):
        e = [bc.transfer_error(o, r, src.V, src.F, lam=LAM, weighting="uniform").total for o, r in zip(outputs, shapes)]
        rows.append((weighting, lam, float(np.mean(e)), truth_errors(outputs, src.truth, src.V)[2]))

    add("–", 0.0, f)
    for weighting in ("uniform", "area"):
        for lam in lams:
            solver = bc.StructureAwareTransfer(src.V, src.F, lam=lam, weighting=weighting)
            add(weighting, lam, solver.transfer_many(shapes, reference_neutral=rig.neutral))
    return rows


# ----------------------------------------------------------------------------------------------
# tables


def fmt(x: float, digits: int = 3) -> str:
    """``digits`` significant digits; scientific notation below 1e-3 and from 1e5; "–" for nan."""
    if x is None or not np.isfinite(x):
        return "–"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e5):
        return f"{x:.{max(digits - 1, 0)}e}"
    return f"{x:.{digits}g}"


def cell_status(res: Result) -> Optional[str]:
    return None if res.status == "ok" else {"not available": "not available", "not applicable": "n/a",
                                            "failed": "failed"}[res.status]


def status_cells(res: Result, n: int) -> List[str]:
    """[status, "", ...] (n cells) for a result that did not run, else []."""
    s = cell_status(res)
    return [s] + [""] * (n - 1) if s else []


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)


def build_tables(results: Sequence[Result], sources: Sequence[Source], rig: Rig, contacts, main: str,
                 remeshed: Optional[str]):
    """Markdown text and {csv name: (header, rows)} for every table."""
    R = {(r.source, r.method): r for r in results}
    methods = list(dict.fromkeys(r.method for r in results))
    names = [s.name for s in sources]
    md, csvs = [], {}
    k = len(rig.selected)

    def num(res, fn):
        s = cell_status(res)
        return s if s else fn(res)

    # Table 1a: the paper's table on the main source
    rows, crow = [], []
    for m in methods:
        r = R[(main, m)]
        em, es = mean_sigma(r.e)
        dm, _ = mean_sigma(r.e_dist)
        gm, _ = mean_sigma(r.e_grad)
        rows.append([m] + (status_cells(r, 4) or [fmt(em, 3), fmt(es, 3), fmt(dm, 3), fmt(gm, 3)]))
    md.append(f"### Table 1 — Eq. 8 error on `{main}` (λ = {LAM:g}, uniform), mean and σ over {k} blendshapes\n")
    md.append(markdown_table(["method", "e", "σ", "e_distribution", "e_gradient"], rows))
    # Table 1b: all sources
    rows = []
    for m in methods:
        row = [m]
        for s in names:
            r = R[(s, m)]
            em, es = mean_sigma(r.e)
            row.append(num(r, lambda _: f"{fmt(em, 3)} ± {fmt(es, 2)}"))
        rows.append(row)
    md.append(f"\n### Table 1b — Eq. 8 error e (mean ± σ over {k} blendshapes) per source\n")
    md.append(markdown_table(["method"] + names, rows))
    crow = []
    for res in results:
        em, es = mean_sigma(res.e)
        dm, ds = mean_sigma(res.e_dist)
        gm, gs = mean_sigma(res.e_grad)
        crow.append([res.source, res.method, res.status, em, es, dm, ds, gm, gs])
    csvs["table1_eq8.csv"] = (["source", "method", "status", "e_mean", "e_sigma", "e_distribution_mean",
                               "e_distribution_sigma", "e_gradient_mean", "e_gradient_sigma"], crow)

    # Table 2: time
    rows = []
    srcs = [main] + ([remeshed] if remeshed else [])
    yardsticks = {y.name for y in YARDSTICKS}
    for m in methods:
        if m in yardsticks:
            continue
        row = [m]
        for s in srcs:
            r = R[(s, m)]
            tm, ts = mean_sigma(r.times)
            if cell_status(r):
                row += status_cells(r, 4)
            else:
                row += [f"{r.setup_s:.3f}", f"{tm * 1e3:.2f}", f"{ts * 1e3:.2f}", f"{r.batch_s * 1e3:.2f}"]
        rows.append(row)
    header = ["method"]
    for s in srcs:
        nv = len(next(x for x in sources if x.name == s).V)
        header += [f"{s} ({nv} v): set-up s", "ms / shape", "σ ms", "batch ms / shape"]
    md.append(f"\n### Table 2 — time: one-off set-up (s); per blendshape, one `transfer` call each (ms, mean, σ "
              f"over {k}); per blendshape within one `transfer_many` batch (ms)\n")
    md.append(markdown_table(header, rows))
    crow = []
    for res in results:
        tm, ts = mean_sigma(res.times)
        crow.append([res.source, res.method, res.status, res.setup_s, tm, ts, res.batch_s, res.batch_mismatch])
    csvs["table2_time.csv"] = (["source", "method", "status", "setup_s", "transfer_s_mean", "transfer_s_sigma",
                                "batch_s_per_shape", "batch_vs_single_max_rel_diff"], crow)

    # Table 3: truth
    others = [s for s in names if s != "neutral"]
    rows = []
    for m in methods:
        row = [m]
        for s in others:
            r = R[(s, m)]
            mm, _ = mean_sigma(r.truth_rms_mm)
            row.append(num(r, lambda _: f"{fmt(r.truth_rel, 3)} ({fmt(mm, 2)} mm)"))
        rows.append(row)
    md.append("\n### Table 3 — error against the linear model's exact answer: relative RMS over the face region "
              "(pooled over blendshapes; 0 = exact, 1 = as far off as not moving at all), and the mean per-shape "
              "RMS vertex error in mm of the unscaled face\n")
    md.append(markdown_table(["method"] + others, rows))
    crow = []
    for res in results:
        mm, ms = mean_sigma(res.truth_rms_mm)
        crow.append([res.source, res.method, res.status, res.truth_rel, mm, ms])
    csvs["table3_truth.csv"] = (["source", "method", "status", "truth_relative_rms", "truth_rms_mm_mean",
                                 "truth_rms_mm_sigma"], crow)

    # Table 4: self-transfer
    if "neutral" in names:
        rows = []
        for m in methods:
            r = R[("neutral", m)]
            mm, ms = mean_sigma(r.truth_rms_mm)
            rows.append([m] + (status_cells(r, 3) or
                               [fmt(r.truth_rel, 3), fmt(mm, 3), fmt(max(r.truth_rms_mm), 3)]))
        md.append("\n### Table 4 — self-transfer (source = reference neutral, so the answer is the reference "
                  "blendshape itself)\n")
        md.append(markdown_table(["method", "relative RMS", "RMS mm (mean)", "RMS mm (worst shape)"], rows))
        crow = []
        for m in methods:
            r = R[("neutral", m)]
            worst = max(r.truth_rms_mm) if r.truth_rms_mm else float("nan")
            crow.append([m, r.status, r.truth_rel, mean_sigma(r.truth_rms_mm)[0], worst])
        csvs["table4_self_transfer.csv"] = (["method", "status", "relative_rms", "rms_mm_mean", "rms_mm_max"], crow)

    # Table 5: contact gaps
    present = [c for c in CONTACT_SHAPES if c in rig.shape_names and c in contacts]
    if present:
        gap_sources = [s for s in names]
        rows = []
        ref_row, truth_row = ["reference blendshape (on the reference)"], ["linear-model truth (on the source)"]
        by = {s.name: s for s in sources}
        for s in gap_sources:
            src = by[s]
            parts_r, parts_t = [], []
            for c in present:
                pairs = contacts[c]
                parts_r.append(fmt(contact_gap(rig.expressions[rig.index(c)], pairs)[0] * 10, 2))
                tg = contact_gap(src.truth[rig.shape_names.index(c)], src.ref_vertex[pairs])[0] * 10 / src.scale
                parts_t.append(fmt(tg, 2))
            ref_row.append(" / ".join(parts_r))
            truth_row.append(" / ".join(parts_t))
        for m in methods:
            row = [m]
            for s in gap_sources:
                r = R[(s, m)]
                row.append(num(r, lambda _: " / ".join(fmt(r.gaps[c][0], 2) for c in present)))
            rows.append(row)
        counts = ", ".join(f"{c}: {len(contacts[c])} pairs" for c in present)
        neutral_gap = " / ".join(fmt(contact_gap(rig.neutral, contacts[c])[0] * 10, 2) for c in present)
        md.append(f"\n### Table 5 — contact: mean gap (mm) between the vertex pairs the reference closes, "
                  f"{' / '.join(present)} ({counts}; {neutral_gap} mm apart in the reference neutral)\n")
        md.append(markdown_table(["method"] + gap_sources, [ref_row, truth_row] + rows))
        crow = []
        for res in results:
            for c in present:
                g = res.gaps.get(c, (float("nan"), float("nan")))
                crow.append([res.source, res.method, res.status, c, len(contacts[c]), g[0], g[1]])
        csvs["table5_contact_gap.csv"] = (["source", "method", "status", "shape", "pairs", "gap_mm_mean",
                                           "gap_mm_max"], crow)

    # Table 6: equivariance
    moved = [s for s in sources if s.base is not None]
    if moved:
        rows = []
        for m in methods:
            row = [m]
            for s in moved:
                r = R[(s.name, m)]
                b = R[(s.base, m)]
                st = cell_status(r) or cell_status(b)
                row.append(st if st else fmt(r.equivariance, 3))
            rows.append(row)
        md.append("\n### Table 6 — equivariance: ‖M(sR·x+t) − (sR·M(x)+t)‖ / ‖sR·(M(x) − x)‖ over all blendshapes "
                  "(0 = the result just rotates and scales with the source)\n")
        md.append(markdown_table(["method"] + [f"{s.name} vs {s.base}" for s in moved], rows))
        csvs["table6_equivariance.csv"] = (
            ["source", "base", "method", "status", "relative_change"],
            [[s.name, s.base, m, R[(s.name, m)].status, R[(s.name, m)].equivariance] for s in moved for m in methods])

    # status notes
    notes = []
    for m in methods:
        bad = [(r.source, r.status, r.reason) for r in results if r.method == m and r.status != "ok"]
        for status in ("not available", "not applicable", "failed"):
            group = [b for b in bad if b[1] == status]
            if group:
                where = "all sources" if len(group) == len(names) else ", ".join(g[0] for g in group)
                notes.append(f"- **{m}** — {status} ({where}): {group[0][2]}")
    if notes:
        md.append("\n### Methods not run\n")
        md.append("\n".join(notes))
    return "\n".join(md) + "\n", csvs


def per_shape_rows(results: Sequence[Result], rig: Rig):
    rows = []
    for res in results:
        if res.status != "ok":
            rows.append([res.source, res.method, res.status, "", "", "", "", "", ""])
            continue
        for j, name in enumerate(rig.shape_names):
            rows.append([res.source, res.method, "ok", name, res.e[j], res.e_dist[j], res.e_grad[j],
                         res.truth_rms_mm[j], res.times[j] if res.times else ""])
    return (["source", "method", "status", "shape", "e", "e_distribution", "e_gradient", "truth_rms_mm",
             "transfer_s"], rows)


def machine_info() -> str:
    lines = [f"date (UTC): {time.strftime('%Y-%m-%d %H:%M', time.gmtime())}",
             f"python {platform.python_version()}, numpy {np.__version__}, {platform.platform()}"]
    try:
        commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, timeout=10).stdout.strip()
        lines.append(f"git HEAD: {commit} (plus uncommitted work in the shared tree, if any)")
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            if re.match(r"(Model name|CPU\(s\)|Thread\(s\) per core|Core\(s\) per socket|CPU max MHz|"
                        r"L2 cache|L3 cache|Architecture)", line):
                lines.append(re.sub(r"\s+", " ", line.strip()))
    except (OSError, subprocess.SubprocessError):
        lines.append("lscpu: not available")
    try:
        mem = Path("/proc/meminfo").read_text().splitlines()[0]
        lines.append(re.sub(r"\s+", " ", mem))
    except OSError:
        pass
    try:
        lines.append("load average at start (1, 5, 15 min): %.2f %.2f %.2f" % os.getloadavg())
    except OSError:
        pass
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# figure


def render_figure(path: Path, rig: Rig, src: Source, kept: Dict[tuple, np.ndarray],
                  methods: Sequence[Method], shapes: Sequence[str], vmax_mm: float = 3.0,
                  heat: bool = True) -> None:
    """Figure 5 in spirit: per row a reference blendshape (on the reference), the linear-model
    truth on the source, and each method's result on the source coloured by its per-vertex
    distance to the truth (mm, clipped at vmax_mm); ``heat=False``: plain grey shading."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _render import draw_mesh

    cmap = plt.get_cmap("inferno")
    ok = [m for m in methods if (src.name, m.name) in kept]
    shapes = [s for s in shapes if s in rig.shape_names]
    cols = 2 + len(ok)
    fig, axes = plt.subplots(len(shapes), cols, figsize=(1.55 * cols, 1.9 * len(shapes) + 0.5), squeeze=False)
    for i, name in enumerate(shapes):
        j = rig.shape_names.index(name)
        draw_mesh(axes[i, 0], rig.expressions[rig.index(name)], rig.F)
        axes[i, 0].text(0.02, 0.5, name, transform=axes[i, 0].transAxes, rotation=90, va="center", ha="right",
                        fontsize=7)
        center, half = draw_mesh(axes[i, 1], src.truth[j], src.F)
        for c, m in enumerate(ok, start=2):
            out = kept[(src.name, m.name)][j]
            err_mm = np.linalg.norm(out - src.truth[j], axis=1) * 10.0 / src.scale
            draw_mesh(axes[i, c], out, src.F, vertex_values=err_mm if heat else None, cmap=cmap, vmax=vmax_mm,
                      center=center, half_extent=half)
            key = " (key)" if m.class_name == "ExampleBasedCloning" and name in EXAMPLE_KEYS else ""
            axes[i, c].text(0.5, 0.0, f"{np.sqrt((err_mm ** 2).mean()):.2f} mm{key}",
                            transform=axes[i, c].transAxes, ha="center", va="top", fontsize=6)
    titles = ["reference", f"truth ({src.name})"] + [m.short or m.name for m in ok]
    for c, t in enumerate(titles):
        axes[0, c].set_title(t, fontsize=7)
    if heat:
        sm = plt.cm.ScalarMappable(cmap=cmap, norm=matplotlib.colors.Normalize(0, vmax_mm))
        cax = fig.add_axes([0.35, 0.055, 0.3, 0.012])
        bar = fig.colorbar(sm, cax=cax, orientation="horizontal")
        bar.set_label(f"distance to the linear-model truth (mm, clipped at {vmax_mm:g}); below each: RMS",
                      fontsize=7)
        bar.ax.tick_params(labelsize=6)
    else:
        fig.text(0.5, 0.04, "below each: RMS distance to the linear-model truth", ha="center", fontsize=7)
    fig.subplots_adjust(left=0.02, right=0.995, top=0.94, bottom=0.1, wspace=0.02, hspace=0.12)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


# ----------------------------------------------------------------------------------------------


DOCS_BEGIN = "<!-- paper_tables:begin -->"
DOCS_END = "<!-- paper_tables:end -->"


def update_docs(path: Path, block: str) -> None:
    """Replace what lies between the DOCS_BEGIN and DOCS_END marker lines of ``path``."""
    text = Path(path).read_text()
    start, end = text.find(DOCS_BEGIN), text.find(DOCS_END)
    if start < 0 or end < start:
        raise ValueError(f"{path} lacks the markers {DOCS_BEGIN} ... {DOCS_END}")
    head = text[: start + len(DOCS_BEGIN)]
    Path(path).write_text(head + "\n" + block.rstrip("\n") + "\n" + text[end:])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="narrow face area, 5 blendshapes, 4 sources (CI)")
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help="folder for tables and the figure")
    parser.add_argument("--data", type=Path, default=None,
                        help="full ICT-FaceKit folder (ict_facekit.npz); default: the repository's subset in data/ict")
    parser.add_argument("--figure", type=Path, default=None, help="figure path (default OUTPUT/figure5.png)")
    parser.add_argument("--no-figure", action="store_true")
    parser.add_argument("--note", default="", help="a line added to the machine block (e.g. which commit was built)")
    parser.add_argument("--docs", type=Path, default=None,
                        help=f"also replace the text between {DOCS_BEGIN!r} and {DOCS_END!r} in this file "
                             "(docs/evaluation.md) with the tables")
    parser.add_argument("--no-user-sources", action="store_true",
                        help="skip Tables 8-11 (sources remeshed, moved, cropped, shuffled, through correspondences)")
    parser.add_argument("--no-peer", action="store_true", help="Tables 8-11 without trimesh's nricp_amberg")
    parser.add_argument("--repeats", type=int, default=None,
                        help="time each transfer call as the best of this many (default 3; 1 with --quick)")
    args = parser.parse_args(argv)
    if args.repeats is None:
        args.repeats = 1 if args.quick else 3

    import blendcore as bc

    wall = time.perf_counter()
    info = machine_info() + (f"\n{args.note}" if args.note else "")
    rig = load_rig(args.data, quick=args.quick)
    sources = make_sources(rig, quick=args.quick)
    figure_source = "identity_A" if args.quick else "exaggerated"
    print(f"blendcore {bc.__version__} from {Path(bc.__file__).parent}")
    print(f"reference: ICT-FaceKit {'narrow' if args.quick else 'full'} face area, {len(rig.neutral)} vertices, "
          f"{len(rig.F)} triangles, {len(rig.selected)} blendshapes")
    for s in sources:
        print(f"source {s.name}: {len(s.V)} vertices, {len(s.F)} triangles — {s.description}")
    missing = sorted({m.class_name for m in METHODS if not hasattr(bc, m.class_name)})
    if missing:
        print("not available in this build: " + ", ".join(f"bc.{c}" for c in missing))
    results, kept, contacts = evaluate(bc, rig, sources, keep=[figure_source], repeats=args.repeats)
    sweep_source = next(s for s in sources if s.name == "identity_A")
    sweep = lambda_sweep(bc, rig, sweep_source)
    remeshed = "remeshed" if any(s.name == "remeshed" for s in sources) else None
    md, csvs = build_tables(results, sources, rig, contacts, main="identity_A", remeshed=remeshed)

    md += (f"\n### Table 7 — λ for the structure-aware method (relative mode) on `identity_A`: Eq. 8 e "
           f"(at λ = {LAM:g}, uniform) and truth relative RMS; λ = 0 is the distribution transfer f alone\n\n")
    md += markdown_table(["weighting", "λ", "e (Eq. 8)", "truth relative RMS"],
                         [[w, f"{lam:g}", fmt(e, 3), fmt(t, 3)] for w, lam, e, t in sweep]) + "\n"
    csvs["table7_lambda.csv"] = (["weighting", "lambda", "e_mean", "truth_relative_rms"], [list(r) for r in sweep])
    if not args.no_user_sources:
        md += "\n" + user_source_tables(bc, rig, sources, csvs, quick=args.quick, peer=not args.quick and not args.no_peer,
                                        timing=not args.quick)
    args.output.mkdir(parents=True, exist_ok=True)
    for name, (header, rows) in csvs.items():
        write_csv(args.output / name, header, rows)
    write_csv(args.output / "per_shape.csv", *per_shape_rows(results, rig))
    (args.output / "machine.txt").write_text(info + "\n")
    sources_md = "\n".join(f"- `{s.name}` ({len(s.V)} vertices): {s.description}" for s in sources)
    mode = "--quick" if args.quick else "full"
    text = (f"# blendcore: the paper's comparison on ICT-FaceKit ({mode} run, timings best of {args.repeats})\n\n"
            f"Reference: ICT-FaceKit {'narrow' if args.quick else 'full'} face area ({len(rig.neutral)} vertices), "
            f"{len(rig.selected)} blendshapes. Sources:\n\n{sources_md}\n\n{md}\n"
            f"### Machine\n\n```\n{info}\n```\n")
    if not args.no_figure:
        figure = args.figure or args.output / "figure5.png"
        start = time.perf_counter()
        shown = next(s for s in sources if s.name == figure_source)
        render_figure(figure, rig, shown, kept, METHODS, FIGURE_SHAPES)
        plain = figure.with_name(figure.stem + "_shapes" + figure.suffix)
        render_figure(plain, rig, shown, kept, METHODS, FIGURE_SHAPES, heat=False)
        print(f"figures: {figure}, {plain} ({time.perf_counter() - start:.1f} s)")
    elapsed = time.perf_counter() - wall
    text += f"\nTotal wall time of this run: {elapsed:.1f} s.\n"
    (args.output / "tables.md").write_text(text)
    if args.docs is not None:
        update_docs(args.docs, text.split("\n", 1)[1].lstrip("\n"))
        print(f"updated the generated block of {args.docs}")
    print()
    print(text)
    print(f"wrote {args.output}/tables.md, {len(csvs) + 1} CSV files, machine.txt")
    return 0


if __name__ == "__main__":
    sys.exit(main())
