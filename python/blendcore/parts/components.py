"""A single mesh that holds a character's parts as separate connected components (eyeballs,
teeth, lashes in the head's mesh, as many exports and scans have them) is split into parts for
the transfer and joined back after it, so the correspondence is fitted on the skin alone and the
other pieces move as parts (:mod:`blendcore.parts.motion`), in the mesh the user gave.

A component is a part when its area is under :data:`PART_AREA_SHARE` of the largest component's;
the larger components stay together as the skin (a head in a few large pieces stays one skin).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, List, Optional, Tuple

import numpy as np

from ..character import Character, Part
from ..rig import BlendshapeSet

#: a component under this share of the largest one's area is a part, not skin
PART_AREA_SHARE = 0.15


def _areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)


def face_components(mesh: BlendshapeSet) -> np.ndarray:
    """The connected component of every polygon of ``mesh`` (through shared vertices), numbered
    by decreasing area."""
    import scipy.sparse
    import scipy.sparse.csgraph

    counts = mesh.face_counts
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    first = mesh.face_indices[np.repeat(starts, counts)]
    n = mesh.vertex_count
    graph = scipy.sparse.coo_matrix((np.ones(len(first)), (first, mesh.face_indices)), shape=(n, n))
    _, label = scipy.sparse.csgraph.connected_components(graph, directed=False)
    polygon_label = label[mesh.face_indices[starts]]
    triangle_polygon = np.repeat(np.arange(len(counts)), counts - 2)
    area = np.bincount(polygon_label[triangle_polygon], weights=_areas(mesh.neutral, mesh.triangles),
                       minlength=label.max() + 1)
    order = np.argsort(-area, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return rank[polygon_label]


def _sub_mesh(mesh: BlendshapeSet, polygons: np.ndarray) -> Tuple[BlendshapeSet, np.ndarray]:
    """The polygons' mesh (vertices compacted, UVs kept) and the original index of each vertex."""
    counts = mesh.face_counts
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    corners = np.concatenate([np.arange(starts[p], starts[p] + counts[p]) for p in polygons])
    used, local = np.unique(mesh.face_indices[corners], return_inverse=True)
    uvs = uv_indices = None
    if mesh.uvs is not None:
        kept, uv_local = np.unique(mesh.uv_indices[corners], return_inverse=True)
        uvs, uv_indices = mesh.uvs[kept], uv_local
    sub = BlendshapeSet(mesh.neutral[used], counts[polygons], local.astype(np.int32), uvs=uvs, uv_indices=uv_indices,
                        meters_per_unit=mesh.meters_per_unit)
    return sub, used


def split_components(character: Character) -> Optional[Tuple[Character, Callable[[Character], Character],
                                                              np.ndarray]]:
    """For a character of one part whose mesh has small separate components: the character with
    the skin (its large components) and every small component as parts, named
    ``"<part> component <i>"``, and the function that joins a transferred character of those
    parts back into the one mesh (a part left unkeyed keeps its neutral in every shape), and the
    mesh's index of every skin vertex. None when there is nothing to split."""
    if len(character) != 1:
        return None
    whole = character.parts[0]
    mesh = whole.mesh
    label = face_components(mesh)
    if label.max() == 0:
        return None
    area = np.bincount(np.repeat(label, mesh.face_counts - 2), weights=_areas(mesh.neutral, mesh.triangles))
    small = [c for c in range(len(area)) if area[c] < PART_AREA_SHARE * area[0]]
    if not small:
        return None
    skin_polygons = np.flatnonzero(~np.isin(label, small))
    pieces: List[Tuple[Part, np.ndarray]] = []
    skin, skin_used = _sub_mesh(mesh, skin_polygons)
    pieces.append((Part(whole.name, skin, "skin"), skin_used))
    for c in small:
        sub, used = _sub_mesh(mesh, np.flatnonzero(label == c))
        pieces.append((Part(f"{whole.name} component {c}", sub, None), used))
    split = Character([p for p, _ in pieces], character.meters_per_unit)

    def join(rig: Character) -> Character:
        names = rig.names
        targets = np.repeat(mesh.neutral[None], len(names), axis=0)
        for (part, used) in pieces:
            moved = rig.part(part.name).mesh
            if len(moved.names):
                targets[:, used] = moved.select(names).targets
        skin_rig = rig.part(whole.name).mesh
        inbetweens = {}
        for name, shapes in skin_rig.inbetweens.items():  # inbetweens move the skin alone
            inbetweens[name] = []
            for b in shapes:
                positions = mesh.neutral.copy()
                positions[skin_used] = b.positions
                inbetweens[name].append(dataclasses.replace(b, positions=positions))
        joined = mesh._replace(meters_per_unit=skin_rig.meters_per_unit).with_targets(names, targets, inbetweens)
        return Character([dataclasses.replace(whole, mesh=joined, kind="skin")], rig.meters_per_unit)

    return split, join, skin_used


def skin_indices(indices, skin_used: np.ndarray, vertex_count: int, what: str = "landmarks"):
    """Vertex indices of the whole mesh (an array, or a ``{name: index}`` dict) as indices of its
    skin (``skin_used``: the mesh's index of every skin vertex); ValueError naming ``what`` for
    an index on a separate component."""
    position = np.full(vertex_count, -1, np.int64)
    position[skin_used] = np.arange(len(skin_used))

    def one(i, label):
        i = int(i)
        if not 0 <= i < vertex_count:
            raise ValueError(f"{what}: {label} {i} is out of range of the mesh's {vertex_count} vertices")
        if position[i] < 0:
            raise ValueError(f"{what}: {label} {i} is on a separate component (an eye, teeth …), not on the skin")
        return int(position[i])

    if isinstance(indices, dict):
        return {name: one(i, f"{name}'s vertex") for name, i in indices.items()}
    return np.array([one(i, "vertex") for i in np.asarray(indices).reshape(-1)], np.int64)
