"""What a user sees in a transferred rig, as numbers (benchmarks/real_heads.py, issue 20).

Every function takes plain arrays: a neutral (n, 3), a shape (n, 3) of the same vertices, triangles
(m, 3), and vertex indices (the measurement points of data/realheads/realheads.py). Lengths are in
the mesh's units unless a function says otherwise; ratios are unitless.

- :func:`opening_ratio`: the mean distance of (upper, lower) pairs in a shape over the neutral's
  (an eye's lids: 0 closed, 1 as open as in the neutral).
- :func:`mean_pair_distance`: the mean distance of the pairs (the lips' gap).
- :func:`face_size`: the distance between the two eyes' lid centroids, the length a face's
  measurements are divided by to compare faces of different size and unit.
- :func:`max_edge_stretch`: the largest |e'| / |e| over the mesh's edges.
- :func:`flipped_triangles`: triangles whose normal turned more than 90 degrees from the neutral's.
- :func:`roughness`: how jagged a shape's deformation is: the change of the deformation gradient
  between neighbouring triangles, per the mesh's spacing, over the deformation's own size, times
  the face size (area-weighted RMS both). Zero for any rigid motion (or none); independent of the mesh's
  resolution for a smooth deformation; large where neighbouring triangles deform differently.
"""

from __future__ import annotations

from typing import Dict, Tuple

import numpy as np


def _pairs(pairs) -> np.ndarray:
    pairs = np.asarray(pairs, dtype=np.int64)
    if pairs.ndim != 2 or pairs.shape[1] != 2 or len(pairs) == 0:
        raise ValueError(f"pairs must have shape (k, 2) with k >= 1, got {pairs.shape}")
    return pairs


def mean_pair_distance(V: np.ndarray, pairs) -> float:
    """Mean distance between the vertices of each pair (k, 2)."""
    p = _pairs(pairs)
    return float(np.linalg.norm(V[p[:, 0]] - V[p[:, 1]], axis=1).mean())


def opening_ratio(neutral: np.ndarray, shape: np.ndarray, pairs) -> float:
    """mean_pair_distance in ``shape`` over the one in ``neutral``."""
    before = mean_pair_distance(neutral, pairs)
    if before <= 0:
        raise ValueError("pairs: the neutral holds the pairs at zero distance, no opening to measure")
    return mean_pair_distance(shape, pairs) / before


def face_size(V: np.ndarray, lids: Dict[str, np.ndarray]) -> float:
    """Distance between the centroids of the left and the right eye's lid vertices."""
    left = V[np.asarray(lids["left"]).ravel()].mean(axis=0)
    right = V[np.asarray(lids["right"]).ravel()].mean(axis=0)
    return float(np.linalg.norm(left - right))


def unique_edges(F: np.ndarray) -> np.ndarray:
    """(e, 2) the mesh's edges, each once, the smaller index first."""
    F = np.asarray(F, dtype=np.int64)
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    n = int(F.max()) + 1
    key = np.unique(E[:, 0] * n + E[:, 1])      # one integer per edge: far faster than unique rows
    return np.stack([key // n, key % n], axis=1)


def max_edge_stretch(neutral: np.ndarray, shape: np.ndarray, F: np.ndarray) -> float:
    """max over edges of |e'| / |e| (edges shorter than 1e-9 of the mesh's size are skipped)."""
    E = unique_edges(F)
    before = np.linalg.norm(neutral[E[:, 0]] - neutral[E[:, 1]], axis=1)
    after = np.linalg.norm(shape[E[:, 0]] - shape[E[:, 1]], axis=1)
    keep = before > 1e-9 * float(np.ptp(neutral, axis=0).max())
    return float((after[keep] / before[keep]).max())


def _normals(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    return np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])


def flipped_triangles(neutral: np.ndarray, shape: np.ndarray, F: np.ndarray) -> int:
    """Triangles whose normal in ``shape`` points more than 90 degrees away from the neutral's."""
    F = np.asarray(F, dtype=np.int64)
    return int(np.count_nonzero((_normals(neutral, F) * _normals(shape, F)).sum(axis=1) < 0))


def deformation_gradients(neutral: np.ndarray, shape: np.ndarray, F: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Per triangle, the 3x3 map J with J [e1 e2 n] = [e1' e2' n'] (Sumner & Popovic 2004; n the
    unit normal scaled by 1/sqrt of the edge cross product's length, so J is rigid for a rigid
    motion), and the triangles' areas in the neutral. Degenerate triangles get J = I, area 0."""
    F = np.asarray(F, dtype=np.int64)

    def frame(V):
        e1 = V[F[:, 1]] - V[F[:, 0]]
        e2 = V[F[:, 2]] - V[F[:, 0]]
        c = np.cross(e1, e2)
        length = np.linalg.norm(c, axis=1)
        n = c / np.sqrt(np.maximum(length, 1e-300))[:, None]
        return np.stack([e1, e2, n], axis=2), length

    A, area2 = frame(neutral)
    B, _ = frame(shape)
    scale = float(np.ptp(neutral, axis=0).max())
    good = area2 > 1e-12 * scale ** 2
    J = np.broadcast_to(np.eye(3), (len(F), 3, 3)).copy()
    J[good] = B[good] @ np.linalg.inv(A[good])
    return J, np.where(good, 0.5 * area2, 0.0)


def roughness(neutral: np.ndarray, shape: np.ndarray, F: np.ndarray, size: float) -> float:
    """(size / h) x RMS_w |J_t - J_u|_F over RMS_A |J_t - R_0|_F: over the edges shared by exactly
    two triangles t, u (weight w = (A_t + A_u) / 2), against over the triangles (weight A_t), where
    h is the w-weighted mean distance between neighbouring triangles' centroids (the mesh's
    spacing: a smooth deformation changes J by about h |grad J| per edge, so the figure does not
    depend on the resolution) and R_0 the area-weighted mean of J projected onto the rotations (the
    shape's overall rigid turn). A rigid motion measures 0/0, reported 0. Unitless: about
    ``size`` over the length over which the deformation changes."""
    F = np.asarray(F, dtype=np.int64)
    J, area = deformation_gradients(neutral, shape, F)
    mean = (J * area[:, None, None]).sum(axis=0) / max(area.sum(), 1e-300)
    U, _, Vt = np.linalg.svd(mean)
    R0 = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0]) @ Vt
    size_of_deformation = np.sqrt((area * ((J - R0) ** 2).sum(axis=(1, 2))).sum() / max(area.sum(), 1e-300))
    m = len(F)
    half = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(m), 3)
    n = int(F.max()) + 1
    _, edge_id, count = np.unique(half[:, 0] * n + half[:, 1], return_inverse=True, return_counts=True)
    edge_id = edge_id.ravel()
    two = count[edge_id] == 2
    order = np.argsort(edge_id[two], kind="stable")
    t, u = owner[two][order][0::2], owner[two][order][1::2]
    centroid = neutral[F].mean(axis=1)
    d = np.linalg.norm(centroid[t] - centroid[u], axis=1)
    w = 0.5 * (area[t] + area[u])
    if size_of_deformation <= 1e-12 or w.sum() <= 0:
        return 0.0
    h = (w * d).sum() / w.sum()
    change = np.sqrt((w * ((J[t] - J[u]) ** 2).sum(axis=(1, 2))).sum() / w.sum())
    return float(size / h * change / size_of_deformation)
