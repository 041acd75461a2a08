"""Real-client tests of multi-part characters in Blender 4.5 (the `bpy` module).

One Blender session (a subprocess, as in test_blender_formats.py: bpy and usd-core's `pxr` stay
out of one process) does four jobs and saves what it saw:

- builds three mesh objects (the sample rig's polygons split into a skin and two moved parts,
  the parts with object transforms), reads them with ``character_from_objects`` (world space,
  one part per object), writes the character's shapes back with ``apply_character_keys``, sets
  the skin's ``eyeBlink_L`` to 1 and records every part's key value and evaluated vertices;
- imports blendcore's multi-part ``.glb`` with an animation (``bpy.ops.import_scene.gltf``) and
  records, at the frame where ``jawOpen`` is 1, every object's keys and evaluated vertices;
- imports blendcore's multi-part ``.usda`` (``bpy.ops.wm.usd_import``) and records every
  object's keys and their positions.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

import blendcore as bc
from blendcore.formats.obj_groups import part_of
from conftest import SAMPLE

#: Blender's world is z up: a y-up point (x, y, z) is at (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])

BLENDER_SESSION = r'''
import json, os, sys
import numpy as np
import bpy
from blendcore.blender.character_keys import apply_character_keys, character_from_objects

jobs = json.loads(sys.argv[1])
out = jobs["out"]
result = {}


def positions(sequence, n):
    co = np.zeros(n * 3)
    sequence.foreach_get("co", co)
    return co.reshape(n, 3)


def evaluated(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    mesh = obj.evaluated_get(depsgraph).to_mesh()
    co = positions(mesh.vertices, len(mesh.vertices))
    obj.evaluated_get(depsgraph).to_mesh_clear()
    world = np.array(obj.matrix_world)
    return co @ world[:3, :3].T + world[:3, 3]


def record_meshes(tag, arrays):
    summary = {}
    for obj in bpy.data.objects:
        if obj.type != "MESH":
            summary[obj.name] = {"type": obj.type}
            continue
        keys = obj.data.shape_keys
        blocks = keys.key_blocks if keys else []
        n = len(obj.data.vertices)
        summary[obj.name] = {"type": "MESH", "keys": [b.name for b in blocks],
                             "values": {b.name: b.value for b in blocks}, "vertices": n}
        arrays[f"{tag}/{obj.name}/world"] = np.array(obj.matrix_world)
        arrays[f"{tag}/{obj.name}/evaluated"] = evaluated(obj)
        for b in blocks:
            arrays[f"{tag}/{obj.name}/key/{b.name}"] = positions(b.data, n)
    return summary


arrays = {}
# 1. objects -> character -> keys with drivers
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
made = {}
for part in jobs["parts"]:
    data = np.load(part["file"])
    mesh = bpy.data.meshes.new(part["name"])
    counts, indices = data["counts"], data["indices"]
    polygons = np.split(indices, np.cumsum(counts)[:-1])
    mesh.from_pydata(data["local"].tolist(), [], [p.tolist() for p in polygons])
    obj = bpy.data.objects.new(part["name"], mesh)
    scene.collection.objects.link(obj)
    obj.location = part["location"]
    obj.rotation_euler = part["rotation"]
    made[part["name"]] = obj
bpy.context.view_layer.update()
character = character_from_objects(list(made.values()))
result["read"] = {"names": character.part_names, "kinds": [p.kind for p in character.parts],
                  "unit": character.meters_per_unit, "shapes": character.names}
for p in character.parts:
    arrays[f"read/{p.name}"] = p.mesh.neutral
# the shapes: the character's own neutral + the test's deltas (world space)
from blendcore.character import Character, Part
shaped = []
for p in character.parts:
    deltas = np.load(jobs["deltas"][p.name])
    shaped.append(Part(p.name, p.mesh.with_targets(jobs["shapes"], p.mesh.neutral[None] + deltas)))
shaped = Character(shaped, character.meters_per_unit)
apply_character_keys(made, shaped, skin=jobs["skin"])
skin = made[jobs["skin"]]
skin.data.shape_keys.key_blocks["eyeBlink_L"].value = 1.0
bpy.context.view_layer.update()
result["drivers"] = record_meshes("drivers", arrays)
result["driver_setup"] = {
    name: [[fc.data_path, fc.driver.type, [[v.type, v.targets[0].id.name if v.targets[0].id else None,
                                             v.targets[0].data_path] for v in fc.driver.variables]]
           for fc in (obj.data.shape_keys.animation_data.drivers if obj.data.shape_keys.animation_data else [])]
    for name, obj in made.items()}

# 2. glTF character with its animation
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=jobs["glb"])
bpy.context.scene.frame_set(jobs["frame"])
result["gltf"] = record_meshes("gltf", arrays)

# 3. USD character
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=jobs["usda"])
bpy.context.view_layer.update()
result["usd"] = record_meshes("usd", arrays)

np.savez(os.path.join(out, "arrays.npz"), **arrays)
with open(os.path.join(out, "result.json"), "w") as f:
    json.dump(result, f)
sys.stdout.flush()
os._exit(0)
'''

SHAPES = ["eyeBlink_L", "jawOpen"]


def rotation_matrix(euler):
    x, y, z = euler
    rx = np.array([[1, 0, 0], [0, np.cos(x), -np.sin(x)], [0, np.sin(x), np.cos(x)]])
    ry = np.array([[np.cos(y), 0, np.sin(y)], [0, 1, 0], [-np.sin(y), 0, np.cos(y)]])
    rz = np.array([[np.cos(z), -np.sin(z), 0], [np.sin(z), np.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx  # Blender's XYZ Euler


@pytest.fixture(scope="module")
def character():
    """The sample rig's polygons as three parts: the first half (the skin), then two quarters,
    moved apart; shapes eyeBlink_L and jawOpen."""
    rig = bc.read_blendshapes(SAMPLE / "reference").select(SHAPES)
    m = rig.polygon_count
    pieces = [np.arange(m // 2), np.arange(m // 2, 3 * m // 4), np.arange(3 * m // 4, m)]
    names = ["skin", "helper-l-eye", "helper-upper-teeth"]
    parts = []
    for i, (name, polygons) in enumerate(zip(names, pieces)):
        mesh = part_of(rig, polygons)
        shift = np.array([0.0, 0.0, 4.0 * i])
        parts.append(bc.Part(name, mesh._replace(neutral=mesh.neutral + shift, targets=mesh.targets + shift)))
    return bc.Character(parts, 0.01)


@pytest.fixture(scope="module")
def blender(tmp_path_factory, character):
    folder = tmp_path_factory.mktemp("blender_character")
    rig_names = character.names
    weights = np.zeros((5, len(rig_names)))
    weights[2, rig_names.index("jawOpen")] = 1.0
    weights[3, rig_names.index("eyeBlink_L")] = 0.5
    animation = bc.ShapeAnimation(weights, tuple(rig_names), 24.0, 1)
    bc.write_character(folder / "character.glb", character, animation=animation)
    bc.write_character(folder / "character.usda", character)
    placements = {"skin": ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
                  "helper-l-eye": ([1.0, 2.0, 3.0], [0.3, 0.0, 0.5]),
                  "helper-upper-teeth": ([-2.0, 0.5, 0.0], [0.0, -0.4, 0.0])}
    jobs = {"parts": [], "deltas": {}, "shapes": SHAPES, "skin": "skin", "out": str(folder),
            "glb": str(folder / "character.glb"), "usda": str(folder / "character.usda"), "frame": 3}
    expected = {}
    rng = np.random.default_rng(7)
    for part in character.parts:
        location, rotation = placements[part.name]
        R = rotation_matrix(rotation)
        local = part.mesh.neutral
        file = folder / f"{part.name}.npz"
        np.savez(file, local=local, counts=part.mesh.face_counts, indices=part.mesh.face_indices)
        jobs["parts"].append({"name": part.name, "file": str(file), "location": location, "rotation": rotation})
        world = local @ R.T + np.array(location)
        deltas = rng.normal(scale=0.1, size=(len(SHAPES), part.vertex_count, 3))
        np.save(folder / f"{part.name}_deltas.npy", deltas)
        jobs["deltas"][part.name] = str(folder / f"{part.name}_deltas.npy")
        expected[part.name] = (world, deltas)
    run = subprocess.run([sys.executable, "-c", BLENDER_SESSION, json.dumps(jobs)], capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    result = json.loads((folder / "result.json").read_text())
    return result, dict(np.load(folder / "arrays.npz")), expected, animation


def test_objects_become_parts_in_world_space(blender, character):
    result, arrays, expected, _ = blender
    assert result["read"]["names"] == character.part_names
    assert result["read"]["kinds"] == [None, None, None]
    assert result["read"]["unit"] == 1.0 and result["read"]["shapes"] == []
    for name, (world, _) in expected.items():
        # float32 in Blender: within float32 steps of the world positions
        np.testing.assert_allclose(arrays[f"read/{name}"], world, rtol=0, atol=1e-5)


def test_one_slider_on_the_skin_drives_every_part(blender):
    result, arrays, expected, _ = blender
    setup = result["driver_setup"]
    assert setup["skin"] == []  # the skin is the control, not driven
    for name in ("helper-l-eye", "helper-upper-teeth"):
        assert sorted(d[0] for d in setup[name]) == sorted(f'key_blocks["{s}"].value' for s in SHAPES)
        for path, kind, variables in setup[name]:
            shape = path.split('"')[1]
            assert kind == "AVERAGE"
            assert variables == [["SINGLE_PROP", "Key", f'key_blocks["{shape}"].value']]
    drivers = result["drivers"]
    for name, (world, deltas) in expected.items():
        info = drivers[name]
        assert info["keys"] == ["Basis"] + SHAPES
        assert info["values"]["eyeBlink_L"] == pytest.approx(1.0)
        assert info["values"]["jawOpen"] == pytest.approx(0.0)
        # the evaluated mesh moved by the eyeBlink_L deltas, in world space
        np.testing.assert_allclose(arrays[f"drivers/{name}/evaluated"], world + deltas[0], rtol=0, atol=1e-4)
        assert np.abs(deltas[0]).max() > 0.05


def test_gltf_character_imports_with_keys_on_every_part_and_one_animation(blender, character):
    result, arrays, _, animation = blender
    meshes = {k: v for k, v in result["gltf"].items() if v["type"] == "MESH"}
    assert sorted(meshes) == sorted(character.part_names)
    frame_weights = animation.weights[2]  # frame 3 of a take starting at frame 1
    for part in character.parts:
        info = meshes[part.name]
        assert info["keys"] == ["Basis"] + character.names
        for name, weight in zip(character.names, frame_weights):
            assert info["values"][name] == pytest.approx(weight, abs=1e-6)
        # the evaluated part is the jawOpen target, in metres, z up
        world = arrays[f"gltf/{part.name}/evaluated"]
        expected = (part.mesh["jawOpen"] * 0.01) @ Y_UP_TO_Z_UP.T
        np.testing.assert_allclose(world, expected, rtol=0, atol=1e-6)
        assert np.abs(part.mesh["jawOpen"] - part.mesh.neutral).max() > 0.1 or part.name != "skin"


def test_usd_character_imports_with_keys_on_every_part(blender, character):
    result, arrays, _, _ = blender
    meshes = {k: v for k, v in result["usd"].items() if v["type"] == "MESH"}
    assert sorted(meshes) == sorted(n.replace("-", "_") for n in character.part_names)
    assert [v["type"] for v in result["usd"].values()].count("ARMATURE") == 1  # the one Skeleton
    for part in character.parts:
        info = meshes[part.name.replace("-", "_")]
        assert info["keys"][0] == "Basis" and sorted(info["keys"][1:]) == sorted(character.names)
        world = arrays[f"usd/{part.name.replace('-', '_')}/world"]
        for name in character.names:
            key = arrays[f"usd/{part.name.replace('-', '_')}/key/{name}"]
            placed = key @ world[:3, :3].T + world[:3, 3]
            expected = (part.mesh[name] * 0.01) @ Y_UP_TO_Z_UP.T
            np.testing.assert_allclose(placed, expected, rtol=0, atol=1e-6)
