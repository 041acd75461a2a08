"""Where the operators appear in Blender's interface: the Shape Keys panel's specials menu
(the ``v`` menu beside the shape key list, ``MESH_MT_shape_key_context_menu``), and a small
panel in the 3D Viewport's sidebar (N), tab "blendcore", that names the target and the
reference of the current selection."""

from __future__ import annotations

import bpy

from .animate_operator import BLENDCORE_OT_animate_shape_keys
from .operator import BLENDCORE_OT_transfer_shape_keys


def draw_menu_entry(menu, context) -> None:
    """Appended to ``MESH_MT_shape_key_context_menu``."""
    menu.layout.separator()
    menu.layout.operator(BLENDCORE_OT_transfer_shape_keys.bl_idname, icon="SHAPEKEY_DATA")
    menu.layout.operator(BLENDCORE_OT_animate_shape_keys.bl_idname, icon="ACTION")


class BLENDCORE_PT_shape_key_transfer(bpy.types.Panel):
    """Sidebar panel: the selection as the operator will read it, and its button."""

    bl_label = "Shape Key Transfer"
    bl_idname = "BLENDCORE_PT_shape_key_transfer"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "blendcore"
    bl_context = "objectmode"

    def draw(self, context):
        layout = self.layout
        target = context.active_object
        others = [obj for obj in context.selected_objects if obj != target]
        column = layout.column(align=True)
        column.label(text=f"Target: {target.name if target else '(none active)'}", icon="OBJECT_DATA")
        column.label(text=f"Reference: {others[0].name if len(others) == 1 else '(select one more mesh)'}",
                     icon="SHAPEKEY_DATA")
        layout.operator(BLENDCORE_OT_transfer_shape_keys.bl_idname, text="Transfer Shape Keys")
        layout.operator(BLENDCORE_OT_animate_shape_keys.bl_idname, text="Animate from a Take", icon="ACTION")
