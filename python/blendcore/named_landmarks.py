"""Named facial landmarks: a small set of points any humanoid face has, the fallback that makes a
correspondence fit work where the automatic one alone does not (a stylized face, a scan in an
odd pose).

The set (:data:`LANDMARK_NAMES`, at most 8 points; give any 3 or more):

==================== ===================================================== =========
name                 where                                                 Multi-PIE
==================== ===================================================== =========
eye_outer_right      outer corner of the right eye                          36
eye_inner_right      inner corner of the right eye                          39
eye_inner_left       inner corner of the left eye                           42
eye_outer_left       outer corner of the left eye                           45
nose_tip             tip of the nose                                        30
mouth_corner_right   right corner of the mouth                              48
mouth_corner_left    left corner of the mouth                               54
chin                 bottom of the chin, on the midline (not the neck)      8
==================== ===================================================== =========

**Right and left are the character's own**, as in anatomy: the right eye is the one a viewer
facing the character sees on the left (on ICT-FaceKit, which looks down +z with y up, it is at
−x). The order is the one the face reads in on screen, front view, left to right and top to
bottom; it is also the order of the Blender add-on's selected vertices. The Multi-PIE column is
the point's index in the 68-point Multi-PIE scheme of most face-landmark detectors
(:func:`from_multi_pie`).

The ICT-FaceKit reference's vertices for these names ship with the package
(``ict_landmarks.txt`` beside this module: vertex indices into the face region
``data/sample/reference/neutral.obj``, the first 9,409 vertices of the full ICT model, and their
positions in cm). :func:`landmark_pairs` uses them when the reference is that face
(:func:`is_ict_reference`); for another reference the caller names its vertices too.
"""

from __future__ import annotations

import numbers
import re
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

#: The named landmarks, in their documented order (the face read on screen, front view).
LANDMARK_NAMES: Tuple[str, ...] = (
    "eye_outer_right", "eye_inner_right", "eye_inner_left", "eye_outer_left",
    "nose_tip", "mouth_corner_right", "mouth_corner_left", "chin",
)

#: Each name's index in the 68-point Multi-PIE landmark scheme (0-based).
MULTI_PIE_INDEX: Dict[str, int] = {
    "eye_outer_right": 36, "eye_inner_right": 39, "eye_inner_left": 42, "eye_outer_left": 45,
    "nose_tip": 30, "mouth_corner_right": 48, "mouth_corner_left": 54, "chin": 8,
}

#: The fewest named landmarks a fit takes (three points fix a similarity).
MIN_LANDMARKS = 3

#: Vertices of the ICT-FaceKit face region (the shipped reference).
ICT_FACE_VERTEX_COUNT = 9409

#: How far (a fraction of the outer eye corners' distance, after the best similarity) a
#: reference's landmark vertices may sit from ICT's and still be taken for ICT's face: ICT
#: identities three standard deviations out stay within 0.07, a mesh of other topology is far out.
ICT_MATCH_TOLERANCE = 0.1

_DATA = Path(__file__).with_name("ict_landmarks.txt")


def _read_ict() -> Tuple[Dict[str, int], Dict[str, np.ndarray]]:
    indices: Dict[str, int] = {}
    positions: Dict[str, np.ndarray] = {}
    for line in _DATA.read_text().splitlines():
        fields = line.split("#", 1)[0].split()
        if fields:
            indices[fields[0]] = int(fields[1])
            positions[fields[0]] = np.array([float(v) for v in fields[2:5]])
    assert tuple(indices) == LANDMARK_NAMES, f"{_DATA} does not hold the named landmarks in order"
    return indices, positions


def ict_reference_landmarks() -> Dict[str, int]:
    """``{name: vertex}`` of the named landmarks on the ICT-FaceKit face region (9,409 vertices),
    in :data:`LANDMARK_NAMES` order."""
    return _read_ict()[0]


def ict_reference_positions() -> Dict[str, np.ndarray]:
    """``{name: (3,) position in cm}`` of those vertices on the ICT-FaceKit neutral."""
    return _read_ict()[1]


def _similarity_residual(model: np.ndarray, points: np.ndarray) -> float:
    """Largest distance between ``model`` and ``points`` (k, 3) after the least-squares
    similarity bringing ``points`` onto ``model`` (Umeyama), in units of ``model``."""
    A = points - points.mean(axis=0)
    B = model - model.mean(axis=0)
    U, S, Vt = np.linalg.svd(B.T @ A)
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = U @ D @ Vt
    var = float((A ** 2).sum())
    if not var > 0:
        return float("inf")
    scale = float((S * np.diag(D)).sum()) / var
    return float(np.linalg.norm(scale * A @ R.T - B, axis=1).max())


def is_ict_reference(reference_V: Any) -> bool:
    """Whether ``reference_V`` (n, 3) is ICT-FaceKit's face region, in any unit and pose: 9,409
    vertices whose named-landmark vertices sit where ICT's do up to a similarity, within
    :data:`ICT_MATCH_TOLERANCE` of the outer eye corners' distance (so an ICT identity or
    expression of that mesh counts too: its vertex indices mean the same points)."""
    V = np.asarray(reference_V, dtype=np.float64)
    if V.ndim != 2 or V.shape != (ICT_FACE_VERTEX_COUNT, 3) or not np.isfinite(V).all():
        return False
    indices, positions = _read_ict()
    model = np.stack([positions[n] for n in LANDMARK_NAMES])
    points = V[[indices[n] for n in LANDMARK_NAMES]]
    eyes = np.linalg.norm(positions["eye_outer_right"] - positions["eye_outer_left"])
    return _similarity_residual(model, points) <= ICT_MATCH_TOLERANCE * eyes


def check_landmarks(landmarks: Any, vertex_count: int, argument: str = "landmarks") -> Dict[str, int]:
    """``landmarks`` (a mapping ``{name: vertex index}``) validated against a mesh of
    ``vertex_count`` vertices, returned in :data:`LANDMARK_NAMES` order as plain ints.

    Raises ValueError naming ``argument`` for: not a mapping, an unknown name (the message lists
    the valid ones), fewer than :data:`MIN_LANDMARKS` names, an index that is not an integer or
    lies outside ``[0, vertex_count)`` (naming the landmark), two names on one vertex."""
    if not isinstance(landmarks, Mapping):
        raise ValueError(f"{argument} must be a dict {{name: vertex index}}, got {type(landmarks).__name__}")
    unknown = [str(n) for n in landmarks if n not in MULTI_PIE_INDEX]
    if unknown:
        raise ValueError(f"{argument}: unknown landmark name{'s' if len(unknown) > 1 else ''} "
                         f"{', '.join(map(repr, unknown))}; the names are {', '.join(LANDMARK_NAMES)}")
    if len(landmarks) < MIN_LANDMARKS:
        raise ValueError(f"{argument}: {len(landmarks)} landmark{'s' if len(landmarks) != 1 else ''} given, at "
                         f"least {MIN_LANDMARKS} are needed (of {', '.join(LANDMARK_NAMES)})")
    out: Dict[str, int] = {}
    for name in LANDMARK_NAMES:
        if name not in landmarks:
            continue
        value = landmarks[name]
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
            raise ValueError(f"{argument}[{name!r}] must be a vertex index (an integer), got {value!r}")
        index = int(value)
        if not 0 <= index < vertex_count:
            raise ValueError(f"{argument}[{name!r}]: vertex {index} is out of range for a mesh of {vertex_count} "
                             f"vertices")
        out[name] = index
    seen: Dict[int, str] = {}
    for name, index in out.items():
        if index in seen:
            raise ValueError(f"{argument}: {seen[index]!r} and {name!r} are both vertex {index}")
        seen[index] = name
    return out


def landmark_pairs(landmarks: Mapping[str, int], source_vertex_count: int, reference_V: Any,
                   reference_landmarks: Optional[Mapping[str, int]] = None) -> Tuple[np.ndarray, np.ndarray]:
    """``(source indices, reference indices)`` int64 arrays, pair k one named point, for
    ``blendcore.fit_correspondence``'s ``source_landmarks`` / ``reference_landmarks``.

    ``landmarks``: the source's vertices by name (any :data:`MIN_LANDMARKS` or more of
    :data:`LANDMARK_NAMES`). ``reference_landmarks``: the reference's by name; None takes the
    shipped ICT ones when the reference is ICT's face (:func:`is_ict_reference`) and is a
    ValueError otherwise. Every name of ``landmarks`` must be in ``reference_landmarks``."""
    source = check_landmarks(landmarks, source_vertex_count, "landmarks")
    V = np.asarray(reference_V)
    if V.ndim != 2 or V.shape[1:] != (3,):
        raise ValueError(f"reference_V must have shape (n, 3), got {V.shape}")
    if reference_landmarks is None:
        if not is_ict_reference(V):
            raise ValueError(f"reference_landmarks: the reference ({len(V)} vertices) is not ICT-FaceKit's face "
                             f"region, whose landmarks ship with blendcore; name its vertices too "
                             f"(reference_landmarks={{'nose_tip': …}}, the same names as landmarks)")
        reference = ict_reference_landmarks()
    else:
        reference = check_landmarks(reference_landmarks, len(V), "reference_landmarks")
    missing = [n for n in source if n not in reference]
    if missing:
        raise ValueError(f"reference_landmarks has no {', '.join(missing)}, which landmarks names (give the "
                         f"reference's vertex for every name of the source's)")
    names = list(source)
    return (np.array([source[n] for n in names], dtype=np.int64),
            np.array([reference[n] for n in names], dtype=np.int64))


def from_multi_pie(indices: Union[Sequence[int], np.ndarray]) -> Dict[str, int]:
    """The named landmarks from a 68-point Multi-PIE landmark list (0-based vertex indices in
    Multi-PIE order, as ``data/ict/landmarks.txt`` or a face-landmark detector gives them)."""
    values = np.asarray(indices).ravel()
    if values.size != 68:
        raise ValueError(f"indices must hold the 68 Multi-PIE landmarks, got {values.size}")
    return {name: int(values[MULTI_PIE_INDEX[name]]) for name in LANDMARK_NAMES}


_ITEM = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*[=:\s]\s*([+-]?\d+)\s*$")


def parse_landmarks(text: str, where: str = "landmarks") -> Dict[str, int]:
    """``{name: index}`` from ``name=index`` items separated by commas or lines
    (``nose_tip=4857,chin=966``), or ``name index`` lines (a file; ``#`` starts a comment).
    Names are checked against :data:`LANDMARK_NAMES` (ValueError naming ``where``, listing the
    valid names); indices are not range-checked here. A name given twice is a ValueError."""
    out: Dict[str, int] = {}
    items = [item for line in text.splitlines() for item in line.split("#", 1)[0].split(",")]
    for number, item in enumerate(items, 1):
        if not item.strip():
            continue
        match = _ITEM.match(item)
        if match is None:
            raise ValueError(f"{where}: {item.strip()!r} is not 'name=index' (or 'name index')")
        name, index = match.group(1), int(match.group(2))
        if name not in MULTI_PIE_INDEX:
            raise ValueError(f"{where}: unknown landmark name {name!r}; the names are {', '.join(LANDMARK_NAMES)}")
        if name in out:
            raise ValueError(f"{where}: landmark {name!r} is given twice")
        out[name] = index
    if not out:
        raise ValueError(f"{where}: no landmarks (expected name=index items, the names: {', '.join(LANDMARK_NAMES)})")
    return out


def looks_named(text: str) -> bool:
    """Whether ``text`` (a ``--landmarks`` value or a file's content) names landmarks (a letter
    starts some item) rather than listing bare vertex indices."""
    body = "\n".join(line.split("#", 1)[0] for line in text.splitlines())
    return re.search(r"(^|[\s,])[A-Za-z_]", body) is not None
