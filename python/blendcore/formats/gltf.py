"""glTF 2.0 rigs (``.gltf`` with an embedded buffer, ``.glb``): one mesh whose primitive holds the
neutral (POSITION, triangle indices) and one morph target per blendshape.

Writing follows the glTF 2.0 rules for morph targets: target POSITION accessors hold float32
deltas (target − neutral) with ``min``/``max``; names go in ``mesh.extras.targetNames`` and
``mesh.weights`` gives every target the default weight 0. Targets that move few vertices can
be stored as sparse accessors (``sparse="auto"``). glTF only has triangles, so the original
polygons are fan-triangulated and their sizes kept in ``primitive.extras.blendcorePolygonSizes``
(run lengths ``[[corners, count], …]``), from which the reader rebuilds the polygons.
The neutral gets smooth vertex NORMALs (targets carry no normal deltas); UVs are not written.
Reading honours sparse accessors, byte strides, normalized integer data, buffers in the GLB
chunk, data URIs or external ``.bin`` files, and concatenates a mesh's triangle primitives.
Node transforms are not applied (vertices are read in the mesh's own space).
"""

from __future__ import annotations

import base64
import json
import struct
import urllib.parse
import warnings
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from .._atomic import write_bytes_atomic
from ..rig import BlendshapeSet, RigFileError, polygons_from_fan

PathLike = Union[str, Path]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
FLOAT, UNSIGNED_INT = 5126, 5125
_COMPONENT_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
POLYGON_SIZES_KEY = "blendcorePolygonSizes"
#: Required extensions the reader copes with (they change nothing it reads).
SUPPORTED_EXTENSIONS = ("KHR_materials_unlit", "KHR_texture_transform", "KHR_materials_emissive_strength")


def _pygltflib():
    try:
        import pygltflib  # noqa: F401
    except ImportError as err:  # pragma: no cover - pygltflib is a runtime dependency
        raise ImportError("glTF support needs pygltflib: pip install pygltflib") from err
    return pygltflib


def _run_lengths(counts: np.ndarray) -> List[List[int]]:
    counts = np.asarray(counts)
    change = np.flatnonzero(np.diff(counts)) + 1
    starts = np.concatenate([[0], change])
    lengths = np.diff(np.concatenate([starts, [counts.size]]))
    return [[int(counts[s]), int(n)] for s, n in zip(starts, lengths)]


def _from_run_lengths(runs: Any) -> np.ndarray:
    return np.concatenate([np.full(int(n), int(c), np.int32) for c, n in runs]) if runs else np.zeros(0, np.int32)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals, float32 (n, 3); (0, 1, 0) where a vertex has none
    (unused or only in degenerate triangles), since glTF normals must have unit length."""
    p = np.asarray(vertices, np.float64)
    tri = np.asarray(triangles, np.int64)
    face = np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])  # length = 2 * area
    normals = np.zeros_like(p)
    for corner in range(3):
        np.add.at(normals, tri[:, corner], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    ok = length[:, 0] > 0
    normals[ok] /= length[ok]
    normals[~ok] = (0.0, 1.0, 0.0)
    return normals.astype(np.float32)


def gltf_document(rig: BlendshapeSet, sparse: Union[bool, str] = "auto", name: str = "blendshapes",
                  normals: bool = True):
    """The pygltflib ``GLTF2`` document and its binary buffer (bytes) for ``rig``.

    ``sparse``: ``False`` writes every target densely, ``True`` writes every target that
    moves at least one vertex as a sparse accessor, ``"auto"`` only those for which the sparse
    form is smaller (fewer than 3/4 of the vertices move). ``normals`` adds smooth NORMALs of
    the neutral (without them glTF viewers must shade flat); targets carry no normal deltas."""
    g = _pygltflib()
    if sparse not in (True, False, "auto"):
        raise ValueError(f"sparse must be True, False or 'auto', got {sparse!r}")
    n = rig.vertex_count
    neutral32 = rig.neutral.astype(np.float32)
    # Deltas against the float32 neutral, so neutral32 + delta32 gives back each target to
    # float32 precision.
    deltas32 = (rig.targets.astype(np.float32).astype(np.float64) - neutral32.astype(np.float64)).astype(np.float32)
    triangles = np.ascontiguousarray(rig.triangles, dtype=np.uint32)

    blob = bytearray()
    views: List[Any] = []
    accessors: List[Any] = []

    def add_view(data: np.ndarray, target: Optional[int]) -> int:
        raw = np.ascontiguousarray(data).tobytes()
        views.append(g.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(raw), target=target))
        blob.extend(raw)
        blob.extend(b"\0" * (-len(blob) % 4))
        return len(views) - 1

    def bounds(values: np.ndarray) -> Tuple[List[float], List[float]]:
        return [float(x) for x in values.min(axis=0)], [float(x) for x in values.max(axis=0)]

    index_view = add_view(triangles.reshape(-1), ELEMENT_ARRAY_BUFFER)
    accessors.append(g.Accessor(bufferView=index_view, componentType=UNSIGNED_INT, count=int(triangles.size),
                                type="SCALAR", min=[int(triangles.min())], max=[int(triangles.max())]))
    position_view = add_view(neutral32, ARRAY_BUFFER)
    lo, hi = bounds(neutral32)
    accessors.append(g.Accessor(bufferView=position_view, componentType=FLOAT, count=n, type="VEC3", min=lo, max=hi))
    position_accessor = len(accessors) - 1
    attributes = {"POSITION": position_accessor}
    if normals:
        unit = vertex_normals(neutral32, triangles)
        lo, hi = bounds(unit)
        accessors.append(g.Accessor(bufferView=add_view(unit, ARRAY_BUFFER), componentType=FLOAT, count=n,
                                    type="VEC3", min=lo, max=hi))
        attributes["NORMAL"] = len(accessors) - 1

    targets = []
    for name_k, delta in zip(rig.names, deltas32):
        moved = np.flatnonzero(np.any(delta != 0, axis=1))
        # Sparse costs 16 bytes per moved vertex (index + value) against 12 per vertex dense.
        use_sparse = moved.size > 0 and (sparse is True or (sparse == "auto" and moved.size < 0.75 * n))
        lo, hi = bounds(delta)
        if moved.size == 0:
            # No bufferView and no sparse: an accessor of zeros (allowed by the spec).
            accessors.append(g.Accessor(componentType=FLOAT, count=n, type="VEC3", min=[0.0] * 3, max=[0.0] * 3,
                                        name=name_k, byteOffset=None))
        elif use_sparse:
            idx_view = add_view(moved.astype(np.uint32), None)  # sparse views have no target
            val_view = add_view(delta[moved], None)
            # byteOffset must not be present without a bufferView (glTF 2.0 accessor rules).
            accessors.append(g.Accessor(
                componentType=FLOAT, count=n, type="VEC3", min=lo, max=hi, name=name_k, byteOffset=None,
                sparse=g.Sparse(count=int(moved.size),
                                indices=g.AccessorSparseIndices(bufferView=idx_view, componentType=UNSIGNED_INT),
                                values=g.AccessorSparseValues(bufferView=val_view))))
        else:
            view = add_view(delta, ARRAY_BUFFER)
            accessors.append(g.Accessor(bufferView=view, componentType=FLOAT, count=n, type="VEC3", min=lo, max=hi,
                                        name=name_k))
        targets.append(g.Attributes(POSITION=len(accessors) - 1))

    primitive = g.Primitive(attributes=g.Attributes(**attributes), indices=0, mode=4,
                            targets=targets,
                            extras={POLYGON_SIZES_KEY: _run_lengths(rig.face_counts)})
    mesh_extras: Dict[str, Any] = {"targetNames": list(rig.names)} if rig.names else {}
    mesh = g.Mesh(name=name, primitives=[primitive], weights=[0.0] * len(rig.names), extras=mesh_extras)
    from .. import __version__
    doc = g.GLTF2(asset=g.Asset(generator=f"blendcore {__version__}", version="2.0"),
                  scene=0, scenes=[g.Scene(nodes=[0])], nodes=[g.Node(mesh=0, name=name)], meshes=[mesh],
                  accessors=accessors, bufferViews=views, buffers=[g.Buffer(byteLength=len(blob))])
    return doc, bytes(blob)


def gltf_bytes(rig: BlendshapeSet, binary: bool, sparse: Union[bool, str] = "auto") -> bytes:
    """The bytes of a ``.glb`` (``binary=True``) or ``.gltf`` (buffer embedded as a base64 data
    URI, so the rig is one self-contained file) holding ``rig``."""
    doc, blob = gltf_document(rig, sparse=sparse)
    if binary:
        doc.set_binary_blob(blob)
        return b"".join(doc.save_to_bytes())
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return doc.gltf_to_json().encode("utf-8")


def write_gltf(path: PathLike, rig: BlendshapeSet, sparse: Union[bool, str] = "auto") -> None:
    """Write ``rig`` to ``path`` (``.glb`` binary or ``.gltf`` JSON, by extension) atomically."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb"):
        raise RigFileError(path, f"not a glTF file name (extension {suffix or 'none'}; use .gltf or .glb)")
    write_bytes_atomic(path, gltf_bytes(rig, binary=suffix == ".glb", sparse=sparse))


# --- reading -----------------------------------------------------------------------------
def _load_document(path: Path):
    g = _pygltflib()
    data = path.read_bytes()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if data[:4] == b"glTF":
                if len(data) < 12 or struct.unpack("<I", data[8:12])[0] > len(data):
                    raise ValueError("the GLB file is truncated")
                doc = g.GLTF2.load_from_bytes(data)
                if doc is None:
                    raise ValueError("the GLB file has no JSON chunk")
            else:
                text = data.decode("utf-8-sig")
                json.loads(text)  # a clear error for broken JSON
                doc = g.GLTF2.gltf_from_json(text)
    except RigFileError:
        raise
    except Exception as err:  # pygltflib raises many kinds of errors for broken files
        raise RigFileError(path, f"not a readable glTF file ({type(err).__name__}: {err})") from None
    return doc


def _buffer_bytes(path: Path, doc, index: int) -> bytes:
    buffer = doc.buffers[index]
    if buffer.uri is None:
        blob = doc.binary_blob()
        if blob is None:
            raise RigFileError(path, f"buffer {index} has no uri and there is no GLB binary chunk")
        data = bytes(blob)
    elif buffer.uri.startswith("data:"):
        try:
            data = base64.b64decode(buffer.uri.split(",", 1)[1], validate=False)
        except (IndexError, ValueError) as err:
            raise RigFileError(path, f"buffer {index} has a broken data URI ({err})") from None
    else:
        external = path.parent / urllib.parse.unquote(buffer.uri)
        if not external.is_file():
            raise RigFileError(path, f"buffer {index} refers to {buffer.uri}, which does not exist")
        data = external.read_bytes()
    if buffer.byteLength is not None and len(data) < buffer.byteLength:
        raise RigFileError(path, f"buffer {index} has {len(data)} bytes, byteLength says {buffer.byteLength}")
    return data


def _integer(path: Path, value: Any, what: str, default: Optional[int] = None) -> int:
    """A non-negative integer field of the JSON, or RigFileError naming the field: pygltflib
    does not check types, so a missing or mistyped field would otherwise surface as None."""
    if value is None and default is not None:
        return default
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise RigFileError(path, f"{what} is missing or not a non-negative integer (got {value!r})")
    return value


class _Reader:
    def __init__(self, path: Path, doc) -> None:
        self.path, self.doc = path, doc
        self.buffers: Dict[int, bytes] = {}

    def buffer(self, index: int) -> bytes:
        index = _integer(self.path, index, "bufferView.buffer")
        if index not in self.buffers:
            if not 0 <= index < len(self.doc.buffers):
                raise RigFileError(self.path, f"buffer {index} does not exist")
            self.buffers[index] = _buffer_bytes(self.path, self.doc, index)
        return self.buffers[index]

    def view_array(self, view_index: int, byte_offset: int, dtype, count: int, width: int) -> np.ndarray:
        view_index = _integer(self.path, view_index, "accessor.bufferView")
        if not 0 <= view_index < len(self.doc.bufferViews or []):
            raise RigFileError(self.path, f"bufferView {view_index} does not exist")
        view = self.doc.bufferViews[view_index]
        data = self.buffer(view.buffer)
        itemsize = np.dtype(dtype).itemsize
        element = itemsize * width
        what = f"bufferView {view_index}"
        stride = _integer(self.path, view.byteStride, f"{what} byteStride", default=0) or element
        view_offset = _integer(self.path, view.byteOffset, f"{what} byteOffset", default=0)
        view_length = _integer(self.path, view.byteLength, f"{what} byteLength")
        byte_offset = _integer(self.path, byte_offset, "accessor byteOffset", default=0)
        count = _integer(self.path, count, "accessor count")
        start = view_offset + byte_offset
        needed = (stride * (count - 1) + element) if count else 0
        if byte_offset + needed > view_length or view_offset + view_length > len(data):
            raise RigFileError(self.path, f"bufferView {view_index} is too short for its accessor")
        if stride == element:
            return np.frombuffer(data, dtype=dtype, count=count * width, offset=start).reshape(count, width)
        rows = np.lib.stride_tricks.as_strided(
            np.frombuffer(data, dtype=np.uint8, count=needed, offset=start), shape=(count, element), strides=(stride, 1))
        return np.ascontiguousarray(rows).view(dtype).reshape(count, width)

    def accessor(self, index: int) -> np.ndarray:
        """Accessor ``index`` as float64 (count, width) (normalized ints mapped as the spec says)
        or as its integer type for non-normalized integer data."""
        if index is None or not 0 <= index < len(self.doc.accessors):
            raise RigFileError(self.path, f"accessor {index} does not exist")
        acc = self.doc.accessors[index]
        if acc.componentType not in _COMPONENT_DTYPES or acc.type not in _TYPE_SIZES:
            raise RigFileError(self.path, f"accessor {index} has an unsupported type "
                                          f"({acc.componentType}, {acc.type})")
        dtype = np.dtype(_COMPONENT_DTYPES[acc.componentType]).newbyteorder("<")
        width = _TYPE_SIZES[acc.type]
        count = int(acc.count or 0)
        if acc.bufferView is not None:
            values = np.array(self.view_array(acc.bufferView, acc.byteOffset or 0, dtype, count, width))
        else:
            values = np.zeros((count, width), dtype=dtype)
        if acc.sparse is not None and acc.sparse.count:
            sp = acc.sparse
            idx_dtype = np.dtype(_COMPONENT_DTYPES.get(sp.indices.componentType, np.uint32)).newbyteorder("<")
            rows = self.view_array(sp.indices.bufferView, sp.indices.byteOffset or 0, idx_dtype, sp.count, 1)[:, 0]
            if rows.size and int(rows.max()) >= count:
                raise RigFileError(self.path, f"accessor {index}: a sparse index is out of range")
            vals = self.view_array(sp.values.bufferView, sp.values.byteOffset or 0, dtype, sp.count, width)
            values[rows.astype(np.int64)] = vals
        if dtype.kind == "f":
            return values.astype(np.float64)
        if acc.normalized:
            info = np.iinfo(values.dtype)
            scaled = values.astype(np.float64) / info.max
            return np.maximum(scaled, -1.0) if dtype.kind == "i" else scaled
        return values


def _pick_mesh(path: Path, doc, mesh: Union[None, int, str]) -> int:
    if not doc.meshes:
        raise RigFileError(path, "the glTF file has no meshes")
    if isinstance(mesh, str):
        for i, m in enumerate(doc.meshes):
            if m.name == mesh:
                return i
        raise RigFileError(path, f"no mesh called {mesh!r}")
    if isinstance(mesh, int):
        if not 0 <= mesh < len(doc.meshes):
            raise RigFileError(path, f"no mesh {mesh} (the file has {len(doc.meshes)})")
        return mesh
    with_targets = [i for i, m in enumerate(doc.meshes) if any(p.targets for p in m.primitives)]
    return with_targets[0] if with_targets else 0


def read_gltf(path: PathLike, mesh: Union[None, int, str] = None) -> BlendshapeSet:
    """Read a rig from a ``.gltf``/``.glb`` file: the first mesh with morph targets (or
    ``mesh``, an index or name). Target positions are neutral + delta in float64. Names come
    from ``mesh.extras.targetNames`` (else ``target_<i>``). RigFileError names the file and the
    problem for anything that cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    doc = _load_document(path)
    try:
        return _read_document(path, doc, mesh)
    except (TypeError, AttributeError, KeyError, IndexError, OverflowError) as err:
        # The JSON parsed but its structure is not glTF's (pygltflib checks no types): the
        # targeted checks above name the common cases; this names the rest.
        raise RigFileError(path, f"malformed glTF structure ({type(err).__name__}: {err})") from None


def _read_document(path: Path, doc, mesh: Union[None, int, str]) -> BlendshapeSet:
    required = [e for e in (doc.extensionsRequired or []) if e not in SUPPORTED_EXTENSIONS]
    if required:
        raise RigFileError(path, f"needs glTF extension(s) {', '.join(required)}, which blendcore cannot read "
                                 "(export without compression or quantization)")
    reader = _Reader(path, doc)
    m = doc.meshes[_pick_mesh(path, doc, mesh)]
    prims = [p for p in m.primitives if p.mode in (None, 4)]
    if not prims:
        raise RigFileError(path, "the mesh has no triangle primitives")
    target_count = len(prims[0].targets or [])
    if any(len(p.targets or []) != target_count for p in prims):
        raise RigFileError(path, "the mesh's primitives have different numbers of morph targets")
    shared = len({p.attributes.POSITION for p in prims}) == 1
    vertex_blocks, target_blocks, tri_blocks = [], [], []
    offset = 0
    for p_index, prim in enumerate(prims):
        if p_index == 0 or not shared:
            if prim.attributes.POSITION is None:
                raise RigFileError(path, "a primitive has no POSITION attribute")
            positions = reader.accessor(prim.attributes.POSITION)
            if positions.shape[1] != 3 or positions.dtype.kind != "f":
                raise RigFileError(path, "POSITION must be VEC3 floats")
            deltas = []
            for t_index, target in enumerate(prim.targets or []):
                # pygltflib leaves morph targets as plain dicts when it parses JSON.
                t_acc = target.get("POSITION") if isinstance(target, dict) else getattr(target, "POSITION", None)
                if t_acc is None:
                    deltas.append(np.zeros_like(positions))
                    continue
                delta = reader.accessor(t_acc)
                if delta.shape != positions.shape or delta.dtype.kind != "f":
                    raise RigFileError(path, f"morph target {t_index} has {delta.shape[0]} POSITION entries, "
                                             f"the primitive has {positions.shape[0]} vertices")
                deltas.append(delta)
            vertex_blocks.append(positions)
            target_blocks.append(np.stack(deltas) if deltas else np.zeros((0,) + positions.shape))
            if p_index > 0:
                offset += len(vertex_blocks[-2])
        if prim.indices is not None:
            tri = reader.accessor(prim.indices).astype(np.int64).reshape(-1)
        else:
            tri = np.arange(len(vertex_blocks[-1]), dtype=np.int64)
        if tri.size % 3:
            raise RigFileError(path, f"a primitive has {tri.size} indices, not a multiple of 3")
        if tri.size and (tri.min() < 0 or tri.max() >= len(vertex_blocks[-1])):
            raise RigFileError(path, "a triangle index is out of range")
        tri_blocks.append(tri.reshape(-1, 3) + offset)
    neutral = np.concatenate(vertex_blocks)
    all_deltas = np.concatenate(target_blocks, axis=1)
    triangles = np.concatenate(tri_blocks)
    names = list((m.extras or {}).get("targetNames") or [])
    if len(names) != target_count:
        names = [f"target_{i}" for i in range(target_count)]
    counts = None
    if len(prims) == 1:
        runs = (prims[0].extras or {}).get(POLYGON_SIZES_KEY)
        if runs:
            candidate = _from_run_lengths(runs)
            if int((candidate - 2).sum()) == len(triangles):
                counts = candidate
    if counts is not None:
        indices = polygons_from_fan(triangles, counts)
    else:
        counts, indices = np.full(len(triangles), 3, np.int32), triangles.reshape(-1)
    try:
        return BlendshapeSet(neutral, counts, indices, names, neutral[None] + all_deltas)
    except ValueError as err:
        raise RigFileError(path, str(err)) from None
