"""USD characters: one Mesh prim per part, one set of blend-shape weights for all of them.

Layout written (:func:`write_usd_character`; y up, ``metersPerUnit`` the character's unit)::

    /Rig                    SkelRoot (default prim): every part under it
    /Rig/<part>             Mesh, as :func:`blendcore.formats.usd.author_mesh` writes a rig (its
                            BlendShape children, materialBind subsets), SkelBindingAPI with
                            skel:skeleton = </Rig/Skeleton>, skel:blendShapes and
                            skel:blendShapeTargets (a material of one name is one Material
                            prim under /Rig, bound by every part that uses it); customData
                            blendcorePartName = the part's
                            name (prim names must be identifiers: ``helper-l-eye`` becomes
                            ``helper_l_eye``)
    /Rig/Skeleton           ONE Skeleton (no joints) with skel:animationSource = </Rig/Animation>
    /Rig/Animation          ONE SkelAnimation: blendShapes = the shape names, blendShapeWeights
                            (the animation's time samples, else 0 for every shape as the default)

UsdSkel maps the SkelAnimation's weights onto every bound mesh by name, so one weight drives
every part (:mod:`blendcore.formats.usd_animation`). Blender imports the Skeleton as an empty
armature beside the parts.

Reading (:func:`read_usd_parts`): one part per Mesh prim, in stage order, each as
:func:`blendcore.formats.usd.read_usd` reads its one mesh (world space, z up turned to y up,
blend shapes and inbetweens, UVs, normals, materials, the stage's ``metersPerUnit``), named by
its ``blendcorePartName`` when blendcore wrote it, else by the prim's name (repeats suffixed
``_1`` …).
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Sequence, TYPE_CHECKING, Tuple, Union

from ..character import unique_names
from ..rig import BlendshapeSet, RigFileError
from .usd import _prim_names, _pxr, author_mesh, export_stage, new_stage, open_stage, read_mesh_prim, usd_file_name
from .usd_animation import ANIMATION_PATH, SKELETON_PATH, author_animation, author_weights

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation

PathLike = Union[str, Path]
PART_NAME_KEY = "blendcorePartName"


def read_usd_parts(path: PathLike) -> List[Tuple[str, BlendshapeSet]]:
    """The parts (name, rig) of a USD file (see the module docstring)."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = Path(path)
    stage = open_stage(path)
    prims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not prims:
        raise RigFileError(path, "the USD file has no Mesh prim")
    names = []
    for prim in prims:
        recorded = prim.GetCustomDataByKey(PART_NAME_KEY)
        names.append(str(recorded) if isinstance(recorded, str) and recorded else prim.GetName())
    return list(zip(unique_names(names), [read_mesh_prim(path, stage, prim) for prim in prims]))


def write_usd_character(path: PathLike, parts: Sequence[Tuple[str, BlendshapeSet]], meters_per_unit: float,
                        animation: Optional["ShapeAnimation"] = None) -> None:
    """Write the parts (name, rig), all in ``meters_per_unit`` and with the same shape names in
    the same order, as one USD character, atomically (see the module docstring)."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = usd_file_name(path)
    stage = new_stage(meters_per_unit)
    reserved = {"Rig", Sdf.Path(SKELETON_PATH).name, Sdf.Path(ANIMATION_PATH).name}
    prim_names = _prim_names(Tf, [name for name, _ in parts], reserved)
    taken = reserved | set(prim_names)
    meshes = []
    shared: dict = {}  # a material of one name is one Material prim, bound by every part using it
    for (name, rig), prim_name in zip(parts, prim_names):
        mesh, materials = author_mesh(stage, path, rig, f"/Rig/{prim_name}", taken, shared)
        mesh.GetPrim().SetCustomDataByKey(PART_NAME_KEY, name)
        taken |= set(materials)
        meshes.append(mesh.GetPrim())
    names = parts[0][1].names
    if names:
        if animation is not None:
            author_animation(stage, meshes, names, animation)
        else:
            author_weights(stage, meshes, names)
    elif animation is not None:
        raise ValueError("animation: the character has no blendshapes to animate")
    export_stage(stage, path)
