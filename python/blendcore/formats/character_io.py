"""read_character / write_character: a :class:`~blendcore.character.Character` (a rig of several
meshes: skin, eyeballs, teeth, tongue, lashes …) in files, one entry point for every format,
chosen by the path as :func:`blendcore.read_blendshapes` chooses it.

Where the parts are in each format:

==================  ===========================================================================
OBJ (``.obj``)      one part per ``g`` group (else ``o``), named by the group
                    (:mod:`~blendcore.formats.obj_groups`); no groups or one: one part named by
                    the file's stem
OBJ folder          the neutral's groups, each shape OBJ giving every part's target; no groups:
                    one part named by the folder
glTF (``.gltf``,    one part per node that shows a mesh, named by the node (else the mesh),
``.glb``)           placed by its world transform (:mod:`~blendcore.formats.gltf_character`)
USD (``.usd*``)     one part per Mesh prim, world space, y up (:mod:`~blendcore.formats.usd_character`)
PLY, OFF, STL       one part named by the file's stem
==================  ===========================================================================

A character of one part is read and written exactly as :func:`blendcore.read_blendshapes` and
:func:`blendcore.write_blendshapes` read and write its mesh (the same rig; the same bytes), so the
part of a one-mesh file written by blendcore comes back named after the file's mesh, node, prim
or stem, not after the part (``blendshapes`` for a ``.glb``, ``Mesh`` for a USD file).

Part kinds are not guessed here: every part read has ``kind=None``.
"""

from __future__ import annotations

import dataclasses

import os
from pathlib import Path
from typing import List, Optional, Sequence, TYPE_CHECKING, Tuple, Union

from ..character import Character, Part, same_shapes
from ..rig import BlendshapeSet, RigFileError
from .rig_io import read_blendshapes, rig_format, write_blendshapes

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation

PathLike = Union[str, "os.PathLike[str]"]
Named = Tuple[str, BlendshapeSet]


def _file_parts(path: Path, neutral: Optional[str], allow_outside_files: bool) -> List[Named]:
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder")
    kind = rig_format(path)
    if kind == "obj-folder":
        from .obj_groups import read_obj_folder_parts
        return read_obj_folder_parts(path, neutral=neutral, allow_outside_files=allow_outside_files)
    if kind == "gltf":
        from .gltf_character import read_gltf_parts
        return read_gltf_parts(path, allow_outside_files=allow_outside_files)
    if kind == "usd":
        from .usd_character import read_usd_parts
        return read_usd_parts(path)
    if path.suffix.lower() == ".obj":
        from .obj_groups import read_obj_parts
        return read_obj_parts(path, allow_outside_files=allow_outside_files)
    return [(path.stem, read_blendshapes(path))]


def read_character(paths: Union[PathLike, Sequence[PathLike]], neutral: Optional[str] = None,
                   allow_outside_files: bool = False) -> Character:
    """Read a character from one file or folder, or several together (their parts, in order).

    Args:
        paths: a path (an OBJ, OBJ folder, ``.gltf``/``.glb``, ``.usd``/``.usda``/``.usdc``, or a
            single ``.ply``/``.off``/``.stl`` mesh), or a sequence of them. A part name that
            another file already gave is prefixed with its file's stem (``<stem>_<name>``).
        neutral: OBJ folders only: the neutral's file name (default ``neutral.obj``); ignored
            for other paths, as :func:`blendcore.read_blendshapes` ignores it.
        allow_outside_files: as for :func:`blendcore.read_blendshapes`.

    Every part gets the shape names of all parts (a part without a shape keeps its neutral for
    it); parts in different units are brought to the first part's unit that a file states
    (centimetres assumed for an OBJ beside a glTF or USD file). Part kinds are None.

    Raises FileNotFoundError for a missing path, RigFileError (a ValueError) naming the file and
    the problem (an OBJ group with no faces names the group), ValueError for no paths.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    files = [Path(p) for p in paths]
    if not files:
        raise ValueError("paths: no file given")
    parts: List[Named] = []
    for path in files:
        taken = {name for name, _ in parts}
        for name, rig in _file_parts(path, neutral, allow_outside_files):
            if name in taken:
                base, i = f"{path.stem}_{name}", 1
                name = base
                while name in taken:
                    name, i = f"{base}_{i}", i + 1
            taken.add(name)
            parts.append((name, rig))
    where = str(files[0]) if len(files) == 1 else ", ".join(map(str, files))
    if len(parts) > 1:
        parts = same_shapes(parts, where)
    units = [rig.meters_per_unit for _, rig in parts]
    stated = [u for u in units if u is not None]
    unit = stated[0] if stated else None
    if unit is not None and any(u != unit for u in units):
        parts = [(name, rig.in_units(unit)) for name, rig in parts]
    return Character([Part(name, rig) for name, rig in parts], unit)


def _checked_parts(character: Character) -> List[Named]:
    """The parts (name, rig) of ``character`` with the skin's shape names in the skin's order,
    ValueError naming the part whose names differ, or a repeated part name."""
    if not isinstance(character, Character):
        raise ValueError(f"character must be a Character, got {type(character).__name__}")
    names = [p.name for p in character.parts]
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"character: part names must be unique, repeated: {', '.join(repeated)}")
    shapes = character.names
    out = []
    for part in character.parts:
        if sorted(part.mesh.names) != sorted(shapes):
            extra = [n for n in part.mesh.names if n not in shapes]
            missing = [n for n in shapes if n not in part.mesh.names]
            what = "; ".join(x for x in (f"has {', '.join(extra[:5])} the skin has not" if extra else "",
                                         f"lacks {', '.join(missing[:5])}" if missing else "") if x)
            raise ValueError(f"part {part.name!r}: its shapes differ from the skin {character.skin.name!r}'s ({what}); "
                             "every part needs the same shape names")
        out.append((part.name, part.mesh if part.mesh.names == shapes else part.mesh.select(shapes)))
    return out


def write_character(path: PathLike, character: Character, sparse: Union[bool, str] = "auto",
                    animation: Optional["ShapeAnimation"] = None) -> None:
    """Write ``character`` to ``path`` in the format its extension names, atomically.

    Args:
        path: an OBJ folder (a path without extension), ``.gltf``/``.glb``, ``.usd``/``.usda``/
            ``.usdc``, or a single ``.obj`` (a character without shapes).
        sparse: glTF only, as for :func:`blendcore.write_blendshapes`.
        animation: a :class:`blendcore.ShapeAnimation` of the shapes (glTF and USD only): one
            animation that drives every part.

    One part: exactly what :func:`blendcore.write_blendshapes` writes for its mesh. Several:
    glTF one mesh and node per part (one animation, a ``weights`` channel per part node, one
    key-time accessor); USD one Mesh per part under the SkelRoot ``/Rig``, one Skeleton and one
    SkelAnimation bound to all; OBJ ``neutral.obj`` and one OBJ per shape, each with every part
    as a ``g`` group, in part order (:mod:`~blendcore.formats.obj_groups`). The parts' shapes are
    written in the skin's order.

    Raises ValueError naming the part whose shape names differ from the skin's, or the repeated
    part name; RigFileError naming the path for a format that cannot hold the character.
    """
    path = Path(path)
    if isinstance(character, Character) and character.meters_per_unit is not None:
        # a part that says no unit is in the character's
        character = character.with_parts([dataclasses.replace(p, mesh=p.mesh._replace(
            meters_per_unit=p.mesh.meters_per_unit or character.meters_per_unit)) for p in character.parts])
    parts = _checked_parts(character)
    kind = rig_format(path, for_writing=True)
    if len(parts) == 1:
        write_blendshapes(path, parts[0][1], sparse=sparse, animation=animation)
        return
    if animation is not None and kind not in ("gltf", "usd"):
        what = "an OBJ folder" if kind == "obj-folder" else "a single mesh file"
        raise RigFileError(path, f"{what} cannot hold animation; write .glb or .usda")
    if kind == "gltf":
        from .._atomic import write_bytes_atomic
        from .gltf_character import gltf_character_bytes
        if path.suffix.lower() not in (".gltf", ".glb"):
            raise RigFileError(path, "not a glTF file name")
        write_bytes_atomic(path, gltf_character_bytes(parts, binary=path.suffix.lower() == ".glb", sparse=sparse,
                                                      source=path, animation=animation))
    elif kind == "usd":
        from .usd_character import write_usd_character
        unit = character.meters_per_unit or character.skin.mesh.unit_or_default
        in_unit = character.in_units(unit)
        write_usd_character(path, [(name, in_unit.part(name).mesh.select(character.names)) for name, _ in parts],
                            unit, animation=animation)
    elif kind == "obj-folder" or path.suffix.lower() == ".obj":
        from .obj_groups import join_parts
        joined, groups = join_parts(parts)
        if kind == "obj-folder":
            from .obj_folder import write_obj_folder
            write_obj_folder(path, joined, groups=groups)
        else:
            if len(joined):
                raise RigFileError(path, f"a single OBJ file cannot hold {len(joined)} blendshapes; write a folder, "
                                         ".gltf/.glb or .usd/.usda/.usdc")
            from .._atomic import write_bytes_atomic
            from .obj_folder import obj_bytes
            write_bytes_atomic(path, obj_bytes(joined.neutral, joined.face_counts, joined.face_indices,
                                               comment="written by blendcore", rig=joined, groups=groups))
    else:
        raise RigFileError(path, f"a {path.suffix} file holds one mesh; write a folder, .obj, .gltf/.glb or "
                                 ".usd/.usda/.usdc for a character of {len(parts)} parts")
