"""glTF 2.0 rigs (``.gltf`` with an embedded buffer, ``.glb``): one mesh, one primitive per
material, sharing one vertex set, with one morph target per blendshape.

**Writing.** glTF is in metres: coordinates are scaled by the rig's ``meters_per_unit``
(centimetres when unknown) and the unit is recorded in ``mesh.extras.blendcoreMetersPerUnit``.
glTF has one UV and one normal per vertex, so a vertex is split wherever its polygons give it
different UVs or normals (UV seams, hard edges); the split vertices are sorted by original
vertex (a rig without seams keeps its vertex order), and the original vertex of each one is an
unsigned-int accessor named in ``mesh.extras.blendcoreVertexIds``. Written: POSITION (float32,
``min``/``max``), NORMAL (the rig's normals, else smooth area-weighted ones), TEXCOORD_0 (glTF's
top-left origin: ``(u, 1 - v)``), one POSITION morph target of float32 deltas per shape (sparse
when it moves few vertices, ``sparse="auto"``), names in ``mesh.extras.targetNames``, weights 0.
Polygons are fan-triangulated; each primitive keeps its polygon sizes as run lengths in
``primitive.extras.blendcorePolygonSizes`` and, when the material grouping changed the polygon
order, the original polygon numbers as an accessor named in ``primitive.extras.blendcorePolygons``.
Materials become glTF materials (base colour, metallic 0) with their base-colour texture embedded
(PNG or JPEG); a texture that is missing or of another type is left out with a
:class:`~blendcore.rig.RigFormatWarning`.

**Reading** takes the mesh with morph targets (or the only mesh, or ``mesh=``), applies the
world transform of the first scene node that instances it (positions, deltas and normals;
mirrored transforms reverse the winding; a skinned node's transform is ignored, as the spec
says, and the skin with a warning), joins its triangle primitives (strips and fans converted,
points and lines left out with a warning) into one surface and welds what glTF splits: by the
recorded original vertex ids when blendcore wrote the file (``asset.generator``) and they fit, otherwise vertices at the same
position (within ``weld_tolerance`` of the bounding-box diagonal) with the same morph deltas and
either the same normal or a cut between them are merged (``weld="position"`` merges every
vertex at one place, ``weld="none"`` keeps glTF's vertices; see :func:`weld_by_position`). UVs and normals come back per corner, materials per polygon. The rig comes back in
metres (``meters_per_unit=1``), or in the unit blendcore recorded. Buffer and image URIs must
stay inside the file's folder (no absolute paths, no ``..`` out of it, no other schemes than
``data:``) unless ``allow_outside_files=True``.
"""

from __future__ import annotations

import base64
import json
import re
import struct
import urllib.parse
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Optional, TYPE_CHECKING, Tuple, Union

import numpy as np

from .._atomic import write_bytes_atomic
from ..rig import BlendshapeSet, Material, RigFileError, RigFormatWarning, fan_triangles, polygons_from_fan

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation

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


VERTEX_IDS_KEY = "blendcoreVertexIds"
POLYGONS_KEY = "blendcorePolygons"
UNITS_KEY = "blendcoreMetersPerUnit"
_IMAGE_TYPES = ("image/png", "image/jpeg")


@dataclass
class SplitVertices:
    """glTF's vertices for a rig: ``original`` (s,) the rig vertex of each split vertex (sorted),
    ``corners`` (sum(face_counts),) the split vertex of each polygon corner, ``uvs`` (s, 2) or
    None, ``normals`` (s, 3) unit length."""

    original: np.ndarray
    corners: np.ndarray
    uvs: Optional[np.ndarray]
    normals: np.ndarray


def split_vertices(rig: BlendshapeSet) -> SplitVertices:
    """Split the rig's vertices where polygons give a vertex different UVs or normals, as glTF
    needs: one split vertex per distinct (vertex, UV row, normal row) of the corners, plus one
    for every vertex no polygon uses (so every rig vertex has at least one)."""
    n = rig.vertex_count
    corners = rig.face_indices.astype(np.int64)
    uv_rows = rig.uv_indices.astype(np.int64) if rig.uvs is not None else np.zeros_like(corners)
    normal_rows = rig.normal_indices.astype(np.int64) if rig.normals is not None else np.zeros_like(corners)
    unused = np.setdiff1d(np.arange(n), corners)
    keys = np.concatenate([np.stack([corners, uv_rows, normal_rows], 1),
                           np.stack([unused, np.zeros_like(unused), np.zeros_like(unused)], 1)])
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    original = unique[:, 0]
    uvs = rig.uvs[unique[:, 1]] if rig.uvs is not None else None
    if rig.normals is not None:
        normals = rig.normals[unique[:, 2]]
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        normals = np.where(length > 0, normals / np.where(length > 0, length, 1), [[0.0, 1.0, 0.0]])
    else:
        normals = vertex_normals(rig.neutral, rig.triangles).astype(np.float64)[original]
    return SplitVertices(original, inverse[:corners.size], uvs, normals.astype(np.float32))


def _primitive_groups(rig: BlendshapeSet) -> List[Tuple[Optional[int], np.ndarray]]:
    """(material index or None, polygon numbers) of every primitive, in order of material."""
    if rig.face_materials is None or not rig.materials:
        return [(None, np.arange(rig.polygon_count))]
    groups = []
    for material in np.unique(rig.face_materials):
        groups.append((None if material < 0 else int(material), np.flatnonzero(rig.face_materials == material)))
    return groups


class DocumentBuilder:
    """The accessors, buffer views, materials and meshes of a glTF document being written, with
    its one binary buffer: :meth:`add_mesh` appends a rig as a mesh (see the module docstring
    for the layout), :meth:`document` makes the pygltflib ``GLTF2`` with one node per mesh.
    ``source`` names the output in warnings."""

    def __init__(self, source: Optional[Path] = None) -> None:
        self.g = _pygltflib()
        self.where = str(source) if source is not None else "glTF"
        self.blob = bytearray()
        self.views: List[Any] = []
        self.accessors: List[Any] = []
        self.materials: List[Any] = []
        self.textures: List[Any] = []
        self.images: List[Any] = []
        self.samplers: List[Any] = []
        self.meshes: List[Any] = []
        self.nodes: List[Any] = []

    def add_view(self, data: np.ndarray, target: Optional[int]) -> int:
        """Append ``data``'s bytes to the buffer (4-byte aligned) as a buffer view; its index."""
        raw = np.ascontiguousarray(data).tobytes()
        self.views.append(self.g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(raw), target=target))
        self.blob.extend(raw)
        self.blob.extend(b"\0" * (-len(self.blob) % 4))
        return len(self.views) - 1

    def add_accessor(self, data: np.ndarray, kind: str, target: Optional[int], bounds: bool = True,
                     **extra: Any) -> int:
        """Append ``data`` (float32 or uint32 rows) as an accessor of type ``kind`` over a new
        view, with ``min``/``max`` when ``bounds``; its index."""
        flat = np.ascontiguousarray(data)
        component = UNSIGNED_INT if flat.dtype == np.uint32 else FLOAT
        rows = flat.reshape(len(flat), -1)
        lo = hi = None
        if bounds:
            cast = int if component == UNSIGNED_INT else float
            lo, hi = [cast(x) for x in rows.min(axis=0)], [cast(x) for x in rows.max(axis=0)]
        self.accessors.append(self.g.Accessor(bufferView=self.add_view(flat, target), componentType=component,
                                              count=len(flat), type=kind, min=lo, max=hi, **extra))
        return len(self.accessors) - 1

    def add_mesh(self, rig: BlendshapeSet, name: str = "blendshapes", sparse: Union[bool, str] = "auto",
                 normals: bool = True) -> int:
        """Append ``rig`` as a mesh called ``name`` and a node of that name showing it; returns
        the node's index. ``sparse`` and ``normals`` as in :func:`gltf_document`."""
        g = self.g
        if sparse not in (True, False, "auto"):
            raise ValueError(f"sparse must be True, False or 'auto', got {sparse!r}")
        add_view, add_accessor, accessors = self.add_view, self.add_accessor, self.accessors
        scale = rig.unit_or_default
        split = split_vertices(rig)
        s = len(split.original)
        neutral_m = (rig.neutral * scale).astype(np.float32)
        # Deltas against the float32 neutral in metres, so neutral + delta gives back each target
        # to float32 precision.
        targets_m = (rig.targets * scale).astype(np.float32).astype(np.float64)
        deltas32 = (targets_m - neutral_m.astype(np.float64)[None]).astype(np.float32)[:, split.original]
        positions = neutral_m[split.original]

        attributes: Dict[str, int] = {"POSITION": add_accessor(positions, "VEC3", ARRAY_BUFFER)}
        if normals:
            attributes["NORMAL"] = add_accessor(split.normals, "VEC3", ARRAY_BUFFER)
        if split.uvs is not None:
            gl_uv = np.column_stack([split.uvs[:, 0], 1.0 - split.uvs[:, 1]]).astype(np.float32)
            attributes["TEXCOORD_0"] = add_accessor(gl_uv, "VEC2", ARRAY_BUFFER)

        targets = []
        for name_k, delta in zip(rig.names, deltas32):
            moved = np.flatnonzero(np.any(delta != 0, axis=1))
            # Sparse costs 16 bytes per moved vertex (index + value) against 12 per vertex dense.
            use_sparse = moved.size > 0 and (sparse is True or (sparse == "auto" and moved.size < 0.75 * s))
            lo, hi = [float(x) for x in delta.min(axis=0)], [float(x) for x in delta.max(axis=0)]
            if moved.size == 0:
                # No bufferView and no sparse: an accessor of zeros (allowed by the spec).
                accessors.append(g.Accessor(componentType=FLOAT, count=s, type="VEC3", min=[0.0] * 3, max=[0.0] * 3,
                                            name=name_k, byteOffset=None))
            elif use_sparse:
                idx_view = add_view(moved.astype(np.uint32), None)  # sparse views have no target
                val_view = add_view(delta[moved], None)
                # byteOffset must not be present without a bufferView (glTF 2.0 accessor rules).
                accessors.append(g.Accessor(
                    componentType=FLOAT, count=s, type="VEC3", min=lo, max=hi, name=name_k, byteOffset=None,
                    sparse=g.Sparse(count=int(moved.size),
                                    indices=g.AccessorSparseIndices(bufferView=idx_view, componentType=UNSIGNED_INT),
                                    values=g.AccessorSparseValues(bufferView=val_view))))
            else:
                view = add_view(delta, ARRAY_BUFFER)
                accessors.append(g.Accessor(bufferView=view, componentType=FLOAT, count=s, type="VEC3", min=lo,
                                            max=hi, name=name_k))
            targets.append(g.Attributes(POSITION=len(accessors) - 1))

        first_material = len(self.materials)
        for material in rig.materials:
            pbr = g.PbrMetallicRoughness(baseColorFactor=list(material.base_color or (1.0, 1.0, 1.0, 1.0)),
                                         metallicFactor=0.0, roughnessFactor=0.5)
            if material.has_texture:
                image = material.texture_bytes()
                if image is None or image[1] not in _IMAGE_TYPES:
                    what = material.texture_path or "embedded image"
                    why = "is missing" if image is None else f"is {image[1]}, not PNG or JPEG"
                    warnings.warn(f"{self.where}: the texture of material {material.name!r} ({what}) {why}; it is "
                                  "left out", RigFormatWarning, stacklevel=5)
                else:
                    if not self.samplers:
                        self.samplers.append(g.Sampler())
                    self.images.append(g.Image(bufferView=add_view(np.frombuffer(image[0], np.uint8), None),
                                               mimeType=image[1], name=material.name))
                    self.textures.append(g.Texture(source=len(self.images) - 1, sampler=0))
                    pbr.baseColorTexture = g.TextureInfo(index=len(self.textures) - 1)
            self.materials.append(g.Material(name=material.name, pbrMetallicRoughness=pbr, doubleSided=False))

        primitives = []
        order = []
        for material, polygons in _primitive_groups(rig):
            counts = rig.face_counts[polygons]
            corner_mask = np.repeat(np.isin(np.arange(rig.polygon_count), polygons), rig.face_counts)
            triangles = fan_triangles(counts, split.corners[corner_mask]).astype(np.uint32)
            extras: Dict[str, Any] = {POLYGON_SIZES_KEY: _run_lengths(counts)}
            order.append(polygons)
            primitives.append([triangles, None if material is None else first_material + material, extras, polygons])
        reordered = not np.array_equal(np.concatenate(order), np.arange(rig.polygon_count))
        prims = []
        for triangles, material, extras, polygons in primitives:
            indices = add_accessor(triangles.reshape(-1), "SCALAR", ELEMENT_ARRAY_BUFFER)
            if reordered:
                extras[POLYGONS_KEY] = add_accessor(polygons.astype(np.uint32), "SCALAR", None, bounds=False)
            prims.append(g.Primitive(attributes=g.Attributes(**attributes), indices=indices, mode=4, targets=targets,
                                     material=material, extras=extras))
        mesh_extras: Dict[str, Any] = {"targetNames": list(rig.names)} if rig.names else {}
        mesh_extras[UNITS_KEY] = scale
        mesh_extras[VERTEX_IDS_KEY] = add_accessor(split.original.astype(np.uint32), "SCALAR", None, bounds=False)
        self.meshes.append(g.Mesh(name=name, primitives=prims, weights=[0.0] * len(rig.names), extras=mesh_extras))
        self.nodes.append(g.Node(mesh=len(self.meshes) - 1, name=name))
        return len(self.nodes) - 1

    def document(self):
        """The pygltflib ``GLTF2`` (one scene of every node, in order) and the buffer's bytes."""
        g = self.g
        from .. import __version__
        doc = g.GLTF2(asset=g.Asset(generator=f"blendcore {__version__}", version="2.0"),
                      scene=0, scenes=[g.Scene(nodes=list(range(len(self.nodes))))], nodes=self.nodes,
                      meshes=self.meshes, accessors=self.accessors, bufferViews=self.views,
                      buffers=[g.Buffer(byteLength=len(self.blob))], materials=self.materials,
                      textures=self.textures, images=self.images, samplers=self.samplers)
        return doc, bytes(self.blob)


def gltf_document(rig: BlendshapeSet, sparse: Union[bool, str] = "auto", name: str = "blendshapes",
                  normals: bool = True, source: Optional[Path] = None):
    """The pygltflib ``GLTF2`` document and its binary buffer (bytes) for ``rig`` (see the module
    docstring for the layout).

    ``sparse``: ``False`` writes every target densely, ``True`` writes every target that
    moves at least one vertex as a sparse accessor, ``"auto"`` only those for which the sparse
    form is smaller (fewer than 3/4 of the split vertices move). ``normals`` writes NORMAL
    (without them glTF viewers must shade flat); targets carry no normal deltas. ``source``
    names the output in warnings."""
    builder = DocumentBuilder(source)
    builder.add_mesh(rig, name=name, sparse=sparse, normals=normals)
    return builder.document()


def document_bytes(doc, blob: bytes, binary: bool) -> bytes:
    """The bytes of a ``.glb`` (``binary=True``) or ``.gltf`` (the buffer embedded as a base64
    data URI, so the file is self-contained) of the document ``doc`` with buffer ``blob``."""
    if binary:
        doc.set_binary_blob(blob)
        return b"".join(doc.save_to_bytes())
    doc.buffers[0].uri = "data:application/octet-stream;base64," + base64.b64encode(blob).decode("ascii")
    return doc.gltf_to_json().encode("utf-8")


def gltf_bytes(rig: BlendshapeSet, binary: bool, sparse: Union[bool, str] = "auto",
               source: Optional[Path] = None, animation: Optional["ShapeAnimation"] = None) -> bytes:
    """The bytes of a ``.glb`` (``binary=True``) or ``.gltf`` (buffer embedded as a base64 data
    URI, so the rig is one self-contained file) holding ``rig`` and, given a
    :class:`~blendcore.animation.ShapeAnimation`, its weights animation
    (:mod:`blendcore.formats.gltf_animation`)."""
    doc, blob = gltf_document(rig, sparse=sparse, source=source)
    if animation is not None:
        from .gltf_animation import add_weights_animation
        blob = bytearray(blob)
        add_weights_animation(doc, blob, rig.names, animation)
        blob = bytes(blob)
    return document_bytes(doc, blob, binary)


def write_gltf(path: PathLike, rig: BlendshapeSet, sparse: Union[bool, str] = "auto",
               animation: Optional["ShapeAnimation"] = None) -> None:
    """Write ``rig`` to ``path`` (``.glb`` binary or ``.gltf`` JSON, by extension) atomically,
    with the weights animation ``animation`` (a ShapeAnimation) when given."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gltf", ".glb"):
        raise RigFileError(path, f"not a glTF file name (extension {suffix or 'none'}; use .gltf or .glb)")
    write_bytes_atomic(path, gltf_bytes(rig, binary=suffix == ".glb", sparse=sparse, source=path,
                                        animation=animation))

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


def resolve_uri(path: Path, uri: str, what: str, allow_outside_files: bool = False) -> Path:
    """The file a relative glTF URI names, relative to the folder of ``path``. Refused with a
    RigFileError naming ``what``: a URI with a scheme (``file:``, ``http:`` …), an absolute
    path, or one that leads out of the file's folder (``../``, or a link pointing outside),
    unless ``allow_outside_files``."""
    relative = urllib.parse.unquote(uri)
    parsed = urllib.parse.urlparse(uri)
    if not allow_outside_files:
        if parsed.scheme and len(parsed.scheme) > 1:  # one letter: a Windows drive, caught below
            raise RigFileError(path, f"{what} has the URI {uri!r} with scheme {parsed.scheme!r}; only files beside "
                                     "the glTF file are read (allow_outside_files=True to allow it)")
        if Path(relative).is_absolute() or re.match(r"^[A-Za-z]:[\\/]", relative) or relative.startswith("\\"):
            raise RigFileError(path, f"{what} has the absolute URI {uri!r}; only files beside the glTF file are "
                                     "read (allow_outside_files=True to allow it)")
    external = path.parent / relative
    if not allow_outside_files:
        folder = path.parent.resolve()
        resolved = external.resolve()
        if folder != resolved and folder not in resolved.parents:
            raise RigFileError(path, f"{what} has the URI {uri!r}, which leads out of the file's folder {folder}; "
                                     "refused (allow_outside_files=True to allow it)")
    return external


def _buffer_bytes(path: Path, doc, index: int, allow_outside_files: bool = False) -> bytes:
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
        external = resolve_uri(path, buffer.uri, f"buffer {index}", allow_outside_files)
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
    def __init__(self, path: Path, doc, allow_outside_files: bool = False) -> None:
        self.path, self.doc = path, doc
        self.allow_outside_files = allow_outside_files
        self.buffers: Dict[int, bytes] = {}

    def buffer(self, index: int) -> bytes:
        index = _integer(self.path, index, "bufferView.buffer")
        if index not in self.buffers:
            if not 0 <= index < len(self.doc.buffers):
                raise RigFileError(self.path, f"buffer {index} does not exist")
            self.buffers[index] = _buffer_bytes(self.path, self.doc, index, self.allow_outside_files)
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
    with_targets = [i for i, m in enumerate(doc.meshes) if any(p.targets for p in (m.primitives or []))]
    if len(with_targets) == 1:
        return with_targets[0]
    candidates = with_targets or list(range(len(doc.meshes)))
    if len(candidates) > 1:
        names = ", ".join(repr(doc.meshes[i].name or f"mesh {i}") for i in candidates[:6])
        what = "meshes with morph targets" if with_targets else "meshes and none has morph targets"
        raise RigFileError(path, f"the file has {len(candidates)} {what} ({names}); blendcore reads one rig: "
                                 "join them into one mesh in the DCC, or pass mesh=NAME or index to read_gltf")
    return candidates[0]


def _node_matrix(node) -> np.ndarray:
    """The node's local 4x4 matrix (glTF stores ``matrix`` column-major, or T * R * S)."""
    if node.matrix is not None and len(node.matrix) == 16:
        return np.array(node.matrix, dtype=np.float64).reshape(4, 4).T
    m = np.eye(4)
    if node.scale is not None:
        m = np.diag(list(np.asarray(node.scale, np.float64)) + [1.0]) @ m
    if node.rotation is not None:
        x, y, z, w = np.asarray(node.rotation, np.float64)
        r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        rot = np.eye(4)
        rot[:3, :3] = r
        m = rot @ m
    if node.translation is not None:
        t = np.eye(4)
        t[:3, 3] = np.asarray(node.translation, np.float64)
        m = t @ m
    return m


def _mesh_instances(path: Path, doc, mesh_index: int) -> List[Tuple[int, np.ndarray]]:
    """(node index, world matrix) of every node of the default scene (else of every root node)
    that instances the mesh, in depth-first order."""
    return [(node, world) for node, mesh, world in scene_instances(path, doc) if mesh == mesh_index]


def scene_instances(path: Path, doc) -> List[Tuple[int, Any, np.ndarray]]:
    """(node index, its ``mesh`` field, world matrix) of every node of the default scene (else
    of every root node) that has a mesh, in depth-first order."""
    nodes = doc.nodes or []
    if doc.scenes:
        scene = doc.scenes[doc.scene if isinstance(doc.scene, int) and 0 <= doc.scene < len(doc.scenes) else 0]
        roots = list(scene.nodes or [])
    else:
        children = {c for n in nodes for c in (n.children or [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    found: List[Tuple[int, Any, np.ndarray]] = []
    stack = [(r, np.eye(4), 0) for r in reversed(roots)]
    while stack:
        index, parent, depth = stack.pop()
        if not (isinstance(index, int) and 0 <= index < len(nodes)) or depth > len(nodes):
            raise RigFileError(path, f"the node hierarchy is broken (node {index!r})")
        node = nodes[index]
        world = parent @ _node_matrix(node)
        if not np.isfinite(world).all():
            raise RigFileError(path, f"node {index} has a non-finite transform")
        if node.mesh is not None:
            found.append((index, node.mesh, world))
        stack.extend((c, world, depth + 1) for c in reversed(node.children or []))
    return found


def _triangle_indices(path: Path, reader: "_Reader", prim, vertex_count: int, p_index: int) -> np.ndarray:
    if prim.indices is not None:
        flat = reader.accessor(prim.indices).astype(np.int64).reshape(-1)
    else:
        flat = np.arange(vertex_count, dtype=np.int64)
    mode = 4 if prim.mode is None else prim.mode
    if mode == 4:
        if flat.size % 3:
            raise RigFileError(path, f"primitive {p_index} has {flat.size} indices, not a multiple of 3")
        tri = flat.reshape(-1, 3)
    elif mode == 5:  # strip: (i, i+1, i+2), every other one flipped to keep the winding
        k = np.arange(max(flat.size - 2, 0))
        tri = np.stack([flat[k], flat[k + 1 + (k % 2)], flat[k + 2 - (k % 2)]], axis=1)
    else:  # 6, fan
        k = np.arange(1, max(flat.size - 1, 1))
        tri = np.stack([np.full(k.size, flat[0] if flat.size else 0), flat[k], flat[k + 1]], axis=1)
    if tri.size and (tri.min() < 0 or tri.max() >= vertex_count):
        raise RigFileError(path, f"primitive {p_index}: a triangle index is out of range")
    return tri


def _attribute(prim, name: str) -> Optional[int]:
    attributes = prim.attributes
    return attributes.get(name) if isinstance(attributes, dict) else getattr(attributes, name, None)


def _target_position(target) -> Optional[int]:
    # pygltflib leaves morph targets as plain dicts when it parses JSON.
    return target.get("POSITION") if isinstance(target, dict) else getattr(target, "POSITION", None)


def _components(n: int, pairs: np.ndarray) -> np.ndarray:
    """Labels 0..c-1 of the groups joined by ``pairs``, numbered by first member."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
        coo_matrix((n, n))
    count, labels = connected_components(graph, directed=False)
    first = np.full(count, n, dtype=np.int64)
    np.minimum.at(first, labels, np.arange(n))
    rank = np.empty(count, dtype=np.int64)
    rank[np.argsort(first, kind="stable")] = np.arange(count)
    return rank[labels]


#: Split copies of one vertex carry the same normal (bit for bit, as exporters copy it) at a
#: UV seam or material border of a smooth surface; this tolerance only absorbs the rounding of
#: a node rotation.
NORMAL_WELD_TOLERANCE = 1e-6


def _cut_joins(place: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Pairs of vertices that face each other across a cut: two open edges (each used by one
    triangle) at the same places, running in opposite directions, as the two sides of a UV
    seam or a material border do (one surface, one orientation). Stacked copies of a surface
    (same direction) and places where three or more open edges meet are not joined."""
    tri = np.asarray(triangles, np.int64)
    directed = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    open_edges = directed[counts[inverse.reshape(-1)] == 1]
    ends = place[open_edges]
    forward = ends[:, 0] < ends[:, 1]
    usable = ends[:, 0] != ends[:, 1]
    open_edges, ends, forward = open_edges[usable], ends[usable], forward[usable]
    key = np.sort(ends, axis=1)
    order = np.lexsort((forward, key[:, 1], key[:, 0]))
    key, open_edges, forward = key[order], open_edges[order], forward[order]
    # Groups of exactly two edges with one key: a backward then a forward one.
    new_group = np.concatenate([[True], np.any(key[1:] != key[:-1], axis=1)])
    starts = np.flatnonzero(new_group)
    sizes = np.diff(np.concatenate([starts, [len(key)]]))
    pair_start = starts[sizes == 2]
    pair_start = pair_start[~forward[pair_start] & forward[pair_start + 1]]
    backward, forward_edge = open_edges[pair_start], open_edges[pair_start + 1]
    # forward x->y (places p<q), backward u->w (places q->p): x~w and y~u.
    return np.concatenate([np.stack([forward_edge[:, 0], backward[:, 1]], 1),
                           np.stack([forward_edge[:, 1], backward[:, 0]], 1)])


def weld_by_position(positions: np.ndarray, deltas: np.ndarray, normals: Optional[np.ndarray],
                     triangles: np.ndarray, tolerance: float, use_open_edges: bool = True) -> np.ndarray:
    """The welded vertex of each split vertex, for files that do not record it.

    Candidates are vertices within ``tolerance`` × the bounding-box diagonal of each other
    whose morph deltas also agree within that distance. A mesh can have distinct vertices at
    one place (eyelashes and stacked eye layers: the ICT head has 859 such pairs), so a
    candidate pair is merged only when its normals are the same (within
    :data:`NORMAL_WELD_TOLERANCE`: the copies an exporter makes at a UV seam or a material
    border of a smooth surface), or when the two vertices face each other across a cut
    (:func:`_cut_joins`: open edges on top of each other, running in opposite directions),
    which is how a UV seam, a material border or a hard edge looks once split, whatever the
    normals (a DCC that re-encodes normals, as Blender does, changes them by up to 1e-2).
    ``use_open_edges=False`` merges every candidate pair. Welded vertices are numbered in
    order of their first split vertex."""
    from scipy.spatial import cKDTree

    n = len(positions)
    diagonal = float(np.linalg.norm(positions.max(axis=0) - positions.min(axis=0))) if n else 0.0
    radius = tolerance * diagonal
    pairs = cKDTree(positions).query_pairs(r=radius, output_type="ndarray") if n > 1 else np.zeros((0, 2), int)
    if len(pairs) and len(deltas):
        gap = np.abs(deltas[:, pairs[:, 0]] - deltas[:, pairs[:, 1]]).max(axis=(0, 2))
        pairs = pairs[gap <= radius]
    if not len(pairs):
        return np.arange(n)
    if not use_open_edges:
        return _components(n, pairs)  # vertices at one place (with one delta)
    if normals is not None:
        turn = np.linalg.norm(normals[pairs[:, 0]] - normals[pairs[:, 1]], axis=1)
        same, rest = pairs[turn <= NORMAL_WELD_TOLERANCE], pairs[turn > NORMAL_WELD_TOLERANCE]
    else:
        same, rest = pairs[:0], pairs
    if len(rest):
        joined = _components(n, _cut_joins(_components(n, pairs), triangles))
        rest = rest[joined[rest[:, 0]] == joined[rest[:, 1]]]
    return _components(n, np.concatenate([same, rest]))


def _written_by_blendcore(doc) -> bool:
    generator = doc.asset.generator if doc.asset is not None else None
    return isinstance(generator, str) and generator.startswith("blendcore")


def _recorded_ids(path: Path, reader: "_Reader", m, count: int, positions: np.ndarray,
                  deltas: np.ndarray) -> Optional[np.ndarray]:
    """The original vertex ids blendcore recorded, when they are there and fit this data (the
    same count, every id used, copies of one vertex at one place with one delta); else None,
    with a warning when the record is there but does not fit (edited by another tool)."""
    index = (m.extras or {}).get(VERTEX_IDS_KEY) if isinstance(m.extras, dict) else None
    if index is None or not _written_by_blendcore(reader.doc):
        # Another tool (Blender keeps a mesh's extras on export) wrote these vertices: its
        # accessor numbers are not blendcore's any more.
        return None
    problem = None
    try:
        acc = reader.doc.accessors[index] if isinstance(index, int) and 0 <= index < len(reader.doc.accessors) else None
        if acc is None or acc.type != "SCALAR" or acc.componentType != UNSIGNED_INT or acc.count != count:
            problem = "it is not an unsigned-int accessor with one entry per vertex"
        else:
            ids = reader.accessor(index).reshape(-1).astype(np.int64)
            n = int(ids.max()) + 1 if ids.size else 0
            if np.unique(ids).size != n:
                problem = "it skips vertex numbers"
            else:
                first = np.full(n, -1, np.int64)
                first[ids[::-1]] = np.arange(count)[::-1]
                scale = max(float(np.abs(positions).max()) if positions.size else 0.0, 1e-30)
                if (np.abs(positions - positions[first[ids]]).max(initial=0) > 1e-6 * scale
                        or (deltas.size and np.abs(deltas - deltas[:, first[ids]]).max() > 1e-6 * scale)):
                    problem = "copies of one vertex are at different places"
                else:
                    return ids
    except RigFileError as err:
        problem = err.problem
    warnings.warn(f"{path}: mesh.extras.{VERTEX_IDS_KEY} does not fit the mesh ({problem}); vertices are welded "
                  "by position instead", RigFormatWarning, stacklevel=5)
    return None


def _materials(path: Path, reader: "_Reader", allow_outside_files: bool) -> List[Material]:
    out = []
    for i, material in enumerate(reader.doc.materials or []):
        name = material.name or f"material_{i}"
        pbr = material.pbrMetallicRoughness
        color = tuple(pbr.baseColorFactor) if pbr is not None and pbr.baseColorFactor else None
        fields: Dict[str, Any] = {}
        info = pbr.baseColorTexture if pbr is not None else None
        if info is not None:
            fields = _texture(path, reader, info.index, name, allow_outside_files)
        out.append(Material(name, base_color=color, **fields))  # type: ignore[arg-type]
    return out


def _texture(path: Path, reader: "_Reader", texture_index: Any, material: str, allow_outside_files: bool) -> Dict[str, Any]:
    doc = reader.doc
    try:
        image = doc.images[doc.textures[texture_index].source]
    except (TypeError, IndexError):
        image = None
    if image is None:
        warnings.warn(f"{path}: material {material!r} names a texture that does not exist; it is left out",
                      RigFormatWarning, stacklevel=5)
        return {}
    if image.bufferView is not None:
        view = doc.bufferViews[_integer(path, image.bufferView, "image.bufferView")]
        data = reader.buffer(view.buffer)
        start = view.byteOffset or 0
        return {"texture_data": bytes(data[start:start + view.byteLength]), "texture_mime": image.mimeType}
    if image.uri and image.uri.startswith("data:"):
        head, _, payload = image.uri.partition(",")
        try:
            return {"texture_data": base64.b64decode(payload), "texture_mime": head[5:].split(";")[0] or None}
        except ValueError:
            warnings.warn(f"{path}: the texture of material {material!r} has a broken data URI; it is left out",
                          RigFormatWarning, stacklevel=5)
            return {}
    if image.uri:
        file = resolve_uri(path, image.uri, f"the texture of material {material!r}", allow_outside_files)
        if not file.is_file():
            warnings.warn(f"{path}: the texture {image.uri} of material {material!r} does not exist; it is left out",
                          RigFormatWarning, stacklevel=5)
            return {}
        return {"texture_path": file}
    return {}


WELD_MODES = ("auto", "position", "none")


def read_gltf(path: PathLike, mesh: Union[None, int, str] = None, allow_outside_files: bool = False,
              weld_tolerance: float = 1e-6, weld: str = "auto") -> BlendshapeSet:
    """Read a rig from a ``.gltf``/``.glb`` file (see the module docstring): the mesh with
    morph targets, or ``mesh`` (an index or name), as one welded surface in world space.

    Target positions are neutral + delta in float64. Names come from ``mesh.extras.targetNames``
    (else ``target_<i>``). ``allow_outside_files`` lets buffer and image URIs name files outside
    the glTF file's folder. ``weld_tolerance`` (relative to the bounding-box diagonal) welds
    split vertices of files that do not record their original vertices. ``weld``: ``"auto"``
    (the recorded ids, else position + deltas + normals: UV seams and material borders of smooth
    surfaces close, hard edges stay split), ``"position"`` (position + deltas only: hard edges
    close too, and so do distinct vertices that touch, such as an eyelash row on its eyelid),
    ``"none"`` (glTF's vertices as they are). RigFileError names the file and the problem for
    anything that cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if not (np.isfinite(weld_tolerance) and weld_tolerance >= 0):
        raise ValueError(f"weld_tolerance must be a non-negative number, got {weld_tolerance!r}")
    if weld not in WELD_MODES:
        raise ValueError(f"weld must be one of {', '.join(WELD_MODES)}, got {weld!r}")
    doc = _load_document(path)
    try:
        return _read_document(path, doc, mesh, allow_outside_files, weld_tolerance, weld)
    except (TypeError, AttributeError, KeyError, IndexError, OverflowError) as err:
        # The JSON parsed but its structure is not glTF's (pygltflib checks no types): the
        # targeted checks name the common cases; this names the rest.
        raise RigFileError(path, f"malformed glTF structure ({type(err).__name__}: {err})") from None


def _read_document(path: Path, doc, mesh: Union[None, int, str], allow_outside_files: bool,
                   weld_tolerance: float, weld: str = "auto",
                   instance: Optional[Tuple[int, np.ndarray]] = None) -> BlendshapeSet:
    """The rig of mesh ``mesh`` of ``doc`` (see :func:`read_gltf`), placed by the world matrix of
    the first node that shows it, or by ``instance`` (node index, 4x4 world matrix) when given."""
    required = [e for e in (doc.extensionsRequired or []) if e not in SUPPORTED_EXTENSIONS]
    if required:
        raise RigFileError(path, f"needs glTF extension(s) {', '.join(required)}, which blendcore cannot read "
                                 "(export without compression or quantization)")
    reader = _Reader(path, doc, allow_outside_files)
    mesh_index = _pick_mesh(path, doc, mesh)
    m = doc.meshes[mesh_index]
    all_prims = list(m.primitives or [])
    prims = [p for p in all_prims if p.mode in (None, 4, 5, 6)]
    if len(prims) < len(all_prims):
        warnings.warn(f"{path}: {len(all_prims) - len(prims)} point or line primitive(s) of the mesh are left out",
                      RigFormatWarning, stacklevel=4)
    if not prims:
        raise RigFileError(path, "the mesh has no triangle primitives")
    target_count = len(prims[0].targets or [])
    if any(len(p.targets or []) != target_count for p in prims):
        raise RigFileError(path, "the mesh's primitives have different numbers of morph targets")

    # Vertex blocks: primitives that share a POSITION accessor share their vertices.
    block_of: Dict[Any, int] = {}
    blocks: List[Dict[str, Any]] = []
    for p_index, prim in enumerate(prims):
        position = _attribute(prim, "POSITION")
        if position is None:
            raise RigFileError(path, f"primitive {p_index} has no POSITION attribute")
        if position in block_of:
            continue
        positions = reader.accessor(position)
        if positions.ndim != 2 or positions.shape[1] != 3 or positions.dtype.kind != "f":
            raise RigFileError(path, "POSITION must be VEC3 floats")
        deltas = np.zeros((target_count,) + positions.shape)
        for t_index, target in enumerate(prim.targets or []):
            t_acc = _target_position(target)
            if t_acc is None:
                continue
            delta = reader.accessor(t_acc)
            if delta.shape != positions.shape or delta.dtype.kind != "f":
                raise RigFileError(path, f"morph target {t_index} has {delta.shape[0]} POSITION entries, "
                                         f"the primitive has {positions.shape[0]} vertices")
            deltas[t_index] = delta
        block: Dict[str, Any] = {"positions": positions, "deltas": deltas, "offset": 0}
        for key, attr, width in (("normals", "NORMAL", 3), ("uvs", "TEXCOORD_0", 2)):
            index = _attribute(prim, attr)
            if index is not None:
                values = reader.accessor(index).astype(np.float64)
                if values.shape != (len(positions), width):
                    raise RigFileError(path, f"primitive {p_index}: {attr} has shape {values.shape}, expected "
                                             f"({len(positions)}, {width})")
                block[key] = values
        block_of[position] = len(blocks)
        blocks.append(block)
    offset = 0
    for block in blocks:
        block["offset"] = offset
        offset += len(block["positions"])
    positions = np.concatenate([b["positions"] for b in blocks])
    deltas = np.concatenate([b["deltas"] for b in blocks], axis=1)
    if not (np.isfinite(positions).all() and np.isfinite(deltas).all()):
        raise RigFileError(path, "POSITION or a morph target holds NaN or inf")
    attributes: Dict[str, Optional[np.ndarray]] = {}
    for key, what in (("uvs", "TEXCOORD_0"), ("normals", "NORMAL")):
        have = [key in b for b in blocks]
        if all(have):
            attributes[key] = np.concatenate([b[key] for b in blocks])
        else:
            if any(have) and key == "uvs":  # normals are recomputed by every writer: no loss
                warnings.warn(f"{path}: only some primitives have {what}; the mesh's {what} is left out",
                              RigFormatWarning, stacklevel=4)
            attributes[key] = None

    # Polygons per primitive, in split vertex numbers.
    counts_blocks, corner_blocks, material_blocks, order_blocks = [], [], [], []
    reorder = True
    for p_index, prim in enumerate(prims):
        block = blocks[block_of[_attribute(prim, "POSITION")]]
        tri = _triangle_indices(path, reader, prim, len(block["positions"]), p_index) + block["offset"]
        extras = prim.extras if isinstance(prim.extras, dict) else {}
        counts = None
        runs = extras.get(POLYGON_SIZES_KEY)
        if runs and (prim.mode in (None, 4)):
            try:
                candidate = _from_run_lengths(runs)
                if candidate.size and candidate.min() >= 3 and int((candidate - 2).sum()) == len(tri):
                    counts = candidate
            except (TypeError, ValueError):
                counts = None
        if counts is None:
            counts, corners = np.full(len(tri), 3, np.int32), tri.reshape(-1)
        else:
            corners = polygons_from_fan(tri, counts).astype(np.int64)
        counts_blocks.append(counts)
        corner_blocks.append(corners)
        material = prim.material if isinstance(prim.material, int) and 0 <= prim.material < len(doc.materials or []) \
            else -1
        material_blocks.append(np.full(counts.size, material, np.int32))
        ids_index = extras.get(POLYGONS_KEY)
        if isinstance(ids_index, int) and 0 <= ids_index < len(doc.accessors):
            order = reader.accessor(ids_index).reshape(-1).astype(np.int64)
            order_blocks.append(order if order.size == counts.size else None)
        else:
            order_blocks.append(None)
            reorder = False
    face_counts = np.concatenate(counts_blocks)
    split_corners = np.concatenate(corner_blocks)
    face_materials = np.concatenate(material_blocks)
    if reorder and all(o is not None for o in order_blocks):
        order = np.concatenate(order_blocks)
        if np.array_equal(np.sort(order), np.arange(face_counts.size)):
            by_polygon = np.split(split_corners, np.cumsum(face_counts)[:-1])
            rank = np.argsort(order, kind="stable")
            split_corners = np.concatenate([by_polygon[i] for i in rank])
            face_counts, face_materials = face_counts[rank], face_materials[rank]

    # World transform of the node that shows the mesh.
    instances = [instance] if instance is not None else _mesh_instances(path, doc, mesh_index)
    world = np.eye(4)
    if instances:
        node_index, world = instances[0]
        if len(instances) > 1:
            warnings.warn(f"{path}: the mesh is shown by {len(instances)} nodes; it is read with the transform of "
                          f"the first (node {node_index})", RigFormatWarning, stacklevel=4)
        if doc.nodes[node_index].skin is not None:
            warnings.warn(f"{path}: the mesh is skinned; it is read in its bind pose (the skin and the node "
                          "transform are ignored, as glTF specifies)", RigFormatWarning, stacklevel=4)
            world = np.eye(4)
    linear, shift = world[:3, :3], world[:3, 3]
    if not np.allclose(world, np.eye(4)):
        if abs(np.linalg.det(linear)) < 1e-300:
            raise RigFileError(path, "the mesh's node transform is singular (scale 0)")
        positions = positions @ linear.T + shift
        deltas = deltas @ linear.T
        if attributes["normals"] is not None:
            turned = attributes["normals"] @ np.linalg.inv(linear)
            length = np.linalg.norm(turned, axis=1, keepdims=True)
            attributes["normals"] = np.where(length > 0, turned / np.where(length > 0, length, 1), turned)
        if np.linalg.det(linear) < 0:  # a mirror: keep the polygons facing outwards
            split_corners = _reverse_polygons(face_counts, split_corners)

    split_triangles = fan_triangles(face_counts, split_corners)
    if weld == "none":
        ids = np.arange(len(positions))
    else:
        ids = _recorded_ids(path, reader, m, len(positions), positions, deltas) if weld == "auto" else None
        if ids is None:
            normals_for_weld = attributes["normals"] if weld == "auto" else None
            ids = weld_by_position(positions, deltas, normals_for_weld, split_triangles, weld_tolerance,
                                   use_open_edges=weld == "auto")
    n = int(ids.max()) + 1
    first = np.full(n, -1, np.int64)
    first[ids[::-1]] = np.arange(len(ids))[::-1]
    neutral = positions[first]
    targets = neutral[None] + deltas[:, first]

    extras = m.extras if isinstance(m.extras, dict) else {}
    names = list(extras.get("targetNames") or [])
    if len(names) != target_count:
        names = [f"target_{i}" for i in range(target_count)]
    meters_per_unit = 1.0
    recorded = extras.get(UNITS_KEY) if _written_by_blendcore(doc) else None
    if isinstance(recorded, (int, float)) and not isinstance(recorded, bool) and np.isfinite(recorded) and recorded > 0:
        meters_per_unit = float(recorded)
        neutral, targets = neutral / meters_per_unit, targets / meters_per_unit
    uvs = attributes["uvs"]
    if uvs is not None:
        uvs = np.column_stack([uvs[:, 0], 1.0 - uvs[:, 1]])  # glTF's top-left origin to OBJ/USD's bottom-left
    materials = _materials(path, reader, allow_outside_files)
    try:
        return BlendshapeSet(
            neutral, face_counts, ids[split_corners], names, targets,
            uvs=uvs, uv_indices=split_corners if uvs is not None else None,
            normals=attributes["normals"], normal_indices=split_corners if attributes["normals"] is not None else None,
            materials=materials, face_materials=face_materials if materials else None,
            meters_per_unit=meters_per_unit)
    except ValueError as err:
        raise RigFileError(path, str(err)) from None


def _reverse_polygons(counts: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Each polygon's corners in the other direction, keeping the first: (v0, v3, v2, v1)."""
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    k = np.arange(corners.size) - starts
    size = np.repeat(counts, counts)
    return corners[starts + np.where(k == 0, 0, size - k)]
