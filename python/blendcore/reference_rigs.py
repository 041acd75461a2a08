"""The reference rigs shipped with blendcore, by name: ``bc.reference_rig("ict")``, and
``ict`` wherever a reference rig is taken (``blendcore transfer ict HEAD -o rig.glb``, the
Blender add-on's "Add ARKit shape keys").

``ict`` is ICT-FaceKit's generic head (USC ICT, MIT licence; credit "ICT-FaceKit, USC ICT"):
26,719 vertices in centimetres, y up, looking down +z, its 53 ARKit-named expressions on every
part, with its UVs. Its parts (:class:`blendcore.Character`): ``face`` (the skin the fit uses:
the full face area, the mesh of data/sample/reference), the head and neck, the mouth and eye
sockets, the upper and lower gums and teeth, the tongue, both eyeballs, the lacrimal fluid,
eye blend, eye occlusion and eyelash meshes, each with its kind of motion
(:data:`blendcore.character.PART_KINDS`). Made by data/ict/make_reference_rig.py.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Dict

import numpy as np

from .character import Character, Part
from .rig import BlendshapeSet

_DATA = Path(__file__).resolve().parent / "data"

#: ``{name: description}`` of every shipped reference rig
REFERENCE_RIGS: Dict[str, str] = {
    "ict": "ICT-FaceKit's generic head (USC ICT, MIT): 53 ARKit-named shapes on the face, the teeth, "
           "gums, tongue, eyeballs, lashes and eye meshes",
}


def reference_rig(name: str = "ict") -> Character:
    """The shipped reference rig ``name`` (:data:`REFERENCE_RIGS`) as a Character; ValueError
    listing the names for another."""
    if name not in REFERENCE_RIGS:
        raise ValueError(f"name: no shipped reference rig called {name!r} (shipped: {', '.join(REFERENCE_RIGS)})")
    return _ict()


#: the parts of ``ict`` that continue its face's surface (one connected surface in ICT-FaceKit)
ICT_LININGS = ("head_and_neck", "mouth_socket", "eye_sockets")


@functools.lru_cache(maxsize=1)
def _ict() -> Character:
    path = _DATA / "ict_reference.npz"
    if not path.is_file():  # pragma: no cover (the wheel and the source tree ship it)
        raise FileNotFoundError(f"{path}: the shipped ICT reference rig is missing from this installation")
    with np.load(path) as z:
        neutral = z["neutral"].astype(np.float64)
        moved = np.unpackbits(z["expression_moved"], axis=1, count=len(neutral)).astype(bool)
        expressions = np.repeat(neutral[None], len(moved), axis=0)
        expressions[moved] = z["expression_rows"]
        polygons, uvs, uv_indices = z["polygons"], z["uvs"].astype(np.float64), z["uv_indices"]
        names = [str(n) for n in z["expression_names"]]
        part_names, part_kinds, polygon_parts = z["part_names"], z["part_kinds"], z["polygon_parts"]
        meters_per_unit = float(z["meters_per_unit"])
    counts = (polygons >= 0).sum(axis=1)
    corner_start = np.concatenate([[0], np.cumsum(counts)])
    parts = []
    for index, (part_name, kind) in enumerate(zip(part_names, part_kinds)):
        rows = np.flatnonzero(polygon_parts == index)
        corners = np.concatenate([np.arange(corner_start[r], corner_start[r + 1]) for r in rows])
        flat = np.concatenate([polygons[r, :counts[r]] for r in rows])
        vertices, local = np.unique(flat, return_inverse=True)
        used_uvs, uv_local = np.unique(uv_indices[corners], return_inverse=True)
        mesh = BlendshapeSet(neutral[vertices], counts[rows], local.astype(np.int32), names,
                             expressions[:, vertices], uvs=uvs[used_uvs], uv_indices=uv_local.astype(np.int32),
                             meters_per_unit=meters_per_unit)
        parts.append(Part(str(part_name), mesh, str(kind)))
    return Character(parts, meters_per_unit, linings=ICT_LININGS)
