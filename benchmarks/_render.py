"""A small headless triangle renderer for the evaluation figure (matplotlib Agg).

Orthographic projection after a fixed view rotation, back faces culled, the remaining faces
sorted far to near (painter's algorithm) and drawn as one PolyCollection with Lambert shading.
No z-buffer: on a face mesh seen from the front the few mis-sorted overlaps are invisible at
figure size, and a few tens of thousands of faces draw in a fraction of a second.
"""

from __future__ import annotations

import numpy as np


def view_rotation(yaw_deg: float = 20.0, pitch_deg: float = 5.0) -> np.ndarray:
    """Rotation applied before projecting onto the (x, y) plane, looking down -z."""
    a, b = np.radians(yaw_deg), np.radians(pitch_deg)
    yaw = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    pitch = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(b), -np.sin(b)], [0.0, np.sin(b), np.cos(b)]])
    return pitch @ yaw


def lambert(V: np.ndarray, F: np.ndarray, light=(0.3, 0.4, 1.0), ambient: float = 0.25):
    """Per-face shade in [ambient, 1] and the face normals' z (for culling), in view space."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    normal = np.cross(e1, e2)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = normal / np.maximum(length, 1e-300)
    light = np.asarray(light, dtype=np.float64)
    light = light / np.linalg.norm(light)
    shade = ambient + (1.0 - ambient) * np.clip(normal @ light, 0.0, 1.0)
    return shade, normal[:, 2]


def draw_mesh(ax, V, F, vertex_values=None, cmap=None, vmax=1.0, rotation=None,
              base_color=(0.78, 0.78, 0.80), center=None, half_extent=None):
    """Draw mesh (V, F) into the matplotlib axes ``ax``.

    vertex_values: optional (n,) scalars (e.g. error in mm) coloured with ``cmap`` on [0, vmax]
    and multiplied by the shade; otherwise a uniform grey. ``center``/``half_extent`` fix the
    view window so that panels of one figure share a scale.
    """
    from matplotlib.collections import PolyCollection

    R = view_rotation() if rotation is None else rotation
    P = np.asarray(V, dtype=np.float64) @ R.T
    F = np.asarray(F)
    shade, nz = lambert(P, F)
    keep = nz > 0.0                                  # faces turned towards the viewer (+z)
    faces = F[keep]
    depth = P[faces, 2].mean(axis=1)
    order = np.argsort(depth)                        # far (small z) first
    faces = faces[order]
    shade = shade[keep][order]
    if vertex_values is None:
        colors = np.tile(np.asarray(base_color, dtype=np.float64), (len(faces), 1))
    else:
        value = np.asarray(vertex_values, dtype=np.float64)[faces].mean(axis=1)
        colors = np.asarray(cmap(np.clip(value / vmax, 0.0, 1.0)))[:, :3]
    colors = colors * shade[:, None]
    polygons = P[faces][:, :, :2]
    collection = PolyCollection(polygons, facecolors=colors, edgecolors="none", antialiaseds=False)
    ax.add_collection(collection)
    if center is None:
        center = 0.5 * (P[:, :2].min(axis=0) + P[:, :2].max(axis=0))
    if half_extent is None:
        half_extent = 0.5 * float((P[:, :2].max(axis=0) - P[:, :2].min(axis=0)).max()) * 1.02
    ax.set_xlim(center[0] - half_extent, center[0] + half_extent)
    ax.set_ylim(center[1] - half_extent, center[1] + half_extent)
    ax.set_aspect("equal")
    ax.set_axis_off()
    return center, half_extent
