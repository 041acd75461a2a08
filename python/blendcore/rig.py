"""BlendshapeSet: a facial rig as arrays — one neutral mesh (its polygons kept as in the file)
and named targets stored as full vertex positions on the neutral's topology.

Conventions (as in the C++ core): vertices are float64 ``(n, 3)``, C-contiguous; targets are
float64 ``(k, n, 3)``. Polygons are kept the way USD stores them: ``face_counts`` (m,) corners
per polygon and ``face_indices`` (sum(face_counts),) 0-based vertex indices, in file order.
:meth:`BlendshapeSet.triangles` fan-triangulates them for the solver exactly as
:func:`blendcore.read_mesh` does ((v0, v1, v2), (v0, v2, v3), …).

The vertices are one welded surface (what the solver sees). What a real rig carries beside it
is indexed per polygon corner, as OBJ and USD faceVarying primvars do, so UV seams and hard
edges need no split vertices: ``uvs`` (u, 2) with ``uv_indices`` (one per corner), ``normals``
(q, 3) with ``normal_indices``, ``materials`` with ``face_materials`` (one per polygon),
``meters_per_unit`` and USD-style ``inbetweens``. Writers of formats that need split vertices
(glTF) split by these corner indices and record each split vertex's original index.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np


#: Metres per unit assumed for a rig whose file does not say (OBJ, PLY …): centimetres, the unit
#: of ICT-FaceKit and of most face scans.
DEFAULT_METERS_PER_UNIT = 0.01


class RigFormatWarning(UserWarning):
    """Something of a rig that a format cannot carry and was left out (a missing texture or
    ``.mtl``, a skin, a line primitive …); the message names the file and what was dropped."""


class RigFileError(ValueError):
    """A rig or mesh file that cannot be read or written as asked; the message names the file
    and the problem (``"path: problem"``). A ValueError, so callers catching ValueError from
    the core see it too."""

    def __init__(self, path: object, problem: str) -> None:
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")


def fan_triangles(face_counts: np.ndarray, face_indices: np.ndarray) -> np.ndarray:
    """Fan-triangulate polygons given as (counts, flat indices): polygon (v0 … v_{c-1}) becomes
    (v0, v1, v2), (v0, v2, v3), … in order. Returns int32 ``(sum(counts - 2), 3)``.
    Raises ValueError for a polygon with fewer than 3 corners."""
    counts = np.asarray(face_counts, dtype=np.int64)
    indices = np.asarray(face_indices, dtype=np.int64)
    if counts.size and counts.min() < 3:
        raise ValueError(f"face_counts: polygons need at least 3 corners, got {int(counts.min())}")
    if counts.sum() != indices.size:
        raise ValueError(f"face_indices has {indices.size} entries, face_counts adds up to {int(counts.sum())}")
    starts = np.cumsum(counts) - counts
    tris_per_face = counts - 2
    face_of_tri = np.repeat(np.arange(counts.size), tris_per_face)
    # k-th triangle of its face: corners (0, k+1, k+2) of that face.
    k = np.arange(face_of_tri.size) - np.repeat(np.cumsum(tris_per_face) - tris_per_face, tris_per_face)
    base = starts[face_of_tri]
    tri = np.stack([indices[base], indices[base + k + 1], indices[base + k + 2]], axis=1)
    return np.ascontiguousarray(tri, dtype=np.int32)


def polygons_from_fan(triangles: np.ndarray, face_counts: Union[Sequence[int], np.ndarray]) -> np.ndarray:
    """Inverse of :func:`fan_triangles`: the flat ``face_indices`` of polygons whose fan
    triangulation (in order) is ``triangles``. Raises ValueError when the triangle count does
    not match ``face_counts``."""
    tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    counts = np.asarray(face_counts, dtype=np.int64)
    if int((counts - 2).sum()) != len(tri):
        raise ValueError(f"{len(tri)} triangles do not make polygons of sizes adding up to "
                         f"{int((counts - 2).sum())} triangles")
    first_tri = np.cumsum(counts - 2) - (counts - 2)
    out = np.empty(int(counts.sum()), dtype=np.int64)
    starts = np.cumsum(counts) - counts
    out[starts] = tri[first_tri, 0]
    out[starts + 1] = tri[first_tri, 1]
    # Corner j >= 2 of a face is the third corner of its (j-2)-th triangle.
    corner = np.arange(out.size) - np.repeat(starts, counts)
    rest = corner >= 2
    face = np.repeat(np.arange(counts.size), counts)[rest]
    out[rest] = tri[first_tri[face] + corner[rest] - 2, 2]
    return out.astype(np.int32)


@dataclass(eq=False)
class Material:
    """A surface material as rig formats share it: a name, an optional base colour (linear RGBA
    in [0, 1], OBJ ``Kd`` / glTF ``baseColorFactor`` / USD ``diffuseColor``) and an optional
    base-colour texture, either a file (``texture_path``) or the image's bytes
    (``texture_data`` with ``texture_mime``, e.g. ``"image/png"``, as embedded in a GLB)."""

    name: str
    base_color: Optional[Tuple[float, float, float, float]] = None
    texture_path: Optional[Path] = None
    texture_data: Optional[bytes] = None
    texture_mime: Optional[str] = None

    def __post_init__(self) -> None:
        self.name = str(self.name)
        if self.base_color is not None:
            color = tuple(float(c) for c in self.base_color)
            if len(color) == 3:
                color = color + (1.0,)
            if len(color) != 4 or not all(np.isfinite(color)):
                raise ValueError(f"material {self.name!r}: base_color must be 3 or 4 finite numbers, got {self.base_color!r}")
            self.base_color = color  # type: ignore[assignment]
        if self.texture_path is not None:
            self.texture_path = Path(self.texture_path)

    @property
    def has_texture(self) -> bool:
        """True when the material names a texture (a file or embedded bytes)."""
        return self.texture_path is not None or self.texture_data is not None

    def texture_bytes(self) -> Optional[Tuple[bytes, str]]:
        """(image bytes, MIME type) of the texture, or None when there is none or its file is
        missing; the MIME type comes from ``texture_mime`` or the file's extension."""
        if self.texture_data is not None:
            return self.texture_data, self.texture_mime or _mime_of(self.texture_data)
        if self.texture_path is not None and self.texture_path.is_file():
            data = self.texture_path.read_bytes()
            return data, _mime_of(data)
        return None


def _mime_of(data: bytes) -> str:
    if data[:8] == b"\x89PNG\r\n\x1a\n":
        return "image/png"
    if data[:3] == b"\xff\xd8\xff":
        return "image/jpeg"
    return "application/octet-stream"


@dataclass(eq=False)
class Inbetween:
    """A USD inbetween shape of a target: at blend weight ``weight`` (strictly between 0 and
    1 for the usual case, any finite number allowed) the mesh has the full positions
    ``positions`` (n, 3); ``name`` is its USD name (``inbetweens:<name>``)."""

    name: str
    weight: float
    positions: np.ndarray

    def __post_init__(self) -> None:
        self.name = str(self.name)
        self.weight = float(self.weight)
        if not np.isfinite(self.weight):
            raise ValueError(f"inbetween {self.name!r}: weight must be finite, got {self.weight}")
        self.positions = np.ascontiguousarray(self.positions, dtype=np.float64)


@dataclass(eq=False)
class BlendshapeSet:
    """A blendshape rig: a neutral mesh and named targets on its topology.

    Attributes:
        neutral: float64 ``(n, 3)`` neutral vertices, in file order.
        face_counts: int32 ``(m,)`` corners of every polygon (3 for triangles, 4 for quads …).
        face_indices: int32 ``(sum(face_counts),)`` 0-based vertex indices of the polygons.
        names: the target names, one per target, unique.
        targets: float64 ``(k, n, 3)`` full vertex positions of every target (not deltas).
        template: optional path of an OBJ file with this topology whose UVs, normals, groups,
            materials and polygons are reused when the rig is written as OBJ (set by the OBJ
            reader to the neutral's file).
        uvs: optional float64 ``(u, 2)`` texture coordinates; ``uv_indices`` int32
            ``(sum(face_counts),)`` gives each polygon corner's row of ``uvs`` (a vertex on a
            UV seam has different rows in different polygons). Both or neither.
        normals: optional float64 ``(q, 3)`` unit normals of the neutral, with
            ``normal_indices`` per corner like ``uv_indices`` (hard edges: several rows per
            vertex). Targets carry no normals (readers recompute them).
        materials: the materials (possibly empty); ``face_materials`` int32 ``(m,)`` the
            material of each polygon (index into ``materials``, -1 for none), or None.
        meters_per_unit: the length of one coordinate unit in metres (0.01: centimetres), or
            None when the file does not say (OBJ); writers then assume centimetres
            (:data:`DEFAULT_METERS_PER_UNIT`).
        inbetweens: ``{target name: [Inbetween, …]}`` for targets with USD inbetween shapes.

    Construct with :meth:`from_polygons` or :meth:`from_triangles`, or read one with
    :func:`blendcore.read_blendshapes`. Arrays are converted and validated once here.
    """

    neutral: np.ndarray
    face_counts: np.ndarray
    face_indices: np.ndarray
    names: List[str] = field(default_factory=list)
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    template: Optional[Path] = None
    uvs: Optional[np.ndarray] = None
    uv_indices: Optional[np.ndarray] = None
    normals: Optional[np.ndarray] = None
    normal_indices: Optional[np.ndarray] = None
    materials: List[Material] = field(default_factory=list)
    face_materials: Optional[np.ndarray] = None
    meters_per_unit: Optional[float] = None
    inbetweens: Dict[str, List[Inbetween]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.neutral = np.ascontiguousarray(self.neutral, dtype=np.float64)
        if self.neutral.ndim != 2 or self.neutral.shape[1] != 3 or len(self.neutral) == 0:
            raise ValueError(f"neutral must have shape (n, 3) with n >= 1, got {self.neutral.shape}")
        n = len(self.neutral)
        self.face_counts = np.ascontiguousarray(self.face_counts, dtype=np.int32).reshape(-1)
        self.face_indices = np.ascontiguousarray(self.face_indices, dtype=np.int32).reshape(-1)
        if self.face_counts.size == 0:
            raise ValueError("face_counts: the mesh has no polygons")
        if self.face_counts.min() < 3:
            raise ValueError(f"face_counts: polygons need at least 3 corners, got {int(self.face_counts.min())}")
        if int(self.face_counts.sum()) != self.face_indices.size:
            raise ValueError(f"face_indices has {self.face_indices.size} entries, face_counts adds up to "
                             f"{int(self.face_counts.sum())}")
        if self.face_indices.min() < 0 or self.face_indices.max() >= n:
            raise ValueError(f"face_indices must lie in [0, {n}), got [{int(self.face_indices.min())}, "
                             f"{int(self.face_indices.max())}]")
        self.names = [str(name) for name in self.names]
        targets = np.asarray(self.targets, dtype=np.float64)
        if targets.size == 0 and not self.names:
            targets = np.zeros((0, n, 3))
        self.targets = np.ascontiguousarray(targets)
        if self.targets.ndim != 3 or self.targets.shape[1:] != (n, 3):
            raise ValueError(f"targets must have shape (k, {n}, 3), got {self.targets.shape}")
        if len(self.names) != len(self.targets):
            raise ValueError(f"{len(self.names)} names for {len(self.targets)} targets")
        if len(set(self.names)) != len(self.names):
            dup = sorted({x for x in self.names if self.names.count(x) > 1})
            raise ValueError(f"target names must be unique, repeated: {', '.join(dup)}")
        if not np.isfinite(self.neutral).all() or not np.isfinite(self.targets).all():
            raise ValueError("neutral and targets must be finite (found NaN or inf)")
        if self.template is not None:
            self.template = Path(self.template)
        corners = self.face_indices.size
        self.uvs, self.uv_indices = self._corner_attribute("uvs", self.uvs, self.uv_indices, 2, corners)
        self.normals, self.normal_indices = self._corner_attribute("normals", self.normals, self.normal_indices,
                                                                   3, corners)
        self.materials = [m if isinstance(m, Material) else Material(str(m)) for m in self.materials]
        if self.face_materials is not None:
            fm = np.ascontiguousarray(self.face_materials, dtype=np.int32).reshape(-1)
            if fm.size != self.face_counts.size:
                raise ValueError(f"face_materials has {fm.size} entries for {self.face_counts.size} polygons")
            if fm.size and (fm.min() < -1 or fm.max() >= len(self.materials)):
                raise ValueError(f"face_materials must lie in [-1, {len(self.materials)}), got "
                                 f"[{int(fm.min())}, {int(fm.max())}]")
            self.face_materials = fm
        if self.meters_per_unit is not None:
            mpu = float(self.meters_per_unit)
            if not (np.isfinite(mpu) and mpu > 0):
                raise ValueError(f"meters_per_unit must be a positive number, got {self.meters_per_unit!r}")
            self.meters_per_unit = mpu
        inbetweens: Dict[str, List[Inbetween]] = {}
        for name, shapes in dict(self.inbetweens).items():
            if name not in self.names:
                raise ValueError(f"inbetweens: no target called {name!r}")
            shapes = list(shapes)
            for shape in shapes:
                if shape.positions.shape != (n, 3) or not np.isfinite(shape.positions).all():
                    raise ValueError(f"inbetween {name}/{shape.name}: positions must be finite with shape ({n}, 3), "
                                     f"got {shape.positions.shape}")
            if shapes:
                inbetweens[name] = shapes
        self.inbetweens = inbetweens
        self._triangles: Optional[np.ndarray] = None

    @staticmethod
    def _corner_attribute(what: str, values: Optional[np.ndarray], indices: Optional[np.ndarray], width: int,
                          corners: int) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
        if values is None and indices is None:
            return None, None
        if values is None or indices is None:
            raise ValueError(f"{what} and its per-corner indices go together (got only one)")
        values = np.ascontiguousarray(values, dtype=np.float64)
        if values.ndim != 2 or values.shape[1] != width or len(values) == 0:
            raise ValueError(f"{what} must have shape (rows, {width}) with rows >= 1, got {values.shape}")
        if not np.isfinite(values).all():
            raise ValueError(f"{what} must be finite (found NaN or inf)")
        indices = np.ascontiguousarray(indices, dtype=np.int32).reshape(-1)
        if indices.size != corners:
            raise ValueError(f"{what}: {indices.size} corner indices for {corners} polygon corners")
        if indices.min() < 0 or indices.max() >= len(values):
            raise ValueError(f"{what} corner indices must lie in [0, {len(values)}), got "
                             f"[{int(indices.min())}, {int(indices.max())}]")
        return values, indices

    def _replace(self, **changes: Any) -> "BlendshapeSet":
        """A copy with some fields changed (validated again); arrays are shared, not copied."""
        return dataclasses.replace(self, **changes)

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_polygons(cls, neutral: np.ndarray, polygons: Sequence[Sequence[int]],
                      names: Sequence[str] = (), targets: Optional[np.ndarray] = None,
                      template: Optional[Path] = None) -> "BlendshapeSet":
        """Build from a list of polygons (each a sequence of 0-based vertex indices) or an
        ``(m, c)`` integer array (entries < 0 pad smaller polygons, as in ICT's ``polygons``)."""
        indices: Any
        if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
            valid = polygons >= 0
            counts = valid.sum(axis=1)
            indices = polygons[valid]
        else:
            counts = np.array([len(p) for p in polygons], dtype=np.int32)
            indices = (np.concatenate([np.asarray(p, dtype=np.int64) for p in polygons]) if len(polygons)
                       else np.zeros(0, np.int64))
        n = len(np.asarray(neutral))
        if targets is None:
            targets = np.zeros((0, n, 3))
        return cls(neutral, counts, indices, list(names), targets, template)

    @classmethod
    def from_triangles(cls, neutral: np.ndarray, triangles: np.ndarray, names: Sequence[str] = (),
                       targets: Optional[np.ndarray] = None) -> "BlendshapeSet":
        """Build from triangles ``(m, 3)`` (e.g. the output of :func:`blendcore.read_mesh`)."""
        tri = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        n = len(np.asarray(neutral))
        if targets is None:
            targets = np.zeros((0, n, 3))
        return cls(neutral, np.full(len(tri), 3, np.int32), tri.reshape(-1), list(names), targets)

    # -- views --------------------------------------------------------------------------
    @property
    def vertex_count(self) -> int:
        """n, the number of vertices of the neutral (and of every target)."""
        return int(len(self.neutral))

    @property
    def polygon_count(self) -> int:
        """m, the number of polygons (before triangulation)."""
        return int(self.face_counts.size)

    @property
    def polygons(self) -> List[np.ndarray]:
        """The polygons as a list of int32 index arrays (a copy; for inspection)."""
        return np.split(self.face_indices, np.cumsum(self.face_counts)[:-1])

    @property
    def triangles(self) -> np.ndarray:
        """int32 ``(t, 3)``: the polygons fan-triangulated for the solver (cached)."""
        if self._triangles is None:
            self._triangles = fan_triangles(self.face_counts, self.face_indices)
            self._triangles.setflags(write=False)
        return self._triangles

    @property
    def deltas(self) -> np.ndarray:
        """float64 ``(k, n, 3)``: targets minus the neutral."""
        return self.targets - self.neutral[None]

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[Tuple[str, np.ndarray]]:
        return iter(zip(self.names, self.targets))

    def __getitem__(self, name: str) -> np.ndarray:
        """The full positions ``(n, 3)`` of the target called ``name`` (KeyError if none)."""
        try:
            return self.targets[self.names.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def as_dict(self) -> Dict[str, np.ndarray]:
        """``{name: (n, 3) positions}`` for every target."""
        return dict(zip(self.names, self.targets))

    def same_topology(self, other: "BlendshapeSet") -> bool:
        """True when ``other`` has the same vertex count and the same polygons."""
        return (self.vertex_count == other.vertex_count
                and np.array_equal(self.face_counts, other.face_counts)
                and np.array_equal(self.face_indices, other.face_indices))

    def select(self, names: Sequence[str]) -> "BlendshapeSet":
        """A rig with only the named targets, in the order given (KeyError naming a missing one)."""
        missing = [name for name in names if name not in self.names]
        if missing:
            raise KeyError(f"no target called {', '.join(missing)} (the rig has {', '.join(self.names)})")
        rows = [self.names.index(name) for name in names]
        return self._replace(names=list(names), targets=self.targets[rows],
                             inbetweens={k: v for k, v in self.inbetweens.items() if k in names})

    def with_targets(self, names: Sequence[str], targets: np.ndarray,
                     inbetweens: Optional[Dict[str, List[Inbetween]]] = None) -> "BlendshapeSet":
        """A rig with this neutral, polygons, UVs, normals, materials, units and template and
        new targets ``(k, n, 3)`` (and ``inbetweens``, none by default)."""
        return self._replace(names=list(names), targets=targets, inbetweens=dict(inbetweens or {}))

    def with_used_materials(self) -> "BlendshapeSet":
        """This rig with only the materials its polygons use, in their order (``face_materials``
        renumbered; None when no polygon has a material)."""
        if self.face_materials is None:
            return self
        used = np.unique(self.face_materials[self.face_materials >= 0])
        if used.size == len(self.materials):
            return self
        remap = np.full(len(self.materials), -1, np.int32)
        remap[used] = np.arange(used.size, dtype=np.int32)
        own = self.face_materials
        return self._replace(materials=[self.materials[i] for i in used],
                             face_materials=np.where(own >= 0, remap[np.maximum(own, 0)], -1) if used.size else None)

    def in_units(self, meters_per_unit: float) -> "BlendshapeSet":
        """This rig with coordinates in another unit (``0.01``: centimetres, ``1``: metres): the
        neutral, targets and inbetweens scaled by ``self.meters_per_unit / meters_per_unit``
        (the rig's unit taken as :data:`DEFAULT_METERS_PER_UNIT` when unknown)."""
        target_mpu = float(meters_per_unit)
        if not (np.isfinite(target_mpu) and target_mpu > 0):
            raise ValueError(f"meters_per_unit must be a positive number, got {meters_per_unit!r}")
        scale = self.unit_or_default / target_mpu
        if scale == 1.0:
            return self._replace(meters_per_unit=target_mpu)
        return self._replace(
            neutral=self.neutral * scale, targets=self.targets * scale, meters_per_unit=target_mpu,
            inbetweens={k: [Inbetween(b.name, b.weight, b.positions * scale) for b in v]
                        for k, v in self.inbetweens.items()})

    @property
    def unit_or_default(self) -> float:
        """``meters_per_unit``, or :data:`DEFAULT_METERS_PER_UNIT` (centimetres) when unknown."""
        return DEFAULT_METERS_PER_UNIT if self.meters_per_unit is None else self.meters_per_unit

    def corner_uvs(self) -> Optional[np.ndarray]:
        """float64 ``(sum(face_counts), 2)``: the UV of every polygon corner, or None."""
        return None if self.uvs is None else self.uvs[self.uv_indices]

    def __repr__(self) -> str:
        return (f"BlendshapeSet(vertex_count={self.vertex_count}, polygon_count={self.polygon_count}, "
                f"targets={self.names!r})")
