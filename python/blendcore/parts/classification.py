"""Which kind of part each part of a character is (:data:`blendcore.character.PART_KINDS`).

A part is placed in the reference's frame through the correspondence: each vertex is carried by
the fit's similarity and by the local offset between the fitted reference and the character's
skin at its closest point there, so the teeth of a head whose mouth sits lower than the
reference's land in the reference's mouth. There the part is compared with every part of the
reference rig (the median distance of its vertices to each reference part's surface, plus the
distance between the two centroids) and takes the kind of the nearest, among the kinds its name allows (a reference part that continues the
reference's skin, its mouth or eye sockets — ``Character.linings`` — is where solid parts sit, not a
candidate):

* ``teeth``/``tooth``/``gum``: ``jaw`` or ``skull`` (``upper``/``lower`` in the name decide it,
  else where it sits); ``tongue``: ``jaw``;
* ``eye``/``eyeball``/``iris``/``pupil``/``cornea``/``sclera``: an eye (the side where it sits);
* ``lash``/``brow``/``hair``/``beard``/``occlusion``/``lacrimal``/``tear``: ``surface``;
* ``joint``/``bone``/``locator``/``null`` (a skeleton's markers, as MakeHuman's ``joint-*``
  helpers): ``static``.

A part no reference part explains (nearer none than :data:`PLACE_LIMIT` of the reference face's
size) is ``surface`` when it lies on the skin, ``static`` when it is away from the face (the
reference does not reach it: hair, clothes, a body's far helpers), and otherwise not placed
(kind None: left unkeyed, with a warning).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..character import Character, check_kind

#: a part is explained by a reference part when its median distance to it is at most this share
#: of the reference face's size (its bounding-box diagonal: ICT-FaceKit's face, 1 cm of 29 cm)
PLACE_LIMIT = 0.035
#: a part lies on the skin when its median distance to the character's skin is at most this share
ON_SKIN_LIMIT = 0.015
#: a part is away from the face when its median distance to the reference's face surface is more
#: than this share
AWAY_LIMIT = 0.25

_SURFACE_WORDS = ("lash", "brow", "hair", "beard", "moustache", "mustache", "occlusion", "lacrimal", "tear",
                  "meniscus", "card", "fuzz", "peach")
_EYE_WORDS = ("eye", "eyeball", "iris", "pupil", "cornea", "sclera")
_TEETH_WORDS = ("teeth", "tooth", "gum", "gums", "dental", "denture", "molar", "incisor")
_UPPER_WORDS = ("upper", "top", "up", "maxilla", "maxillary", "superior")
_LOWER_WORDS = ("lower", "bottom", "low", "mandible", "mandibular", "inferior", "jaw")


def _words(name: str) -> List[str]:
    spaced = re.sub(r"([a-z])([A-Z])", r"\1 \2", name)
    return [w for w in re.split(r"[^a-z]+", spaced.lower()) if w]


def name_hint(name: str) -> Tuple[str, ...]:
    """The kinds a part's name allows (empty: the name says nothing)."""
    words = _words(name)
    joined = "".join(words)
    if any(w in ("joint", "bone", "locator", "null") for w in words):
        return ("static",)  # a skeleton's markers: they do not deform with the face
    if any(w in joined for w in _SURFACE_WORDS):
        return ("surface",)
    if "tongue" in joined:
        return ("jaw",)
    if any(w in joined for w in _TEETH_WORDS):
        if any(w in words for w in _UPPER_WORDS):
            return ("skull",)
        if any(w in words for w in _LOWER_WORDS):
            return ("jaw",)
        return ("jaw", "skull")
    if any(w in words for w in _EYE_WORDS) or any(joined.endswith(w) or joined.startswith(w) for w in _EYE_WORDS):
        return ("eye_left", "eye_right")
    if any(w in words for w in ("body", "skin", "head", "face")):
        return ("skin",)
    return ()


@dataclass
class PartPlacement:
    """One part's classification.

    Attributes:
        name, kind: the part and its kind (None: not placed).
        how: ``"given"``, ``"skin"``, ``"name and place"``, ``"place"``, ``"name"``, ``"on the skin"``,
            ``"away from the face"`` or ``"not placed"``.
        nearest: the nearest reference part and its median distance as a share of the
            reference face's size (None when the reference has no parts or nothing placed it).
        distances: ``{reference part: median distance share}``.
        reason: why a part was not placed.
        points: the sampled vertices (``samples``) in the reference's frame (None when not
            placed there).
        samples: the indices of the part's vertices that placed it.
    """

    name: str
    kind: Optional[str]
    how: str
    nearest: Optional[Tuple[str, float]] = None
    distances: Dict[str, float] = field(default_factory=dict)
    reason: str = ""
    points: Optional[np.ndarray] = None
    samples: Optional[np.ndarray] = None


def reference_frame_points(points: np.ndarray, correspondence, reference_neutral: np.ndarray,
                           reference_F: np.ndarray) -> np.ndarray:
    """Character points (p, 3) in the reference's frame: each carried by the fit's similarity and
    by the offset between the fitted reference and the reference at its closest point on the
    fitted reference (identity when ``correspondence`` is None)."""
    import blendcore as bc

    P = np.asarray(points, np.float64)
    if correspondence is None:
        return P.copy()
    fitted = np.asarray(correspondence.fitted_reference)
    face, bary, closest, _ = bc.closest_points(fitted, reference_F, P)
    on_reference = np.einsum("pk,pkd->pd", bary, reference_neutral[reference_F[face]])
    R = np.asarray(correspondence.rotation)
    return on_reference + (P - closest) @ R / float(correspondence.scale)


#: the vertices of a part that place it (evenly spread over its vertex order)
SAMPLES = 256


def _samples(count: int) -> np.ndarray:
    return np.unique(np.linspace(0, count - 1, min(count, SAMPLES)).round().astype(np.int64))


def _median_distances(groups: Sequence[np.ndarray], V: np.ndarray, F: np.ndarray) -> List[float]:
    """The median distance of each group of points to the mesh (V, F), in one query."""
    import blendcore as bc

    if not groups:
        return []
    distance = bc.closest_points(V, F, np.concatenate(groups))[3]
    bounds = np.cumsum([0] + [len(g) for g in groups])
    return [float(np.median(distance[lo:hi])) for lo, hi in zip(bounds[:-1], bounds[1:])]


def classify_parts(reference: Optional[Character], character: Character, correspondence=None,
                   overrides: Optional[Mapping[str, str]] = None, skin_index: Optional[int] = None,
                   reference_skin=None) -> List[PartPlacement]:
    """The kind of every part of ``character`` (see the module docstring), in part order.

    Args:
        reference: the reference rig with its parts (None or one part: names and the skin alone
            decide).
        character: the new character (its skin: ``character.skin`` unless ``skin_index``).
        correspondence: the fit of the reference's skin onto the character's skin (None: the two
            share a frame).
        overrides: ``{part name: kind}`` that win (KeyError for a name the character lacks).
        reference_skin: the reference skin mesh the correspondence was fitted with (default the
            reference's skin part).
    """
    overrides = dict(overrides or {})
    for name, kind in overrides.items():
        character.part(name)
        check_kind(kind, f"parts[{name!r}]")
    skin_index = character.skin_index if skin_index is None else skin_index
    skin = character.parts[skin_index].mesh
    ref_skin = reference_skin if reference_skin is not None else (reference.skin.mesh if reference is not None
                                                                  else None)
    size = None
    if ref_skin is not None:
        lo, hi = ref_skin.neutral.min(axis=0), ref_skin.neutral.max(axis=0)
        size = float(np.linalg.norm(hi - lo))
    ref_parts = [p for p in (reference.parts if reference is not None else []) if p.kind not in (None, "skin")
                 and p.name not in reference.linings]
    others = [i for i in range(len(character.parts)) if i != skin_index and character.parts[i].name not in overrides]
    samples = {i: _samples(character.parts[i].vertex_count) for i in others}
    raw = [character.parts[i].mesh.neutral[samples[i]] for i in others]
    scale = float(correspondence.scale) if correspondence is not None else 1.0
    on_skin = dict(zip(others, (d / (size * scale) for d in _median_distances(raw, skin.neutral, skin.triangles)))) \
        if size else {}
    placed = ref_skin is not None and size and (correspondence is not None or skin.same_topology(ref_skin))
    points: Dict[int, np.ndarray] = {}
    distances: Dict[int, Dict[str, float]] = {i: {} for i in others}
    away: Dict[int, float] = {}
    if placed:
        for i, r in zip(others, raw):
            points[i] = reference_frame_points(r, correspondence, ref_skin.neutral, ref_skin.triangles)
        groups = [points[i] for i in others]
        for p in ref_parts:
            for i, d in zip(others, _median_distances(groups, p.mesh.neutral, p.mesh.triangles)):
                distances[i][p.name] = d / size
        away = dict(zip(others, (d / size for d in _median_distances(groups, ref_skin.neutral, ref_skin.triangles))))
        centres = {p.name: p.mesh.neutral.mean(axis=0) for p in ref_parts}
        centroid_gap = {i: {name: float(np.linalg.norm(points[i].mean(axis=0) - c)) / size
                            for name, c in centres.items()} for i in others}
    out: List[PartPlacement] = []
    for index, part in enumerate(character.parts):
        if index == skin_index:
            out.append(PartPlacement(part.name, "skin", "skin"))
            continue
        if part.name in overrides:
            out.append(PartPlacement(part.name, overrides[part.name], "given"))
            continue
        hint = tuple(k for k in name_hint(part.name) if k != "skin")
        placement = PartPlacement(part.name, None, "not placed", distances=distances[index],
                                  points=points.get(index), samples=samples[index])
        if hint == ("static",):
            placement.kind, placement.how = "static", "name"
            out.append(placement)
            continue
        if placed:
            allowed = [p for p in ref_parts if not hint or p.kind in hint]
            if allowed:
                # nearest by the median distance to the part's surface plus the distance between
                # the two centroids: teeth that touch the other jaw's gums still sit where their
                # own teeth are
                best = min(allowed, key=lambda p: placement.distances[p.name] + centroid_gap[index][p.name])
                placement.nearest = (best.name, placement.distances[best.name])
                if placement.distances[best.name] <= PLACE_LIMIT:
                    placement.kind, placement.how = best.kind, "name and place" if hint else "place"
                elif hint and (len(hint) == 1 or hint[0].startswith("eye") or "jaw" in hint):
                    # the name is clear and the nearest part it allows decides what remains
                    # (which side, upper or lower)
                    placement.kind, placement.how = best.kind, "name"
            if placement.kind is None and not hint and away[index] > AWAY_LIMIT:
                placement.kind, placement.how = "static", "away from the face"
        if placement.kind is None and hint == ("surface",):
            placement.kind, placement.how = "surface", "name"
        if placement.kind is None and not hint and on_skin.get(index, np.inf) <= ON_SKIN_LIMIT:
            placement.kind, placement.how = "surface", "on the skin"
        if placement.kind is None:
            if not ref_parts and hint and hint != ("surface",):
                placement.reason = (f"its name says {' or '.join(hint)}, but the reference rig has no part to follow "
                                    "(use a reference with its parts, e.g. the shipped 'ict')")
            elif placement.nearest is not None:
                placement.reason = (f"no part of the reference explains it (nearest {placement.nearest[0]}, "
                                    f"{placement.nearest[1]:.1%} of the face's size away)")
            else:
                placement.reason = "nothing places it (give its kind with parts={name: kind})"
        out.append(placement)
    return out
