"""OBJ groups as a character's parts: reading an OBJ (or an OBJ-folder rig) whose polygons are
split by ``g`` lines (else ``o`` lines) into one part per group, and joining parts back into one
OBJ with a ``g`` line per part.

Reading: a group is every polygon after a ``g <name>`` line up to the next one (a name that comes
back later adds to the same group; ``g a b``, a polygon in two groups, is the group ``"a b"``).
Polygons before any group line are in the group ``default`` (OBJ's own name for it). A file with
``g`` lines is split by them and its ``o`` lines are ignored (Blender and Maya write ``o``/``g``
pairs of an object and its material groups); a file with only ``o`` lines is split by those. A
group's part has the vertices its polygons use, in file order (so a vertex no polygon uses is
not in any part), with the ``vt``/``vn`` rows and materials its polygons use. A named group with
no polygons is a RigFileError naming it, except ``default``, the header group Maya and 3ds Max
write before the vertices. A file whose polygons are all in one group is one part, exactly the
rig :func:`blendcore.read_blendshapes` reads (template included).

Writing (:func:`join_parts`): every part's vertices one after the other, then their UVs and
normals, then the polygons, part by part, each part's after a ``g <part name>`` line. UVs are
written when some part has them (a part without gets the UV (0, 0)), normals only when every
part has them (readers recompute missing ones), materials merged by name.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ..rig import BlendshapeSet, Inbetween, Material, RigFileError
from .obj_folder import read_obj, read_obj_folder, rig_from_obj, statement_before_faces, _neutral_file

PathLike = Union[str, Path]

#: The group of polygons before any ``g``/``o`` line, as OBJ names it.
DEFAULT_GROUP = "default"
_GROUP_ROW = re.compile(rb"^[ \t]*([go])(?=[ \t\r\n#]|$)([^\r\n#]*)", re.M)


def face_groups(data: bytes) -> Optional[Tuple[List[str], np.ndarray]]:
    """(group names in order of first appearance, the group of every ``f`` line as an index
    into them) of an OBJ's bytes, or None when it has no ``g`` or ``o`` lines (see the module
    docstring for which lines count)."""
    rows = [(m.group(1), m.group(2).strip().decode("utf-8", "replace"), m.start()) for m in _GROUP_ROW.finditer(data)]
    if not rows:
        return None
    kind = b"g" if any(r[0] == b"g" for r in rows) else b"o"
    rows = [r for r in rows if r[0] == kind]
    order: Dict[str, int] = {}
    for _, name, _ in rows:
        order.setdefault(name or DEFAULT_GROUP, len(order))
    row_group = np.array([order[name or DEFAULT_GROUP] for _, name, _ in rows], np.int64)
    last = statement_before_faces(data, [start for _, _, start in rows])
    if (last < 0).any():
        order.setdefault(DEFAULT_GROUP, len(order))
    group = np.where(last >= 0, row_group[np.maximum(last, 0)], order.get(DEFAULT_GROUP, -1))
    return list(order), group


def _compact(values: Optional[np.ndarray], rows: Optional[np.ndarray]) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    if values is None or rows is None:
        return None, None
    used, new_rows = np.unique(rows, return_inverse=True)
    return values[used], new_rows.reshape(-1).astype(np.int32)


def part_of(rig: BlendshapeSet, polygons: np.ndarray) -> BlendshapeSet:
    """The rig of some of ``rig``'s polygons (ascending polygon numbers): the vertices they use
    in their order in ``rig``, their UV and normal rows, their materials, every target (and
    inbetween) on those vertices; the unit kept, no template."""
    chosen = np.zeros(rig.polygon_count, bool)
    chosen[polygons] = True
    corners = np.repeat(chosen, rig.face_counts)
    used, indices = np.unique(rig.face_indices[corners], return_inverse=True)
    uvs, uv_indices = _compact(rig.uvs, None if rig.uv_indices is None else rig.uv_indices[corners])
    normals, normal_indices = _compact(rig.normals, None if rig.normal_indices is None else rig.normal_indices[corners])
    inbetweens = {name: [Inbetween(b.name, b.weight, b.positions[used]) for b in shapes]
                  for name, shapes in rig.inbetweens.items()}
    return BlendshapeSet(rig.neutral[used], rig.face_counts[chosen], indices.reshape(-1), rig.names,
                         rig.targets[:, used], uvs=uvs, uv_indices=uv_indices, normals=normals,
                         normal_indices=normal_indices, materials=rig.materials,
                         face_materials=None if rig.face_materials is None else rig.face_materials[chosen],
                         meters_per_unit=rig.meters_per_unit, inbetweens=inbetweens).with_used_materials()


def split_by_groups(path: PathLike, rig: BlendshapeSet, data: bytes, name: str) -> List[Tuple[str, BlendshapeSet]]:
    """The parts (name, rig) of ``rig``, read from the OBJ whose bytes are ``data`` (named
    ``path`` in errors), one per group of its polygons (see the module docstring); ``name`` for
    the one part of a file without groups."""
    found = face_groups(data)
    if found is None:
        return [(name, rig)]
    names, group = found
    sizes = np.bincount(group, minlength=len(names))
    empty = [n for n, size in zip(names, sizes) if size == 0 and n != DEFAULT_GROUP]
    if empty:
        raise RigFileError(path, f"group {empty[0]!r} has no faces (a part needs polygons; remove the 'g' line or "
                                 "give it faces)")
    filled = [i for i, size in enumerate(sizes) if size > 0]
    if len(filled) == 1:
        return [(names[filled[0]], rig)]
    return [(names[i], part_of(rig, np.flatnonzero(group == i))) for i in filled]


def read_obj_parts(path: PathLike, allow_outside_files: bool = False) -> List[Tuple[str, BlendshapeSet]]:
    """The parts of one OBJ file: one per group, or the whole file (named by its stem)."""
    path = Path(path)
    rig = rig_from_obj(read_obj(path, allow_outside_files=allow_outside_files), template=path)
    return split_by_groups(path, rig, path.read_bytes(), path.stem)


def read_obj_folder_parts(folder: PathLike, neutral: Optional[str] = None,
                          allow_outside_files: bool = False) -> List[Tuple[str, BlendshapeSet]]:
    """The parts of an OBJ-folder rig (:func:`~blendcore.formats.obj_folder.read_obj_folder`):
    one per group of the neutral's polygons, every shape OBJ giving each part's target; the
    whole rig (named after the folder) when the neutral has no groups."""
    folder = Path(folder)
    rig = read_obj_folder(folder, neutral=neutral, allow_outside_files=allow_outside_files)
    neutral_path = _neutral_file(folder, neutral)
    return split_by_groups(neutral_path, rig, neutral_path.read_bytes(), folder.name)


def join_parts(parts: Sequence[Tuple[str, BlendshapeSet]]) -> Tuple[BlendshapeSet, List[Tuple[int, str]]]:
    """One rig of all ``parts`` (name, rig), which have the same shape names in the same order,
    and the ``(first polygon, part name)`` of every part, for :func:`obj_bytes`'s ``groups``
    (see the module docstring for what is merged)."""
    rigs = [rig for _, rig in parts]
    vertex_offsets = np.cumsum([0] + [r.vertex_count for r in rigs])
    polygon_offsets = np.cumsum([0] + [r.polygon_count for r in rigs])
    fields: Dict[str, object] = {}
    if any(r.uvs is not None for r in rigs):
        blocks = [r.uvs if r.uvs is not None else np.zeros((1, 2)) for r in rigs]
        offsets = np.cumsum([0] + [len(b) for b in blocks])
        fields["uvs"] = np.concatenate(blocks)
        fields["uv_indices"] = np.concatenate([
            (r.uv_indices if r.uvs is not None else np.zeros(r.face_indices.size, np.int64)) + offset
            for r, offset in zip(rigs, offsets)])
    if all(r.normals is not None for r in rigs):
        offsets = np.cumsum([0] + [len(r.normals) for r in rigs])  # type: ignore[arg-type]
        fields["normals"] = np.concatenate([r.normals for r in rigs])  # type: ignore[misc]
        fields["normal_indices"] = np.concatenate([r.normal_indices + o for r, o in zip(rigs, offsets)])  # type: ignore[operator]
    if any(r.materials and r.face_materials is not None for r in rigs):
        materials: List[Material] = []
        index: Dict[str, int] = {}
        face_materials = []
        for r in rigs:
            if not r.materials or r.face_materials is None:
                face_materials.append(np.full(r.polygon_count, -1, np.int32))
                continue
            remap = []
            for material in r.materials:
                if material.name not in index:
                    index[material.name] = len(materials)
                    materials.append(material)
                remap.append(index[material.name])
            own = r.face_materials
            face_materials.append(np.where(own >= 0, np.asarray(remap, np.int32)[np.maximum(own, 0)], -1))
        fields["materials"], fields["face_materials"] = materials, np.concatenate(face_materials)
    joined = BlendshapeSet(
        np.concatenate([r.neutral for r in rigs]), np.concatenate([r.face_counts for r in rigs]),
        np.concatenate([r.face_indices + o for r, o in zip(rigs, vertex_offsets)]), rigs[0].names,
        np.concatenate([r.targets for r in rigs], axis=1), meters_per_unit=rigs[0].meters_per_unit,
        **fields)  # type: ignore[arg-type]
    return joined, [(int(first), name) for first, (name, _) in zip(polygon_offsets, parts)]
