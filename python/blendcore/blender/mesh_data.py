"""Reading meshes and shape keys out of Blender objects as numpy arrays, and writing new shape
keys back, with ``foreach_get``/``foreach_set`` (no per-vertex Python loops).

Coordinates are the mesh data's own: object space, before modifiers (shape keys live on the
undeformed mesh; the object's modifiers apply on top of them as usual), float32 in Blender
and float64 here. :func:`frame_matrix` maps one object's space into another's through their
world matrices, for the operator's "World" space option.
"""

from __future__ import annotations

from typing import Dict, List, Optional, Tuple

import numpy as np

from ..rig import BlendshapeSet


def _positions(sequence, count: int) -> np.ndarray:
    flat = np.empty(count * 3, dtype=np.float32)
    sequence.foreach_get("co", flat)
    return flat.reshape(count, 3).astype(np.float64)


def polygons(mesh) -> Tuple[np.ndarray, np.ndarray]:
    """``(face_counts (m,), face_indices (sum,))`` int32 of a ``bpy.types.Mesh``, polygons in
    Blender's order and each polygon's corners in its loop order (as OBJ export writes them)."""
    m = len(mesh.polygons)
    counts = np.empty(m, dtype=np.int32)
    starts = np.empty(m, dtype=np.int32)
    mesh.polygons.foreach_get("loop_total", counts)
    mesh.polygons.foreach_get("loop_start", starts)
    loop_vertex = np.empty(len(mesh.loops), dtype=np.int32)
    mesh.loops.foreach_get("vertex_index", loop_vertex)
    corner = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    return counts, loop_vertex[np.repeat(starts, counts) + corner]


def basis_positions(obj) -> np.ndarray:
    """float64 ``(n, 3)``: the Basis (reference key) of a mesh object with shape keys, else its
    vertices."""
    mesh = obj.data
    n = len(mesh.vertices)
    keys = mesh.shape_keys
    if keys is not None and keys.reference_key is not None:
        return _positions(keys.reference_key.data, n)
    return _positions(mesh.vertices, n)


def shape_key_names(obj) -> List[str]:
    """The names of an object's shape keys other than its Basis (reference key), in order."""
    keys = obj.data.shape_keys
    if keys is None:
        return []
    basis = keys.reference_key
    return [block.name for block in keys.key_blocks if block != basis]


def key_positions(obj, name: str) -> np.ndarray:
    """float64 ``(n, 3)``: the full positions of the shape key called ``name``."""
    return _positions(obj.data.shape_keys.key_blocks[name].data, len(obj.data.vertices))


def relative_key_names(obj) -> Dict[str, Optional[str]]:
    """``{key: the key it is relative to}`` for every non-Basis key; None for the Basis."""
    keys = obj.data.shape_keys
    if keys is None:
        return {}
    basis = keys.reference_key
    return {block.name: (None if block.relative_key in (None, basis) else block.relative_key.name)
            for block in keys.key_blocks if block != basis}


def frame_matrix(from_obj, to_obj) -> np.ndarray:
    """float64 4×4 mapping ``from_obj``'s object space into ``to_obj``'s:
    ``to_obj.matrix_world⁻¹ · from_obj.matrix_world``. Raises ValueError when ``to_obj``'s
    world matrix cannot be inverted (a zero scale)."""
    target = np.array(to_obj.matrix_world, dtype=np.float64)
    if abs(np.linalg.det(target[:3, :3])) < 1e-30:
        raise ValueError(f"object {to_obj.name!r} has a zero scale: its space cannot be inverted")
    return np.linalg.inv(target) @ np.array(from_obj.matrix_world, dtype=np.float64)


def apply_matrix(matrix: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Positions ``(..., 3)`` mapped by a 4×4 affine matrix."""
    return positions @ matrix[:3, :3].T + matrix[:3, 3]


def rig_from_object(obj, matrix: Optional[np.ndarray] = None) -> BlendshapeSet:
    """A :class:`BlendshapeSet` of a mesh object: its Basis as the neutral, its polygons, and
    every other shape key as a target (full positions), optionally mapped by ``matrix``.
    Raises ValueError (from BlendshapeSet) for a mesh without polygons."""
    counts, indices = polygons(obj.data)
    names = shape_key_names(obj)
    neutral = basis_positions(obj)
    targets = (np.stack([key_positions(obj, name) for name in names]) if names
               else np.zeros((0, len(neutral), 3)))
    if matrix is not None:
        neutral, targets = apply_matrix(matrix, neutral), apply_matrix(matrix, targets)
    return BlendshapeSet(neutral, counts, indices, names, targets)


def vertex_group_indices(obj, name: str) -> Optional[np.ndarray]:
    """The ascending indices of the vertices in ``obj``'s vertex group ``name`` (any weight
    above 0), or None when the object has no such group."""
    group = obj.vertex_groups.get(name)
    if group is None:
        return None
    members = [v.index for v in obj.data.vertices
               if any(g.group == group.index and g.weight > 0 for g in v.groups)]
    return np.asarray(members, dtype=np.int64)


def vertex_groups_named(obj, names) -> Dict[str, np.ndarray]:
    """``{name: ascending vertex indices}`` for each of ``names`` that ``obj`` has a vertex group
    of (vertices with any weight above 0)."""
    out: Dict[str, np.ndarray] = {}
    for name in names:
        members = vertex_group_indices(obj, name)
        if members is not None:
            out[name] = members
    return out


def selection_history(obj) -> List[int]:
    """The indices of ``obj``'s vertices in the order they were selected (Blender's select
    history, kept in the mesh when Edit Mode is left); edges and faces in it are skipped."""
    import bmesh

    bm = bmesh.new()
    try:
        bm.from_mesh(obj.data)
        return [element.index for element in bm.select_history if isinstance(element, bmesh.types.BMVert)]
    finally:
        bm.free()


def write_shape_keys(obj, names: List[str], positions: np.ndarray, relative_to: Dict[str, Optional[str]],
                     replace_existing: bool, like: Optional[object] = None) -> List[str]:
    """Write one shape key per name onto the mesh object ``obj`` (a Basis is added first when it
    has none): ``positions[i]`` (n, 3) object-space positions become key ``names[i]``. A key of
    that name is overwritten when ``replace_existing``, else Blender names the new one
    (``name.001``). ``relative_to`` maps a name to the name of the key it is relative to (None:
    the Basis), kept where that key was written too. Slider ranges are copied from ``like``
    (the reference object) when given. Returns the names of the keys written."""
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    blocks = obj.data.shape_keys.key_blocks
    written: Dict[str, object] = {}
    for name, pos in zip(names, positions):
        block = blocks.get(name) if replace_existing else None
        if block is None or block == obj.data.shape_keys.reference_key:
            block = obj.shape_key_add(name=name, from_mix=False)
        block.data.foreach_set("co", np.ascontiguousarray(pos, dtype=np.float32).reshape(-1))
        if like is not None:
            source = like.data.shape_keys.key_blocks[name]
            block.slider_max = source.slider_max  # max first: Blender keeps min below max
            block.slider_min = source.slider_min
        written[name] = block
    for name, block in written.items():
        parent = relative_to.get(name)
        block.relative_key = written.get(parent, obj.data.shape_keys.reference_key) if parent else \
            obj.data.shape_keys.reference_key
    obj.data.update()
    return [block.name for block in written.values()]
