"""glTF 2.0 rigs: what the writer produces is read back by pygltflib and checked a second time by
an independent parser of the GLB/JSON container written here (accessor bounds, buffer sizes,
alignment, sparse indices, metres, split vertices and their recorded ids, one primitive per
material, UVs); the reader handles hand-made files (byte strides, sparse accessors on a base,
external .bin, several primitives, node transforms, strips and fans), welds split vertices back
without the record, refuses URIs that leave the file's folder and reports broken files naming
them. Files exported by Blender itself: test_blender_formats.py."""

import base64
import json
import struct

import numpy as np
import pygltflib
import pytest

import blendcore as bc
from blendcore.formats.gltf import gltf_bytes
from blendcore.rig import BlendshapeSet, Material, RigFileError, RigFormatWarning, fan_triangles, polygons_from_fan
from conftest import ICT, SAMPLE

COMPONENT = {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


@pytest.fixture(scope="module")
def sample():
    return bc.read_blendshapes(SAMPLE / "reference")


@pytest.fixture(scope="module")
def ict_rig():
    return bc.read_blendshapes(ICT / "obj", neutral="generic_neutral_mesh", shapes=["jawOpen", "eyeBlink_L"])


# --- an independent container parser -------------------------------------------------------
def parse_container(raw: bytes):
    """(json document, list of buffer bytes), parsed without pygltflib."""
    if raw[:4] == b"glTF":
        magic, version, length = struct.unpack_from("<4sII", raw, 0)
        assert version == 2 and length == len(raw)
        offset, chunks = 12, []
        while offset < length:
            chunk_length, chunk_type = struct.unpack_from("<II", raw, offset)
            assert chunk_length % 4 == 0, "GLB chunks must be 4-byte aligned"
            chunks.append((chunk_type, raw[offset + 8: offset + 8 + chunk_length]))
            offset += 8 + chunk_length
        assert offset == length
        assert chunks[0][0] == 0x4E4F534A and chunks[1][0] == 0x004E4942
        doc = json.loads(chunks[0][1].decode("utf-8"))
        assert "uri" not in doc["buffers"][0]
        assert 0 <= len(chunks[1][1]) - doc["buffers"][0]["byteLength"] < 4
        return doc, [chunks[1][1]]
    doc = json.loads(raw.decode("utf-8"))
    buffers = []
    for buffer in doc["buffers"]:
        head, data = buffer["uri"].split(",", 1)
        assert head == "data:application/octet-stream;base64"
        buffers.append(base64.b64decode(data))
        assert len(buffers[-1]) == buffer["byteLength"]
    return doc, buffers


def decode(doc, buffers, index):
    """Accessor `index` as a numpy array, checking every bound on the way."""
    acc = doc["accessors"][index]
    dtype = np.dtype(COMPONENT[acc["componentType"]])
    width = WIDTH[acc["type"]]
    count = acc["count"]
    out = np.zeros((count, width), dtype)
    assert acc.get("normalized", False) is False or acc["componentType"] not in (5125, 5126)
    if "bufferView" not in acc:
        assert "byteOffset" not in acc  # the spec forbids byteOffset without a bufferView
    if "bufferView" in acc:
        view = doc["bufferViews"][acc["bufferView"]]
        buffer = buffers[view["buffer"]]
        assert view.get("byteOffset", 0) + view["byteLength"] <= len(buffer)
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        assert start % dtype.itemsize == 0 and start % 4 == 0
        assert "byteStride" not in view  # the writer packs tightly
        assert acc.get("byteOffset", 0) + count * width * dtype.itemsize <= view["byteLength"]
        out = np.frombuffer(buffer, dtype, count * width, start).reshape(count, width).copy()
    if "sparse" in acc:
        sp = acc["sparse"]
        assert sp["count"] >= 1
        iview = doc["bufferViews"][sp["indices"]["bufferView"]]
        vview = doc["bufferViews"][sp["values"]["bufferView"]]
        assert "target" not in iview and "target" not in vview
        idtype = np.dtype(COMPONENT[sp["indices"]["componentType"]])
        assert sp["count"] * idtype.itemsize <= iview["byteLength"]
        assert sp["count"] * width * dtype.itemsize <= vview["byteLength"]
        rows = np.frombuffer(buffers[iview["buffer"]], idtype, sp["count"], iview.get("byteOffset", 0))
        assert np.all(np.diff(rows.astype(np.int64)) > 0) and rows.max() < count  # strictly increasing, in range
        vals = np.frombuffer(buffers[vview["buffer"]], dtype, sp["count"] * width, vview.get("byteOffset", 0))
        out[rows] = vals.reshape(-1, width)
    if "min" in acc:
        np.testing.assert_array_equal(np.asarray(acc["min"], dtype), out.min(axis=0))
        np.testing.assert_array_equal(np.asarray(acc["max"], dtype), out.max(axis=0))
    return out


def check_document(raw: bytes, rig: BlendshapeSet):
    """Check a written glTF against the rig it holds: metres, one primitive per material over
    one shared vertex set, every split vertex a copy of the rig vertex its recorded id names
    (same place, same deltas), the primitives' triangles those of the rig's polygons."""
    doc, buffers = parse_container(raw)
    assert doc["asset"]["version"] == "2.0"
    for view in doc["bufferViews"]:
        assert view.get("byteOffset", 0) % 4 == 0
        assert view.get("byteOffset", 0) + view["byteLength"] <= doc["buffers"][view["buffer"]]["byteLength"]
    (mesh,) = doc["meshes"]
    scale = rig.unit_or_default
    assert mesh["extras"]["blendcoreMetersPerUnit"] == scale
    assert mesh["extras"].get("targetNames", []) == rig.names
    assert mesh["weights"] == [0.0] * len(rig)
    ids = decode(doc, buffers, mesh["extras"]["blendcoreVertexIds"])[:, 0].astype(np.int64)
    assert np.array_equal(np.unique(ids), np.arange(rig.vertex_count))  # every rig vertex, sorted copies
    assert np.all(np.diff(ids) >= 0)
    prims = mesh["primitives"]
    first = prims[0]
    assert all(p["attributes"] == first["attributes"] and p["targets"] == first["targets"] for p in prims)
    positions = decode(doc, buffers, first["attributes"]["POSITION"])
    assert doc["accessors"][first["attributes"]["POSITION"]]["componentType"] == 5126
    np.testing.assert_array_equal(positions, (rig.neutral * scale).astype(np.float32)[ids])
    normals = decode(doc, buffers, first["attributes"]["NORMAL"])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=5e-4)  # the spec's unit-length rule
    if rig.uvs is None:
        assert "TEXCOORD_0" not in first["attributes"] and len(ids) == rig.vertex_count
    else:
        uv = decode(doc, buffers, first["attributes"]["TEXCOORD_0"]).astype(np.float64)
        # every corner's UV is its split vertex's UV (v flipped: glTF's origin is top-left)
        corner_uv = rig.corner_uvs()
    groups = [None] if rig.face_materials is None or not rig.materials else sorted(set(rig.face_materials.tolist()))
    assert len(prims) == len(groups)
    for prim, material in zip(prims, groups):
        assert prim.get("material") == (None if material is None or material < 0 else material)
        polygons = np.arange(rig.polygon_count) if material is None else np.flatnonzero(rig.face_materials == material)
        tri = decode(doc, buffers, prim["indices"]).reshape(-1, 3).astype(np.int64)
        expected = fan_triangles(rig.face_counts[polygons], rig.face_indices[np.repeat(
            np.isin(np.arange(rig.polygon_count), polygons), rig.face_counts)])
        np.testing.assert_array_equal(ids[tri], expected)
        if rig.uvs is not None:
            split_corners = polygons_from_fan(tri, rig.face_counts[polygons])
            mask = np.repeat(np.isin(np.arange(rig.polygon_count), polygons), rig.face_counts)
            np.testing.assert_allclose(uv[split_corners, 0], corner_uv[mask, 0], atol=1e-7)
            np.testing.assert_allclose(1 - uv[split_corners, 1], corner_uv[mask, 1], atol=1e-7)
    assert len(first["targets"]) == len(rig)
    for target, full in zip(first["targets"], rig.targets):
        acc = doc["accessors"][target["POSITION"]]
        assert acc["componentType"] == 5126 and acc["type"] == "VEC3" and "min" in acc and "max" in acc
        delta = decode(doc, buffers, target["POSITION"])
        np.testing.assert_allclose(positions.astype(np.float64) + delta, (full * scale)[ids], rtol=0, atol=2e-6 * scale)
    return doc


# --- writing --------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("sparse", ["auto", True, False])
def test_written_sample_passes_both_checks(tmp_path, sample, suffix, sparse):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, sample, sparse=sparse)
    doc = check_document(path.read_bytes(), sample)
    sparse_count = sum("sparse" in doc["accessors"][t["POSITION"]] for t in doc["meshes"][0]["primitives"][0]["targets"])
    assert doc["meshes"][0]["extras"]["blendcoreMetersPerUnit"] == 0.01  # OBJ: centimetres assumed
    if sparse is False:
        assert sparse_count == 0
    if sparse is True:
        assert sparse_count == len(sample)
    # pygltflib reads it back too
    g = pygltflib.GLTF2().load(str(path))
    assert g.meshes[0].extras["targetNames"] == sample.names
    assert len(g.meshes[0].primitives[0].targets) == len(sample)
    ids_accessor = g.meshes[0].extras["blendcoreVertexIds"]
    for i, acc in enumerate(g.accessors):
        assert i == ids_accessor or (acc.min is not None and acc.max is not None)
    back = bc.read_blendshapes(path)
    assert back.names == sample.names and back.same_topology(sample)  # polygons (quads) come back
    assert back.meters_per_unit == 0.01  # the recorded unit: the rig comes back in centimetres
    np.testing.assert_allclose(back.targets, sample.targets, rtol=0, atol=4e-6)


def test_auto_sparse_is_used_for_local_shapes(sample):
    doc, _ = parse_container(gltf_bytes(sample, binary=True, sparse="auto"))
    targets = doc["meshes"][0]["primitives"][0]["targets"]
    kinds = {name: "sparse" in doc["accessors"][t["POSITION"]] for name, t in zip(sample.names, targets)}
    moved = {name: int(np.any(sample[name] != sample.neutral, axis=1).sum()) for name in sample.names}
    for name in sample.names:
        assert kinds[name] == (moved[name] < 0.75 * sample.vertex_count)


def test_real_ict_rig_round_trip(tmp_path, ict_rig):
    path = tmp_path / "ict.glb"
    bc.write_blendshapes(path, ict_rig)
    check_document(path.read_bytes(), ict_rig)
    back = bc.read_blendshapes(path)
    assert back.same_topology(ict_rig)  # 25,836 quads and 548 triangles restored, in the rig's vertex order
    np.testing.assert_allclose(back.targets, ict_rig.targets, rtol=0, atol=4e-6)
    np.testing.assert_allclose(back.neutral, ict_rig.neutral, rtol=0, atol=4e-6)
    # UVs with their seams, and the 12 materials of the ICT head, per polygon
    np.testing.assert_allclose(back.corner_uvs(), ict_rig.corner_uvs(), atol=3e-7)
    assert [m.name for m in back.materials] == [m.name for m in ict_rig.materials]
    np.testing.assert_array_equal(back.face_materials, ict_rig.face_materials)


def test_unchanged_target_and_empty_rig(tmp_path, sample):
    rig = sample.with_targets(["same"], sample.neutral[None])
    raw = gltf_bytes(rig, binary=True)
    doc = check_document(raw, rig)
    acc = doc["accessors"][doc["meshes"][0]["primitives"][0]["targets"][0]["POSITION"]]
    assert "bufferView" not in acc and "sparse" not in acc and acc["min"] == [0, 0, 0]
    mesh_only = sample.with_targets([], np.zeros((0, sample.vertex_count, 3)))
    bc.write_blendshapes(tmp_path / "mesh.glb", mesh_only)
    assert len(bc.read_blendshapes(tmp_path / "mesh.glb")) == 0


def test_failed_write_leaves_no_file(tmp_path, sample, monkeypatch):
    from blendcore.formats import gltf

    def boom(*args, **kwargs):
        raise RuntimeError("simulated")

    monkeypatch.setattr(gltf, "gltf_bytes", boom)
    with pytest.raises(RuntimeError):
        bc.write_blendshapes(tmp_path / "rig.glb", sample)
    assert list(tmp_path.iterdir()) == []


# --- hand-made files -----------------------------------------------------------------------
def hand_made(tmp_path, external=True):
    """A quad (two triangles) with interleaved POSITION+NORMAL (byteStride 24), no indices on the
    second primitive, a dense target and a sparse target on a non-zero base."""
    positions = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
    normals = np.tile(np.array([0, 0, 1], np.float32), (4, 1))
    interleaved = np.hstack([positions, normals]).astype(np.float32).tobytes()  # 4 * 24 bytes
    indices = np.array([0, 1, 2, 0, 2, 3], np.uint16).tobytes() + b"\0\0"  # pad to 4
    dense = np.array([[0, 0, 1]] * 4, np.float32).tobytes()
    base = np.array([[0.5, 0, 0]] * 4, np.float32).tobytes()
    sparse_idx = np.array([2], np.uint8).tobytes() + b"\0\0\0"
    sparse_val = np.array([[0, 0, 3]], np.float32).tobytes()
    tri_positions = np.array([[5, 5, 5], [6, 5, 5], [5, 6, 5]], np.float32).tobytes()
    tri_target = np.zeros((3, 3), np.float32).tobytes()
    parts = [interleaved, indices, dense, base, sparse_idx, sparse_val, tri_positions, tri_target, tri_target]
    offsets = np.cumsum([0] + [len(p) for p in parts])
    blob = b"".join(parts)
    views = [{"buffer": 0, "byteOffset": int(o), "byteLength": len(p)} for o, p in zip(offsets, parts)]
    views[0]["byteStride"] = 24
    doc = {
        "asset": {"version": "2.0"},
        "buffers": [{"byteLength": len(blob), "uri": "hand.bin" if external else
                     "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 0, "byteOffset": 12, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": 5123, "count": 6, "type": "SCALAR"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 1], "max": [0, 0, 1]},
            {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0.5, 0, 0], "max": [0.5, 0, 3],
             "sparse": {"count": 1, "indices": {"bufferView": 4, "componentType": 5121}, "values": {"bufferView": 5}}},
            {"bufferView": 6, "componentType": 5126, "count": 3, "type": "VEC3", "min": [5, 5, 5], "max": [6, 6, 5]},
            {"bufferView": 7, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 0]},
            {"bufferView": 8, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [0, 0, 0]},
        ],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": 0, "NORMAL": 1}, "indices": 2, "targets": [{"POSITION": 3}, {"POSITION": 4}]},
            {"attributes": {"POSITION": 5}, "targets": [{"POSITION": 6}, {"POSITION": 7}]},
        ], "weights": [0, 0]}],
        "nodes": [{"mesh": 0}], "scenes": [{"nodes": [0]}], "scene": 0,
    }
    if external:
        (tmp_path / "hand.bin").write_bytes(blob)
    path = tmp_path / "hand.gltf"
    path.write_text(json.dumps(doc))
    return path, doc


@pytest.mark.parametrize("external", [True, False])
def test_hand_made_gltf_with_strides_sparse_and_two_primitives(tmp_path, external):
    path, _ = hand_made(tmp_path, external)
    rig = bc.read_blendshapes(path)
    assert rig.names == ["target_0", "target_1"]  # no extras.targetNames
    np.testing.assert_array_equal(rig.neutral[:4], [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    np.testing.assert_array_equal(rig.neutral[4:], [[5, 5, 5], [6, 5, 5], [5, 6, 5]])
    np.testing.assert_array_equal(rig.triangles, [[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(rig.deltas[0, :4], [[0, 0, 1]] * 4)
    np.testing.assert_array_equal(rig.deltas[1, :4], [[0.5, 0, 0], [0.5, 0, 0], [0, 0, 3], [0.5, 0, 0]])
    np.testing.assert_array_equal(rig.deltas[:, 4:], 0)


def test_glb_written_by_pygltflib_is_read(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    g = pygltflib.GLTF2().load(str(path))
    g.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    g.save(str(tmp_path / "hand.glb"))
    rig = bc.read_blendshapes(tmp_path / "hand.glb")
    assert rig.vertex_count == 7 and len(rig) == 2


def test_broken_gltf_files_name_the_file(tmp_path, sample):
    good = gltf_bytes(sample, binary=True)
    cases = {
        "truncated.glb": good[: len(good) // 2],
        "notjson.gltf": b"{ this is not json",
        "header.glb": b"glTF\x02\x00\x00\x00",
        "nomesh.gltf": json.dumps({"asset": {"version": "2.0"}}).encode(),
    }
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(RigFileError) as info:
            bc.read_blendshapes(tmp_path / name)
        assert name in str(info.value)
    path, doc = hand_made(tmp_path, external=True)
    (tmp_path / "hand.bin").unlink()
    with pytest.raises(RigFileError, match="hand.bin, which does not exist"):
        bc.read_blendshapes(path)
    doc["accessors"][0]["count"] = 1000
    path.write_text(json.dumps(doc))
    (tmp_path / "hand.bin").write_bytes(b"\0" * 300)
    with pytest.raises(RigFileError, match="buffer 0 has 300 bytes, byteLength says"):
        bc.read_blendshapes(path)
    (tmp_path / "hand.bin").write_bytes(b"\0" * doc["buffers"][0]["byteLength"])
    with pytest.raises(RigFileError, match="bufferView 0 is too short"):
        bc.read_blendshapes(path)


def test_required_extension_it_cannot_read(tmp_path):
    path, doc = hand_made(tmp_path, external=True)
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match="hand.gltf: needs glTF extension.*KHR_draco_mesh_compression"):
        bc.read_blendshapes(path)


def test_normals_point_out_of_the_face(sample):
    from blendcore.formats.gltf import vertex_normals

    normals = vertex_normals(sample.neutral, sample.triangles)
    nose = int(np.argmax(sample.neutral[:, 2]))  # the face looks down +z
    assert normals[nose, 2] > 0.9
    flat = vertex_normals(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]]), np.array([[0, 1, 2]]))
    np.testing.assert_allclose(flat, [[0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 1, 0]])


# --- URIs, node transforms, welding, materials --------------------------------------------
@pytest.mark.parametrize("uri", ["../outside.bin", "sub/../../outside.bin", "/etc/passwd", "file:///etc/passwd",
                                 "%2E%2E/outside.bin"])
def test_uris_leaving_the_folder_are_refused(tmp_path, uri):
    inner = tmp_path / "inner"
    inner.mkdir()
    path, doc = hand_made(inner, external=True)
    (tmp_path / "outside.bin").write_bytes((inner / "hand.bin").read_bytes())
    doc["buffers"][0]["uri"] = uri
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match=r"hand.gltf: buffer 0 has the (absolute )?URI .*allow_outside_files=True"):
        bc.read_blendshapes(path)
    if uri.startswith(("..", "%2E")):  # allowed when asked for: the same rig as beside the file
        rig = bc.read_blendshapes(path, allow_outside_files=True)
        assert rig.vertex_count == 7


def test_image_uri_leaving_the_folder_is_refused(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    doc["materials"] = [{"name": "skin", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}]
    doc["textures"] = [{"source": 0}]
    doc["images"] = [{"uri": "../../etc/passwd"}]
    doc["meshes"][0]["primitives"][0]["material"] = 0
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match="texture of material 'skin' has the URI '../../etc/passwd', which leads out"):
        bc.read_blendshapes(path)


def rotation_x(degrees):
    half = np.radians(degrees) / 2
    return [float(np.sin(half)), 0.0, 0.0, float(np.cos(half))]


def test_node_transform_is_applied_to_positions_deltas_and_normals(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    doc["meshes"][0]["primitives"].pop()  # keep the primitive with normals
    path.write_text(json.dumps(doc))
    plain = bc.read_blendshapes(path)
    doc["nodes"] = [{"children": [1], "translation": [1.0, 2.0, 3.0]},
                    {"mesh": 0, "rotation": rotation_x(90), "scale": [2.0, 2.0, 2.0]}]
    path.write_text(json.dumps(doc))
    moved = bc.read_blendshapes(path)
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # +90 degrees about x
    np.testing.assert_allclose(moved.neutral, 2 * plain.neutral @ rot.T + [1, 2, 3], atol=1e-12)
    np.testing.assert_allclose(moved.deltas, 2 * plain.deltas @ rot.T, atol=1e-12)
    np.testing.assert_allclose(moved.normals[moved.normal_indices[:3]], [[0, -1, 0]] * 3, atol=1e-12)
    assert moved.same_topology(plain)
    # a column-major matrix that mirrors x: the polygons turn to keep facing out
    doc["nodes"] = [{"mesh": 0, "matrix": [-1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]
    path.write_text(json.dumps(doc))
    mirrored = bc.read_blendshapes(path)
    np.testing.assert_allclose(mirrored.neutral, plain.neutral * [-1, 1, 1])
    np.testing.assert_array_equal(mirrored.polygons[0], plain.polygons[0][[0, 2, 1]])


def test_several_meshes_skins_and_lines(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    doc["meshes"].append(json.loads(json.dumps(doc["meshes"][0])) | {"name": "second"})
    doc["meshes"][0]["name"] = "first"
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match=r"hand.gltf: the file has 2 meshes with morph targets \('first', 'second'\)"):
        bc.read_blendshapes(path)
    from blendcore.formats.gltf import read_gltf
    assert read_gltf(path, mesh="second").vertex_count == 7
    doc["meshes"].pop()
    doc["meshes"][0]["primitives"].append({"attributes": {"POSITION": 5}, "mode": 1})
    doc["nodes"] = [{"mesh": 0, "skin": 0, "scale": [5, 5, 5]}]
    doc["skins"] = [{"joints": [0]}]
    path.write_text(json.dumps(doc))
    with pytest.warns(RigFormatWarning) as caught:
        rig = bc.read_blendshapes(path)
    messages = " | ".join(str(w.message) for w in caught)
    assert "1 point or line primitive(s) of the mesh are left out" in messages
    assert "skinned; it is read in its bind pose" in messages
    assert rig.vertex_count == 7 and rig.neutral.max() == 6  # the node's scale is ignored for a skin


@pytest.fixture(scope="module")
def ict_textured(tmp_path_factory, ict_rig):
    """The ICT rig (UVs with seams, 12 materials) with a PNG texture on its face material."""
    png = tiny_png()
    folder = tmp_path_factory.mktemp("tex")
    (folder / "skin.png").write_bytes(png)
    materials = list(ict_rig.materials)
    materials[0] = Material("M_Face", base_color=(0.8, 0.6, 0.5, 1.0), texture_path=folder / "skin.png")
    return ict_rig._replace(materials=materials), png


def tiny_png():
    import zlib

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    raw = b"".join(b"\0" + bytes([200, 150, 120]) * 2 for _ in range(2))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_materials_and_texture_are_carried_over(tmp_path, ict_textured):
    rig, png = ict_textured
    path = tmp_path / "textured.glb"
    bc.write_blendshapes(path, rig)
    doc = check_document(path.read_bytes(), rig)
    assert len(doc["meshes"][0]["primitives"]) == 12 and len(doc["images"]) == 1
    assert doc["images"][0]["mimeType"] == "image/png"
    back = bc.read_blendshapes(path)
    assert back.materials[0].texture_data == png and back.materials[0].base_color == (0.8, 0.6, 0.5, 1.0)
    assert [m.has_texture for m in back.materials] == [True] + [False] * 11
    # a texture that is gone is left out with a warning, the rest is written
    missing = rig._replace(materials=[Material("M_Face", texture_path=tmp_path / "gone.png")] + rig.materials[1:])
    with pytest.warns(RigFormatWarning, match=r"texture of material 'M_Face' \(.*gone.png\) is missing; it is left out"):
        bc.write_blendshapes(tmp_path / "missing.glb", missing)
    assert not bc.read_blendshapes(tmp_path / "missing.glb").materials[0].has_texture


def strip_ids(path, out):
    """Save ``path`` again with pygltflib (which signs it as its generator: blendcore's records
    no longer count) and without the vertex-id record."""
    g = pygltflib.GLTF2().load(str(path))
    del g.meshes[0].extras["blendcoreVertexIds"]
    g.save(str(out))
    assert not pygltflib.GLTF2().load(str(out)).asset.generator.startswith("blendcore")


def test_split_vertices_weld_back_by_position(tmp_path, ict_rig):
    path = tmp_path / "ict.glb"
    bc.write_blendshapes(path, ict_rig)
    doc, _ = parse_container(path.read_bytes())
    split = doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["count"]
    assert split > ict_rig.vertex_count  # UV seams: vertices were split
    strip_ids(path, tmp_path / "no_ids.glb")
    back = bc.read_blendshapes(tmp_path / "no_ids.glb")
    assert back.same_topology(ict_rig)  # welded to the rig's own vertices, in its order
    assert back.meters_per_unit == 1.0  # another tool's file: metres, as glTF says
    np.testing.assert_allclose(back.targets, ict_rig.targets * 0.01, atol=4e-8)
    from blendcore.mesh_info import mesh_info
    assert mesh_info(back).components == mesh_info(ict_rig).components == 56


def test_a_record_that_no_longer_fits_is_ignored(tmp_path, sample):
    path = tmp_path / "rig.gltf"
    bc.write_blendshapes(path, sample)
    doc = json.loads(path.read_text())
    doc["meshes"][0]["extras"]["blendcoreVertexIds"] = doc["meshes"][0]["primitives"][0]["indices"]  # another accessor
    path.write_text(json.dumps(doc))
    with pytest.warns(RigFormatWarning, match="blendcoreVertexIds does not fit the mesh"):
        back = bc.read_blendshapes(path)
    assert back.same_topology(sample)


def test_strips_fans_and_uvs_on_some_primitives_only(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    doc["meshes"][0]["primitives"][1]["mode"] = 5  # a strip of its 3 vertices: one triangle
    base = bc.read_blendshapes(path)
    path.write_text(json.dumps(doc))
    strip = bc.read_blendshapes(path)
    np.testing.assert_array_equal(strip.triangles, base.triangles)
    # a fan over the quad's 4 vertices (no indices): (0, 1, 2), (0, 2, 3), as the indexed list
    fan = json.loads(json.dumps(doc))
    fan["meshes"][0]["primitives"] = [{"attributes": {"POSITION": 0}, "mode": 6, "targets": [{"POSITION": 3}, {"POSITION": 4}]}]
    path.write_text(json.dumps(fan))
    np.testing.assert_array_equal(bc.read_blendshapes(path).triangles, [[0, 1, 2], [0, 2, 3]])
    # TEXCOORD_0 on the first primitive only: the UVs are left out with a warning
    blob = base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]) + np.zeros((4, 2), np.float32).tobytes()
    doc["buffers"][0] = {"byteLength": len(blob), "uri": "data:application/octet-stream;base64,"
                         + base64.b64encode(blob).decode()}
    doc["bufferViews"].append({"buffer": 0, "byteOffset": len(blob) - 32, "byteLength": 32})
    doc["accessors"].append({"bufferView": len(doc["bufferViews"]) - 1, "componentType": 5126, "count": 4,
                             "type": "VEC2"})
    doc["meshes"][0]["primitives"][0]["attributes"]["TEXCOORD_0"] = len(doc["accessors"]) - 1
    path.write_text(json.dumps(doc))
    with pytest.warns(RigFormatWarning, match="only some primitives have TEXCOORD_0"):
        assert bc.read_blendshapes(path).uvs is None
    doc["meshes"][0]["primitives"].pop()
    path.write_text(json.dumps(doc))
    rig = bc.read_blendshapes(path)
    np.testing.assert_array_equal(rig.corner_uvs(), [[0, 1]] * 6)  # glTF v=0 is OBJ/USD v=1


def test_non_finite_positions_are_refused(tmp_path):
    path, doc = hand_made(tmp_path, external=False)
    blob = bytearray(base64.b64decode(doc["buffers"][0]["uri"].split(",", 1)[1]))
    blob[0:4] = np.float32(np.nan).tobytes()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()
    path.write_text(json.dumps(doc))
    with pytest.raises(RigFileError, match="hand.gltf: POSITION or a morph target holds NaN or inf"):
        bc.read_blendshapes(path)


def test_hard_edges_are_welded_as_cuts(tmp_path, sample):
    """A flat-shaded rig (one normal per face: every edge hard), written without the id record."""
    from blendcore.formats.gltf import read_gltf

    triangles = sample.triangles
    p = sample.neutral
    face_normals = np.cross(p[triangles[:, 1]] - p[triangles[:, 0]], p[triangles[:, 2]] - p[triangles[:, 0]])
    face_normals /= np.linalg.norm(face_normals, axis=1, keepdims=True)
    flat = BlendshapeSet.from_triangles(p, triangles, sample.names, sample.targets)
    flat = flat._replace(normals=face_normals, normal_indices=np.repeat(np.arange(len(triangles)), 3))
    bc.write_blendshapes(tmp_path / "flat.glb", flat)
    strip_ids(tmp_path / "flat.glb", tmp_path / "flat_no_ids.glb")
    assert read_gltf(tmp_path / "flat.glb").same_topology(flat)  # the record welds everything
    # normals differ across every edge, but every edge is a cut between two oriented sides
    auto = read_gltf(tmp_path / "flat_no_ids.glb")
    assert auto.same_topology(flat)
    np.testing.assert_allclose(auto.targets, flat.targets * 0.01, atol=4e-8)
    by_position = read_gltf(tmp_path / "flat_no_ids.glb", weld="position")
    assert by_position.same_topology(flat)  # the sample has no distinct vertices at one place
    assert read_gltf(tmp_path / "flat.glb", weld="none").vertex_count == 3 * len(triangles)
    with pytest.raises(ValueError, match="weld must be one of auto, position, none"):
        read_gltf(tmp_path / "flat.glb", weld="normals")


def test_records_of_other_generators_are_not_trusted(tmp_path, sample):
    """Blender keeps a mesh's extras when it exports: a stale record must not be used."""
    path = tmp_path / "rig.gltf"
    bc.write_blendshapes(path, sample)
    doc = json.loads(path.read_text())
    doc["asset"]["generator"] = "Khronos glTF Blender I/O v4.5.48"
    doc["meshes"][0]["extras"]["blendcoreVertexIds"] = 0  # an unrelated accessor now
    path.write_text(json.dumps(doc))
    back = bc.read_blendshapes(path)  # no warning: the record is simply not blendcore's
    assert back.same_topology(sample) and back.meters_per_unit == 1.0
    np.testing.assert_allclose(back.neutral, sample.neutral * 0.01, atol=1e-8)
