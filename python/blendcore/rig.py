"""BlendshapeSet: a facial rig as arrays — one neutral mesh (its polygons kept as in the file)
and named targets stored as full vertex positions on the neutral's topology.

Conventions (as in the C++ core): vertices are float64 ``(n, 3)``, C-contiguous; targets are
float64 ``(k, n, 3)``. Polygons are kept the way USD stores them: ``face_counts`` (m,) corners
per polygon and ``face_indices`` (sum(face_counts),) 0-based vertex indices, in file order.
:meth:`BlendshapeSet.triangles` fan-triangulates them for the solver exactly as
:func:`blendcore.read_mesh` does ((v0, v1, v2), (v0, v2, v3), …).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np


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

    Construct with :meth:`from_polygons` or :meth:`from_triangles`, or read one with
    :func:`blendcore.read_blendshapes`. Arrays are converted and validated once here.
    """

    neutral: np.ndarray
    face_counts: np.ndarray
    face_indices: np.ndarray
    names: List[str] = field(default_factory=list)
    targets: np.ndarray = field(default_factory=lambda: np.zeros((0, 0, 3)))
    template: Optional[Path] = None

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
        self._triangles: Optional[np.ndarray] = None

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
        return BlendshapeSet(self.neutral, self.face_counts, self.face_indices, list(names),
                             self.targets[rows], self.template)

    def with_targets(self, names: Sequence[str], targets: np.ndarray) -> "BlendshapeSet":
        """A rig with this neutral, polygons and template and new targets ``(k, n, 3)``."""
        return BlendshapeSet(self.neutral, self.face_counts, self.face_indices, list(names), targets,
                             self.template)

    def __repr__(self) -> str:
        return (f"BlendshapeSet(vertex_count={self.vertex_count}, polygon_count={self.polygon_count}, "
                f"targets={self.names!r})")
