"""Real-client test: Blender 4.5 (the `bpy` module) plays the animation blendcore writes.

One Blender session (a subprocess, as in test_blender_formats.py) imports the sample ICT rig
written with a ShapeAnimation (48 frames at 30 fps from frame 12, one shape not animated) as
``.glb`` (``bpy.ops.import_scene.gltf``, the scene's frame rate set to the take's first, since
glTF has no frame rate) and as ``.usda`` (``bpy.ops.wm.usd_import``, the scene left at
Blender's default 24 fps) and records, for the shape keys: the action's frame range, the scene's
frame range, the keyframe count and interpolation of every F-curve, and every key's value at
several frames and between two frames (``scene.frame_set``). The tests compare them with the
weights that were written."""

import json
import subprocess
import sys

import numpy as np
import pytest

import blendcore as bc
from blendcore.animation import ShapeAnimation
from conftest import SAMPLE

FRAMES = [12, 13, 20, 33, 47, 59]

BLENDER_SESSION = r'''
import json, sys
import bpy

jobs = json.loads(sys.argv[1])
out = {}
for job in jobs["imports"]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if job["scene_fps"]:
        scene.render.fps = job["scene_fps"]
    if job["path"].endswith(".glb"):
        bpy.ops.import_scene.gltf(filepath=job["path"])
    else:
        bpy.ops.wm.usd_import(filepath=job["path"])
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    record = {"objects": sorted((o.type, o.name) for o in bpy.data.objects), "scene_fps": scene.render.fps,
              "scene_range": [scene.frame_start, scene.frame_end]}
    key = meshes[0].data.shape_keys
    action = key.animation_data.action
    record["action_range"] = list(action.frame_range)
    record["fcurves"] = {fc.data_path: [len(fc.keyframe_points), sorted({k.interpolation for k in fc.keyframe_points})]
                         for fc in action.fcurves}
    values = {}
    for frame in jobs["frames"]:
        scene.frame_set(frame)
        values[str(frame)] = {k.name: k.value for k in key.key_blocks[1:]}
    scene.frame_set(20, subframe=0.5)
    values["20.5"] = {k.name: k.value for k in key.key_blocks[1:]}
    record["values"] = values
    out[job["name"]] = record
with open(jobs["out"], "w") as f:
    json.dump(out, f)
'''


@pytest.fixture(scope="module")
def rig():
    return bc.read_blendshapes(SAMPLE / "reference")


@pytest.fixture(scope="module")
def animation():
    names = ["jawOpen", "mouthSmile_L", "eyeBlink_R", "eyeBlink_L"]  # mouthClose is not animated
    t = np.arange(48)[:, None]
    weights = 0.5 - 0.5 * np.cos(2 * np.pi * t / 48 * np.array([1, 2, 3, 5])[None])
    return ShapeAnimation(weights, names, 30, start_frame=12)


@pytest.fixture(scope="module")
def blender(tmp_path_factory, rig, animation):
    folder = tmp_path_factory.mktemp("blender_animation")
    bc.write_blendshapes(folder / "rig.glb", rig, animation=animation)
    bc.write_blendshapes(folder / "rig.usda", rig, animation=animation)
    jobs = {"imports": [{"name": "gltf", "path": str(folder / "rig.glb"), "scene_fps": 30},
                        {"name": "usd", "path": str(folder / "rig.usda"), "scene_fps": None}],
            "frames": FRAMES, "out": str(folder / "blender.json")}
    result = subprocess.run([sys.executable, "-c", BLENDER_SESSION, json.dumps(jobs)], capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads((folder / "blender.json").read_text())


def check_values(record, rig, animation):
    weights = animation.weights_for(rig.names)
    for frame in FRAMES:
        got = record["values"][str(frame)]
        assert sorted(got) == sorted(rig.names)
        for j, name in enumerate(rig.names):
            assert got[name] == pytest.approx(weights[frame - 12, j], abs=1e-6), (frame, name)
    # halfway between frames 20 and 21 Blender interpolates linearly, as glTF LINEAR and UsdSkel do
    for j, name in enumerate(rig.names):
        middle = 0.5 * (weights[8, j] + weights[9, j])
        assert record["values"]["20.5"][name] == pytest.approx(middle, abs=1e-6)
    # one F-curve per rig shape (mouthClose held at 0 is keyed too), a key per frame, linear
    assert sorted(record["fcurves"]) == sorted(f'key_blocks["{n}"].value' for n in rig.names)
    assert all(v == [48, ["LINEAR"]] for v in record["fcurves"].values())


def test_glb_animation_in_blender(blender, rig, animation):
    record = blender["gltf"]
    assert record["objects"] == [["MESH", "blendshapes"]]
    # keys at time x the scene's rate: with the scene at the take's 30 fps, on the take's frames
    assert record["action_range"] == [12.0, 59.0]
    check_values(record, rig, animation)


def test_usda_animation_in_blender(blender, rig, animation):
    record = blender["usd"]
    # the Skeleton UsdSkel needs for blend-shape animation comes in as an (empty) armature
    assert record["objects"] == [["ARMATURE", "Skeleton"], ["EMPTY", "Rig"], ["MESH", "Mesh"]]
    # USD time codes are frames: the keys land on the take's frames whatever the scene's rate,
    # and the importer sets the scene's frame range; it leaves the scene's rate alone
    assert record["action_range"] == [12.0, 59.0] and record["scene_range"] == [12, 59]
    assert record["scene_fps"] == 24
    check_values(record, rig, animation)
