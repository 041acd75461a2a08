"""``bpy.ops.blendcore.add_arkit_shape_keys``: the 53 ARKit shape keys on a whole character, in
one step, from the reference rig shipped with blendcore (ICT-FaceKit's head, ``bc.reference_rig("ict")``;
no reference object in the scene).

**The active character** is:

* the **active object**, which must be a mesh: the character's **skin** (the head or body mesh
  the face is fitted on, and the one whose shape keys become the sliders);
* the other **selected** mesh objects (eyes, teeth, tongue, lashes …): its other parts; selected
  objects that are not meshes (an armature, an empty) are skipped;
* with ``use_children`` (default on), also every mesh among the active object's children, at any
  depth, selected or not (importers often parent a character's eyes and teeth to its head).

So with only the active object selected and no child meshes, the character is that one mesh.
Every part is read in world space (Blender's z up) from its base mesh (Basis, before modifiers),
in the scene's unit (*Scene ▸ Units ▸ Unit Scale*: metres per Blender unit), and passed to the one
pipeline :func:`blendcore.transfer_rig`: the correspondence fit finds the face at any scale and
pose, the skin's shapes are transferred, and each other part is classified (rides the skin like
lashes, follows the jaw like the lower teeth and tongue, stays with the skull like the upper teeth,
turns with an eye) and moved that way (``part_kinds`` overrides the classification).

The result is written by :func:`~blendcore.blender.character_keys.apply_character_keys`: every part
that moves gets a Basis and the shape keys; the **skin's keys are the sliders** and every other
part's key of the same name is **driven** by the skin's, so ``jawOpen`` on the head opens the jaw,
moves the lower teeth and the tongue. Parts the pipeline leaves unkeyed (static, or not placed)
are left alone; a part it could not place is a ``{'WARNING'}`` report naming it.

Nothing is written until the whole transfer has succeeded: an error (no active mesh, a face the
fit refuses, bad options) is one ``{'ERROR'}`` report and ``{'CANCELLED'}``, with no key added to
any object. Progress: the window manager's progress cursor and the status bar.
"""

from __future__ import annotations

import math
import re
import time
from typing import Dict, List, Optional

import numpy as np

import bpy
from bpy.props import BoolProperty, StringProperty

from .. import rig_transfer
from ..character import check_kind
from ..named_landmarks import LANDMARK_NAMES
from . import mesh_data
from .character_keys import apply_character_keys, character_from_objects
from .operator_common import Refusal, named_landmarks_of, run_reported

#: the shipped reference rig the operator uses (``bc.reference_rig``)
REFERENCE = "ict"
#: a fitted face this many times larger or smaller than the reference's, in the scene's unit,
#: is reported: the keys fit it anyway, but the scene's unit scale (or the object's scale) is off
UNIT_WARNING_RATIO = 3.0


def character_objects(context, use_children: bool = True) -> List[object]:
    """The mesh objects of the active character (module docstring), the active object first.
    Refusal for no active object or a non-mesh active object."""
    active = context.active_object
    if active is None:
        raise Refusal("no active object: make the character's skin (its head or body mesh) active, with its other "
                      "parts (eyes, teeth, lashes) selected")
    if active.type != "MESH":
        raise Refusal(f"the active object {active.name!r} is a {active.type.lower()}, not a mesh: make the "
                      "character's skin mesh active")
    objects = [active]
    others = [obj for obj in context.selected_objects if obj != active]
    if use_children:
        others += list(active.children_recursive)
    for obj in others:
        if obj.type == "MESH" and obj not in objects:
            objects.append(obj)
    return objects


def parse_names(text: str) -> Optional[List[str]]:
    """Shape names separated by commas or spaces; None for a blank text (all shapes)."""
    names = [n for n in re.split(r"[,\s]+", text.strip()) if n]
    return names or None


def parse_part_kinds(text: str) -> Dict[str, str]:
    """``"Eye_L=eye_left, Teeth_Lower=jaw"`` -> ``{"Eye_L": "eye_left", …}`` (items separated by
    commas or semicolons; a kind of :data:`blendcore.PART_KINDS`). Refusal for a bad item."""
    kinds: Dict[str, str] = {}
    for item in re.split(r"[,;]", text):
        if not item.strip():
            continue
        name, sep, kind = item.partition("=")
        if not sep or not name.strip() or not kind.strip():
            raise Refusal(f"part kinds: {item.strip()!r} is not 'object name=kind' (e.g. 'Teeth_Lower=jaw')")
        try:
            kinds[name.strip()] = check_kind(kind.strip(), f"part kinds: {name.strip()!r}")
        except ValueError as err:
            raise Refusal(str(err)) from None
    return kinds


class BLENDCORE_OT_add_arkit_shape_keys(bpy.types.Operator):
    """Add the 53 ARKit shape keys to the active character (the active mesh is the skin; the selected meshes and \
its child meshes are its eyes, teeth, lashes …), from the reference rig shipped with blendcore; one slider on \
the skin moves every part"""

    bl_idname = "blendcore.add_arkit_shape_keys"
    bl_label = "Add ARKit Shape Keys (blendcore)"
    bl_options = {"REGISTER", "UNDO"}

    use_children: BoolProperty(name="Child Meshes", default=True,
                               description="The active object's child meshes (any depth, selected or not) are parts "
                                           "of the character too")
    replace_existing: BoolProperty(name="Replace Existing", default=True,
                                   description="Overwrite shape keys of the ARKit names the parts already have "
                                               "(otherwise such keys stop the operator before it changes anything)")
    use_landmarks: BoolProperty(name="Named Landmarks", default=False,
                                description="Guide the face fit with named landmarks on the skin: its vertex groups "
                                            "named " + ", ".join(LANDMARK_NAMES) + " (any 3 or more, one vertex "
                                            "each; a group of several takes the one nearest their centre), or, with "
                                            "none of those groups, its 8 vertices selected one by one in Edit Mode "
                                            "in that order. Right and left are the character's own")
    part_kinds: StringProperty(name="Part Kinds", default="",
                               description="Override how parts move, 'object=kind' separated by commas (kinds: skin, "
                                           "surface, jaw, skull, eye_left, eye_right, static); blank: classified "
                                           "by where each part sits on the fitted face")
    shapes: StringProperty(name="Shapes", default="",
                           description="Only these ARKit shapes (names separated by commas); blank: all 53")
    force: BoolProperty(name="Accept a Poor Fit", default=False,
                        description="Use the face fit even when its quality checks fail (better: named landmarks)")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        for name in ("use_children", "replace_existing", "use_landmarks", "part_kinds", "shapes", "force"):
            layout.prop(self, name)

    def execute(self, context):
        return run_reported(self, context, lambda: self._run(context))

    # -- the work ---------------------------------------------------------------------------
    def _objects(self, context) -> List[object]:
        if context.mode != "OBJECT":
            raise Refusal("switch to Object Mode first (shape keys are edited there)")
        objects = character_objects(context, self.use_children)
        seen: Dict[object, str] = {}
        for obj in objects:
            if len(obj.data.polygons) == 0:
                raise Refusal(f"the part {obj.name!r} has no faces")
            if obj.data in seen:
                raise Refusal(f"{seen[obj.data]!r} and {obj.name!r} share one mesh: every part needs its own "
                              "(Object ▸ Relations ▸ Make Single User)")
            seen[obj.data] = obj.name
            if abs(np.linalg.det(np.array(obj.matrix_world, dtype=np.float64)[:3, :3])) < 1e-30:
                raise Refusal(f"the part {obj.name!r} has a zero scale")
        return objects

    def _refuse_existing(self, objects, shapes: Optional[List[str]]) -> None:
        """Without replace_existing, keys of the names to add stop the operator before any work."""
        if self.replace_existing:
            return
        from ..reference_rigs import reference_rig

        names = set(shapes if shapes is not None else reference_rig(REFERENCE).names)
        for obj in objects:
            clash = [n for n in mesh_data.shape_key_names(obj) if n in names]
            if clash:
                raise Refusal(f"{obj.name!r} already has shape key{'s' if len(clash) > 1 else ''} "
                              f"{', '.join(clash[:5])}{' …' if len(clash) > 5 else ''}: turn on Replace Existing, "
                              "or remove them")

    def _run(self, context):
        started = time.perf_counter()
        wm, workspace = context.window_manager, context.workspace
        objects = self._objects(context)
        skin = objects[0]
        shapes = parse_names(self.shapes)
        kinds = parse_part_kinds(self.part_kinds)
        unknown = [name for name in kinds if name not in {obj.name for obj in objects}]
        if unknown:
            raise Refusal(f"part kinds: {unknown[0]!r} is not a part of the character (its parts: "
                          f"{', '.join(obj.name for obj in objects)})")
        if "skin" not in kinds.values():
            kinds[skin.name] = "skin"  # the active object is the skin unless the override says another
        self._refuse_existing(objects, shapes)
        landmarks = (named_landmarks_of(skin, mesh_data.basis_positions(skin), f"the skin {skin.name!r}")
                     if self.use_landmarks else None)
        unit = float(context.scene.unit_settings.scale_length)
        character = character_from_objects(objects, context.scene)

        stages = {"fit": (0, 60, "fitting the reference face onto"), "transfer": (60, 90, "shape keys for"),
                  "parts": (90, 100, "moving the parts of")}
        wm.progress_begin(0, 100)

        def progress(stage: str, done: int, total: int) -> None:
            low, high, what = stages.get(stage, (0, 100, "working on"))
            wm.progress_update(low + (high - low) * done / max(total, 1))
            if workspace is not None:
                count = f", {done} of {total}" if stage == "transfer" else ""
                workspace.status_text_set(f"blendcore: {what} {skin.name!r}{count}")

        progress("fit", 0, 1)
        rig, report = rig_transfer.transfer_rig(REFERENCE, character, shapes=shapes, landmarks=landmarks,
                                                units=unit, force=self.force, parts=kinds, progress=progress)
        objects_by_part = {obj.name: obj for obj in objects}
        names = apply_character_keys(objects_by_part, rig, skin=skin.name)

        keyed = [p.name for p in rig.parts if len(p.mesh)]
        driven = len(keyed) - 1
        kinds_said = ", ".join(f"{name} {kind or 'unkeyed'}" for name, kind in report.parts.items()
                               if name != skin.name) or "no other part"
        self.report({"INFO"}, f"blendcore: {len(names)} ARKit shape key{'s' if len(names) != 1 else ''} on "
                              f"{len(keyed)} object{'s' if len(keyed) != 1 else ''} ({skin.name!r} drives "
                              f"{driven} other{'s' if driven != 1 else ''}: "
                              f"{kinds_said}) "
                              f"in {time.perf_counter() - started:.1f} s")
        for line in report.warnings:
            self.report({"WARNING"}, f"blendcore: {line}")
        warning = unit_warning(report, unit)
        if warning:
            self.report({"WARNING"}, warning)
        return {"FINISHED"}


def unit_warning(report, scene_unit: float) -> Optional[str]:
    """A warning when the fitted face is far from a real face's size in the scene's unit (the fit's
    scale against the reference brought to that unit), else None."""
    corr = report.correspondence
    if report.correspondence_origin != "fitted" or corr is None or report.source_unit is None:
        return None
    scale = float(corr.scale)  # source units per reference unit, the reference in the source's unit
    if not (math.isfinite(scale) and scale > 0) or 1 / UNIT_WARNING_RATIO <= scale <= UNIT_WARNING_RATIO:
        return None
    from ..units import describe_unit, unit_from_scale

    implied = unit_from_scale(scale, report.source_unit.meters_per_unit).meters_per_unit
    return (f"blendcore: the face measures {scale:.3g} times a real face's size in the scene's unit "
            f"({describe_unit(scene_unit)} per Blender unit): as if a unit were {describe_unit(implied)}. The keys "
            "fit the mesh either way; set Scene > Units > Unit Scale (or the objects' scale) for exports in metres")
