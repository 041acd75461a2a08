"""``bpy.ops.blendcore.add_arkit_shape_keys`` (blendcore.blender.arkit_operator) driven headless
through bpy 4.5 in this process, as test_blender_addon.py does (registered for the module and
unregistered after it, so the interpreter can exit).

The character is MakeHuman's head with its nine helper parts (data/realheads/characters.py,
``mh-head-parts``), one Blender object per part, placed as an importer places a y-up
decimetre model: turned to Blender's z up and scaled to metres (object transforms, the meshes
as the file has them), in a scene whose unit is the metre. One run of the operator (all 53 shapes)
is shared by the assertions; it is compared with ``bc.transfer_rig("ict", …)`` on the same
character read from the same objects (``character_from_objects``): the skin's ``jawOpen`` slider
moves the lower teeth's evaluated vertices (through their driver) to the API's lower teeth, the
upper teeth stay, the lashes follow ``eyeBlink_L``. Errors (nothing active, a non-mesh, a sphere
the fit refuses, keys already there) are Blender reports adding no key to any object.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

import bpy  # noqa: E402  (bpy 4.5 LTS from PyPI; requirements-test.txt)

import blendcore as bc
import blendcore.blender as addon
from blendcore import rig_transfer
from blendcore.blender.character_keys import character_from_objects
from conftest import REPO

sys.path.insert(0, str(REPO / "data" / "realheads"))
import characters  # noqa: E402

SKIN = "head"
LOWER_TEETH, UPPER_TEETH, TONGUE = "helper-lower-teeth", "helper-upper-teeth", "helper-tongue"
LASHES = "helper-l-eyelashes-1"  # the character's left upper lashes: they follow eyeBlink_L
#: MakeHuman's y-up decimetres -> Blender's z up, metres
TURN = (np.pi / 2, 0.0, 0.0)
TO_METRES = 0.1
LOCATION = (0.3, -0.2, -0.5)


# --- scene helpers -------------------------------------------------------------------------
def make_object(name: str, mesh: bc.BlendshapeSet, scale: float = TO_METRES, parent=None):
    data = bpy.data.meshes.new(name)
    data.from_pydata(mesh.neutral.tolist(), [], [p.tolist() for p in mesh.polygons])
    data.update()
    obj = bpy.data.objects.new(name, data)
    bpy.context.scene.collection.objects.link(obj)
    obj.rotation_euler = TURN
    obj.scale = (scale, scale, scale)
    obj.location = LOCATION
    if parent is not None:
        obj.parent = parent
    return obj


def make_character(character: bc.Character, scale: float = TO_METRES):
    objects = {p.name: make_object(p.name, p.mesh, scale) for p in character.parts}
    bpy.context.view_layer.update()
    return objects


def select(active, *others) -> None:
    for obj in bpy.context.scene.objects:
        obj.select_set(False)
    for obj in others:
        obj.select_set(True)
    if active is not None:
        active.select_set(True)
    bpy.context.view_layer.objects.active = active


def clear_scene() -> None:
    if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
        bpy.ops.object.mode_set(mode="OBJECT")
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for data in (bpy.data.meshes, bpy.data.shape_keys):
        for block in list(data):
            if block.users == 0:
                data.remove(block)
    bpy.context.scene.unit_settings.scale_length = 1.0
    bpy.context.view_layer.update()


def key_names(obj):
    keys = obj.data.shape_keys
    return None if keys is None else [b.name for b in keys.key_blocks]


def evaluated_world(obj) -> np.ndarray:
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = obj.evaluated_get(depsgraph).to_mesh()
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    obj.evaluated_get(depsgraph).to_mesh_clear()
    world = np.array(obj.matrix_world, dtype=np.float64)
    return co.reshape(-1, 3).astype(np.float64) @ world[:3, :3].T + world[:3, 3]


def with_slider(skin, name: str, objects) -> dict:
    """Every object's evaluated world positions with the skin's key ``name`` at 1."""
    block = skin.data.shape_keys.key_blocks[name]
    block.value = 1.0
    bpy.context.view_layer.update()
    try:
        return {obj.name: evaluated_world(obj) for obj in objects}
    finally:
        block.value = 0.0
        bpy.context.view_layer.update()


def run_refused(**options) -> str:
    with pytest.raises(RuntimeError) as caught:
        bpy.ops.blendcore.add_arkit_shape_keys(**options)
    text = str(caught.value)
    assert text.startswith("Error: ") and "Traceback" not in text, text
    return text


# --- fixtures ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def registered():
    addon.register()
    yield
    addon.unregister()


@pytest.fixture(scope="module")
def mh():
    return characters.build("mh-head-parts")


@pytest.fixture(scope="module")
def keyed(registered, mh):
    """The operator run once on the MakeHuman character in metres (all 53 shapes), the API's
    transfer of the same character (jawOpen and eyeBlink_L), and what the sliders move."""
    clear_scene()
    objects = make_character(mh)
    skin = objects[SKIN]
    select(skin, *[o for n, o in objects.items() if n != SKIN])
    character = character_from_objects(list(objects.values()))
    rest = {name: evaluated_world(obj) for name, obj in objects.items()}
    result = bpy.ops.blendcore.add_arkit_shape_keys()
    api, report = bc.transfer_rig("ict", character, shapes=["jawOpen", "eyeBlink_L"], parts={SKIN: "skin"})
    moved = {name: with_slider(skin, name, objects.values()) for name in ("jawOpen", "eyeBlink_L")}
    yield {"result": result, "objects": objects, "character": character, "api": api, "report": report,
           "rest": rest, "moved": moved}
    clear_scene()


@pytest.fixture
def scene(registered, mh):
    """A fresh scene with the MakeHuman character (no keys), the head active, the rest selected."""
    clear_scene()
    objects = make_character(mh)
    select(objects[SKIN], *[o for n, o in objects.items() if n != SKIN])
    yield objects
    clear_scene()


# --- registration --------------------------------------------------------------------------
def test_the_operator_is_registered_with_the_others(registered):
    assert bpy.ops.blendcore.add_arkit_shape_keys.idname() == "BLENDCORE_OT_add_arkit_shape_keys"
    assert hasattr(bpy.types, "BLENDCORE_OT_transfer_shape_keys")  # the two-object operator stays
    assert hasattr(bpy.types, "BLENDCORE_PT_shape_key_transfer")
    properties = bpy.ops.blendcore.add_arkit_shape_keys.get_rna_type().properties
    assert {"use_children", "replace_existing", "use_landmarks", "part_kinds", "shapes", "force"} <= \
        set(properties.keys())
    assert properties["shapes"].default == ""  # all 53 by default


# --- the whole character -------------------------------------------------------------------
def test_every_keyed_part_has_the_53_arkit_keys(keyed):
    assert keyed["result"] == {"FINISHED"}
    names = bc.reference_rig("ict").names
    assert len(names) == 53 and "jawOpen" in names and "eyeBlink_L" in names
    kinds = keyed["report"].parts
    assert kinds[SKIN] == "skin" and kinds[LOWER_TEETH] == "jaw" and kinds[TONGUE] == "jaw"
    assert kinds[UPPER_TEETH] == "skull" and kinds[LASHES] == "surface"
    assert kinds["helper-l-eye"] == "eye_left" and kinds["helper-r-eye"] == "eye_right"
    for name, obj in keyed["objects"].items():
        if kinds[name] in (None, "static"):
            assert key_names(obj) is None, name
        else:
            assert key_names(obj) == ["Basis", *names], name


def test_the_skin_keys_drive_every_other_part(keyed):
    skin = keyed["objects"][SKIN]
    assert skin.data.shape_keys.animation_data is None or not skin.data.shape_keys.animation_data.drivers
    for name, obj in keyed["objects"].items():
        if name == SKIN:
            continue
        drivers = obj.data.shape_keys.animation_data.drivers
        assert len(drivers) == 53
        variable = drivers.find('key_blocks["jawOpen"].value').driver.variables[0]
        assert variable.targets[0].id == skin.data.shape_keys
        assert variable.targets[0].data_path == 'key_blocks["jawOpen"].value'


def test_jaw_open_on_the_skin_moves_the_lower_teeth_as_the_api_does(keyed):
    api, moved, rest = keyed["api"], keyed["moved"]["jawOpen"], keyed["rest"]
    teeth = api.part(LOWER_TEETH).mesh
    expected = teeth["jawOpen"]
    assert np.linalg.norm(expected - teeth.neutral, axis=1).max() > 0.003  # the jaw opens (> 3 mm, metres)
    np.testing.assert_allclose(rest[LOWER_TEETH], teeth.neutral, rtol=0, atol=1e-5)
    np.testing.assert_allclose(moved[LOWER_TEETH], expected, rtol=0, atol=1e-5)
    np.testing.assert_allclose(moved[TONGUE], api.part(TONGUE).mesh["jawOpen"], rtol=0, atol=1e-5)
    np.testing.assert_allclose(moved[SKIN], api.part(SKIN).mesh["jawOpen"], rtol=0, atol=1e-5)
    # a rigid motion: the teeth keep their shape
    np.testing.assert_allclose(np.linalg.norm(moved[LOWER_TEETH][1:] - moved[LOWER_TEETH][0], axis=1),
                               np.linalg.norm(rest[LOWER_TEETH][1:] - rest[LOWER_TEETH][0], axis=1), atol=1e-5)
    # the upper teeth stay with the skull
    np.testing.assert_allclose(moved[UPPER_TEETH], rest[UPPER_TEETH], rtol=0, atol=1e-6)


def test_the_lashes_follow_eye_blink_on_the_skin(keyed):
    api, moved, rest = keyed["api"], keyed["moved"]["eyeBlink_L"], keyed["rest"]
    lashes = api.part(LASHES).mesh["eyeBlink_L"]
    assert np.linalg.norm(moved[LASHES] - rest[LASHES], axis=1).max() > 0.002  # they come down with the lid
    np.testing.assert_allclose(moved[LASHES], lashes, rtol=0, atol=1e-5)
    np.testing.assert_allclose(moved["helper-r-eyelashes-1"], rest["helper-r-eyelashes-1"], rtol=0, atol=2e-4)
    np.testing.assert_allclose(moved[LOWER_TEETH], rest[LOWER_TEETH], rtol=0, atol=1e-6)


def test_a_character_in_decimetres_in_a_metre_scene_is_keyed_and_warned_about(registered, mh, capfd, keyed):
    """The same character left at MakeHuman's size (1 unit = 1 dm, in a metre scene): the fit still
    finds the face; the jaw moves 10x the metre character's; the odd size is a warning."""
    metres = keyed["moved"]["jawOpen"][LOWER_TEETH] - keyed["rest"][LOWER_TEETH]
    clear_scene()
    objects = make_character(mh, scale=1.0)
    select(objects[SKIN], *[o for n, o in objects.items() if n != SKIN])
    capfd.readouterr()
    assert bpy.ops.blendcore.add_arkit_shape_keys(shapes="jawOpen") == {"FINISHED"}
    out = capfd.readouterr().out
    assert "Warning: blendcore: the face measures" in out and "as if a unit were decimetres" in out, out
    assert key_names(objects[LOWER_TEETH]) == ["Basis", "jawOpen"]
    rest = evaluated_world(objects[LOWER_TEETH])
    moved = with_slider(objects[SKIN], "jawOpen", [objects[LOWER_TEETH]])[LOWER_TEETH]
    np.testing.assert_allclose(moved - rest, 10 * metres, rtol=0, atol=0.02 * np.abs(10 * metres).max())
    clear_scene()


# --- what is the character -----------------------------------------------------------------
@pytest.fixture
def spy(monkeypatch):
    """bc.transfer_rig replaced by one that records its arguments and fails (so nothing is written)."""
    calls = []

    def transfer_rig(reference, source, **kwargs):
        calls.append((reference, source, kwargs))
        raise ValueError("spied: no transfer")

    monkeypatch.setattr(rig_transfer, "transfer_rig", transfer_rig)
    return calls


def test_the_character_is_the_active_mesh_the_selected_meshes_and_its_children(scene, spy):
    objects = scene
    skin = objects[SKIN]
    for name in (UPPER_TEETH, LOWER_TEETH):  # parented to the head, not selected
        objects[name].parent = skin
        objects[name].matrix_parent_inverse = skin.matrix_world.inverted()
    armature = bpy.data.objects.new("rig", bpy.data.armatures.new("rig"))
    bpy.context.scene.collection.objects.link(armature)
    bpy.context.view_layer.update()
    select(skin, objects["helper-l-eye"], armature)
    bpy.context.scene.unit_settings.scale_length = 0.01
    assert "spied: no transfer" in run_refused()
    reference, source, kwargs = spy[-1]
    assert reference == "ict"
    names = source.part_names  # the active one first, the selected meshes, then its child meshes
    assert names[:2] == [SKIN, "helper-l-eye"] and sorted(names[2:]) == sorted([UPPER_TEETH, LOWER_TEETH])
    assert source.meters_per_unit == pytest.approx(0.01) and kwargs["units"] == pytest.approx(0.01)
    assert kwargs["parts"] == {SKIN: "skin"} and kwargs["shapes"] is None and kwargs["landmarks"] is None
    assert run_refused(use_children=False)
    assert spy[-1][1].part_names == [SKIN, "helper-l-eye"]
    select(skin)
    run_refused(use_children=False)
    assert spy[-1][1].part_names == [SKIN]  # only the active object selected: it alone
    run_refused(part_kinds=f"{SKIN}=skin, helper-upper-teeth = jaw", shapes="jawOpen, eyeBlink_L")
    assert spy[-1][2]["parts"] == {SKIN: "skin", UPPER_TEETH: "jaw"}
    assert spy[-1][2]["shapes"] == ["jawOpen", "eyeBlink_L"]
    assert all(key_names(obj) is None for obj in objects.values())  # a failed transfer writes nothing


def test_named_landmarks_come_from_the_skins_vertex_groups(scene, spy):
    skin = scene[SKIN]
    marked = {"nose_tip": 10, "chin": 20, "mouth_corner_left": 30}
    for name, index in marked.items():
        skin.vertex_groups.new(name=name).add([index], 1.0, "REPLACE")
    run_refused(use_landmarks=True)
    assert spy[-1][2]["landmarks"] == marked
    text = run_refused(use_landmarks=False)
    assert spy[-1][2]["landmarks"] is None and "spied" in text


def test_a_part_the_transfer_could_not_place_is_a_warning_and_left_unkeyed(scene, monkeypatch, capfd):
    """transfer_rig replaced by one that keys every part but the tongue, which it reports (as
    blendcore.parts does for a part it cannot place)."""
    def transfer_rig(reference, source, **kwargs):
        report = rig_transfer.TransferReport(method="contact-aware", shapes=["jawOpen"])
        parts = []
        for part in source.parts:
            if part.name == TONGUE:
                parts.append(bc.Part(part.name, part.mesh, None))
                report.warnings.append(f"part {TONGUE!r} (jaw): the reference rig has no jaw part to follow; "
                                       "left unkeyed")
            else:
                parts.append(bc.Part(part.name, part.mesh.with_targets(["jawOpen"], part.mesh.neutral[None] + 0.01),
                                     "skin" if part.name == SKIN else "surface"))
            report.parts[part.name] = parts[-1].kind
        return bc.Character(parts, source.meters_per_unit), report

    monkeypatch.setattr(rig_transfer, "transfer_rig", transfer_rig)
    capfd.readouterr()
    assert bpy.ops.blendcore.add_arkit_shape_keys() == {"FINISHED"}
    out = capfd.readouterr().out
    assert f"Warning: blendcore: part {TONGUE!r} (jaw): the reference rig has no jaw part" in out, out
    assert key_names(scene[TONGUE]) is None
    for name, obj in scene.items():
        if name != TONGUE:
            assert key_names(obj) == ["Basis", "jawOpen"], name
    moved = with_slider(scene[SKIN], "jawOpen", [scene[LOWER_TEETH]])[LOWER_TEETH]
    np.testing.assert_allclose(moved - evaluated_world(scene[LOWER_TEETH]), 0.01, atol=1e-6)


# --- errors --------------------------------------------------------------------------------
def test_nothing_active_is_reported(scene):
    select(None, *scene.values())
    assert "no active object: make the character's skin" in run_refused()


def test_a_non_mesh_active_object_is_reported(scene):
    empty = bpy.data.objects.new("empty", None)
    bpy.context.scene.collection.objects.link(empty)
    select(empty, *scene.values())
    assert "the active object 'empty' is a empty, not a mesh" in run_refused()
    assert all(key_names(obj) is None for obj in scene.values())


def test_edit_mode_is_reported(scene):
    bpy.ops.object.mode_set(mode="EDIT")
    assert "switch to Object Mode first" in run_refused()


def test_bad_part_kinds_are_reported(scene):
    assert "'helper-tongue' is not 'object name=kind'" in run_refused(part_kinds="helper-tongue")
    assert "unknown part kind 'teeth'" in run_refused(part_kinds="helper-tongue=teeth")
    assert "'hat' is not a part of the character" in run_refused(part_kinds="hat=static")


def test_keys_already_there_stop_it_without_replace_existing(scene):
    teeth = scene[LOWER_TEETH]
    teeth.shape_key_add(name="Basis")
    teeth.shape_key_add(name="jawOpen")
    text = run_refused(replace_existing=False)
    assert f"{LOWER_TEETH!r} already has shape key jawOpen: turn on Replace Existing" in text
    assert key_names(teeth) == ["Basis", "jawOpen"]
    assert all(key_names(obj) is None for name, obj in scene.items() if name != LOWER_TEETH)


def test_a_sphere_is_refused_by_the_fit_and_nothing_is_keyed(registered):
    import trimesh

    clear_scene()
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    sphere = make_object("sphere", bc.BlendshapeSet.from_triangles(ball.vertices, ball.faces), scale=1.0)
    cube = make_object("cube", bc.BlendshapeSet.from_triangles(box.vertices, box.faces), scale=1.0)
    select(sphere, cube)
    text = run_refused()
    assert text.startswith("Error: blendcore: the correspondence fit failed"), text
    assert key_names(sphere) is None and key_names(cube) is None
    clear_scene()
