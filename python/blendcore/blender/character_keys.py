"""A character in Blender: its parts as mesh objects, and one slider per shape for all of them.

:func:`character_from_objects` reads mesh objects (a collection's, a selection's) as a
:class:`~blendcore.character.Character`: one part per object, named after the object, in
Blender's world space (z up) and the scene's unit (``unit_settings.scale_length`` metres per
Blender unit), from each object's base mesh (its Basis key and shape keys, before modifiers).

:func:`apply_character_keys` writes a character's shapes back as shape keys on every part's
object (a Basis, then one key per shape, in the character's order) and makes the skin the
control, as Faceit and ARKit-style face rigs do: the skin object's shape keys are the sliders
(what an animation, Live Link Face or a user keys), and the key of the same name on every other
part is driven by it, a driver on ``key_blocks["<name>"].value`` with one SINGLE_PROP variable
reading the skin's ``key_blocks["<name>"].value`` (type AVERAGE: the value itself, no Python
expression, so it runs with scripts disabled). Moving ``eyeBlink_L`` on the skin moves the
lashes' ``eyeBlink_L``; the driven keys' slider ranges are the skin's. Nothing here registers a
class, so it is safe to call from any script.
"""

from __future__ import annotations

from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np

from ..character import Character, Part, same_shapes
from .mesh_data import apply_matrix, rig_from_object, write_shape_keys


def character_from_objects(objects: Sequence[object], scene: Optional[object] = None) -> Character:
    """The character of mesh objects (non-mesh objects are skipped): one part per object, named
    after it, ``kind`` None, its Basis and shape keys in world space. Objects whose shape keys
    differ share all names (an object without a shape keeps its Basis for it). ValueError when
    no object is a mesh, or naming the object whose mesh has no polygons."""
    import bpy

    meshes = [obj for obj in objects if getattr(obj, "type", None) == "MESH"]
    if not meshes:
        raise ValueError("objects: no mesh object among them")
    parts = []
    for obj in meshes:
        try:
            rig = rig_from_object(obj, np.array(obj.matrix_world, dtype=np.float64))
        except ValueError as err:
            raise ValueError(f"object {obj.name!r}: {err}") from None
        parts.append((obj.name, rig))
    scene = scene if scene is not None else bpy.context.scene
    unit = float(scene.unit_settings.scale_length) if scene is not None else 1.0
    parts = same_shapes(parts, "Blender objects")
    return Character([Part(name, rig._replace(meters_per_unit=unit)) for name, rig in parts], unit)


def _path(name: str) -> str:
    import bpy
    return f'key_blocks["{bpy.utils.escape_identifier(name)}"].value'


def drive_keys(obj, control, names: Sequence[str]) -> None:
    """Drive ``obj``'s shape keys ``names`` by ``control``'s keys of the same names (see the
    module docstring); a driver they had is replaced."""
    key = obj.data.shape_keys
    source = control.data.shape_keys
    for name in names:
        block = key.key_blocks[name]
        block.driver_remove("value")
        curve = block.driver_add("value")
        driver = curve.driver
        driver.type = "AVERAGE"
        while driver.variables:
            driver.variables.remove(driver.variables[0])
        variable = driver.variables.new()
        variable.name = "weight"
        variable.type = "SINGLE_PROP"
        target = variable.targets[0]
        target.id_type = "KEY"
        target.id = source
        target.data_path = _path(name)
        control_block = source.key_blocks[name]
        block.slider_max = control_block.slider_max  # max first: Blender keeps min below max
        block.slider_min = control_block.slider_min


def apply_character_keys(objects_by_part: Mapping[str, object], character: Character,
                         skin: Optional[str] = None) -> List[str]:
    """Write ``character``'s shapes onto the objects ``objects_by_part`` (``{part name: mesh
    object}``, every part present, each object with its part's vertex count): positions are
    in world space, as :func:`character_from_objects` gives them, and are written in each
    object's own space. Keys of the shape names are replaced; an object without keys gets a Basis
    (its mesh as it is). Then every part other than the skin (``skin``, default the character's skin part)
    has its keys driven by the skin's (see the module docstring). A part with no shapes at all (one
    :func:`blendcore.transfer_rig` left unkeyed: a static part, or one it could not place) is
    left alone, its object need not be given. Returns the shape names. Everything is checked
    before any object is changed: ValueError naming a missing part, a part whose vertex count
    differs from its object's, or a part whose shape names differ from the skin's."""
    names = character.names
    control_name = character.skin.name if skin is None else skin
    character.part(control_name)
    keyed = [part for part in character.parts if len(part.mesh) or part.name == control_name]
    for part in keyed:
        if part.name not in objects_by_part:
            raise ValueError(f"objects_by_part: no object for part {part.name!r}")
        obj = objects_by_part[part.name]
        if len(obj.data.vertices) != part.vertex_count:
            raise ValueError(f"part {part.name!r}: {part.vertex_count} vertices, its object {obj.name!r} has "
                             f"{len(obj.data.vertices)}")
        if sorted(part.mesh.names) != sorted(names):
            raise ValueError(f"part {part.name!r}: its shapes differ from the skin's; every part needs the same "
                             "shape names")
    for part in keyed:
        obj = objects_by_part[part.name]
        to_local = np.linalg.inv(np.array(obj.matrix_world, dtype=np.float64))
        mesh = part.mesh.select(names)
        write_shape_keys(obj, list(names), apply_matrix(to_local, mesh.targets), {}, replace_existing=True)
    control = objects_by_part[control_name]
    for part in keyed:
        if part.name != control_name:
            drive_keys(objects_by_part[part.name], control, names)
    return list(names)
