"""glTF 2.0 rigs: what the writer produces is read back by pygltflib and checked a second time by
an independent parser of the GLB/JSON container written here (accessor bounds, buffer sizes,
alignment, sparse indices); the reader handles hand-made files (byte strides, sparse accessors
on a base, external .bin, several primitives) and reports broken ones naming the file."""

import base64
import json
import struct

import numpy as np
import pygltflib
import pytest

import blendcore as bc
from blendcore.formats.gltf import gltf_bytes
from blendcore.rig import BlendshapeSet, RigFileError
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
    doc, buffers = parse_container(raw)
    assert doc["asset"]["version"] == "2.0"
    for view in doc["bufferViews"]:
        assert view.get("byteOffset", 0) % 4 == 0
        assert view.get("byteOffset", 0) + view["byteLength"] <= doc["buffers"][view["buffer"]]["byteLength"]
    (mesh,) = doc["meshes"]
    (prim,) = mesh["primitives"]
    assert mesh["extras"]["targetNames"] == rig.names
    assert mesh["weights"] == [0.0] * len(rig)
    positions = decode(doc, buffers, prim["attributes"]["POSITION"])
    assert doc["accessors"][prim["attributes"]["POSITION"]]["componentType"] == 5126
    np.testing.assert_array_equal(positions, rig.neutral.astype(np.float32))
    normals = decode(doc, buffers, prim["attributes"]["NORMAL"])
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=5e-4)  # the spec's unit-length rule
    indices = decode(doc, buffers, prim["indices"]).reshape(-1, 3)
    np.testing.assert_array_equal(indices, rig.triangles)
    assert len(prim["targets"]) == len(rig)
    for target, full in zip(prim["targets"], rig.targets):
        acc = doc["accessors"][target["POSITION"]]
        assert acc["componentType"] == 5126 and acc["type"] == "VEC3" and "min" in acc and "max" in acc
        delta = decode(doc, buffers, target["POSITION"])
        np.testing.assert_allclose(positions.astype(np.float64) + delta, full, rtol=0, atol=2e-6)
    return doc


# --- writing --------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("sparse", ["auto", True, False])
def test_written_sample_passes_both_checks(tmp_path, sample, suffix, sparse):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, sample, sparse=sparse)
    doc = check_document(path.read_bytes(), sample)
    sparse_count = sum("sparse" in doc["accessors"][t["POSITION"]] for t in doc["meshes"][0]["primitives"][0]["targets"])
    if sparse is False:
        assert sparse_count == 0
    if sparse is True:
        assert sparse_count == len(sample)
    # pygltflib reads it back too
    g = pygltflib.GLTF2().load(str(path))
    assert g.meshes[0].extras["targetNames"] == sample.names
    assert len(g.meshes[0].primitives[0].targets) == len(sample)
    for acc in g.accessors[1:]:
        assert acc.min is not None and acc.max is not None
    back = bc.read_blendshapes(path)
    assert back.names == sample.names and back.same_topology(sample)  # polygons (quads) come back
    np.testing.assert_allclose(back.targets, sample.targets, rtol=0, atol=2e-6)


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
    assert back.same_topology(ict_rig)  # 25,836 quads and 548 triangles restored
    np.testing.assert_allclose(back.targets, ict_rig.targets, rtol=0, atol=2e-6)
    np.testing.assert_array_equal(back.neutral, ict_rig.neutral.astype(np.float32))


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
