"""Write blendcore's shipped reference rig, ``ict`` (python/blendcore/data/ict_reference.npz),
from this folder's ICT-FaceKit subset (model.npz, MIT licence; see LICENSE and README.md).

The rig is ICT-FaceKit's whole generic head: its neutral, its 53 ARKit-style expressions on every
vertex, its UVs (from generic_neutral_mesh.obj), and its parts as polygon ranges, each named and
given the kind of motion blendcore's parts follow (blendcore.character.PART_KINDS):

    face                     skin     the full face area, what the correspondence is fitted on
    head_and_neck, mouth_socket, eye_sockets            surface
    upper_gums (the gums and tongue's vertices that jawOpen leaves still)  skull
    lower_gums_and_tongue    jaw      (the rest of the gums and tongue)
    upper_teeth              skull
    lower_teeth              jaw
    eyeball_left / _right    eye_left / eye_right   (left and right: the character's own; +x)
    lacrimal_fluid_*, eye_blend_*, eye_occlusion_*, eyelashes_*  surface

Expressions are stored as in model.npz: a bit mask of the vertices each moves and their exact
float32 values. The output is reproducible (fixed zip dates); tests/python/test_reference_rigs.py
checks that it gives back the subset's arrays bit for bit.

    python data/ict/make_reference_rig.py
"""

from __future__ import annotations

import io
import sys
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
OUTPUT = HERE.parents[1] / "python" / "blendcore" / "data" / "ict_reference.npz"
sys.path.insert(0, str(HERE))
import ict_facekit  # noqa: E402

#: (name, kind, first vertex, last vertex + 1): ICT-FaceKit's vertex ranges (README.md's table,
#: split per side and per component)
RANGES = (
    ("face", "skin", 0, 9409),
    ("head_and_neck", "surface", 9409, 11248),
    ("mouth_socket", "surface", 11248, 13294),
    ("eye_sockets", "surface", 13294, 14062),
    ("gums_and_tongue", None, 14062, 17039),  # split below by what jawOpen moves
    ("upper_teeth", "skull", 17039, 19247),
    ("lower_teeth", "jaw", 19247, 21451),
    ("eyeball_left", "eye_left", 21451, 23021),
    ("eyeball_right", "eye_right", 23021, 24591),
    ("lacrimal_fluid_left", "surface", 24591, 24795),
    ("lacrimal_fluid_right", "surface", 24795, 24999),
    ("eye_blend_left", "surface", 24999, 25023),
    ("eye_blend_right", "surface", 25023, 25047),
    ("eye_occlusion_left", "surface", 25047, 25199),
    ("eye_occlusion_right", "surface", 25199, 25351),
    ("eyelashes_left", "surface", 25351, 26035),
    ("eyelashes_right", "surface", 26035, 26719),
)


#: (first polygon, last polygon + 1, the first vertex of its range) of the connected surface
SURFACE_POLYGONS = ((0, 9230, 0), (9230, 11144, 9409), (11144, 13226, 11248), (13226, 14034, 13294))


def part_table(model: dict):
    """(names, kinds, polygon part index (m,)): every polygon's part. A polygon belongs to the
    range of its first corner; the gums and tongue are split into the polygons jawOpen leaves
    entirely still (upper gums) and the rest."""
    P = model["polygons"]
    names, kinds = [], []
    first = P[:, 0].copy()
    # the face, head, mouth and eye sockets are one connected surface: their polygons are told
    # apart by their ranges (README.md), the separate components by their first corner
    for lo_polygon, hi_polygon, lo_vertex in SURFACE_POLYGONS:
        first[lo_polygon:hi_polygon] = lo_vertex
    part = np.full(len(P), -1, np.int32)
    jaw = list(model["expression_names"]).index("jawOpen")
    still = np.all(model["expressions"][jaw] == model["neutral"], axis=1)
    for name, kind, lo, hi in RANGES:
        inside = (first >= lo) & (first < hi)
        if name == "gums_and_tongue":
            corners = np.where(P >= 0, P, P[:, :1])
            upper = inside & still[corners].all(axis=1)
            for sub, sub_kind, rows in (("upper_gums", "skull", upper), ("lower_gums_and_tongue", "jaw",
                                                                         inside & ~upper)):
                part[rows] = len(names)
                names.append(sub)
                kinds.append(sub_kind)
            continue
        part[inside] = len(names)
        names.append(name)
        kinds.append(kind)
    assert (part >= 0).all()
    return np.array(names), np.array(kinds), part


def uv_table(obj: Path, polygons: np.ndarray):
    """(uvs (u, 2) float32, uv index per polygon corner (sum of corners,) int32) from the OBJ."""
    uvs, corners = [], []
    for line in obj.read_text().splitlines():
        if line.startswith("vt "):
            uvs.append([float(x) for x in line.split()[1:3]])
        elif line.startswith("f "):
            corners.extend(int(c.split("/")[1]) - 1 for c in line.split()[1:])
    counts = (polygons >= 0).sum(axis=1)
    if len(corners) != counts.sum():
        raise ValueError(f"{obj}: {len(corners)} UV corners for {counts.sum()} polygon corners")
    return np.array(uvs, np.float32), np.array(corners, np.int32)


def write(path: Path = OUTPUT) -> None:
    model = ict_facekit.load()
    names, kinds, part = part_table(model)
    uvs, uv_indices = uv_table(ict_facekit.obj_folder() / "generic_neutral_mesh.obj", model["polygons"])
    neutral = model["neutral"]
    moved = np.any(model["expressions"] != neutral[None], axis=2)
    arrays = {
        "neutral": neutral, "polygons": model["polygons"], "expression_names": model["expression_names"],
        "expression_moved": np.packbits(moved, axis=1), "expression_rows": model["expressions"][moved],
        "uvs": uvs, "uv_indices": uv_indices, "part_names": names, "part_kinds": kinds, "polygon_parts": part,
        "meters_per_unit": np.array(0.01),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as z:
        for key, value in arrays.items():
            member = io.BytesIO()
            np.save(member, np.asarray(value), allow_pickle=False)
            info = zipfile.ZipInfo(f"{key}.npy", date_time=(2026, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_LZMA
            z.writestr(info, member.getvalue())
    path.write_bytes(buffer.getvalue())
    print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB): {len(names)} parts, "
          f"{len(model['expression_names'])} shapes")


if __name__ == "__main__":
    write()
