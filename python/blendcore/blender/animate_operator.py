"""``bpy.ops.blendcore.animate_shape_keys``: animate the active mesh's shape keys from a take.

The take is an ARKit weight-curve CSV (the iPhone's Live Link Face export, or a plain CSV: a
frame or time column, then one column per shape; ``bc.read_weight_curves``) or an animation
that ``blendcore animate`` wrote (``.glb``/``.gltf``/``.usda``/``.usdc``; ``bc.read_animation``).
Curves are matched to the shape keys by name as on the command line: case-insensitively, then
ARKit ↔ ICT-FaceKit aliases (``EyeBlinkLeft`` drives ``eyeBlink_L``). Curves that drive no key,
and keys no curve drives, are reported, never dropped silently.

The result is one action on the object's shape keys (``shape_key_animation``), a linear key per
frame from ``first_frame``, and, with ``set_scene_timing`` (default on), the scene's frame rate
and range set to the take's: Blender's glTF importer places keys at ``time × the scene's rate``
and leaves the rate, so this is the way to play a take at its own speed. Errors (no active mesh,
no shape keys, a file that cannot be read, weights outside [0, 1] without ``clip``, nothing
matched) are reported as Blender reports and change nothing.
"""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy.props import BoolProperty, IntProperty, StringProperty

from . import mesh_data
from .shape_key_animation import keyframe_shape_keys, set_scene_timing

CURVE_SUFFIXES = (".csv",)
ANIMATION_SUFFIXES = (".glb", ".gltf", ".usd", ".usda", ".usdc")


class Refusal(Exception):
    """A reason not to run, reported to the user as one line."""


def read_take(path: Path, key_names, clip: bool):
    """(the take as a ShapeAnimation of the shape keys it drives, curves that drive no key, keys no curve drives)."""
    from .. import read_animation
    from ..animation import read_weight_curves

    suffix = path.suffix.lower()
    if suffix in CURVE_SUFFIXES:
        curves = read_weight_curves(path, clip=clip)
        animation, report = curves.match(key_names, clip=clip)
        driven = [name for name in key_names if name in report.matched]
        return animation.select(driven), list(report.unmatched_curves), list(report.unanimated_shapes)
    if suffix in ANIMATION_SUFFIXES:
        animation = read_animation(path)
        driven = [name for name in animation.names if name in key_names]
        if not driven:
            raise Refusal(f"{path.name}: none of its {animation.shape_count} animated shapes is a shape key of the "
                          f"object (it animates {', '.join(animation.names[:8])})")
        unmatched = [name for name in animation.names if name not in key_names]
        return animation.select(driven), unmatched, [n for n in key_names if n not in driven]
    raise Refusal(f"{path.name}: not a take blendcore reads (a weight-curve .csv, or .glb/.gltf/.usd/.usda/.usdc "
                  "written by blendcore animate)")


class BLENDCORE_OT_animate_shape_keys(bpy.types.Operator):
    """Animate the active mesh's shape keys from ARKit weight curves (Live Link Face CSV) or a blendcore animation"""

    bl_idname = "blendcore.animate_shape_keys"
    bl_label = "Animate Shape Keys from a Take (blendcore)"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="Take", subtype="FILE_PATH",
                             description="A weight-curve CSV (Live Link Face, or frame/time + one column per shape) "
                                         "or an animation written by blendcore animate (.glb, .usda)")
    filter_glob: StringProperty(default="*.csv;*.glb;*.gltf;*.usd;*.usda;*.usdc", options={"HIDDEN"})
    clip: BoolProperty(name="Clip", default=False,
                       description="Clip weights outside [0, 1] instead of refusing the file")
    first_frame: IntProperty(name="First Frame", default=1,
                             description="The scene frame of the take's first frame")
    set_scene_timing: BoolProperty(name="Set Scene Rate and Range", default=True,
                                   description="Set the scene's frame rate to the take's and its range to the take's "
                                               "frames")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        try:
            return self._run(context)
        except Refusal as why:
            self.report({"ERROR"}, str(why))
        except (ValueError, RuntimeError, OSError) as err:
            self.report({"ERROR"}, f"blendcore: {' '.join(str(err).split()) or type(err).__name__}")
        except Exception as err:  # anything else still becomes a report, never a traceback
            self.report({"ERROR"}, f"blendcore: unexpected {type(err).__name__}: {err}")
        return {"CANCELLED"}

    def _run(self, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            raise Refusal("make a mesh with shape keys the active object")
        if context.mode != "OBJECT":
            raise Refusal("switch to Object Mode first")
        names = mesh_data.shape_key_names(obj)
        if not names:
            raise Refusal(f"{obj.name!r} has no shape keys besides its Basis: nothing to animate")
        if not self.filepath:
            raise Refusal("no take file given (filepath)")
        path = Path(bpy.path.abspath(self.filepath))
        if not path.is_file():
            raise Refusal(f"{path}: no such file")
        animation, unmatched, undriven = read_take(path, names, self.clip)
        keyframe_shape_keys(obj, animation, self.first_frame, action_name=f"{obj.name} {path.stem}")
        last = self.first_frame + animation.frame_count - 1
        if self.set_scene_timing:
            set_scene_timing(context.scene, animation.fps, self.first_frame, last)
        self.report({"INFO"}, f"blendcore: {len(animation.names)} shape key{'s' if len(animation.names) != 1 else ''} "
                              f"of {obj.name!r} animated from {path.name}: {animation.frame_count} frames at "
                              f"{animation.fps:g} fps (frames {self.first_frame}-{last})")
        if unmatched:
            self.report({"WARNING"}, f"blendcore: {len(unmatched)} curve(s) drive no shape key: {', '.join(unmatched)}")
        if undriven:
            self.report({"WARNING"}, f"blendcore: {len(undriven)} shape key(s) no curve drives: {', '.join(undriven)}")
        return {"FINISHED"}
