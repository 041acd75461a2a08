"""read_blendshapes / write_blendshapes: one entry point for every rig format, chosen by the
path — a folder (OBJ folder), ``.gltf``/``.glb`` (glTF 2.0 morph targets), ``.usd``/``.usda``/
``.usdc`` (UsdSkel blend shapes, needs ``blendcore[usd]``) — plus single meshes (``.obj``
keeps its polygons; ``.ply``/``.off``/``.stl`` through the core's OpenMesh reader)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Sequence, TYPE_CHECKING, Union

from ..rig import BlendshapeSet, RigFileError

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation
    from ..character import Character

PathLike = Union[str, Path]

GLTF_SUFFIXES = (".gltf", ".glb")
USD_SUFFIXES = (".usd", ".usda", ".usdc")
MESH_SUFFIXES = (".obj", ".ply", ".off", ".stl")
RIG_SUFFIXES = GLTF_SUFFIXES + USD_SUFFIXES


def rig_format(path: PathLike, for_writing: bool = False) -> str:
    """The format of ``path``: ``"obj-folder"``, ``"gltf"``, ``"usd"`` or ``"mesh"`` (a single
    mesh file). A path without an extension is an OBJ folder. RigFileError for anything else."""
    path = Path(path)
    suffix = path.suffix.lower()
    if path.is_dir() or (suffix == "" and (for_writing or not path.exists())):
        return "obj-folder"
    if suffix in GLTF_SUFFIXES:
        return "gltf"
    if suffix in USD_SUFFIXES:
        return "usd"
    if suffix in MESH_SUFFIXES:
        return "mesh"
    known = ", ".join(("folder",) + RIG_SUFFIXES + MESH_SUFFIXES)
    raise RigFileError(path, f"unknown extension {suffix or '(none)'} (known: {known})")


def read_blendshapes(path: PathLike, neutral: Optional[str] = None,
                     shapes: Optional[Sequence[str]] = None, allow_outside_files: bool = False) -> BlendshapeSet:
    """Read a rig (or a single mesh, as a rig without targets) from ``path``.

    Args:
        path: an OBJ folder, a ``.gltf``/``.glb`` file, a ``.usd``/``.usda``/``.usdc`` file,
            or a single mesh (``.obj``, ``.ply``, ``.off``, ``.stl``).
        neutral: OBJ folders only: the neutral's file name (default ``neutral.obj``).
        shapes: only these targets, in this order (KeyError naming a missing one).
        allow_outside_files: let glTF buffer and image URIs and OBJ ``mtllib``/texture paths
            name files outside the file's folder (absolute, ``../``): refused by default (a
            RigFileError for glTF buffers and images, left out with a RigFormatWarning for
            OBJ materials).

    Raises FileNotFoundError for a missing path, RigFileError (a ValueError) naming the file
    and the problem for unreadable or inconsistent data, ImportError naming the
    ``blendcore[usd]`` extra when USD support is not installed.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    kind = rig_format(path)
    if kind == "obj-folder":
        from .obj_folder import read_obj_folder
        return read_obj_folder(path, neutral=neutral, shapes=shapes, allow_outside_files=allow_outside_files)
    if kind == "gltf":
        from .gltf import read_gltf
        rig = read_gltf(path, allow_outside_files=allow_outside_files)
    elif kind == "usd":
        from .usd import read_usd
        rig = read_usd(path)
    elif path.suffix.lower() == ".obj":
        from .obj_folder import read_obj, rig_from_obj
        rig = rig_from_obj(read_obj(path, allow_outside_files=allow_outside_files), template=path)
    else:
        from .. import _core
        V, F = _core.read_mesh(path)
        rig = BlendshapeSet.from_triangles(V, F)
    return rig.select(list(shapes)) if shapes is not None else rig


def write_blendshapes(path: PathLike, rig: BlendshapeSet, template: Optional[PathLike] = None,
                      sparse: Union[bool, str] = "auto", allow_outside_files: bool = False,
                      animation: Optional["ShapeAnimation"] = None) -> None:
    """Write ``rig`` to ``path`` in the format its extension names (a path without extension is
    an OBJ folder), atomically.

    Args:
        template: OBJ folders and single ``.obj`` files: an OBJ of the rig's topology whose UVs,
            normals, groups and polygons are copied (only ``v`` lines change); default
            ``rig.template``.
        sparse: glTF only: ``"auto"`` (sparse accessors for targets that move few vertices),
            ``True`` or ``False``.
        allow_outside_files: OBJ folders: copy a template's ``.mtl`` and textures even when
            they lie outside the template's folder (left out with a warning by default).
        animation: a :class:`blendcore.animation.ShapeAnimation` of the rig's shapes, written
            as a glTF ``weights`` animation or a USD ``SkelAnimation`` (glTF and USD only; an
            animated name the rig lacks is a ValueError, rig shapes it does not animate stay 0).

    A single mesh file (``.obj``, ``.ply`` …) can only hold a rig without targets.
    """
    path = Path(path)
    kind = rig_format(path, for_writing=True)
    if animation is not None and kind not in ("gltf", "usd"):
        what = "an OBJ folder" if kind == "obj-folder" else "a single mesh file"
        raise RigFileError(path, f"{what} cannot hold animation; write .glb or .usda")
    if kind == "obj-folder":
        from .obj_folder import write_obj_folder
        write_obj_folder(path, rig, template=template, allow_outside_files=allow_outside_files)
    elif kind == "gltf":
        from .gltf import write_gltf
        write_gltf(path, rig, sparse=sparse, animation=animation)
    elif kind == "usd":
        from .usd import write_usd
        write_usd(path, rig, animation=animation)
    else:
        if len(rig):
            raise RigFileError(path, f"a single mesh file cannot hold {len(rig)} blendshapes; "
                                     "write a folder, .gltf/.glb or .usd/.usda/.usdc")
        if path.suffix.lower() == ".obj":
            from .obj_folder import write_obj
            if template is None and rig.template is not None and Path(rig.template).is_file():
                template = rig.template
            write_obj(path, rig.neutral, rig.face_counts, rig.face_indices, template=template)
        else:
            from .. import _core
            _core.write_mesh(path, rig.neutral, rig.triangles)


def write_rig(path: PathLike, rig: Union[BlendshapeSet, "Character"], sparse: Union[bool, str] = "auto",
              animation: Optional["ShapeAnimation"] = None) -> None:
    """Write a transferred rig, one part or several (:func:`blendcore.transfer_rig`'s result):
    a character of one part, or a BlendshapeSet, exactly as :func:`write_blendshapes` writes
    that mesh; a character of several parts through
    :func:`blendcore.formats.character_io.write_character` (every part's mesh, one set of shape
    weights driving all)."""
    from ..character import Character

    if isinstance(rig, BlendshapeSet):
        write_blendshapes(path, rig, sparse=sparse, animation=animation)
        return
    if not isinstance(rig, Character):
        raise TypeError(f"rig: expected a BlendshapeSet or a Character, got {type(rig).__name__}")
    if len(rig) == 1:
        write_blendshapes(path, rig.skin.mesh, sparse=sparse, animation=animation)
        return
    from .character_io import write_character

    write_character(path, rig, sparse=sparse, animation=animation)


def read_animation(path: PathLike) -> "ShapeAnimation":
    """The blendshape animation stored in a ``.gltf``/``.glb`` (the first ``weights``
    animation) or ``.usd``/``.usda``/``.usdc`` file (the first ``SkelAnimation`` with
    ``blendShapeWeights``) as a :class:`blendcore.animation.ShapeAnimation` with the file's
    shape names. FileNotFoundError for a missing file; RigFileError for another format or a
    file without such an animation."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    kind = rig_format(path)
    if kind == "gltf":
        from .gltf_animation import read_gltf_animation
        return read_gltf_animation(path)
    if kind == "usd":
        from .usd_animation import read_usd_animation
        return read_usd_animation(path)
    raise RigFileError(path, "only glTF (.gltf/.glb) and USD (.usd/.usda/.usdc) files hold animation")
