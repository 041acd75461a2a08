"""OBJ files and OBJ-folder rigs (one OBJ per blendshape plus the neutral, one topology).

Reading keeps the ``v`` order exactly (nothing is merged or split at UV seams: ``vt``/``vn``
indices are ignored, only the vertex index of every ``f`` corner is kept) and parses with
numpy and regular expressions over the whole file, not line by line in Python. Writing with a
template copies the template file byte for byte except its ``v`` lines, so UVs, normals,
groups, materials, smoothing groups and polygons stay exactly as in the original and the
files open in Maya and Blender like the originals.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional, Sequence, Union

import numpy as np

from .._atomic import atomic_folder, write_bytes_atomic
from ..rig import BlendshapeSet, RigFileError

PathLike = Union[str, Path]

_V_ROW = re.compile(rb"^[ \t]*v[ \t]+([^\r\n]*)", re.M)
_F_ROW = re.compile(rb"^[ \t]*f[ \t]+([^\r\n]*)", re.M)
_V_LINE = re.compile(rb"^[ \t]*v[ \t][^\r\n]*", re.M)
_SLASH_PART = re.compile(rb"/[^\s]*")
_COMMENT = re.compile(rb"#[^\r\n]*")

NEUTRAL_NAME = "neutral"


@dataclass
class ObjMesh:
    """What :func:`read_obj` returns: ``vertices`` float64 (n, 3) in file order, and the
    polygons as ``face_counts`` int32 (m,) and 0-based ``face_indices`` int32."""

    vertices: np.ndarray
    face_counts: np.ndarray
    face_indices: np.ndarray


def _parse_vertices(path: Path, rows: List[bytes]) -> np.ndarray:
    if not rows:
        raise RigFileError(path, "no vertices ('v' lines)")
    tokens = b" ".join(rows).split()
    try:
        if len(tokens) == 3 * len(rows):
            values = np.array(list(map(float, tokens)), dtype=np.float64).reshape(-1, 3)
        else:  # 'v x y z w' or 'v x y z r g b': keep x y z of each row
            parts = [row.split() for row in rows]
            short = next((i for i, p in enumerate(parts) if len(p) < 3), None)
            if short is not None:
                raise RigFileError(path, f"vertex {short + 1} has fewer than 3 coordinates: {rows[short][:60]!r}")
            values = np.array([p[:3] for p in parts]).astype(np.float64)
    except ValueError as err:
        if isinstance(err, RigFileError):
            raise
        raise RigFileError(path, f"a 'v' line has a coordinate that is not a number ({err})") from None
    if not np.isfinite(values).all():
        raise RigFileError(path, "vertex coordinates must be finite (found nan or inf)")
    return values


def _parse_faces(path: Path, data: bytes, rows: List[bytes], vertex_count: int):
    if not rows:
        raise RigFileError(path, "no faces ('f' lines)")
    joined = b"\n".join(rows)
    if b"#" in joined:
        joined = _COMMENT.sub(b"", joined)
    # Keep the vertex index of each corner (drop /uv/normal), and mark the end of each face with
    # a 0, which no valid OBJ index can be: one int() pass over all tokens, then numpy.
    joined = _SLASH_PART.sub(b"", joined).replace(b"\n", b" 0 ")
    try:
        values = np.array(list(map(int, joined.split())), dtype=np.int64)
    except ValueError:
        raise RigFileError(path, "an 'f' line has a vertex index that is not an integer") from None
    except OverflowError:
        raise RigFileError(path, "an 'f' line has a vertex index too large for any mesh") from None
    markers = np.flatnonzero(values == 0)
    if markers.size != len(rows) - 1:
        raise RigFileError(path, "vertex index 0 in an 'f' line (OBJ indices start at 1)")
    counts = np.diff(np.concatenate([[-1], markers, [values.size]])) - 1
    indices = np.delete(values, markers)
    if counts.min() < 3:
        bad = int(np.argmin(counts))
        raise RigFileError(path, f"face {bad + 1} has {int(counts[bad])} corners (at least 3 needed)")
    if (indices < 0).any():
        # Relative indices count back from the vertices defined so far: find, for each face
        # line, how many 'v' lines come before it.
        v_starts = np.array([m.start() for m in _V_ROW.finditer(data)])
        f_starts = np.array([m.start() for m in _F_ROW.finditer(data)])
        before = np.searchsorted(v_starts, f_starts)
        corner_before = np.repeat(before, counts)
        indices = np.where(indices < 0, corner_before + indices, indices - 1)
    else:
        indices = indices - 1
    if indices.min() < 0 or indices.max() >= vertex_count:
        raise RigFileError(path, f"a face uses vertex {int(indices.max()) + 1 if indices.max() >= vertex_count else int(indices.min()) + 1}, "
                                 f"the file has {vertex_count} vertices")
    return counts.astype(np.int32), indices.astype(np.int32)


def read_obj(path: PathLike) -> ObjMesh:
    """Read one OBJ file: vertices in file order and polygons (not triangulated).

    Raises FileNotFoundError naming the path when it does not exist, and RigFileError (a
    ValueError) naming the path and the problem when it is not a readable OBJ mesh (no
    vertices, no faces, bad numbers, indices out of range)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        raise RigFileError(path, "not a text OBJ file (binary data)")
    vertices = _parse_vertices(path, _V_ROW.findall(data))
    counts, indices = _parse_faces(path, data, _F_ROW.findall(data), len(vertices))
    return ObjMesh(vertices, counts, indices)


def _format_vertices(vertices: np.ndarray) -> List[bytes]:
    # repr() is the shortest text that reads back to the same float64, so writing then reading
    # an OBJ is exact.
    return [f"v {x!r} {y!r} {z!r}".encode() for x, y, z in np.asarray(vertices, np.float64).tolist()]


def _template_parts(template: PathLike, vertex_count: int, face_counts: np.ndarray,
                    face_indices: np.ndarray) -> List[bytes]:
    """The template's bytes split around its ``v`` lines (vertex_count + 1 pieces), after
    checking that it has the rig's vertex count and polygons."""
    template = Path(template)
    data = template.read_bytes()
    parts = _V_LINE.split(data)
    if len(parts) - 1 != vertex_count:
        raise RigFileError(template, f"template has {len(parts) - 1} vertices, the rig has {vertex_count}")
    mesh = read_obj(template)
    if not (np.array_equal(mesh.face_counts, face_counts) and np.array_equal(mesh.face_indices, face_indices)):
        raise RigFileError(template, "template's faces differ from the rig's polygons")
    return parts


def _fill_template(parts: List[bytes], vertices: np.ndarray) -> bytes:
    out: List[bytes] = [b""] * (2 * len(parts) - 1)
    out[0::2] = parts
    out[1::2] = _format_vertices(vertices)
    return b"".join(out)


def obj_bytes(vertices: np.ndarray, face_counts: np.ndarray, face_indices: np.ndarray,
              template: Optional[PathLike] = None, comment: Optional[str] = None) -> bytes:
    """The text of an OBJ file with these vertices. With ``template`` (an OBJ file of the same
    topology) the template's bytes are kept except its ``v`` lines, which are replaced in order;
    without one, plain ``v`` and ``f`` lines are written. Raises RigFileError naming the
    template when its vertex count or polygons differ."""
    if template is not None:
        return _fill_template(_template_parts(template, len(vertices), face_counts, face_indices), vertices)
    lines: List[bytes] = []
    if comment:
        lines += [b"# " + line.encode() for line in comment.splitlines()]
    lines += _format_vertices(vertices)
    starts = np.cumsum(face_counts) - face_counts
    one_based = (np.asarray(face_indices, np.int64) + 1).astype(str)
    for start, count in zip(starts.tolist(), np.asarray(face_counts).tolist()):
        lines.append(("f " + " ".join(one_based[start:start + count])).encode())
    return b"\n".join(lines) + b"\n"


def write_obj(path: PathLike, vertices: np.ndarray, face_counts: np.ndarray, face_indices: np.ndarray,
              template: Optional[PathLike] = None, comment: Optional[str] = None) -> None:
    """Write one OBJ file atomically (see :func:`obj_bytes` for ``template``)."""
    write_bytes_atomic(path, obj_bytes(vertices, face_counts, face_indices, template, comment))


def _neutral_file(folder: Path, neutral: Optional[str]) -> Path:
    name = neutral or NEUTRAL_NAME
    candidate = folder / name
    if candidate.suffix.lower() != ".obj":
        candidate = folder / f"{name}.obj"
    if not candidate.is_file():
        present = ", ".join(sorted(p.name for p in folder.glob("*.obj"))[:8]) or "no OBJ files"
        raise RigFileError(folder, f"no neutral {candidate.name} in the folder (it has {present}); "
                                   "name the neutral with neutral=... / --neutral")
    return candidate


def read_obj_folder(folder: PathLike, neutral: Optional[str] = None,
                    shapes: Optional[Sequence[str]] = None) -> BlendshapeSet:
    """Read a folder of OBJ files with one topology as a rig.

    ``neutral`` names the neutral's file (``"neutral.obj"`` by default, with or without the
    extension); every other ``*.obj`` is a target named after its file (sorted by name), or
    only those named in ``shapes``. Every file must have the neutral's vertex count and faces;
    RigFileError names the first file that does not."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder")
    neutral_path = _neutral_file(folder, neutral)
    base = read_obj(neutral_path)
    if shapes is None:
        paths = sorted((p for p in folder.glob("*.obj") if p.name != neutral_path.name), key=lambda p: p.stem)
    else:
        paths = [folder / f"{name}.obj" for name in shapes]
    targets = np.empty((len(paths), len(base.vertices), 3))
    for i, path in enumerate(paths):
        mesh = read_obj(path)
        if len(mesh.vertices) != len(base.vertices):
            raise RigFileError(path, f"has {len(mesh.vertices)} vertices, the neutral {neutral_path.name} has "
                                     f"{len(base.vertices)}")
        if not (np.array_equal(mesh.face_counts, base.face_counts)
                and np.array_equal(mesh.face_indices, base.face_indices)):
            raise RigFileError(path, f"its faces differ from the neutral {neutral_path.name}'s")
        targets[i] = mesh.vertices
    return BlendshapeSet(base.vertices, base.face_counts, base.face_indices, [p.stem for p in paths], targets,
                         template=neutral_path)


_BAD_NAME = re.compile(r"[\\/:*?\"<>|\x00-\x1f]")


def write_obj_folder(folder: PathLike, rig: BlendshapeSet, template: Optional[PathLike] = None,
                     neutral: Optional[str] = None) -> None:
    """Write a rig as a folder: ``neutral.obj`` (or ``<neutral>.obj``) and one ``<name>.obj``
    per target. ``template`` (default: ``rig.template`` when it still exists) is an OBJ of the
    rig's topology whose non-``v`` lines are copied into every file. The files are written into
    a temporary folder first and moved in only when all are complete."""
    folder = Path(folder)
    neutral_name = Path(neutral or NEUTRAL_NAME).stem
    for name in rig.names:
        if not name or _BAD_NAME.search(name) or name in (".", ".."):
            raise RigFileError(folder, f"target name {name!r} cannot be a file name")
    if neutral_name in rig.names:
        raise RigFileError(folder, f"a target is called {neutral_name!r}, the neutral's name")
    if template is None and rig.template is not None and Path(rig.template).is_file():
        template = rig.template
    # Validate the template once (vertex count and polygons), then reuse its pieces for every file.
    parts = None if template is None else _template_parts(template, rig.vertex_count, rig.face_counts,
                                                          rig.face_indices)
    with atomic_folder(folder) as tmp:
        items = [(neutral_name, rig.neutral)] + list(zip(rig.names, rig.targets))
        for name, vertices in items:
            if parts is not None:
                data = _fill_template(parts, vertices)
            else:
                data = obj_bytes(vertices, rig.face_counts, rig.face_indices,
                                 comment=f"{name} (written by blendcore)")
            (tmp / f"{name}.obj").write_bytes(data)
