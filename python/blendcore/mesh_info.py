"""Topology facts about a mesh or rig, for ``blendcore info``: polygon sizes, connected
components and boundary loops (computed on the polygons, with scipy's graph routines)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Dict, List

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .rig import BlendshapeSet


@dataclass
class MeshInfo:
    """What :func:`mesh_info` reports about a rig's neutral mesh and targets."""

    vertices: int
    polygons: int
    triangles: int
    polygon_sizes: Dict[int, int]
    components: int
    unused_vertices: int
    boundary_loops: int
    boundary_edges: int
    bounding_box_min: List[float]
    bounding_box_max: List[float]
    shapes: List[str]
    max_displacement: Dict[str, float]

    def as_dict(self) -> Dict[str, Any]:
        """The fields as plain Python values (JSON-serialisable)."""
        return asdict(self)


def _edges(rig: BlendshapeSet) -> np.ndarray:
    counts = rig.face_counts.astype(np.int64)
    idx = rig.face_indices.astype(np.int64)
    starts = np.repeat(np.cumsum(counts) - counts, counts)
    pos = np.arange(idx.size) - starts
    nxt = starts + (pos + 1) % np.repeat(counts, counts)
    return np.stack([idx, idx[nxt]], axis=1)


def mesh_info(rig: BlendshapeSet) -> MeshInfo:
    """Vertex/polygon/triangle counts, polygon sizes, connected components (of the vertices
    used by faces), boundary loops (connected chains of edges used by one polygon only) and
    per-target maximum displacement from the neutral."""
    n = rig.vertex_count
    edges = _edges(rig)
    used = np.zeros(n, bool)
    used[rig.face_indices] = True
    graph = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    components = int(np.unique(labels[used]).size)
    undirected = np.sort(edges, axis=1)
    unique, multiplicity = np.unique(undirected, axis=0, return_counts=True)
    boundary = unique[multiplicity == 1]
    loops = 0
    if len(boundary):
        bgraph = coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n, n))
        _, blabels = connected_components(bgraph, directed=False)
        loops = int(np.unique(blabels[np.unique(boundary)]).size)
    sizes, size_counts = np.unique(rig.face_counts, return_counts=True)
    disp = np.linalg.norm(rig.deltas, axis=2).max(axis=1) if len(rig) else np.zeros(0)
    return MeshInfo(
        vertices=n, polygons=rig.polygon_count, triangles=int(len(rig.triangles)),
        polygon_sizes={int(s): int(c) for s, c in zip(sizes, size_counts)},
        components=components, unused_vertices=int(n - used.sum()),
        boundary_loops=loops, boundary_edges=int(len(boundary)),
        bounding_box_min=[float(x) for x in rig.neutral.min(axis=0)],
        bounding_box_max=[float(x) for x in rig.neutral.max(axis=0)],
        shapes=list(rig.names), max_displacement={k: float(d) for k, d in zip(rig.names, disp)})
