"""OBJ files and OBJ-folder rigs (one OBJ per blendshape plus the neutral, one topology).

Reading keeps the ``v`` order exactly (nothing is merged or split at UV seams) and parses with
numpy and regular expressions over the whole file, not line by line in Python. The ``vt`` and
``vn`` of every ``f`` corner become the rig's per-corner ``uvs``/``normals`` (a vertex on a UV
seam keeps one position and several UVs), ``usemtl`` the polygons' materials, and ``mtllib``
files beside the OBJ give the materials' ``Kd`` colour and ``map_Kd`` texture.

Writing with a template copies the template file byte for byte except its ``v`` lines, so UVs,
normals, groups, materials, smoothing groups and polygons stay exactly as in the original and
the files open in Maya and Blender like the originals. The template's ``.mtl`` files and the
textures they name are copied beside the written files (an ``mtllib`` whose file is missing
is dropped with a :class:`~blendcore.rig.RigFormatWarning`, and so is a texture line whose
image is missing). Without a template the rig's own UVs, normals and materials are written
(``vt``/``vn``/``usemtl`` and a ``materials.mtl``).
"""

from __future__ import annotations

import os
import re
import shutil
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .._atomic import atomic_folder, write_bytes_atomic
from ..rig import BlendshapeSet, Material, RigFileError, RigFormatWarning

PathLike = Union[str, Path]

_V_ROW = re.compile(rb"^[ \t]*v[ \t]+([^\r\n]*)", re.M)
_F_ROW = re.compile(rb"^[ \t]*f[ \t]+([^\r\n]*)", re.M)
_V_LINE = re.compile(rb"^[ \t]*v[ \t][^\r\n]*", re.M)
_SLASH_PART = re.compile(rb"/[^\s]*")
_COMMENT = re.compile(rb"#[^\r\n]*")
_VT_ROW = re.compile(rb"^[ \t]*vt[ \t]+([^\r\n]*)", re.M)
_VN_ROW = re.compile(rb"^[ \t]*vn[ \t]+([^\r\n]*)", re.M)
_USEMTL_ROW = re.compile(rb"^[ \t]*usemtl[ \t]+([^\r\n#]*)", re.M)
_MTLLIB_ROW = re.compile(rb"^[ \t]*mtllib[ \t]+([^\r\n#]*)", re.M)
_MTLLIB_LINE = re.compile(rb"^[ \t]*mtllib[ \t][^\r\n]*(\r?\n)?", re.M)
_CORNER = re.compile(rb"(-?\d+)(?:/(-?\d*))?(?:/(-?\d*))?")
#: .mtl statements that name a texture file (the file name is the statement's last word).
_MTL_MAPS = (b"map_Ka", b"map_Kd", b"map_Ks", b"map_Ns", b"map_d", b"map_bump", b"bump", b"disp", b"decal",
             b"refl", b"norm", b"map_Pr", b"map_Pm", b"map_Ke")
_MTL_MAP_KEYS = frozenset(m.lower() for m in _MTL_MAPS)

NEUTRAL_NAME = "neutral"


@dataclass
class ObjMesh:
    """What :func:`read_obj` returns: ``vertices`` float64 (n, 3) in file order, and the
    polygons as ``face_counts`` int32 (m,) and 0-based ``face_indices`` int32; the ``vt`` rows
    ``uvs`` (u, 2) and each corner's row ``uv_indices`` (or None when the corners have no
    ``vt``), likewise ``normals``/``normal_indices`` for ``vn``; ``materials`` (in order of
    first ``usemtl``, with ``Kd``/``map_Kd`` from the ``.mtl`` when it is there) and
    ``face_materials`` (-1 before any ``usemtl``), None without ``usemtl``."""

    vertices: np.ndarray
    face_counts: np.ndarray
    face_indices: np.ndarray
    uvs: Optional[np.ndarray] = None
    uv_indices: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None
    normal_indices: Optional[np.ndarray] = None
    materials: Optional[List[Material]] = None
    face_materials: Optional[np.ndarray] = None


def _parse_vertices(path: Path, rows: List[bytes], width: int = 3, what: str = "v") -> np.ndarray:
    if not rows:
        raise RigFileError(path, f"no vertices ('{what}' lines)")
    if width != 3:
        tokens = b" ".join(rows).split()
        if len(tokens) == width * len(rows):
            try:
                values = np.array(tokens).astype(np.float64).reshape(-1, width)
            except ValueError as err:
                raise RigFileError(path, f"a '{what}' line has a value that is not a number ({err})") from None
            if not np.isfinite(values).all():
                raise RigFileError(path, f"'{what}' values must be finite (found nan or inf)")
            return values
        parts = [row.split() for row in rows]
        short = next((i for i, p in enumerate(parts) if len(p) < width), None)
        if short is not None:
            raise RigFileError(path, f"'{what}' line {short + 1} has fewer than {width} numbers: {rows[short][:60]!r}")
        try:
            values = np.array([p[:width] for p in parts]).astype(np.float64)
        except ValueError as err:
            raise RigFileError(path, f"a '{what}' line has a value that is not a number ({err})") from None
        if not np.isfinite(values).all():
            raise RigFileError(path, f"'{what}' values must be finite (found nan or inf)")
        return values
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


def _resolve_indices(path: Path, data: bytes, row: "re.Pattern[bytes]", indices: np.ndarray, counts: np.ndarray,
                     available: int, what: str) -> np.ndarray:
    """0-based indices from OBJ's 1-based ones; negative ones count back from the ``what``
    lines defined before each face (found by the positions of the lines in ``data``)."""
    if (indices < 0).any():
        starts = np.array([m.start() for m in row.finditer(data)])
        f_starts = np.array([m.start() for m in _F_ROW.finditer(data)])
        before = np.repeat(np.searchsorted(starts, f_starts), counts)
        indices = np.where(indices < 0, before + indices, indices - 1)
    else:
        indices = indices - 1
    if indices.size and (indices.min() < 0 or indices.max() >= available):
        bad = int(indices.max()) + 1 if indices.max() >= available else int(indices.min()) + 1
        raise RigFileError(path, f"a face uses {what} {bad}, the file has {available}")
    return indices


def _parse_corner_attributes(path: Path, data: bytes, joined: bytes, counts: np.ndarray):
    """The ``vt`` and ``vn`` index of every corner (0-based arrays, or None when no corner
    has one). When only some corners have one, that attribute is left out with a
    RigFormatWarning (a mesh cannot have UVs on some corners only)."""
    corners = joined.split()
    slashes = joined.count(b"/")
    uniform = slashes in (len(corners), 2 * len(corners)) and b"//" not in joined
    if uniform:
        width = slashes // len(corners) + 1
        uniform = bool(np.all(np.char.count(np.array(corners), b"/") == width - 1))
    if uniform:
        # Fast path: every corner is v/vt or v/vt/vn (all three filled): one numpy parse.
        try:
            table = np.array(joined.replace(b"/", b" ").split()).astype(np.int64).reshape(-1, width)
        except ValueError:
            raise RigFileError(path, "an 'f' line has an index that is not an integer") from None
        out = []
        for column, (row, what) in ((1, (_VT_ROW, "vt")), (2, (_VN_ROW, "vn"))):
            if column >= width:
                out.append(None)
                continue
            out.append(_resolve_indices(path, data, row, table[:, column], counts, len(row.findall(data)), what))
        return out
    found = _CORNER.findall(joined)
    out = []
    for column, (row, what) in ((1, (_VT_ROW, "vt")), (2, (_VN_ROW, "vn"))):
        tokens = [c[column] for c in found]
        given = sum(1 for t in tokens if t)
        if given == 0:
            out.append(None)
            continue
        if given != len(tokens):
            warnings.warn(f"{path}: {len(tokens) - given} of {len(tokens)} face corners have no {what} index; "
                          f"the file's {what} data are left out", RigFormatWarning, stacklevel=4)
            out.append(None)
            continue
        out.append(_resolve_indices(path, data, row, np.array(list(map(int, tokens)), np.int64), counts,
                                    len(row.findall(data)), what))
    return out


def _parse_faces(path: Path, data: bytes, rows: List[bytes], vertex_count: int, corner_attributes: bool = True):
    if not rows:
        raise RigFileError(path, "no faces ('f' lines)")
    joined = b"\n".join(rows)
    if b"#" in joined:
        joined = _COMMENT.sub(b"", joined)
    corner_text = joined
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
    # Relative (negative) indices count back from the vertices defined so far.
    indices = _resolve_indices(path, data, _V_ROW, indices, counts, vertex_count, "vertex")
    uv_indices = normal_indices = None
    if corner_attributes and b"/" in corner_text:
        uv_indices, normal_indices = _parse_corner_attributes(path, data, corner_text, counts)
    return counts.astype(np.int32), indices.astype(np.int32), uv_indices, normal_indices


def _face_materials(path: Path, data: bytes, face_count: int):
    """(material names in order of first use, material index per face) from ``usemtl``."""
    uses = _line_matches(_USEMTL_ROW, data, b"usemtl")
    if not uses:
        return None, None
    names = [m.group(1).strip().decode("utf-8", "replace") for m in uses]
    order: Dict[str, int] = {}
    for name in names:
        order.setdefault(name, len(order))
    use_index = np.array([order[name] for name in names], np.int32)
    last = statement_before_faces(data, [m.start() for m in uses])  # the usemtl before each face
    face_materials = np.where(last >= 0, use_index[np.maximum(last, 0)], -1).astype(np.int32)
    assert face_materials.size == face_count
    return list(order), face_materials


def statement_before_faces(data: bytes, starts: Sequence[int]) -> np.ndarray:
    """For every ``f`` line of ``data``, in order, the index into ``starts`` (ascending byte
    offsets of statements such as ``usemtl`` or ``g`` lines) of the last statement before it,
    -1 for a face before all of them."""
    f_starts = np.array([m.start() for m in _F_ROW.finditer(data)])
    return np.searchsorted(np.asarray(starts, dtype=np.int64), f_starts) - 1


def _line_matches(pattern: "re.Pattern[bytes]", data: bytes, word: bytes) -> List["re.Match[bytes]"]:
    """The matches of a line ``pattern`` that starts with ``word``, found from the (few)
    places ``word`` occurs instead of scanning every line with the regular expression."""
    out, start = [], data.find(word)
    while start >= 0:
        line = data.rfind(b"\n", 0, start) + 1
        match = pattern.match(data, line)
        if match is not None and (not out or out[-1].start() != match.start()):
            out.append(match)
        start = data.find(word, start + len(word))
    return out


def mtl_libraries(path: Path, data: bytes) -> List[Tuple[str, Path]]:
    """The ``.mtl`` files an OBJ names (``mtllib``): (the name as written, the file relative
    to the OBJ's folder)."""
    out = []
    for m in _line_matches(_MTLLIB_ROW, data, b"mtllib"):
        name = m.group(1).strip().decode("utf-8", "replace")
        if name:
            out.append((name, path.parent / name))
    return out


def leads_outside(folder: Path, name: str, target: Path) -> bool:
    """True when ``name`` (as written in a file) is absolute or ``target`` (what it names)
    lies outside ``folder`` once links are resolved."""
    if Path(name).is_absolute() or re.match(r"^[A-Za-z]:[\\/]", name) or name.startswith("\\"):
        return True
    base, resolved = folder.resolve(), target.resolve()
    return base != resolved and base not in resolved.parents


def _outside_warning(source: Path, what: str, name: str, stacklevel: int) -> None:
    warnings.warn(f"{source}: {what} {name} leads out of the OBJ's folder; it is left out "
                  "(allow_outside_files=True to use it)", RigFormatWarning, stacklevel=stacklevel)


def read_mtl(path: Path, folder: Optional[Path] = None, allow_outside_files: bool = False) -> Dict[str, Material]:
    """The materials of an ``.mtl`` file: ``Kd`` as base colour (with ``d`` as alpha) and
    ``map_Kd`` (its last word, relative to the file) as texture. A texture outside ``folder``
    (the OBJ's folder; default the file's) is left out with a RigFormatWarning unless
    ``allow_outside_files``."""
    folder = path.parent if folder is None else folder
    materials: Dict[str, Dict[str, object]] = {}
    current: Optional[Dict[str, object]] = None
    for raw in path.read_text(encoding="utf-8", errors="replace").splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        key, _, rest = line.partition(" ")
        rest = rest.strip()
        if key == "newmtl":
            current = materials.setdefault(rest, {})
        elif current is None:
            continue
        elif key == "Kd":
            try:
                current["Kd"] = tuple(float(x) for x in rest.split()[:3])
            except ValueError:
                pass
        elif key == "d":
            try:
                current["d"] = float(rest.split()[0])
            except (ValueError, IndexError):
                pass
        elif key == "map_Kd" and rest:
            name = rest.split()[-1]
            texture = path.parent / name
            if not allow_outside_files and leads_outside(folder, name, texture):
                _outside_warning(path, "texture", name, 5)
                continue
            current["map_Kd"] = texture
    out = {}
    for name, fields in materials.items():
        kd = fields.get("Kd")
        color = None if kd is None or len(kd) != 3 else tuple(kd) + (float(fields.get("d", 1.0)),)  # type: ignore[arg-type]
        out[name] = Material(name, base_color=color, texture_path=fields.get("map_Kd"))  # type: ignore[arg-type]
    return out


def read_obj(path: PathLike, attributes: bool = True, allow_outside_files: bool = False) -> ObjMesh:
    """Read one OBJ file: vertices in file order and polygons (not triangulated), and with
    ``attributes`` the corners' UVs and normals and the polygons' materials. A ``.mtl`` or
    texture named by an absolute path or a path out of the OBJ's folder is not read (left out
    with a RigFormatWarning) unless ``allow_outside_files``.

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
    counts, indices, uv_indices, normal_indices = _parse_faces(path, data, _F_ROW.findall(data), len(vertices),
                                                               attributes)
    mesh = ObjMesh(vertices, counts, indices)
    if not attributes:
        return mesh
    if uv_indices is not None:
        mesh.uvs, mesh.uv_indices = _parse_vertices(path, _VT_ROW.findall(data), 2, "vt"), uv_indices
    if normal_indices is not None:
        mesh.normals, mesh.normal_indices = _parse_vertices(path, _VN_ROW.findall(data), 3, "vn"), normal_indices
    names, face_materials = _face_materials(path, data, counts.size)
    if names is not None:
        library: Dict[str, Material] = {}
        for name, mtl in mtl_libraries(path, data):
            if not allow_outside_files and leads_outside(path.parent, name, mtl):
                _outside_warning(path, "mtllib", name, 3)
            elif mtl.is_file():
                library.update(read_mtl(mtl, path.parent, allow_outside_files))
        mesh.materials = [library.get(name, Material(name)) for name in names]
        mesh.face_materials = face_materials
    return mesh


def rig_from_obj(mesh: ObjMesh, **fields) -> BlendshapeSet:
    """A BlendshapeSet of one read OBJ (UVs, normals and materials included)."""
    return BlendshapeSet(mesh.vertices, mesh.face_counts, mesh.face_indices, uvs=mesh.uvs, uv_indices=mesh.uv_indices,
                         normals=mesh.normals, normal_indices=mesh.normal_indices, materials=mesh.materials or [],
                         face_materials=mesh.face_materials, **fields)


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
    mesh = read_obj(template, attributes=False)  # the topology is what must match
    if not (np.array_equal(mesh.face_counts, face_counts) and np.array_equal(mesh.face_indices, face_indices)):
        raise RigFileError(template, "template's faces differ from the rig's polygons")
    return parts


def _fill_template(parts: List[bytes], vertices: np.ndarray) -> bytes:
    out: List[bytes] = [b""] * (2 * len(parts) - 1)
    out[0::2] = parts
    out[1::2] = _format_vertices(vertices)
    return b"".join(out)


def obj_bytes(vertices: np.ndarray, face_counts: np.ndarray, face_indices: np.ndarray,
              template: Optional[PathLike] = None, comment: Optional[str] = None,
              rig: Optional[BlendshapeSet] = None, mtllib: Optional[str] = None,
              groups: Optional[Sequence[Tuple[int, str]]] = None) -> bytes:
    """The text of an OBJ file with these vertices. With ``template`` (an OBJ file of the same
    topology) the template's bytes are kept except its ``v`` lines, which are replaced in order;
    without one, ``v`` and ``f`` lines are written, with the ``rig``'s UVs (``vt``), normals
    (``vn``) and materials (``usemtl``, and ``mtllib`` naming ``mtllib``) when given, and a
    ``g <name>`` line before polygon ``first`` for every ``(first, name)`` of ``groups`` (a
    character's parts). Raises RigFileError naming the template when its vertex count or
    polygons differ."""
    if template is not None:
        return _fill_template(_template_parts(template, len(vertices), face_counts, face_indices), vertices)
    lines: List[bytes] = []
    if comment:
        lines += [b"# " + line.encode() for line in comment.splitlines()]
    if mtllib:
        lines.append(f"mtllib {mtllib}".encode())
    lines += _format_vertices(vertices)
    columns = [np.asarray(face_indices, np.int64) + 1]
    if rig is not None and rig.uvs is not None:
        lines += [f"vt {u!r} {v!r}".encode() for u, v in rig.uvs.tolist()]
        columns.append(rig.uv_indices.astype(np.int64) + 1)
    if rig is not None and rig.normals is not None:
        lines += [f"vn {x!r} {y!r} {z!r}".encode() for x, y, z in rig.normals.tolist()]
        if len(columns) == 1:
            columns.append(None)  # type: ignore[arg-type]
        columns.append(rig.normal_indices.astype(np.int64) + 1)
    if len(columns) == 1:
        corner = columns[0].astype(str)
    else:
        text = [c.astype(str) if c is not None else np.full(columns[0].size, "", dtype=object) for c in columns]
        corner = np.array(["/".join(parts) for parts in zip(*text)])
    starts = np.cumsum(face_counts) - face_counts
    materials = rig.face_materials if rig is not None and rig.materials and mtllib else None
    current = -2
    group_at = dict(groups or ())
    for face, (start, count) in enumerate(zip(starts.tolist(), np.asarray(face_counts).tolist())):
        if face in group_at:
            lines.append(f"g {group_at[face]}".encode())
            current = -2  # each group names its material again
        if materials is not None and materials[face] != current:
            current = int(materials[face])
            if current >= 0:
                lines.append(f"usemtl {rig.materials[current].name}".encode())  # type: ignore[union-attr]
        lines.append(("f " + " ".join(corner[start:start + count])).encode())
    return b"\n".join(lines) + b"\n"


def _unique_name(name: str, taken: set) -> str:
    stem, suffix = Path(name).stem, Path(name).suffix
    candidate, i = name, 1
    while candidate.lower() in taken:
        candidate, i = f"{stem}_{i}{suffix}", i + 1
    taken.add(candidate.lower())
    return candidate


def _copy_materials(template: Path, parts: List[bytes], out: Path, allow_outside_files: bool = False) -> List[bytes]:
    """Make the template's ``mtllib`` lines work beside the written files: each ``.mtl`` is
    copied into ``out`` with the textures it names (all under their own file names, the lines
    rewritten to match). A missing ``.mtl`` loses its ``mtllib`` line, a missing texture its
    line in the copied ``.mtl``, each with a RigFormatWarning. Returns the changed parts."""
    taken: set = set()
    changed = []
    for part in parts:
        if b"mtllib" not in part:
            changed.append(part)
            continue

        def replace(match: "re.Match[bytes]") -> bytes:
            line_end = match.group(1) or b""
            name = _MTLLIB_ROW.match(match.group(0)).group(1).strip().decode("utf-8", "replace")  # type: ignore[union-attr]
            source = template.parent / name
            if not allow_outside_files and leads_outside(template.parent, name, source):
                _outside_warning(template, "mtllib", name, 6)
                return b""
            if not source.is_file():
                warnings.warn(f"{template}: mtllib {name} does not exist; the line is left out of the written files",
                              RigFormatWarning, stacklevel=6)
                return b""
            copied = _unique_name(source.name, taken)
            (out / copied).write_text(_copy_mtl(source, out, taken, template.parent, allow_outside_files),
                                      encoding="utf-8")
            return f"mtllib {copied}".encode() + line_end

        changed.append(_MTLLIB_LINE.sub(replace, part))
    return changed


def _copy_mtl(source: Path, out: Path, taken: set, folder: Path, allow_outside_files: bool) -> str:
    lines = []
    for line in source.read_text(encoding="utf-8", errors="replace").splitlines():
        words = line.split("#", 1)[0].split()
        if words and words[0].lower().encode() in _MTL_MAP_KEYS and len(words) > 1:
            texture = source.parent / words[-1]
            if not allow_outside_files and leads_outside(folder, words[-1], texture):
                _outside_warning(source, "texture", words[-1], 7)
                continue
            if not texture.is_file():
                warnings.warn(f"{source}: texture {words[-1]} does not exist; its line {words[0]} is left out",
                              RigFormatWarning, stacklevel=7)
                continue
            copied = _unique_name(texture.name, taken)
            shutil.copyfile(texture, out / copied)
            line = " ".join(words[:-1] + [copied])
        lines.append(line)
    return "\n".join(lines) + "\n"


def _write_rig_materials(rig: BlendshapeSet, out: Path, name: str) -> str:
    """Write the rig's materials as ``out/name`` (an .mtl: ``Kd``, ``d``, ``map_Kd``) with
    their textures beside it; a texture that is missing is left out with a warning."""
    taken = {name.lower()}
    lines = ["# written by blendcore"]
    for material in rig.materials:
        lines.append(f"newmtl {material.name}")
        color = material.base_color or (0.8, 0.8, 0.8, 1.0)
        lines.append("Kd {:.6g} {:.6g} {:.6g}".format(*color[:3]))
        if color[3] != 1.0:
            lines.append(f"d {color[3]:.6g}")
        if material.has_texture:
            image = material.texture_bytes()
            if image is None:
                warnings.warn(f"{out}: the texture of material {material.name!r} ({material.texture_path}) is missing; "
                              "it is left out", RigFormatWarning, stacklevel=4)
            else:
                suffix = {"image/png": ".png", "image/jpeg": ".jpg"}.get(image[1], "")
                base = material.texture_path.name if material.texture_path is not None else f"{material.name}{suffix}"
                file_name = _unique_name(base, taken)
                (out / file_name).write_bytes(image[0])
                lines.append(f"map_Kd {file_name}")
    return "\n".join(lines) + "\n"


def _relink_materials(template: Path, parts: List[bytes], folder: Path) -> List[bytes]:
    """The template's ``mtllib`` lines pointing at the template's ``.mtl`` files from
    ``folder`` (a relative path), for a single OBJ written elsewhere; a missing ``.mtl`` loses
    its line with a RigFormatWarning."""
    def replace(match: "re.Match[bytes]") -> bytes:
        name = _MTLLIB_ROW.match(match.group(0)).group(1).strip().decode("utf-8", "replace")  # type: ignore[union-attr]
        source = template.parent / name
        if not source.is_file():
            warnings.warn(f"{template}: mtllib {name} does not exist; the line is left out of the written file",
                          RigFormatWarning, stacklevel=6)
            return b""
        try:
            link = os.path.relpath(source.resolve(), folder.resolve())
        except ValueError:  # another drive
            link = str(source.resolve())
        return f"mtllib {Path(link).as_posix()}".encode() + (match.group(1) or b"")
    return [_MTLLIB_LINE.sub(replace, part) if b"mtllib" in part else part for part in parts]


def write_obj(path: PathLike, vertices: np.ndarray, face_counts: np.ndarray, face_indices: np.ndarray,
              template: Optional[PathLike] = None, comment: Optional[str] = None) -> None:
    """Write one OBJ file atomically (see :func:`obj_bytes` for ``template``). A template's
    ``mtllib`` lines are rewritten to reach its ``.mtl`` from the new file's folder (dropped
    with a RigFormatWarning when the ``.mtl`` is missing)."""
    path = Path(path)
    if template is None:
        write_bytes_atomic(path, obj_bytes(vertices, face_counts, face_indices, comment=comment))
        return
    parts = _template_parts(template, len(vertices), face_counts, face_indices)
    parts = _relink_materials(Path(template), parts, path.parent if str(path.parent) else Path("."))
    write_bytes_atomic(path, _fill_template(parts, vertices))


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
                    shapes: Optional[Sequence[str]] = None, allow_outside_files: bool = False) -> BlendshapeSet:
    """Read a folder of OBJ files with one topology as a rig.

    ``neutral`` names the neutral's file (``"neutral.obj"`` by default, with or without the
    extension); every other ``*.obj`` is a target named after its file (sorted by name), or
    only those named in ``shapes``. Every file must have the neutral's vertex count and faces;
    RigFileError names the first file that does not."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{folder}: no such folder")
    neutral_path = _neutral_file(folder, neutral)
    base = read_obj(neutral_path, allow_outside_files=allow_outside_files)
    if shapes is None:
        paths = sorted((p for p in folder.glob("*.obj") if p.name != neutral_path.name), key=lambda p: p.stem)
    else:
        paths = [folder / f"{name}.obj" for name in shapes]
    targets = np.empty((len(paths), len(base.vertices), 3))
    for i, path in enumerate(paths):
        mesh = read_obj(path, attributes=False)
        if len(mesh.vertices) != len(base.vertices):
            raise RigFileError(path, f"has {len(mesh.vertices)} vertices, the neutral {neutral_path.name} has "
                                     f"{len(base.vertices)}")
        if not (np.array_equal(mesh.face_counts, base.face_counts)
                and np.array_equal(mesh.face_indices, base.face_indices)):
            raise RigFileError(path, f"its faces differ from the neutral {neutral_path.name}'s")
        targets[i] = mesh.vertices
    return rig_from_obj(base, names=[p.stem for p in paths], targets=targets, template=neutral_path)


_BAD_NAME = re.compile(r"[\\/:*?\"<>|\x00-\x1f]")


def write_obj_folder(folder: PathLike, rig: BlendshapeSet, template: Optional[PathLike] = None,
                     neutral: Optional[str] = None, allow_outside_files: bool = False,
                     groups: Optional[Sequence[Tuple[int, str]]] = None) -> None:
    """Write a rig as a folder: ``neutral.obj`` (or ``<neutral>.obj``) and one ``<name>.obj``
    per target. ``template`` (default: ``rig.template`` when it still exists) is an OBJ of the
    rig's topology whose non-``v`` lines are copied into every file; its ``.mtl`` files and
    their textures are copied into the folder (missing ones: the line is dropped with a
    RigFormatWarning). Without a template the rig's UVs, normals and materials are written
    (``materials.mtl`` and the textures beside it), with the ``g`` lines of ``groups`` (see
    :func:`obj_bytes`; not with a template, whose own lines are kept). The files are written
    into a temporary folder first and moved in only when all are complete."""
    folder = Path(folder)
    neutral_name = Path(neutral or NEUTRAL_NAME).stem
    for name in rig.names:
        if not name or _BAD_NAME.search(name) or name in (".", ".."):
            raise RigFileError(folder, f"target name {name!r} cannot be a file name")
    if neutral_name in rig.names:
        raise RigFileError(folder, f"a target is called {neutral_name!r}, the neutral's name")
    if groups is not None and template is not None:
        raise ValueError("write_obj_folder: groups are written without a template only")
    if template is None and groups is None and rig.template is not None and Path(rig.template).is_file():
        template = rig.template
    # Validate the template once (vertex count and polygons), then reuse its pieces for every file.
    parts = None if template is None else _template_parts(template, rig.vertex_count, rig.face_counts,
                                                          rig.face_indices)
    with atomic_folder(folder) as tmp:
        mtllib = None
        if parts is not None:
            parts = _copy_materials(Path(template), parts, tmp, allow_outside_files)  # type: ignore[arg-type]
        elif rig.materials and rig.face_materials is not None:
            mtllib = "materials.mtl"
            (tmp / mtllib).write_text(_write_rig_materials(rig, tmp, mtllib), encoding="utf-8")
        items = [(neutral_name, rig.neutral)] + list(zip(rig.names, rig.targets))
        for name, vertices in items:
            if parts is not None:
                data = _fill_template(parts, vertices)
            else:
                data = obj_bytes(vertices, rig.face_counts, rig.face_indices,
                                 comment=f"{name} (written by blendcore)", rig=rig, mtllib=mtllib, groups=groups)
            (tmp / f"{name}.obj").write_bytes(data)
