"""A :class:`~blendcore.animation.ShapeAnimation` written onto a Blender object's shape keys: one
action with one linear F-curve per animated shape key (``key_blocks["name"].value``), a key per
frame, and the scene's frame rate and range set to the take's.

Frame ``start_frame + i`` of the take lands on scene frame ``first_frame + i`` (Blender counts
from 1 by default). Blender's frame rate is ``render.fps / render.fps_base`` with an integer
``fps``: a rate of 29.97 becomes ``fps = 30``, ``fps_base = 30 / 29.97``. The shape keys' action
replaces the one they had (that one stays in ``bpy.data.actions``). Blender 4.4+ assigns the
action's slot when the action is assigned after its F-curves exist, which is the order here.
"""

from __future__ import annotations

import bpy
import numpy as np


def set_scene_timing(scene, fps: float, first_frame: int, last_frame: int) -> None:
    """The scene's frame rate ``fps`` (frames per second, > 0) and range ``first…last``."""
    whole = max(1, int(round(fps)))
    scene.render.fps = whole
    scene.render.fps_base = whole / float(fps)
    scene.frame_start = int(first_frame)
    scene.frame_end = int(last_frame)


def keyframe_shape_keys(obj, animation, first_frame: int = 1, action_name: str = "") -> "bpy.types.Action":
    """Write every curve of ``animation`` (each named after a shape key of ``obj``) as a new
    action on ``obj``'s shape keys; returns it."""
    key = obj.data.shape_keys
    action = bpy.data.actions.new(action_name or f"{obj.name} blendcore take")
    frames = first_frame + np.arange(animation.frame_count, dtype=np.float64)
    interpolation = bpy.types.Keyframe.bl_rna.properties["interpolation"].enum_items["LINEAR"].value
    for name in animation.names:
        curve = action.fcurves.new(data_path=f'key_blocks["{bpy.utils.escape_identifier(name)}"].value')
        points = curve.keyframe_points
        points.add(animation.frame_count)
        points.foreach_set("co", np.column_stack([frames, animation.curve(name)]).astype(np.float32).ravel())
        points.foreach_set("interpolation", np.full(animation.frame_count, interpolation, dtype=np.int32))
        curve.update()
    animation_data = key.animation_data or key.animation_data_create()
    animation_data.action = action
    return action
