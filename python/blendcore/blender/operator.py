"""``bpy.ops.blendcore.transfer_shape_keys``: transfer a reference's shape keys onto the target.

Blender's own convention (as ``object.shape_key_transfer``): the **active** object is the target
mesh, which receives the keys; the one **other selected** object is the reference, which has
them (a Basis and one or more keys). For every reference key the operator makes one shape key
of the same name on the target (a Basis is added first if the target has none), computed by
blendcore with the chosen method, the command line's choices.

Spaces, transforms, modifiers:
* Coordinates are the mesh data's: object space, before modifiers. Shape keys live on the
  undeformed mesh, so the target's modifiers (subdivision, armature …) apply on top of the new
  keys as usual, and the reference's modifiers are not seen.
* ``space='OBJECT'`` (default) reads both meshes in their own object space, as if both objects
  sat at the origin unrotated and unscaled: right when the two meshes were modelled in the same
  frame (the usual case for a rig and a character exported from one tool).
* ``space='WORLD'`` first maps the reference into the target's object space through both world
  matrices (``target.matrix_world⁻¹ · reference.matrix_world``): right when the reference was
  moved, rotated or scaled in the scene to line it up with the target. The keys written are
  always in the target's object space.
* A key relative to another key (not the Basis) stays relative to that key's transferred copy.

Named landmarks (``use_landmarks``, for the correspondence fit when the topologies differ; see
:mod:`blendcore.named_landmarks`): the target's vertex groups named ``eye_outer_right``,
``eye_inner_right``, ``eye_inner_left``, ``eye_outer_left``, ``nose_tip``,
``mouth_corner_right``, ``mouth_corner_left``, ``chin`` (any 3 or more; right and left the
character's own), one vertex each (a group of several vertices takes the one nearest to their
centroid); or, when the target has none of those groups, its vertices selected one by one in Edit
Mode (Blender's select history, kept when Edit Mode is left), all eight, in that order. The
reference's are its own vertex groups of the same names or, without them, ICT-FaceKit's shipped
ones when the reference is ICT's face region.

Errors (nothing selected, a reference without keys, a non-mesh, a method that cannot work on
these meshes, a bad mesh) are reported as Blender reports (``self.report({'ERROR'}, …)``) and
the operator returns ``{'CANCELLED'}`` leaving the target unchanged: never a traceback.
Progress is shown with the window manager's progress cursor and in the status bar.
"""

from __future__ import annotations

import time

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from .. import methods as registry
from . import mesh_data
from ..named_landmarks import LANDMARK_NAMES
from .key_transfer import (KeyTransferSettings, landmark_indices, landmarks_from_groups, named_landmark_pairs,
                           transfer_keys)
from .operator_common import Refusal, named_landmarks_of, run_reported


def method_identifier(name: str) -> str:
    """The enum identifier of a registry method name: ``"structure-aware"`` -> ``"STRUCTURE_AWARE"``."""
    return name.upper().replace("-", "_")


def method_name(identifier: str) -> str:
    """Inverse of :func:`method_identifier`."""
    return identifier.lower().replace("_", "-")


#: How the menu names the registry's methods (others: their name in title case).
METHOD_LABELS = {"structure-aware": "Structure-Aware (paper)", "delta": "Delta", "deformation": "Deformation Transfer",
                 "contact-aware": "Contact-Aware Transfer", "expression-cloning": "Expression Cloning",
                 "example-based": "Example-Based Cloning"}


def _method_items():
    return [(method_identifier(m.name), METHOD_LABELS.get(m.name, m.name.replace("-", " ").title()), m.description)
            for m in registry.available_methods().values()]


class BLENDCORE_OT_transfer_shape_keys(bpy.types.Operator):
    """Transfer the shape keys of the selected reference mesh onto the active mesh with blendcore"""

    bl_idname = "blendcore.transfer_shape_keys"
    bl_label = "Transfer Shape Keys (blendcore)"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(name="Method", items=_method_items(), default=method_identifier(registry.DEFAULT_METHOD),
                         description="Transfer method (the blendcore command line's --method)")
    lam: FloatProperty(name="Lambda", default=1.0, min=1e-9, soft_min=0.001, soft_max=100.0, precision=4,
                       description="Structure-aware: weight of gradient maintenance (units of length² with "
                                   "uniform weighting, see the user guide)")
    weighting: EnumProperty(name="Weighting", default="uniform",
                            items=[("uniform", "Uniform", "The paper's W = I (lambda depends on the unit)"),
                                   ("area", "Area", "Face-area weights: the cotangent Laplacian, scale-free")],
                            description="Structure-aware: gradient weighting")
    ordering: EnumProperty(name="Ordering", default="auto",
                           items=[("auto", "Auto", "AMD below 150,000 vertices, METIS above"),
                                  ("amd", "AMD", "Approximate minimum degree"),
                                  ("metis", "METIS", "Nested dissection (this build must have METIS)")],
                           description="Structure-aware: fill-reducing ordering (same result to rounding)")
    absolute: BoolProperty(name="Absolute", default=False,
                           description="Structure-aware: the paper's plain mode, ignoring the reference Basis")
    space: EnumProperty(name="Space", default="OBJECT",
                        items=[("OBJECT", "Object", "Both meshes in their own object space, transforms ignored"),
                               ("WORLD", "World", "The reference mapped into the target's object space through "
                                                  "both objects' world transforms")],
                        description="How the reference is placed relative to the target")
    landmark_group: StringProperty(name="Landmark Group", default="landmarks",
                                   description="Expression cloning: vertex group of landmarks on the target (and "
                                               "on the reference, paired in index order; if the reference has no "
                                               "such group, the same vertex indices)")
    use_landmarks: BoolProperty(name="Named Landmarks", default=False,
                                description="Guide the correspondence fit (another topology) with named landmarks "
                                            "on the target: its vertex groups named " + ", ".join(LANDMARK_NAMES) +
                                            " (any 3 or more, one vertex each; a group of several takes the one "
                                            "nearest their centre), or, with none of those groups, its 8 vertices "
                                            "selected one by one in Edit Mode in that order. Right and left are the "
                                            "character's own. The reference's are ICT-FaceKit's when it is that "
                                            "face, else its vertex groups of the same names")
    replace_existing: BoolProperty(name="Replace Existing", default=True,
                                   description="Overwrite a target key of the same name (otherwise a new key "
                                               "named name.001 is added)")
    batch: IntProperty(name="Batch", default=8, min=1, soft_max=64,
                       description="Keys solved together between progress updates")

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "method")
        name = method_name(self.method)
        if name == "structure-aware":
            layout.prop(self, "lam")
            layout.prop(self, "weighting")
            layout.prop(self, "ordering")
            layout.prop(self, "absolute")
        if name == "expression-cloning":
            layout.prop(self, "landmark_group")
        if name in ("delta", "deformation", "contact-aware"):
            layout.prop(self, "use_landmarks")
        layout.prop(self, "space")
        layout.prop(self, "replace_existing")

    def execute(self, context):
        return run_reported(self, context, lambda: self._run(context, context.window_manager))

    # -- the work ---------------------------------------------------------------------------
    def _selection(self, context):
        if context.mode != "OBJECT":
            raise Refusal("switch to Object Mode first (shape keys are edited there)")
        target = context.active_object
        if target is None:
            raise Refusal("no active object: make the target mesh active and select the reference too")
        if target.type != "MESH":
            raise Refusal(f"the active object {target.name!r} is a {target.type.lower()}, not a mesh: "
                          "make the target mesh active")
        others = [obj for obj in context.selected_objects if obj != target]
        if not others:
            raise Refusal("no reference selected: select the reference mesh (with shape keys), then the "
                          "target mesh last so it is active")
        if len(others) > 1:
            raise Refusal(f"{len(others)} objects are selected besides the target: select exactly one "
                          "reference mesh")
        reference = others[0]
        if reference.type != "MESH":
            raise Refusal(f"the reference {reference.name!r} is a {reference.type.lower()}, not a mesh")
        if reference.data == target.data:
            raise Refusal(f"{reference.name!r} and {target.name!r} share one mesh: the target needs its own")
        if not mesh_data.shape_key_names(reference):
            raise Refusal(f"the reference {reference.name!r} has no shape keys besides its Basis")
        if len(target.data.polygons) == 0:
            raise Refusal(f"the target {target.name!r} has no faces")
        return target, reference

    def _settings(self, target, reference, reference_rig, target_rig) -> KeyTransferSettings:
        name = method_name(self.method)
        options = registry.TransferOptions(lam=self.lam, weighting=self.weighting, ordering=self.ordering,
                                           absolute=self.absolute)
        if name == "expression-cloning":
            group = mesh_data.vertex_group_indices(target, self.landmark_group)
            if group is None:
                raise Refusal(f"expression cloning needs landmarks: the target {target.name!r} has no vertex "
                              f"group {self.landmark_group!r}")
            options.source_landmarks, options.reference_landmarks = landmark_indices(
                group, mesh_data.vertex_group_indices(reference, self.landmark_group), target_rig.vertex_count,
                reference_rig.vertex_count)
        if name == "example-based":
            examples = [n for n in mesh_data.shape_key_names(target) if n in reference_rig.names]
            if not examples:
                raise Refusal(f"example-based cloning needs key shapes sculpted on the target {target.name!r}, "
                              "named like reference keys; it has none")
            source_keys = target_rig.select(examples)
        else:
            source_keys = None
        fit_landmarks = self._named_landmarks(target, reference, reference_rig, target_rig) if self.use_landmarks \
            else None
        return KeyTransferSettings(method=name, options=options, batch=self.batch, fit_landmarks=fit_landmarks,
                                   source_keys=source_keys)

    @staticmethod
    def _named_landmarks(target, reference, reference_rig, target_rig):
        """(target indices, reference indices) of the named landmarks: the target's vertex groups
        of those names, else its selection history; the reference's groups, else ICT's own."""
        named = named_landmarks_of(target, target_rig.neutral, f"the target {target.name!r}")
        reference_groups = mesh_data.vertex_groups_named(reference, LANDMARK_NAMES)
        reference_named = (landmarks_from_groups(reference_groups, reference_rig.neutral,
                                                 f"the reference {reference.name!r}") if reference_groups else None)
        return named_landmark_pairs(named, target_rig.vertex_count, reference_rig.neutral, reference_named)

    def _run(self, context, wm):
        target, reference = self._selection(context)
        started = time.perf_counter()
        matrix = mesh_data.frame_matrix(reference, target) if self.space == "WORLD" else None
        reference_rig = mesh_data.rig_from_object(reference, matrix)
        target_rig = mesh_data.rig_from_object(target)
        settings = self._settings(target, reference, reference_rig, target_rig)
        workspace = context.workspace
        k = len(reference_rig)
        wm.progress_begin(0, k)

        def progress(done: int, total: int) -> None:
            wm.progress_update(done)
            if workspace is not None:
                workspace.status_text_set(f"blendcore: {settings.method} transfer, {done} of {total} shape keys")

        result = transfer_keys(target_rig, reference_rig, settings, progress)
        written = mesh_data.write_shape_keys(target, result.names, result.positions,
                                             mesh_data.relative_key_names(reference), self.replace_existing,
                                             like=reference)
        via = " through a fitted correspondence" if result.correspondence is not None else ""
        if via and settings.fit_landmarks is not None:
            via += f" with {len(settings.fit_landmarks[0])} named landmarks"
        self.report({"INFO"}, f"blendcore: {len(written)} shape key{'s' if len(written) != 1 else ''} from "
                              f"{reference.name!r} onto {target.name!r} ({settings.method}{via}) in "
                              f"{time.perf_counter() - started:.2f} s")
        return {"FINISHED"}
