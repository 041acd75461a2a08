"""glTF 2.0 characters: one mesh and one node per part.

**Reading** (:func:`read_gltf_parts`): one part per node of the default scene that shows a mesh
(a mesh shown by two nodes, a left and a right eye, is two parts), in depth-first order, each
read as :func:`blendcore.formats.gltf.read_gltf` reads a mesh (welded, its morph targets, UVs,
normals and materials) and placed by its node's world transform. A part is named after its node,
else its mesh, else ``mesh_<i>``; a repeated name gets ``_1``, ``_2`` … Meshes with no triangle
primitives (points, lines) are left out with a RigFormatWarning. A file whose meshes no node
shows has one part per mesh, untransformed.

**Writing** (:func:`gltf_character_bytes`): every part as :func:`~blendcore.formats.gltf.gltf_document`
writes a rig (metres, split vertices, float32 deltas, ``extras.targetNames``, weights 0), one
mesh and one root node per part, both named after the part, all in one buffer and one scene.
Every mesh has the same target names in the same order, so a viewer's or a DCC's weight by name
or by index is the same for every part. With an animation there is ONE glTF animation with one
``weights`` channel per part node; their samplers share the key-time and the weight accessors, so
one weight curve drives every part (:func:`blendcore.formats.gltf_animation.add_weights_animation`).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import List, Optional, Sequence, TYPE_CHECKING, Tuple, Union

import numpy as np

from ..character import unique_names
from ..rig import BlendshapeSet, RigFileError, RigFormatWarning
from .gltf import DocumentBuilder, _load_document, _read_document, document_bytes, scene_instances

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation

PathLike = Union[str, Path]


def read_gltf_parts(path: PathLike, allow_outside_files: bool = False) -> List[Tuple[str, BlendshapeSet]]:
    """The parts (name, rig) of a ``.gltf``/``.glb`` file (see the module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    doc = _load_document(path)
    try:
        if not doc.meshes:
            raise RigFileError(path, "the glTF file has no meshes")
        instances: List[Tuple[Optional[int], int, Optional[np.ndarray]]] = []
        for node, mesh, world in scene_instances(path, doc):
            if not (isinstance(mesh, int) and 0 <= mesh < len(doc.meshes)):
                raise RigFileError(path, f"node {node} shows mesh {mesh!r}, which does not exist")
            instances.append((node, mesh, world))
        if not instances:
            instances = [(None, i, None) for i in range(len(doc.meshes))]
        parts, names = [], []
        for node, mesh_index, world in instances:
            mesh = doc.meshes[mesh_index]
            name = (doc.nodes[node].name if node is not None else None) or mesh.name or f"mesh_{mesh_index}"
            if not any(p.mode in (None, 4, 5, 6) for p in (mesh.primitives or [])):
                warnings.warn(f"{path}: part {name!r} has no triangles (points or lines only); it is left out",
                              RigFormatWarning, stacklevel=3)
                continue
            instance = (node, world) if node is not None else None
            rig = _read_document(path, doc, mesh_index, allow_outside_files, 1e-6, "auto", instance=instance)
            parts.append(rig)
            names.append(str(name))
    except (TypeError, AttributeError, KeyError, IndexError, OverflowError) as err:
        raise RigFileError(path, f"malformed glTF structure ({type(err).__name__}: {err})") from None
    if not parts:
        raise RigFileError(path, "the glTF file has no mesh with triangles")
    if len(parts) > 1:  # the file's materials are every mesh's: each part keeps its own
        parts = [rig.with_used_materials() for rig in parts]
    return list(zip(unique_names(names), parts))


def gltf_character_bytes(parts: Sequence[Tuple[str, BlendshapeSet]], binary: bool, sparse: Union[bool, str] = "auto",
                         source: Optional[Path] = None, animation: Optional["ShapeAnimation"] = None) -> bytes:
    """The bytes of a ``.glb`` (``binary``) or self-contained ``.gltf`` of the parts (name,
    rig), which have the same shape names in the same order (see the module docstring)."""
    builder = DocumentBuilder(source)
    nodes = [builder.add_mesh(rig, name=name, sparse=sparse) for name, rig in parts]
    doc, blob = builder.document()
    if animation is not None:
        from .gltf_animation import add_weights_animation
        grown = bytearray(blob)
        add_weights_animation(doc, grown, parts[0][1].names, animation, nodes=nodes)
        blob = bytes(grown)
    return document_bytes(doc, blob, binary)
