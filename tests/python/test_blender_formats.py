"""Real-client tests: Blender itself (the `bpy` module from PyPI, 4.5 LTS) imports every format
blendcore writes, and exports a rig that blendcore reads back.

One Blender session (a subprocess: bpy and usd-core's `pxr` are kept out of one process, and
bpy's start-up is paid once) runs every import and the export and saves what Blender built;
the tests then compare it with the rig that was written:

- OBJ folder through Blender's OBJ importer and the user guide's own script (taken from
  docs/user_guide.md and run as it is), `.glb` through Blender's glTF importer, `.usda`/`.usdc`
  through its USD importer: shape-key names, every key's deltas in world units (metres, Blender's
  z up) within 1e-6 of the rig's size, UVs present and equal to the rig's per corner, the world
  size in metres, and no extra objects (no armature);
- the ICT head imported, smooth-shaded, with UVs, 12 materials and a shape key, exported by
  Blender's own glTF exporter (12 primitives, vertices split at UV seams and material borders)
  and read by blendcore: the head's own vertex count, connected components and boundary loops,
  so gradient-based methods do not tear along the seams; and the same head exported by Blender's
  USD exporter (a Skeleton, z up, the object transform on the prim) reads back vertex for vertex,
  y up; and blendcore's own glb imported into Blender and exported again reads back whole.
"""

import json
import re
import subprocess
import sys
import warnings

import numpy as np
import pytest

import blendcore as bc
from blendcore.formats.gltf import split_vertices
from blendcore.mesh_info import mesh_info
from conftest import ICT, REPO

ICT_OBJ = ICT / "obj"
ICT_NEUTRAL = ICT_OBJ / "generic_neutral_mesh.obj"
SHAPES = ["jawOpen", "eyeBlink_L", "mouthSmile_L"]
#: Blender's world is z up: a y-up point (x, y, z) is at (x, -z, y).
Y_UP_TO_Z_UP = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def guide_script() -> str:
    """The user guide's Blender script for OBJ folders, as printed there."""
    text = (REPO / "docs" / "user_guide.md").read_text()
    match = re.search(r"```python\n(# blendcore: load an OBJ-folder rig into Blender.*?)```", text, re.S)
    assert match, "docs/user_guide.md has no Blender OBJ-folder script"
    return match.group(1)


BLENDER_SESSION = r'''
import json, sys
import numpy as np
import bpy

jobs = json.loads(sys.argv[1])


def record(name, out):
    """Everything the tests check about the scene Blender built, saved as out/<name>.npz/.json."""
    summary = {"objects": [], "mesh": None}
    arrays = {}
    for obj in bpy.data.objects:
        summary["objects"].append({"name": obj.name, "type": obj.type, "parent": obj.parent.name if obj.parent else None})
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    if len(meshes) == 1:
        obj = meshes[0]
        me = obj.data
        n = len(me.vertices)
        co = np.zeros(n * 3)
        me.vertices.foreach_get("co", co)
        arrays["co"] = co.reshape(n, 3)
        arrays["world"] = np.array(obj.matrix_world)
        keys = me.shape_keys.key_blocks if me.shape_keys else []
        summary["mesh"] = {"keys": [k.name for k in keys], "uv_layers": list(me.uv_layers.keys()),
                           "materials": len(me.materials), "polygons": len(me.polygons)}
        for i, key in enumerate(keys):
            data = np.zeros(n * 3)
            key.data.foreach_get("co", data)
            arrays[f"key_{i}"] = data.reshape(n, 3)
        loops = len(me.loops)
        loop_vertices = np.zeros(loops, dtype=np.int64)
        me.loops.foreach_get("vertex_index", loop_vertices)
        arrays["loop_vertices"] = loop_vertices
        totals = np.zeros(len(me.polygons), dtype=np.int64)
        me.polygons.foreach_get("loop_total", totals)
        arrays["loop_totals"] = totals
        if me.uv_layers:
            uv = np.zeros(loops * 2)
            me.uv_layers[0].data.foreach_get("uv", uv)
            arrays["uv"] = uv.reshape(loops, 2)
    np.savez(f"{out}/{name}.npz", **arrays)
    with open(f"{out}/{name}.json", "w") as f:
        json.dump(summary, f)


for job in jobs["imports"]:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if job["kind"] == "obj-folder":
        script = jobs["guide_script"].replace('"/path/to/new_rig"', repr(job["path"]))
        exec(compile(script, "user_guide.md", "exec"), {})
    elif job["kind"] == "gltf":
        bpy.ops.import_scene.gltf(filepath=job["path"])
    else:
        bpy.ops.wm.usd_import(filepath=job["path"])
    record(job["name"], jobs["out"])

# blendcore's glb through Blender and back out (import, export with Blender's exporter).
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=jobs["roundtrip_in"])
bpy.ops.export_scene.gltf(filepath=jobs["roundtrip_out"], export_format="GLB")

# A rig made in Blender: the ICT head, smooth, with its UVs and 12 materials, and a shape key.
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=jobs["ict_neutral"], global_scale=0.01)
obj = bpy.context.active_object
obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
obj.shape_key_add(name="Basis")
coords = [float(x) for line in open(jobs["ict_jaw"]) if line.startswith("v ") for x in line.split()[1:4]]
obj.shape_key_add(name="jawOpen", from_mix=False).data.foreach_set("co", coords)
bpy.ops.export_scene.gltf(filepath=jobs["export"], export_format="GLB")
bpy.ops.wm.usd_export(filepath=jobs["export_usd"], export_shapekeys=True)
record("blender_source", jobs["out"])
'''


@pytest.fixture(scope="module")
def ict_rig():
    """The ICT head with three shapes: quads, UVs with seams, 12 materials, centimetres."""
    return bc.read_blendshapes(ICT_OBJ, neutral="generic_neutral_mesh", shapes=SHAPES)


@pytest.fixture(scope="module")
def blender(tmp_path_factory, ict_rig):
    """Write the rig in every format, run the one Blender session, return (folder, written)."""
    folder = tmp_path_factory.mktemp("blender")
    written = {"obj-folder": folder / "rig", "gltf": folder / "rig.glb", "usda": folder / "rig.usda",
               "usdc": folder / "rig.usdc"}
    with warnings.catch_warnings():  # ICT-FaceKit names a .mtl it does not ship (test_rig_obj checks the warning)
        warnings.simplefilter("ignore", bc.RigFormatWarning)
        bc.write_blendshapes(written["obj-folder"], ict_rig)
    for kind in ("gltf", "usda", "usdc"):
        bc.write_blendshapes(written[kind], ict_rig)
    out = folder / "out"
    out.mkdir()
    jobs = {
        "imports": [{"name": name, "kind": "usd" if name.startswith("usd") else name, "path": str(path)}
                    for name, path in written.items()],
        "guide_script": guide_script(), "out": str(out), "ict_neutral": str(ICT_NEUTRAL),
        "ict_jaw": str(ICT_OBJ / "jawOpen.obj"), "export": str(folder / "from_blender.glb"),
        "export_usd": str(folder / "from_blender.usdc"),
        "roundtrip_in": str(written["gltf"]), "roundtrip_out": str(folder / "through_blender.glb"),
    }
    result = subprocess.run([sys.executable, "-c", BLENDER_SESSION, json.dumps(jobs)], capture_output=True,
                            text=True, timeout=900)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return out, written, folder / "from_blender.glb", result.stdout + result.stderr


def scene(out, name):
    summary = json.loads((out / f"{name}.json").read_text())
    return summary, dict(np.load(out / f"{name}.npz"))


def to_world(arrays, points):
    world = arrays["world"]
    return points @ world[:3, :3].T + world[:3, 3]


def check_import(summary, arrays, rig, vertex_of):
    """Blender's mesh against the rig: ``vertex_of`` (Blender vertex count,) is the rig vertex
    of every Blender vertex."""
    metres = rig.in_units(1.0)
    size = float(np.linalg.norm(np.ptp(metres.neutral, axis=0)))
    expected_world = metres.neutral @ Y_UP_TO_Z_UP.T
    assert sorted(summary["mesh"]["keys"]) == sorted(["Basis"] + rig.names) and summary["mesh"]["keys"][0] == "Basis"
    basis = to_world(arrays, arrays["key_0"])
    np.testing.assert_allclose(basis, expected_world[vertex_of], rtol=0, atol=1e-6 * size)
    # world size: the head is 0.25 m wide
    np.testing.assert_allclose(np.ptp(basis, axis=0), np.ptp(expected_world, axis=0), rtol=1e-6)
    linear = arrays["world"][:3, :3]
    for key, name in enumerate(summary["mesh"]["keys"][1:], start=1):
        delta = (arrays[f"key_{key}"] - arrays["key_0"]) @ linear.T
        expected = (metres[name] - metres.neutral) @ Y_UP_TO_Z_UP.T
        np.testing.assert_allclose(delta, expected[vertex_of], rtol=0, atol=1e-6 * size)
        assert np.abs(expected).max() > 1e-3  # the shape moves the face by millimetres at least
    assert summary["mesh"]["uv_layers"], "no UV layer"


def test_obj_folder_in_blender_with_the_guides_script(blender, ict_rig):
    out, written, _, _ = blender
    summary, arrays = scene(out, "obj-folder")
    assert [o["type"] for o in summary["objects"]] == ["MESH"]  # the neutral only; targets are shape keys
    assert len(arrays["co"]) == ict_rig.vertex_count  # the file's vertex order
    check_import(summary, arrays, ict_rig, np.arange(ict_rig.vertex_count))
    # UVs per corner, polygons as in the file (quads kept)
    np.testing.assert_array_equal(arrays["loop_totals"], ict_rig.face_counts)
    np.testing.assert_array_equal(arrays["loop_vertices"], ict_rig.face_indices)
    np.testing.assert_allclose(arrays["uv"], ict_rig.corner_uvs(), atol=1e-6)
    assert summary["mesh"]["materials"] == 12


def blender_gltf_order(path):
    """The glTF vertex behind each vertex Blender's importer makes: primitive by primitive, the
    vertices its indices use, in index order, each once (read from the file with pygltflib)."""
    import pygltflib

    doc = pygltflib.GLTF2().load(str(path))
    blob = doc.binary_blob()
    order, seen = [], set()
    for prim in doc.meshes[0].primitives:
        accessor = doc.accessors[prim.indices]
        view = doc.bufferViews[accessor.bufferView]
        indices = np.frombuffer(blob, np.uint32, accessor.count, (view.byteOffset or 0) + (accessor.byteOffset or 0))
        for vertex in np.unique(indices).tolist():
            if vertex not in seen:
                seen.add(vertex)
                order.append(vertex)
    return np.array(order)


def test_glb_in_blender(blender, ict_rig):
    out, written, _, _ = blender
    summary, arrays = scene(out, "gltf")
    assert [o["type"] for o in summary["objects"]] == ["MESH"]
    split = split_vertices(ict_rig)
    # glTF splits vertices at UV seams: Blender has the split vertices, each a copy of its rig vertex
    assert len(arrays["co"]) == len(split.original) > ict_rig.vertex_count
    order = blender_gltf_order(written["gltf"])
    check_import(summary, arrays, ict_rig, split.original[order])
    # every loop's UV is the UV of its vertex, which is the rig's UV there
    np.testing.assert_allclose(arrays["uv"], split.uvs[order][arrays["loop_vertices"]], atol=1e-6)
    assert summary["mesh"]["materials"] == 12


@pytest.mark.parametrize("name", ["usda", "usdc"])
def test_usd_in_blender(blender, ict_rig, name):
    out, _, _, _ = blender
    summary, arrays = scene(out, name)
    # the mesh, under one empty for the SkelRoot (UsdSkel requires it, Blender makes an object
    # of it); no armature, since no Skeleton is written
    assert sorted((o["type"], o["parent"]) for o in summary["objects"]) == [("EMPTY", None), ("MESH", "Rig")]
    assert len(arrays["co"]) == ict_rig.vertex_count
    check_import(summary, arrays, ict_rig, np.arange(ict_rig.vertex_count))
    np.testing.assert_array_equal(arrays["loop_totals"], ict_rig.face_counts)
    np.testing.assert_array_equal(arrays["loop_vertices"], ict_rig.face_indices)
    np.testing.assert_allclose(arrays["uv"], ict_rig.corner_uvs(), atol=1e-6)
    assert summary["mesh"]["materials"] == 12


def test_glb_exported_by_blender_reads_as_the_head_without_tears(blender, ict_rig):
    out, _, exported, _ = blender
    import pygltflib

    doc = pygltflib.GLTF2().load(str(exported))
    (mesh,) = doc.meshes
    split_count = sum(doc.accessors[p.attributes.POSITION].count for p in mesh.primitives)
    assert len(mesh.primitives) == 12 and split_count > ict_rig.vertex_count  # one per material, split
    rig = bc.read_blendshapes(exported)
    info, original = mesh_info(rig), mesh_info(ict_rig)
    assert rig.vertex_count == ict_rig.vertex_count == 26719
    assert info.components == original.components == 56
    assert info.boundary_loops == original.boundary_loops == 23
    assert rig.names == ["jawOpen"] and rig.meters_per_unit == 1.0
    # the same head in metres, y up (Blender's exporter turns its z up back), in some order:
    # compare the rows (position, delta) as sets
    ours = np.hstack([rig.neutral, rig.deltas[0]])
    theirs = np.hstack([ict_rig.neutral, ict_rig["jawOpen"] - ict_rig.neutral]) * 0.01
    ours, theirs = ours[np.lexsort(ours.T[::-1])], theirs[np.lexsort(theirs.T[::-1])]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
    assert rig.uvs is not None and len(rig.materials) == 12
    assert np.bincount(rig.face_materials).tolist() == np.bincount(
        np.repeat(ict_rig.face_materials, ict_rig.face_counts - 2)).tolist()  # triangles per material


def test_usd_exported_by_blender_reads_as_the_head(blender, ict_rig):
    out, _, exported, _ = blender
    rig = bc.read_blendshapes(exported.with_suffix(".usdc"))
    assert rig.vertex_count == ict_rig.vertex_count and rig.names == ["jawOpen"]
    assert rig.meters_per_unit == 1.0 and rig.uvs is not None
    info = mesh_info(rig)
    assert info.components == 56 and info.boundary_loops == 23
    # Blender writes its own z-up world (upAxis Z, the object's turn and scale in the prim's
    # transform); blendcore applies the transform and turns z up to y up: the ICT head in
    # metres, as in its files, vertex for vertex
    np.testing.assert_allclose(rig.neutral, ict_rig.neutral * 0.01, rtol=0, atol=1e-6)
    np.testing.assert_allclose(rig.deltas[0], (ict_rig["jawOpen"] - ict_rig.neutral) * 0.01, rtol=0, atol=1e-6)


def test_blendcore_glb_through_blender_comes_back_whole(blender, ict_rig):
    """Imported into Blender and exported again (Blender keeps blendcore's mesh extras, so the
    stale id record must be ignored and the vertices welded by position and normal)."""
    out, _, exported, _ = blender
    rig = bc.read_blendshapes(exported.parent / "through_blender.glb")
    assert rig.vertex_count == ict_rig.vertex_count
    assert mesh_info(rig).components == 56 and mesh_info(rig).boundary_loops == 23
    assert sorted(rig.names) == sorted(ict_rig.names) and rig.meters_per_unit == 1.0
    ours = np.hstack([rig.neutral] + [rig[name] - rig.neutral for name in SHAPES])
    theirs = np.hstack([ict_rig.neutral] + [ict_rig[name] - ict_rig.neutral for name in SHAPES]) * 0.01
    ours, theirs = ours[np.lexsort(ours.T[::-1])], theirs[np.lexsort(theirs.T[::-1])]
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-6)
