"""The Blender add-on (blendcore.blender) driven headless through bpy from PyPI (4.5 LTS).

The sample rig (data/sample/reference: a Basis and five keys) and the sample face
(data/sample/source_face.obj, same topology) become a reference and a target object; the
operator's keys are compared with what blendcore's Python API gives on the same float32
coordinates Blender holds (to 1e-6 of the face's size), for every method of the menu. Errors
must come back as Blender reports (bpy raises them as ``RuntimeError("Error: …")``) and leave
the target unchanged. Finally the extension zip (scripts/build_blender_extension.py, with the
session's self-contained wheel) passes Blender's own manifest validator and is installed into a
temporary Blender user folder by ``bpy.ops.extensions.package_install_files``, in a process that
cannot see this environment's blendcore, where it registers and runs.
"""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

import bpy  # noqa: E402  (bpy 4.5 LTS from PyPI; requirements-test.txt)

import blendcore as bc
import blendcore.blender as addon
from blendcore.blender.key_transfer import KeyTransferSettings, transfer_keys
from conftest import REPO, SAMPLE
from wheel_build import repaired_wheel

KEYS = ["eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthClose", "mouthSmile_L"]


# --- scene helpers -------------------------------------------------------------------------
def f32(a: np.ndarray) -> np.ndarray:
    """What Blender stores: float32 coordinates, back in float64."""
    return np.asarray(a, dtype=np.float32).astype(np.float64)


def make_mesh_object(name: str, rig: bc.BlendshapeSet) -> "bpy.types.Object":
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(rig.neutral.tolist(), [], [p.tolist() for p in rig.polygons])
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    if len(rig):
        obj.shape_key_add(name="Basis", from_mix=False)
        for key, positions in rig:
            block = obj.shape_key_add(name=key, from_mix=False)
            block.data.foreach_set("co", positions.astype(np.float32).ravel())
    return obj


def key_positions(obj, name: str) -> np.ndarray:
    flat = np.empty(len(obj.data.vertices) * 3, dtype=np.float32)
    obj.data.shape_keys.key_blocks[name].data.foreach_get("co", flat)
    return flat.reshape(-1, 3).astype(np.float64)


def key_names(obj):
    return None if obj.data is None or getattr(obj.data, "shape_keys", None) is None else \
        [b.name for b in obj.data.shape_keys.key_blocks]


def select(target, *others) -> None:
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    for obj in others:
        obj.select_set(True)
    if target is not None:
        target.select_set(True)
    bpy.context.view_layer.objects.active = target


def clear_scene() -> None:
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    bpy.context.view_layer.update()
    for data in (bpy.data.meshes, bpy.data.curves, bpy.data.shape_keys):
        for block in list(data):
            if block.users == 0 and hasattr(data, "remove"):
                data.remove(block)


# --- fixtures ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def registered():
    """The add-on registered from the source tree for this module's tests."""
    addon.register()
    yield
    addon.unregister()


@pytest.fixture(scope="module")
def rigs():
    """(reference, target) as Blender will hold them: float32 coordinates, quads kept."""
    reference = bc.read_blendshapes(SAMPLE / "reference")
    target = bc.read_blendshapes(SAMPLE / "source_face.obj")
    assert reference.names == KEYS and reference.same_topology(target)
    reference = bc.BlendshapeSet(f32(reference.neutral), reference.face_counts, reference.face_indices,
                                 reference.names, f32(reference.targets))
    target = bc.BlendshapeSet(f32(target.neutral), target.face_counts, target.face_indices)
    return reference, target


@pytest.fixture
def scene(registered, rigs):
    """A fresh scene with the reference and the target selected, the target active."""
    clear_scene()
    reference_rig, target_rig = rigs
    reference = make_mesh_object("reference", reference_rig)
    target = make_mesh_object("target", target_rig)
    select(target, reference)
    yield reference, target
    clear_scene()


def size_of(rig: bc.BlendshapeSet) -> float:
    return float(np.linalg.norm(rig.neutral.max(0) - rig.neutral.min(0)))


def assert_keys_match(target, names, expected, size) -> None:
    assert key_names(target) == ["Basis", *names]
    for i, name in enumerate(names):
        got = key_positions(target, name)
        np.testing.assert_allclose(got, expected[i], rtol=0, atol=1e-6 * size, err_msg=name)
        assert target.data.shape_keys.key_blocks[name].relative_key.name == "Basis"
        assert target.data.shape_keys.key_blocks[name].value == 0.0
    basis = key_positions(target, "Basis")
    moved = max(np.linalg.norm(expected[i] - basis, axis=1).max() for i in range(len(names)))
    assert moved > 1e-3 * size  # the keys really move: the comparison is not of Basis copies


# --- registration --------------------------------------------------------------------------
def test_register_adds_the_operator_panel_and_menu_entry(registered):
    assert hasattr(bpy.types, "BLENDCORE_OT_transfer_shape_keys")
    assert hasattr(bpy.types, "BLENDCORE_OT_animate_shape_keys")
    assert hasattr(bpy.types, "BLENDCORE_PT_shape_key_transfer")
    assert bpy.ops.blendcore.transfer_shape_keys.idname() == "BLENDCORE_OT_transfer_shape_keys"
    draw_functions = bpy.types.MESH_MT_shape_key_context_menu._dyn_ui_initialize()
    assert addon.ui.draw_menu_entry in draw_functions
    methods = {item.identifier for item in
               bpy.ops.blendcore.transfer_shape_keys.get_rna_type().properties["method"].enum_items}
    assert methods == {m.upper().replace("-", "_") for m in bc.methods.available_methods()}


def test_unregister_removes_everything_and_register_again_works(registered):
    addon.unregister()
    assert not hasattr(bpy.types, "BLENDCORE_OT_transfer_shape_keys")
    assert addon.ui.draw_menu_entry not in bpy.types.MESH_MT_shape_key_context_menu._dyn_ui_initialize()
    addon.register()
    assert hasattr(bpy.types, "BLENDCORE_OT_transfer_shape_keys")


# --- the transfer against the API ----------------------------------------------------------
def api_result(method: str, target_rig, reference_rig, **options) -> np.ndarray:
    """What blendcore's Python API gives, called directly (not through the registry)."""
    S, F = target_rig.neutral, target_rig.triangles
    n, Fr, refs = reference_rig.neutral, reference_rig.triangles, reference_rig.targets
    if method == "structure-aware":
        solver = bc.StructureAwareTransfer(S, F, lam=options.get("lam", 1.0),
                                           weighting=options.get("weighting", "uniform"))
        return solver.transfer_many(refs, reference_neutral=None if options.get("absolute") else n)
    if method == "delta":
        return bc.DeltaTransfer(S, F, n).transfer_many(refs)
    if method == "deformation":
        return bc.DeformationTransfer(S, F, n, Fr).transfer_many(refs)
    if method == "contact-aware":
        # The add-on, like the command line, takes the contact shapes from the rig: in the sample
        # rig the two blinks and mouthClose (tests/python/test_contact_shapes.py checks the finding).
        names = list(reference_rig.names)
        contact = refs[[names.index(c) for c in ("eyeBlink_L", "eyeBlink_R", "mouthClose")]]
        return bc.ContactAwareTransfer(S, F, n, Fr, contact_shapes=contact).transfer_many(refs)
    raise AssertionError(method)


@pytest.mark.parametrize("method, options", [
    ("structure-aware", {}),
    ("structure-aware", {"lam": 4.0, "weighting": "area", "absolute": True}),
    ("delta", {}),
    ("deformation", {}),
    ("contact-aware", {}),
])
def test_one_new_key_per_reference_key_equal_to_the_api(scene, rigs, method, options):
    reference_rig, target_rig = rigs
    reference, target = scene
    result = bpy.ops.blendcore.transfer_shape_keys(method=method.upper().replace("-", "_"), **options)
    assert result == {"FINISHED"}
    assert_keys_match(target, KEYS, api_result(method, target_rig, reference_rig, **options), size_of(target_rig))
    assert key_names(reference) == ["Basis", *KEYS]  # the reference is left alone


def test_expression_cloning_takes_landmarks_from_a_vertex_group(scene, rigs):
    reference_rig, target_rig = rigs
    reference, target = scene
    landmarks = np.linspace(0, target_rig.vertex_count - 1, 24).astype(np.int64)
    group = target.vertex_groups.new(name="landmarks")
    group.add(landmarks.tolist(), 1.0, "REPLACE")
    assert bpy.ops.blendcore.transfer_shape_keys(method="EXPRESSION_CLONING") == {"FINISHED"}
    expected = bc.ExpressionCloning(target_rig.neutral, target_rig.triangles, reference_rig.neutral,
                                    reference_rig.triangles, landmarks, landmarks).transfer_many(reference_rig.targets)
    assert_keys_match(target, KEYS, expected, size_of(target_rig))


def test_example_based_cloning_uses_the_targets_sculpted_keys(scene, rigs):
    reference_rig, target_rig = rigs
    reference, target = scene
    sculpted = {"jawOpen": target_rig.neutral + 0.8 * reference_rig.deltas[KEYS.index("jawOpen")],
                "eyeBlink_L": target_rig.neutral + 1.1 * reference_rig.deltas[KEYS.index("eyeBlink_L")]}
    target.shape_key_add(name="Basis", from_mix=False)
    for name, positions in sculpted.items():
        target.shape_key_add(name=name, from_mix=False).data.foreach_set("co", positions.astype(np.float32).ravel())
    examples = [n for n in sculpted]  # the target's key order
    source_keys = np.stack([f32(sculpted[n]) for n in examples])
    assert bpy.ops.blendcore.transfer_shape_keys(method="EXAMPLE_BASED") == {"FINISHED"}
    expected = bc.ExampleBasedCloning(target_rig.neutral, target_rig.triangles, source_keys, reference_rig.neutral,
                                      reference_rig.select(examples).targets).transfer_many(reference_rig.targets)
    # The sculpted keys are replaced in place; the others are added after them.
    names = examples + [n for n in KEYS if n not in sculpted]
    assert key_names(target) == ["Basis", *names]
    size = size_of(target_rig)
    for name in KEYS:
        np.testing.assert_allclose(key_positions(target, name), expected[KEYS.index(name)], rtol=0, atol=1e-6 * size)


def test_world_space_maps_the_reference_through_both_transforms(scene, rigs):
    reference_rig, target_rig = rigs
    reference, target = scene
    reference.location = (30.0, -4.0, 2.0)
    reference.scale = (2.0, 2.0, 2.0)
    target.location = (-5.0, 0.0, 0.0)
    bpy.context.view_layer.update()
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", space="WORLD") == {"FINISHED"}
    # Relative to the target, the reference is twice as large: its deltas arrive doubled.
    doubled = target_rig.neutral[None] + 2.0 * reference_rig.deltas
    assert_keys_match(target, KEYS, doubled, size_of(target_rig))

    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", space="OBJECT") == {"FINISHED"}
    assert_keys_match(target, KEYS, target_rig.neutral[None] + reference_rig.deltas, size_of(target_rig))


def test_a_key_relative_to_another_key_stays_relative_to_its_copy(scene):
    reference, target = scene
    blocks = reference.data.shape_keys.key_blocks
    blocks["mouthClose"].relative_key = blocks["jawOpen"]
    blocks["jawOpen"].slider_max = 2.5
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA") == {"FINISHED"}
    out = target.data.shape_keys.key_blocks
    assert out["mouthClose"].relative_key.name == "jawOpen"
    assert out["jawOpen"].relative_key.name == "Basis"
    assert out["jawOpen"].slider_max == pytest.approx(2.5)


def test_replace_existing_off_adds_numbered_keys(scene):
    reference, target = scene
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA") == {"FINISHED"}
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", replace_existing=False) == {"FINISHED"}
    assert key_names(target) == ["Basis", *KEYS, *[k + ".001" for k in KEYS]]
    np.testing.assert_array_equal(key_positions(target, "jawOpen"), key_positions(target, "jawOpen.001"))


def test_progress_is_reported_per_batch_and_batches_do_not_change_the_result(rigs):
    reference_rig, target_rig = rigs
    calls = []
    result = transfer_keys(target_rig, reference_rig, KeyTransferSettings(batch=2), lambda d, t: calls.append((d, t)))
    assert calls == [(0, 5), (2, 5), (4, 5), (5, 5)]
    whole = transfer_keys(target_rig, reference_rig, KeyTransferSettings(batch=8))
    np.testing.assert_allclose(result.positions, whole.positions, rtol=0, atol=1e-12 * size_of(target_rig))


# --- errors as Blender reports -------------------------------------------------------------
def _no_reference(reference, target):
    select(target)
    return "no reference selected"


def _reference_without_keys(reference, target):
    reference.shape_key_clear()
    return "has no shape keys besides its Basis"


def _active_is_not_a_mesh(reference, target):
    empty = bpy.data.objects.new("empty", None)
    bpy.context.scene.collection.objects.link(empty)
    select(empty, reference, target)
    return "'empty' is a empty, not a mesh"


def _reference_is_not_a_mesh(reference, target):
    curve = bpy.data.objects.new("curve", bpy.data.curves.new("curve", "CURVE"))
    bpy.context.scene.collection.objects.link(curve)
    select(target, curve)
    return "the reference 'curve' is a curve, not a mesh"


def _two_references(reference, target):
    other = bpy.data.objects.new("other", reference.data)
    bpy.context.scene.collection.objects.link(other)
    select(target, reference, other)
    return "2 objects are selected besides the target"


def _nothing_active(reference, target):
    select(None, reference, target)
    return "no active object"


def _in_edit_mode(reference, target):
    bpy.ops.object.mode_set(mode="EDIT")
    return "switch to Object Mode first"


@pytest.mark.parametrize("make_bad", [_no_reference, _reference_without_keys, _active_is_not_a_mesh,
                                      _reference_is_not_a_mesh, _two_references, _nothing_active,
                                      _in_edit_mode])
def test_bad_selections_are_reported_and_cancelled(scene, make_bad):
    reference, target = scene
    message = make_bad(reference, target)
    with pytest.raises(RuntimeError) as caught:
        bpy.ops.blendcore.transfer_shape_keys()
    text = str(caught.value)
    assert text.startswith("Error: ") and message in text, text  # a report, not a traceback
    assert "Traceback" not in text
    assert key_names(target) is None  # nothing written


# --- animating shape keys from a take ------------------------------------------------------
LIVE_LINK = SAMPLE / "motion" / "live_link_face.csv"


@pytest.fixture
def rig_object(registered, rigs):
    """The sample rig (a Basis and five keys) as the active object of a fresh scene."""
    clear_scene()
    obj = make_mesh_object("rig", rigs[0])
    select(obj)
    yield obj
    clear_scene()
    for action in list(bpy.data.actions):
        bpy.data.actions.remove(action)


def assert_keys_play(obj, animation, first_frame: int = 1) -> None:
    """Every animated key holds the take's weight at three frames, and halfway between two frames
    the linear interpolation."""
    scene = bpy.context.scene
    blocks = obj.data.shape_keys.key_blocks
    moved = 0.0
    for i in (0, animation.frame_count // 3, animation.frame_count - 1):
        scene.frame_set(first_frame + i)
        for name in animation.names:
            assert blocks[name].value == pytest.approx(animation.curve(name)[i], abs=1e-6), (name, i)
            moved = max(moved, abs(animation.curve(name)[i]))
    assert moved > 0.1  # the take really moves at the frames looked at
    i = animation.frame_count // 3
    scene.frame_set(first_frame + i, subframe=0.5)
    for name in animation.names:
        halfway = 0.5 * (animation.curve(name)[i] + animation.curve(name)[i + 1])
        assert blocks[name].value == pytest.approx(halfway, abs=1e-6), name


def test_animate_shape_keys_from_a_live_link_take(rig_object):
    assert bpy.ops.blendcore.animate_shape_keys(filepath=str(LIVE_LINK), first_frame=11) == {"FINISHED"}
    animation, report = bc.read_weight_curves(LIVE_LINK).match(KEYS)
    assert sorted(report.matched) == sorted(KEYS) and not report.unanimated_shapes
    scene = bpy.context.scene
    assert scene.render.fps / scene.render.fps_base == pytest.approx(animation.fps)  # 60 fps, not Blender's 24
    assert (scene.frame_start, scene.frame_end) == (11, 10 + animation.frame_count)
    action = rig_object.data.shape_keys.animation_data.action
    assert action.name == "rig live_link_face"
    assert sorted(c.data_path for c in action.fcurves) == sorted(f'key_blocks["{n}"].value' for n in KEYS)
    assert_keys_play(rig_object, animation.select(KEYS), first_frame=11)


def test_animate_shape_keys_from_a_blendcore_animation_file(rig_object, rigs, tmp_path):
    """What `blendcore animate` writes (a .glb with a weights channel) plays the same; a shape of
    the file the object lacks is reported, the rest still plays."""
    animation, _ = bc.read_weight_curves(LIVE_LINK).match(KEYS)
    path = tmp_path / "take.glb"
    bc.write_blendshapes(path, rigs[0], animation=animation)
    bpy.context.scene.render.fps = 24
    rig_object.shape_key_remove(rig_object.data.shape_keys.key_blocks["mouthSmile_L"])
    assert bpy.ops.blendcore.animate_shape_keys(filepath=str(path)) == {"FINISHED"}
    assert bpy.context.scene.render.fps == 60
    assert_keys_play(rig_object, animation.select(KEYS[:4]))


@pytest.mark.parametrize("make_bad, message", [
    (lambda obj, tmp: (obj.shape_key_clear(), LIVE_LINK)[1], "no shape keys besides its Basis"),
    (lambda obj, tmp: tmp / "missing.csv", "no such file"),
    (lambda obj, tmp: (tmp / "take.txt", (tmp / "take.txt").write_text("x"))[0], "not a take blendcore reads"),
    (lambda obj, tmp: (tmp / "hot.csv", (tmp / "hot.csv").write_text("frame,jawOpen\n0,0.5\n1,1.5\n"))[0],
     "outside [0, 1]"),
    (lambda obj, tmp: (tmp / "other.csv", (tmp / "other.csv").write_text("frame,tongueOut\n0,0.5\n1,0.6\n"))[0],
     "tongueOut"),
])
def test_bad_takes_are_reported_and_change_nothing(rig_object, tmp_path, make_bad, message):
    path = make_bad(rig_object, tmp_path)
    with pytest.raises(RuntimeError) as caught:
        bpy.ops.blendcore.animate_shape_keys(filepath=str(path))
    text = str(caught.value)
    assert text.startswith("Error: ") and message in text and "Traceback" not in text, text
    keys = rig_object.data.shape_keys
    assert keys is None or keys.animation_data is None or keys.animation_data.action is None


def test_out_of_range_weights_play_clipped_when_asked(rig_object, tmp_path):
    path = tmp_path / "hot.csv"
    path.write_text("frame,jawOpen\n0,0.5\n1,1.5\n2,0.25\n")
    assert bpy.ops.blendcore.animate_shape_keys(filepath=str(path), clip=True) == {"FINISHED"}
    bpy.context.scene.frame_set(2)
    assert rig_object.data.shape_keys.key_blocks["jawOpen"].value == pytest.approx(1.0)


def cropped(rig: bc.BlendshapeSet, drop: int = 200):
    """The rig's neutral without its last ``drop`` polygons and the vertices only they used:
    another topology. Returns (mesh, the kept vertices' indices in ``rig``)."""
    counts = rig.face_counts[:-drop]
    indices = rig.face_indices[:int(counts.sum())]
    used = np.unique(indices)
    remap = np.full(rig.vertex_count, -1)
    remap[used] = np.arange(len(used))
    return bc.BlendshapeSet(rig.neutral[used], counts, remap[indices]), used


def test_a_fit_that_fails_on_another_topology_is_reported(scene, rigs):
    reference_rig, target_rig = rigs
    reference, target = scene
    # a sphere has another topology and no face: the correspondence fit refuses it, and the
    # operator reports the fit's reason the way Blender reports errors, adding no key
    import trimesh

    ball = trimesh.creation.icosphere(subdivisions=3, radius=9.0)
    smaller = make_mesh_object("smaller", bc.BlendshapeSet.from_triangles(ball.vertices, ball.faces))
    select(smaller, reference)
    with pytest.raises(RuntimeError, match=r"^Error: blendcore: the correspondence fit failed: .*"):
        bpy.ops.blendcore.transfer_shape_keys(method="DELTA")
    assert key_names(smaller) is None
    # structure-aware needs no correspondence: it works on the other topology.
    assert bpy.ops.blendcore.transfer_shape_keys(method="STRUCTURE_AWARE") == {"FINISHED"}
    assert key_names(smaller) == ["Basis", *KEYS]


def test_another_topology_goes_through_fit_correspondence(scene, rigs, monkeypatch):
    """Where blendcore has fit_correspondence, delta/deformation/contact-aware transfer onto another
    topology use it: the add-on fits once on (target, reference) and passes correspondence= on.
    The fit is replaced here by the exact correspondence of a cropped copy (every target vertex
    is a reference vertex), so the keys must equal the API's through that correspondence and
    the reference's own displacements at those vertices."""
    reference_rig, target_rig = rigs
    reference, target = scene
    small, used = cropped(target_rig)
    # one piece: the crop's small separate bits would be parts, fitted apart (test_parts.py)
    from blendcore.parts.components import face_components

    keep = np.flatnonzero(face_components(small) == 0)
    counts = small.face_counts[keep]
    starts = np.concatenate([[0], np.cumsum(small.face_counts)[:-1]])
    corners = np.concatenate([small.face_indices[starts[k]:starts[k] + small.face_counts[k]] for k in keep])
    inner, local = np.unique(corners, return_inverse=True)
    small, used = bc.BlendshapeSet(small.neutral[inner], counts, local), used[inner]
    smaller = make_mesh_object("smaller", small)
    select(smaller, reference)
    F_r = reference_rig.triangles
    # For each kept vertex, a reference triangle that has it as a corner, with weight 1 there.
    corner_of = np.full(reference_rig.vertex_count, -1)
    corner_at = np.zeros(reference_rig.vertex_count, dtype=np.int64)
    for corner in range(3):
        free = corner_of[F_r[:, corner]] < 0
        corner_of[F_r[free, corner]] = np.nonzero(free)[0]
        corner_at[F_r[free, corner]] = corner
    barycentric = np.zeros((len(used), 3))
    barycentric[np.arange(len(used)), corner_at[used]] = 1.0
    exact = bc.Correspondence(corner_of[used], barycentric, np.ones(len(used), bool), 1.0, np.eye(3), np.zeros(3),
                              reference_rig.neutral, F_r)
    calls = []

    def fit_correspondence(source_V, source_F, reference_V, reference_F):
        calls.append((source_V, source_F, reference_V, reference_F))
        return exact

    monkeypatch.setattr(bc, "fit_correspondence", fit_correspondence, raising=False)
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA") == {"FINISHED"}
    (source_V, source_F, reference_V, reference_F), = calls
    np.testing.assert_array_equal(source_V, small.neutral)
    np.testing.assert_array_equal(source_F, small.triangles)
    np.testing.assert_array_equal(reference_V, reference_rig.neutral)
    np.testing.assert_array_equal(reference_F, F_r)
    expected = bc.DeltaTransfer(small.neutral, small.triangles, reference_rig.neutral,
                                correspondence=exact).transfer_many(reference_rig.targets)
    assert_keys_match(smaller, KEYS, expected, size_of(small))
    own = small.neutral[None] + reference_rig.deltas[:, used]
    np.testing.assert_allclose(expected, own, rtol=0, atol=1e-6 * size_of(small))


def test_a_degenerate_target_is_reported_not_raised(scene, rigs):
    reference_rig, target_rig = rigs
    reference, target = scene
    flat = target_rig.neutral.copy()
    flat[target_rig.face_indices[:3]] = flat[target_rig.face_indices[0]]  # collapse the first face
    target.data.vertices.foreach_set("co", flat.astype(np.float32).ravel())
    target.data.update()
    with pytest.raises(RuntimeError, match=r"^Error: blendcore: .*degenerate"):
        bpy.ops.blendcore.transfer_shape_keys(method="STRUCTURE_AWARE")
    assert key_names(target) is None


# --- named landmarks ---------------------------------------------------------------------
def test_landmarks_from_groups_take_one_vertex_or_the_one_nearest_the_centre():
    from blendcore.blender.key_transfer import landmarks_from_groups

    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0.9, 0.1, 0], [5, 5, 5]], dtype=float)
    got = landmarks_from_groups({"chin": [4], "nose_tip": [0, 1, 2, 3], "other": [1]}, V)
    assert got == {"nose_tip": 1, "chin": 4}  # the set's order; names outside the set are not groups of it
    with pytest.raises(ValueError, match=r"the vertex group 'chin' of the target holds no vertex"):
        landmarks_from_groups({"chin": []}, V)


def test_landmarks_from_the_selection_need_all_eight_in_order():
    from blendcore.blender.key_transfer import landmarks_from_selection

    assert landmarks_from_selection(range(10, 18)) == dict(zip(bc.LANDMARK_NAMES, range(10, 18)))
    with pytest.raises(ValueError, match=r"need the 8 vertices selected one by one on the target, in this order: "
                                         r"eye_outer_right, eye_inner_right, .*, chin; 3 are in its selection"):
        landmarks_from_selection([1, 2, 3])
    with pytest.raises(ValueError, match="holds a vertex twice"):
        landmarks_from_selection([1, 2, 3, 4, 5, 6, 7, 1])


@pytest.fixture
def new_head_scene(registered, rigs):
    """The sample rig as the reference, the sample head of another topology as the target, with
    the head's named landmarks (from its Multi-PIE ones); bc.fit_correspondence spied on."""
    clear_scene()
    reference_rig, _ = rigs
    head = bc.read_blendshapes(SAMPLE / "new_head.obj")
    head = bc.BlendshapeSet(f32(head.neutral), head.face_counts, head.face_indices)
    reference = make_mesh_object("reference", reference_rig)
    target = make_mesh_object("head", head)
    select(target, reference)
    named = bc.named_landmarks.from_multi_pie(np.array((SAMPLE / "new_head_landmarks.txt").read_text().split(),
                                                       dtype=np.int64))
    yield reference, target, head, named
    clear_scene()


@pytest.fixture
def fit_calls(monkeypatch):
    real = bc.fit_correspondence
    calls = []

    def spy(*args, **kwargs):
        calls.append(kwargs)
        return real(*args, **kwargs)

    monkeypatch.setattr(bc, "fit_correspondence", spy)
    return calls


def test_named_landmarks_from_vertex_groups_guide_the_fit(new_head_scene, fit_calls):
    reference, target, head, named = new_head_scene
    for name in ("nose_tip", "chin", "mouth_corner_left", "eye_outer_right"):
        target.vertex_groups.new(name=name).add([named[name]], 1.0, "REPLACE")
    # a painted patch: the vertex nearest to the centre of the patch is the landmark
    ring = np.argsort(np.linalg.norm(head.neutral - head.neutral[named["eye_outer_left"]], axis=1))[:7]
    target.vertex_groups.new(name="eye_outer_left").add(ring.tolist(), 1.0, "REPLACE")
    centre = head.neutral[ring].mean(axis=0)
    patch_vertex = int(ring[np.argmin(np.linalg.norm(head.neutral[ring] - centre, axis=1))])
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True) == {"FINISHED"}
    (kwargs,) = fit_calls
    ict = bc.named_landmarks.ict_reference_landmarks()
    order = ["eye_outer_right", "eye_outer_left", "nose_tip", "mouth_corner_left", "chin"]
    expected = {**named, "eye_outer_left": patch_vertex}
    assert kwargs["source_landmarks"].tolist() == [expected[n] for n in order]
    assert kwargs["reference_landmarks"].tolist() == [ict[n] for n in order]  # the reference is ICT's face
    assert key_names(target) == ["Basis", *KEYS]
    # without the option the groups are not read
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA") == {"FINISHED"}
    assert "source_landmarks" not in fit_calls[-1]


def test_named_landmarks_from_vertices_selected_in_order(new_head_scene, fit_calls):
    import bmesh

    reference, target, head, named = new_head_scene
    bpy.context.view_layer.objects.active = target
    bpy.ops.object.mode_set(mode="EDIT")
    bm = bmesh.from_edit_mesh(target.data)
    bm.verts.ensure_lookup_table()
    for v in bm.verts:
        v.select = False
    for name in bc.LANDMARK_NAMES:  # clicked one by one, in the documented order
        bm.verts[named[name]].select = True
        bm.select_history.add(bm.verts[named[name]])
    bmesh.update_edit_mesh(target.data)
    bpy.ops.object.mode_set(mode="OBJECT")
    select(target, reference)
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True) == {"FINISHED"}
    (kwargs,) = fit_calls
    assert kwargs["source_landmarks"].tolist() == [named[n] for n in bc.LANDMARK_NAMES]
    # the fitted reference's landmark vertices sit on the head's (the fit the operator ran)
    corr = bc.fit_correspondence(head.neutral, head.triangles, reference_positions(reference), REFERENCE_F[0],
                                 **kwargs)
    ict = bc.named_landmarks.ict_reference_landmarks()
    miss = [np.linalg.norm(corr.fitted_reference[ict[n]] - head.neutral[named[n]]) for n in bc.LANDMARK_NAMES]
    assert max(miss) < 0.1, miss  # 1 mm


def reference_positions(obj):
    return key_positions(obj, "Basis")


REFERENCE_F = [bc.read_blendshapes(SAMPLE / "reference").triangles]


def test_named_landmarks_that_are_missing_or_bad_are_reported(new_head_scene, fit_calls):
    reference, target, head, named = new_head_scene
    with pytest.raises(RuntimeError, match=r"^Error: named landmarks: the target 'head' has no vertex group named "
                                           r"eye_outer_right, .* and no vertices selected one by one"):
        bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True)
    target.vertex_groups.new(name="nose_tip").add([named["nose_tip"]], 1.0, "REPLACE")
    target.vertex_groups.new(name="chin").add([named["chin"]], 1.0, "REPLACE")
    with pytest.raises(RuntimeError, match=r"^Error: blendcore: landmarks: 2 landmarks given, at least 3"):
        bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True)
    target.vertex_groups.new(name="mouth_corner_left")
    with pytest.raises(RuntimeError, match=r"the vertex group 'mouth_corner_left' of the target 'head' holds no "
                                           r"vertex"):
        bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True)
    assert key_names(target) is None and not fit_calls


def test_a_reference_other_than_ict_needs_its_own_landmark_groups(new_head_scene, rigs, fit_calls):
    reference, target, head, named = new_head_scene
    reference_rig, _ = rigs
    for name in ("nose_tip", "chin", "mouth_corner_left"):
        target.vertex_groups.new(name=name).add([named[name]], 1.0, "REPLACE")
    # another reference: the sample rig with its vertices in another order (ICT's indices mean nothing there)
    order = np.random.default_rng(1).permutation(reference_rig.vertex_count)   # new vertex k is old order[k]
    new_index = np.argsort(order)
    shuffled = bc.BlendshapeSet(reference_rig.neutral[order], reference_rig.face_counts,
                                new_index[reference_rig.face_indices], reference_rig.names,
                                reference_rig.targets[:, order])
    stranger = make_mesh_object("stranger", shuffled)
    select(target, stranger)
    with pytest.raises(RuntimeError, match=r"the reference \(9409 vertices\) is not ICT-FaceKit's face.*vertex "
                                           r"groups named like the target's \(nose_tip, mouth_corner_left, chin\)"):
        bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True)
    ict = bc.named_landmarks.ict_reference_landmarks()
    for name in ("nose_tip", "chin", "mouth_corner_left"):
        stranger.vertex_groups.new(name=name).add([int(new_index[ict[name]])], 1.0, "REPLACE")
    assert bpy.ops.blendcore.transfer_shape_keys(method="DELTA", use_landmarks=True) == {"FINISHED"}
    (kwargs,) = fit_calls
    names = ["nose_tip", "mouth_corner_left", "chin"]
    assert kwargs["source_landmarks"].tolist() == [named[n] for n in names]
    assert kwargs["reference_landmarks"].tolist() == [int(new_index[ict[n]]) for n in names]


# --- the extension zip in a stock Blender --------------------------------------------------
BLENDER_EXT = Path(bpy.utils.system_resource("SCRIPTS")) / "addons_core" / "bl_pkg" / "cli" / "blender_ext.py"

INSTALL_AND_RUN = r'''
import importlib.machinery, json, os, site, sys

# Blender without blendcore: hide this environment's blendcore, so that only the extension's
# bundled wheel can provide it.
hidden = {os.path.realpath(p) for p in site.getsitepackages() + [site.getusersitepackages()]}
hidden |= {os.path.realpath(p) for p in sys.path if os.path.isdir(os.path.join(p, "blendcore"))
           and "extensions" not in p}

class HideInstalledBlendcore:
    @staticmethod
    def find_spec(name, path=None, target=None):
        if name != "blendcore":
            return None
        paths = [p for p in sys.path if os.path.realpath(p) not in hidden]
        spec = importlib.machinery.PathFinder.find_spec(name, paths)
        if spec is None:
            raise ModuleNotFoundError("No module named 'blendcore'", name=name)
        return spec

sys.meta_path.insert(0, HideInstalledBlendcore)
try:
    import blendcore
    raise SystemExit("blendcore is importable before the extension is installed")
except ModuleNotFoundError:
    pass

import bpy
import numpy as np

result = bpy.ops.extensions.package_install_files(filepath=sys.argv[1], repo="user_default",
                                                  enable_on_install=True)
import blendcore
out = {"install": sorted(result), "blendcore_file": blendcore.__file__,
       "addons": sorted(bpy.context.preferences.addons.keys()),
       "registered": hasattr(bpy.types, "BLENDCORE_OT_transfer_shape_keys"),
       "arkit_registered": hasattr(bpy.types, "BLENDCORE_OT_add_arkit_shape_keys")}
# the shipped reference rig loads from the installed wheel (what Add ARKit Shape Keys transfers)
ict = blendcore.reference_rig("ict")
out["ict"] = [len(ict.parts), len(ict.names), blendcore.reference_rigs.__file__]

# A small grid with one key on the reference, and the same grid as target.
n = 6
xy = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2).astype(float)
V = np.column_stack([xy, 0.1 * np.sin(xy[:, 0])])
faces = [(i * n + j, (i + 1) * n + j, (i + 1) * n + j + 1, i * n + j + 1) for i in range(n - 1) for j in range(n - 1)]
objs = []
for name in ("reference", "target"):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(V.tolist(), [], faces)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    objs.append(obj)
reference, target = objs
reference.shape_key_add(name="Basis")
key = reference.shape_key_add(name="lift")
lifted = V.copy(); lifted[:, 2] += 0.5 * (xy[:, 0] == 2)
key.data.foreach_set("co", lifted.astype(np.float32).ravel())
for obj in bpy.context.scene.objects:
    obj.select_set(False)
reference.select_set(True); target.select_set(True)
bpy.context.view_layer.objects.active = target
out["run"] = sorted(bpy.ops.blendcore.transfer_shape_keys(method="DELTA"))
flat = np.empty(len(V) * 3, np.float32)
target.data.shape_keys.key_blocks["lift"].data.foreach_get("co", flat)
out["max_error"] = float(np.abs(flat.reshape(-1, 3) - lifted).max())
out["keys"] = [b.name for b in target.data.shape_keys.key_blocks]
print("RESULT " + json.dumps(out))
'''


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("extension")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([sys.executable, str(REPO / "scripts" / "build_blender_extension.py"),
                           "--wheel", str(repaired_wheel()), "--output-dir", str(out)], env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr
    return Path(done.stdout.strip().splitlines()[-1])


def test_the_extension_zip_holds_a_valid_manifest_and_every_wheel(extension_zip):
    archive = zipfile.ZipFile(extension_zip)
    names = archive.namelist()
    manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert manifest["schema_version"] == "1.0.0" and manifest["id"] == "blendcore"
    assert manifest["version"] == project["version"] and manifest["type"] == "add-on"
    assert manifest["blender_version_min"] == "4.2.0" and manifest["license"] == ["SPDX:MIT"]
    assert manifest["platforms"] == ["linux-x64"]
    assert "Read motion takes" in manifest["permissions"]["files"]  # the animate operator reads a file
    wheels = [Path(w).name for w in manifest["wheels"]]
    assert sorted("wheels/" + w for w in wheels) == sorted(n for n in names if n.endswith(".whl"))
    projects = {w.split("-")[0].lower() for w in wheels}
    assert {"blendcore", "scipy", "pygltflib", "tqdm"} <= projects
    assert "numpy" not in projects  # Blender's own NumPy is used
    assert all("-cp311-" in w or w.endswith("-none-any.whl") for w in wheels), wheels
    assert "__init__.py" in names
    # the blendcore wheel inside carries the shipped reference rig that Add ARKit Shape Keys uses
    (blendcore_wheel,) = [n for n in names if Path(n).name.startswith("blendcore-")]
    with zipfile.ZipFile(io.BytesIO(archive.read(blendcore_wheel))) as wheel:
        assert "blendcore/data/ict_reference.npz" in wheel.namelist()
    # Blender's own validator (bl_pkg's command-line tool, as `blender --command extension validate`).
    done = subprocess.run([sys.executable, str(BLENDER_EXT), "validate", str(extension_zip)],
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert done.returncode == 0, done.stdout
    assert "Success" in done.stdout, done.stdout


def test_the_extension_installs_registers_and_runs_in_a_blender_without_blendcore(extension_zip, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender-user")
    script = tmp_path / "install_and_run.py"
    script.write_text(INSTALL_AND_RUN)
    done = subprocess.run([sys.executable, str(script), str(extension_zip)], env=env, cwd=tmp_path,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-3000:] + done.stderr[-3000:]
    result = json.loads(lines[-1][len("RESULT "):])
    assert result["install"] == ["FINISHED"]
    site = tmp_path / "blender-user" / "extensions" / ".local"
    assert Path(result["blendcore_file"]).resolve().is_relative_to(site.resolve()), result["blendcore_file"]
    assert "bl_ext.user_default.blendcore" in result["addons"]
    assert result["registered"] and result["arkit_registered"] and result["run"] == ["FINISHED"]
    parts, shapes, module = result["ict"]
    assert (parts, shapes) == (18, 53) and Path(module).resolve().is_relative_to(site.resolve())
    assert result["keys"] == ["Basis", "lift"] and result["max_error"] < 1e-6
