"""blendcore's Blender add-on: ``bpy.ops.blendcore.add_arkit_shape_keys``,
``bpy.ops.blendcore.transfer_shape_keys`` and ``bpy.ops.blendcore.animate_shape_keys``.

"Add ARKit Shape Keys (blendcore)" puts the 53 ARKit shape keys on the active character in one
step, from the reference rig shipped with blendcore (no reference object needed): the active
mesh is the skin, the other selected meshes and the active object's child meshes are its eyes,
teeth, tongue and lashes; every part gets the keys and the skin's keys drive the others'
(:mod:`blendcore.blender.arkit_operator`).

Transfers the shape keys of a reference mesh onto another mesh with blendcore, following
Blender's own convention (as ``object.shape_key_transfer``): select the reference (which has a
Basis and shape keys), then the target last, so it is the active object, and run
"Transfer Shape Keys (blendcore)" from the Shape Keys panel's specials menu or the 3D
Viewport's sidebar (tab blendcore). See :mod:`blendcore.blender.operator` for the options and
how spaces, transforms and modifiers are handled, and docs/user_guide.md ("Blender add-on").
"Animate Shape Keys from a Take (blendcore)", in the same places, keys the active mesh's shape
keys from an ARKit weight-curve CSV (Live Link Face) or a blendcore animation file, and sets the
scene's frame rate and range to the take's (:mod:`blendcore.blender.animate_operator`).

Use it from Python (``import blendcore.blender; blendcore.blender.register()``), or install the
extension zip that ``scripts/build_blender_extension.py`` builds (Blender 4.2+: Preferences >
Get Extensions > Install from Disk), whose ``__init__.py`` calls :func:`register` and
:func:`unregister` here. Importing this module needs ``bpy``; the rest of blendcore does not.
"""

from __future__ import annotations

import bpy

from .animate_operator import BLENDCORE_OT_animate_shape_keys
from .arkit_operator import BLENDCORE_OT_add_arkit_shape_keys
from .operator import BLENDCORE_OT_transfer_shape_keys
from .ui import BLENDCORE_PT_shape_key_transfer, draw_menu_entry

CLASSES = (BLENDCORE_OT_add_arkit_shape_keys, BLENDCORE_OT_transfer_shape_keys, BLENDCORE_OT_animate_shape_keys,
           BLENDCORE_PT_shape_key_transfer)


def register() -> None:
    """Register the operators, the sidebar panel and the Shape Keys specials menu entries."""
    for cls in CLASSES:
        bpy.utils.register_class(cls)
    bpy.types.MESH_MT_shape_key_context_menu.append(draw_menu_entry)


def unregister() -> None:
    """Undo :func:`register` (safe to call after a partial registration)."""
    bpy.types.MESH_MT_shape_key_context_menu.remove(draw_menu_entry)
    for cls in reversed(CLASSES):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
