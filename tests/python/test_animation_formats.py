"""Animation out (blendcore.formats.gltf_animation, usd_animation, rig_io): the sample ICT rig
written with a ShapeAnimation as glTF and USD. The glTF structure is read with pygltflib alone
(sampler, accessors with their min/max and counts, the channel on the mesh node, the key values
in the mesh's morph-target order); the USD file passes every usd-core validator and UsdSkel
itself (UsdSkel.Cache, the animation query, the skinning query's blend-shape mapper and
BlendShapeQuery) evaluates the deformed mesh at several frames, compared with the linear blend
computed here; the round trips through read_animation; OBJ folders and single meshes refuse
animation; writes stay atomic."""

import struct

import numpy as np
import pygltflib
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation, Vt

import blendcore as bc
from blendcore.animation import ShapeAnimation
from blendcore.rig import RigFileError
from conftest import SAMPLE


@pytest.fixture(scope="module")
def rig():
    return bc.read_blendshapes(SAMPLE / "reference")  # eyeBlink_L, eyeBlink_R, jawOpen, mouthClose, mouthSmile_L


@pytest.fixture(scope="module")
def animation(rig):
    """Every shape but mouthClose, out of the rig's order, 48 frames at 30 fps from frame 12."""
    names = ["jawOpen", "mouthSmile_L", "eyeBlink_R", "eyeBlink_L"]
    t = np.arange(48)[:, None]
    weights = 0.5 - 0.5 * np.cos(2 * np.pi * t / 48 * np.array([1, 2, 3, 4])[None])
    return ShapeAnimation(weights, names, 30, start_frame=12)


def accessor_values(doc, index, dtype=np.float32):
    accessor = doc.accessors[index]
    view = doc.bufferViews[accessor.bufferView]
    width = {"SCALAR": 1, "VEC3": 3}[accessor.type]
    start = (view.byteOffset or 0) + (accessor.byteOffset or 0)
    return np.frombuffer(doc.binary_blob(), dtype, accessor.count * width, start).reshape(accessor.count, width)


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_gltf_weights_animation_structure(tmp_path, rig, animation, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, rig, animation=animation)
    doc = pygltflib.GLTF2().load(str(path))
    if suffix == ".gltf":
        doc.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    (anim,) = doc.animations
    (sampler,), (channel,) = anim.samplers, anim.channels
    assert sampler.interpolation == "LINEAR"
    assert channel.target.path == "weights" and doc.nodes[channel.target.node].mesh == 0
    times_acc, values_acc = doc.accessors[sampler.input], doc.accessors[sampler.output]
    assert times_acc.componentType == values_acc.componentType == 5126 and times_acc.type == "SCALAR"
    assert times_acc.count == 48 and values_acc.count == 48 * len(rig)
    assert times_acc.min == [pytest.approx(12 / 30)] and times_acc.max == [pytest.approx(59 / 30)]
    times = accessor_values(doc, sampler.input)[:, 0]
    np.testing.assert_allclose(times, np.arange(12, 60) / 30, rtol=1e-7)
    assert times_acc.min[0] == float(times.min()) and times_acc.max[0] == float(times.max())
    # frame by frame the weights of the mesh's morph targets, in the mesh's order; mouthClose 0
    names = doc.meshes[0].extras["targetNames"]
    assert names == rig.names and len(doc.meshes[0].primitives[0].targets) == len(rig)
    values = accessor_values(doc, sampler.output).reshape(48, len(rig))
    for j, name in enumerate(names):
        expected = animation.curve(name) if name in animation.names else np.zeros(48)
        np.testing.assert_allclose(values[:, j], expected, atol=1e-7)
    assert anim.extras == {"blendcoreFps": 30.0, "blendcoreStartFrame": 12}
    # the buffer holds everything it says
    assert doc.buffers[0].byteLength == len(doc.binary_blob())
    if suffix == ".glb":
        assert struct.unpack("<I", path.read_bytes()[8:12])[0] == path.stat().st_size
    # the rig itself is unchanged
    back = bc.read_blendshapes(path)
    assert back.names == rig.names
    np.testing.assert_allclose(back.targets, rig.targets, atol=2e-5)


@pytest.mark.parametrize("suffix", [".glb", ".usda", ".usdc"])
def test_round_trip(tmp_path, rig, animation, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, rig, animation=animation)
    back = bc.read_animation(path)
    assert back.names == tuple(rig.names) and back.fps == 30 and back.start_frame == 12 and back.frame_count == 48
    np.testing.assert_allclose(back.weights, animation.weights_for(rig.names), atol=1e-7)  # float32 in the file


def test_gltf_without_blendcore_extras_takes_the_rate_from_the_keys(tmp_path, rig, animation):
    path = tmp_path / "rig.gltf"
    bc.write_blendshapes(path, rig, animation=animation)
    doc = pygltflib.GLTF2().load(str(path))
    doc.animations[0].extras = {}
    doc.save(str(path))
    back = bc.read_animation(path)
    assert back.fps == pytest.approx(30, rel=1e-5) and back.start_frame == 12


def validation_errors(path):
    registry = UsdValidation.ValidationRegistry()
    context = UsdValidation.ValidationContext(registry.GetOrLoadAllValidators())
    return [f"{e.GetName()}: {e.GetMessage()}" for e in context.Validate(Usd.Stage.Open(str(path)))]


def linear_blend(rig, weights):
    return rig.neutral + np.tensordot(weights, rig.deltas, axes=1)


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_usd_skel_animation_evaluated_by_usdskel(tmp_path, rig, animation, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, rig, animation=animation)
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    assert stage.GetTimeCodesPerSecond() == 30 and stage.GetFramesPerSecond() == 30
    assert stage.GetStartTimeCode() == 12 and stage.GetEndTimeCode() == 59
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    mesh_prim = stage.GetPrimAtPath("/Rig/Mesh")
    skinning = cache.GetSkinningQuery(mesh_prim)
    assert skinning and skinning.HasBlendShapes()
    skeleton = UsdSkel.BindingAPI(mesh_prim).GetInheritedSkeleton()
    anim_query = cache.GetSkelQuery(skeleton).GetAnimQuery()
    assert anim_query and list(anim_query.GetBlendShapeOrder()) == rig.names
    mapper = skinning.GetBlendShapeMapper()
    blend_query = UsdSkel.BlendShapeQuery(UsdSkel.BindingAPI(mesh_prim))
    offsets = blend_query.ComputeSubShapePointOffsets()
    point_indices = blend_query.ComputeBlendShapePointIndices()
    rest = UsdGeom.Mesh(mesh_prim).GetPointsAttr().Get()
    for frame in (12, 13, 30, 47, 59):
        weights = anim_query.ComputeBlendShapeWeights(Usd.TimeCode(frame))
        mesh_weights = mapper.Remap(weights)  # the animation's order to the mesh's skel:blendShapes
        expected_weights = animation.weights_for(rig.names)[frame - 12]
        np.testing.assert_allclose(np.array(mesh_weights), expected_weights, atol=1e-7)
        sub_weights, shape_indices, sub_indices = blend_query.ComputeSubShapeWeights(mesh_weights)
        points = Vt.Vec3fArray(rest)
        assert blend_query.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices, point_indices, offsets,
                                                 points)
        np.testing.assert_allclose(np.array(points, dtype=np.float64), linear_blend(rig, expected_weights),
                                   rtol=0, atol=1e-5)
    # between frames UsdSkel interpolates the weights linearly
    half = np.array(anim_query.ComputeBlendShapeWeights(Usd.TimeCode(20.5)))
    expected = 0.5 * (animation.weights_for(rig.names)[8] + animation.weights_for(rig.names)[9])
    np.testing.assert_allclose(half, expected, atol=1e-6)
    # the rig reads back as before
    back = bc.read_blendshapes(path)
    assert back.names == rig.names
    np.testing.assert_allclose(back.targets, rig.targets, atol=2e-6)


def test_a_rig_without_animation_still_has_no_skeleton(tmp_path, rig):
    path = tmp_path / "rig.usda"
    bc.write_blendshapes(path, rig)
    stage = Usd.Stage.Open(str(path))
    assert not [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton) or p.IsA(UsdSkel.Animation)]
    with pytest.raises(RigFileError, match="no SkelAnimation with blendShapeWeights"):
        bc.read_animation(path)
    bc.write_blendshapes(tmp_path / "rig.glb", rig)
    with pytest.raises(RigFileError, match="no animation of morph-target weights"):
        bc.read_animation(tmp_path / "rig.glb")


@pytest.mark.parametrize("name, message", [
    ("rig_folder", "an OBJ folder cannot hold animation; write .glb or .usda"),
    ("neutral.obj", "a single mesh file cannot hold animation; write .glb or .usda"),
    ("neutral.ply", "a single mesh file cannot hold animation"),
])
def test_formats_without_animation_refuse_it(tmp_path, rig, animation, name, message):
    with pytest.raises(RigFileError, match=message):
        bc.write_blendshapes(tmp_path / name, rig, animation=animation)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".glb", ".usda"])
def test_bad_animation_leaves_the_file_alone(tmp_path, rig, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, rig)
    before = path.read_bytes()
    stranger = ShapeAnimation([[0.5]], ["tongueOut"], 30)
    with pytest.raises(ValueError, match="the rig has no shape called tongueOut"):
        bc.write_blendshapes(path, rig, animation=stranger)
    assert path.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [path.name]
    with pytest.raises(ValueError, match="animation must be a ShapeAnimation"):
        bc.write_blendshapes(path, rig, animation=np.zeros((3, 5)))
    no_targets = bc.BlendshapeSet(rig.neutral, rig.face_counts, rig.face_indices)
    with pytest.raises(ValueError, match="no blendshapes to animate"):
        bc.write_blendshapes(path, no_targets, animation=stranger)
    assert path.read_bytes() == before


def test_read_animation_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        bc.read_animation(tmp_path / "none.glb")
    (tmp_path / "mesh.obj").write_text("v 0 0 0\n")
    with pytest.raises(RigFileError, match="only glTF .* and USD .* files hold animation"):
        bc.read_animation(tmp_path / "mesh.obj")


def test_broken_gltf_animation_is_a_clear_error(tmp_path, rig, animation):
    """Key times that do not increase (all 0, the case the fuzzer found: a division by zero),
    a recorded rate that is not a number > 0, and a sampler that names no accessor."""
    path = tmp_path / "rig.gltf"
    bc.write_blendshapes(path, rig, animation=animation)
    doc = pygltflib.GLTF2().load(str(path))
    doc.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    sampler = doc.animations[0].samplers[0]
    times = doc.accessors[sampler.input]
    view = doc.bufferViews[times.bufferView]
    blob = bytearray(doc.binary_blob())
    blob[view.byteOffset:view.byteOffset + view.byteLength] = bytes(view.byteLength)
    doc.set_binary_blob(bytes(blob))
    doc.animations[0].extras = {"blendcoreFps": True, "blendcoreStartFrame": "12"}
    doc.convert_buffers(pygltflib.BufferFormat.DATAURI)
    broken = tmp_path / "broken.gltf"
    doc.save(str(broken))
    with pytest.raises(RigFileError, match="broken.gltf: the weight keys' times must be finite and strictly increasing"):
        bc.read_animation(broken)
    doc.animations[0].samplers[0].input = 999
    doc.save(str(broken))
    with pytest.raises(RigFileError, match="broken.gltf: accessor 999 does not exist"):
        bc.read_animation(broken)


@pytest.mark.parametrize("suffix", [".glb", ".usda"])
def test_awkward_shape_names_round_trip(tmp_path, rig, suffix):
    """USD prim names are made valid identifiers, but UsdSkel matches animation to blend shapes
    by the names in skel:blendShapes: the rig's own names, kept as they are."""
    names = ["jaw open.v2", "1st-blink", "eyeBlink_R", "mouthClose", "smile:L"]
    odd = rig.with_targets(names, rig.targets)
    animation = ShapeAnimation(np.linspace(0, 1, 10)[:, None] * np.ones((1, 2)), ["smile:L", "jaw open.v2"], 60)
    path = tmp_path / f"odd{suffix}"
    bc.write_blendshapes(path, odd, animation=animation)
    if suffix == ".usda":
        assert validation_errors(path) == []
    back = bc.read_animation(path)
    assert back.names == tuple(names) and back.fps == 60
    np.testing.assert_allclose(back.weights, animation.weights_for(names), atol=1e-7)


def test_live_link_take_onto_the_ict_face_end_to_end(tmp_path, ict):
    """A Live Link Face take (ARKit names) matched to the ICT face region's 53 expressions
    (ICT names), written as .glb and .usdc and read back: every ICT shape carries its ARKit
    curve (browInnerUp and cheekPuff on both sides), tongueOut is reported, not written."""
    from conftest import FACE_POLYGONS, FACE_VERTICES
    from test_weight_curves import LIVE_LINK_HEADER, live_link_rows

    polygons = ict.polygons[:FACE_POLYGONS]
    counts = np.where(polygons[:, 3] >= 0, 4, 3)
    indices = np.concatenate([p[:c] for p, c in zip(polygons, counts)])
    face = bc.BlendshapeSet(ict.neutral[:FACE_VERTICES], counts, indices, ict.expression_names,
                            ict.expressions[:, :FACE_VERTICES])
    rng = np.random.default_rng(3)
    weights, rotations = rng.uniform(0, 1, (90, 52)), rng.uniform(-0.3, 0.3, (90, 9))
    take = tmp_path / "take.csv"
    take.write_text(live_link_rows(weights, rotations, rate=30))
    animation, report = bc.read_weight_curves(take).match(face.names)
    assert report.unmatched_curves == ["TongueOut"] and not report.unanimated_shapes
    column = {n.lower(): i for i, n in enumerate(LIVE_LINK_HEADER[2:54])}
    for suffix in (".glb", ".usdc"):
        path = tmp_path / f"face{suffix}"
        bc.write_blendshapes(path, face, animation=animation)
        back = bc.read_animation(path)
        assert back.names == tuple(face.names) and back.fps == 30 and back.frame_count == 90
        for name in ("eyeBlink_L", "browInnerUp_R", "cheekPuff_L", "jawOpen", "mouthRight", "noseSneer_R"):
            arkit = {"eyeBlink_L": "eyeblinkleft", "browInnerUp_R": "browinnerup", "cheekPuff_L": "cheekpuff",
                     "jawOpen": "jawopen", "mouthRight": "mouthright", "noseSneer_R": "nosesneerright"}[name]
            np.testing.assert_allclose(back.curve(name), np.round(weights[:, column[arkit]], 6), atol=1e-6)
