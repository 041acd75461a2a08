"""Where the operators appear in Blender's interface: the Shape Keys panel's specials menu
(the ``v`` menu beside the shape key list, ``MESH_MT_shape_key_context_menu``), and a small
panel in the 3D Viewport's sidebar (N), tab "blendcore": the active character (its skin and how
many other parts) with "Add ARKit Shape Keys", then the target and the reference of the current
selection with "Transfer Shape Keys"."""

from __future__ import annotations

import bpy

from .animate_operator import BLENDCORE_OT_animate_shape_keys
from .arkit_operator import BLENDCORE_OT_add_arkit_shape_keys, character_objects
from .operator_common import Refusal
from .operator import BLENDCORE_OT_transfer_shape_keys


def draw_menu_entry(menu, context) -> None:
    """Appended to ``MESH_MT_shape_key_context_menu``."""
    menu.layout.separator()
    menu.layout.operator(BLENDCORE_OT_add_arkit_shape_keys.bl_idname, icon="SHAPEKEY_DATA")
    menu.layout.operator(BLENDCORE_OT_transfer_shape_keys.bl_idname, icon="SHAPEKEY_DATA")
    menu.layout.operator(BLENDCORE_OT_animate_shape_keys.bl_idname, icon="ACTION")


class BLENDCORE_PT_shape_key_transfer(bpy.types.Panel):
    """Sidebar panel: the selection as the operators will read it, and their buttons."""

    bl_label = "Shape Key Transfer"
    bl_idname = "BLENDCORE_PT_shape_key_transfer"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "blendcore"
    bl_context = "objectmode"

    def draw(self, context):
        layout = self.layout
        box = layout.box()
        try:
            parts = character_objects(context)
            said = f"Skin: {parts[0].name}" + (f" + {len(parts) - 1} part{'s' if len(parts) > 2 else ''}"
                                               if len(parts) > 1 else "")
        except Refusal:
            said = "Character: (make its skin mesh active)"
        box.label(text=said, icon="OUTLINER_OB_ARMATURE")
        box.operator(BLENDCORE_OT_add_arkit_shape_keys.bl_idname, text="Add ARKit Shape Keys")
        target = context.active_object
        others = [obj for obj in context.selected_objects if obj != target]
        column = layout.column(align=True)
        column.label(text=f"Target: {target.name if target else '(none active)'}", icon="OBJECT_DATA")
        column.label(text=f"Reference: {others[0].name if len(others) == 1 else '(select one more mesh)'}",
                     icon="SHAPEKEY_DATA")
        layout.operator(BLENDCORE_OT_transfer_shape_keys.bl_idname, text="Transfer Shape Keys")
        layout.operator(BLENDCORE_OT_animate_shape_keys.bl_idname, text="Animate from a Take", icon="ACTION")
