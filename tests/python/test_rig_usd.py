"""USD rigs with UsdSkel blend shapes (usd-core, the `blendcore[usd]` extra, installed for the
tests): the prims and attributes written, reading hand-made and real files, the round trip
OBJ folder -> glTF -> USD -> OBJ folder to float32 precision, and the error naming the extra
when usd-core is missing."""

import sys

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import blendcore as bc
from blendcore.formats import usd as usd_module
from blendcore.rig import RigFileError
from conftest import ICT, SAMPLE


def assert_float32_precision(back, rig):
    """Every coordinate within two float32 steps (ulps) of the original: targets are stored as
    float32 deltas on a float32 neutral, so the step is that of the larger of |target| and
    |neutral|."""
    np.testing.assert_array_equal(back.neutral, rig.neutral.astype(np.float32))
    scale = np.maximum(np.abs(rig.targets), np.abs(rig.neutral)[None]).astype(np.float32)
    assert np.all(np.abs(back.targets - rig.targets) <= 2 * np.spacing(scale).astype(np.float64))


@pytest.fixture(scope="module")
def sample():
    return bc.read_blendshapes(SAMPLE / "reference")


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd"])
def test_written_rig_is_valid_usdskel(tmp_path, sample, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, sample)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Rig/Mesh"))
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexCountsAttr().Get()), sample.face_counts)  # quads kept
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()), sample.face_indices)
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    assert list(binding.GetBlendShapesAttr().Get()) == sample.names
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    assert [str(t) for t in targets] == [f"/Rig/Mesh/{n}" for n in sample.names]
    neutral32 = sample.neutral.astype(np.float32)
    for name, target_path in zip(sample.names, targets):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target_path))
        offsets = np.array(shape.GetOffsetsAttr().Get())
        full = neutral32.astype(np.float64).copy()
        if shape.GetPointIndicesAttr().HasAuthoredValue():
            full[np.array(shape.GetPointIndicesAttr().Get())] += offsets
        else:
            full += offsets
        np.testing.assert_allclose(full, sample[name], rtol=0, atol=2e-6)
    # the skeleton drives the shapes: UsdSkel's own query sees them
    cache = UsdSkel.Cache()
    skel_root = UsdSkel.Root(root)
    cache.Populate(skel_root, Usd.PrimDefaultPredicate)
    query = cache.GetSkinningQuery(mesh.GetPrim())
    assert query and query.HasBlendShapes()
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Rig/Skel/Anim"))
    assert list(anim.GetBlendShapesAttr().Get()) == sample.names
    assert list(anim.GetBlendShapeWeightsAttr().Get()) == [0.0] * len(sample)


def test_read_back(tmp_path, sample):
    bc.write_blendshapes(tmp_path / "rig.usdc", sample)
    back = bc.read_blendshapes(tmp_path / "rig.usdc")
    assert back.names == sample.names and back.same_topology(sample)
    np.testing.assert_allclose(back.targets, sample.targets, rtol=0, atol=2e-6)


def test_awkward_names_become_valid_prims(tmp_path, sample):
    rig = sample.select(["jawOpen", "eyeBlink_L"])
    rig = rig.with_targets(["jaw open.v2", "1st-blink"], rig.targets)
    bc.write_blendshapes(tmp_path / "rig.usda", rig)
    assert bc.read_blendshapes(tmp_path / "rig.usda").names == ["jaw open.v2", "1st-blink"]


HAND = """#usda 1.0
(
    defaultPrim = "Root"
)
def SkelRoot "Root"
{
    def Mesh "Quad" (
        prepend apiSchemas = ["SkelBindingAPI"]
    )
    {
        int[] faceVertexCounts = [4, 3]
        int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0.5, 0)]
        uniform token[] skel:blendShapes = ["lift", "push"]
        rel skel:blendShapeTargets = [</Root/Quad/lift_shape>, </Root/Quad/push_shape>]

        def BlendShape "lift_shape"
        {
            uniform vector3f[] offsets = [(0, 0, 1), (0, 0, 2)]
            uniform int[] pointIndices = [1, 4]
        }
        def BlendShape "push_shape"
        {
            uniform vector3f[] offsets = [(1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0), (1, 0, 0)]
        }
    }
}
"""


def test_hand_made_usda(tmp_path):
    path = tmp_path / "hand.usda"
    path.write_text(HAND)
    rig = bc.read_blendshapes(path)
    assert rig.names == ["lift", "push"]
    np.testing.assert_array_equal(rig.face_counts, [4, 3])
    np.testing.assert_array_equal(rig.deltas[0], [[0, 0, 0], [0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 2]])
    np.testing.assert_array_equal(rig.deltas[1], [[1, 0, 0]] * 5)
    path.write_text(HAND.replace("[1, 4]", "[1, 9]"))
    with pytest.raises(RigFileError, match="lift_shape has bad pointIndices"):
        bc.read_blendshapes(path)
    path.write_text(HAND.replace(", </Root/Quad/push_shape>", ""))
    with pytest.raises(RigFileError, match="2 skel:blendShapes but 1 skel:blendShapeTargets"):
        bc.read_blendshapes(path)


def test_broken_usd_names_the_file(tmp_path):
    for name, data in {"bad.usda": b"#usda 1.0\n(\n  nonsense\n", "bad.usdc": b"PXR-USDC garbage",
                       "empty.usda": b"#usda 1.0\n"}.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(RigFileError) as info:
            bc.read_blendshapes(tmp_path / name)
        assert name in str(info.value)


def test_round_trip_obj_gltf_usd_obj_keeps_float32_precision(tmp_path, sample):
    bc.write_blendshapes(tmp_path / "rig.glb", sample)
    bc.write_blendshapes(tmp_path / "rig.usdc", bc.read_blendshapes(tmp_path / "rig.glb"))
    bc.write_blendshapes(tmp_path / "back", bc.read_blendshapes(tmp_path / "rig.usdc"),
                         template=SAMPLE / "reference" / "neutral.obj")
    back = bc.read_blendshapes(tmp_path / "back")
    assert back.names == sample.names and back.same_topology(sample)
    assert_float32_precision(back, sample)


def test_round_trip_on_the_real_ict_files(tmp_path):
    rig = bc.read_blendshapes(ICT / "obj", neutral="generic_neutral_mesh")
    bc.write_blendshapes(tmp_path / "rig.gltf", rig)
    bc.write_blendshapes(tmp_path / "rig.usda", bc.read_blendshapes(tmp_path / "rig.gltf"))
    bc.write_blendshapes(tmp_path / "back", bc.read_blendshapes(tmp_path / "rig.usda"))  # no template: plain OBJ
    back = bc.read_blendshapes(tmp_path / "back")
    assert back.names == rig.names and back.same_topology(rig)
    assert_float32_precision(back, rig)


def test_missing_usd_core_names_the_extra(tmp_path, sample, monkeypatch):
    for module in [m for m in sys.modules if m == "pxr" or m.startswith("pxr.")]:
        monkeypatch.setitem(sys.modules, module, None)
    monkeypatch.setitem(sys.modules, "pxr", None)
    assert not usd_module.usd_available()
    with pytest.raises(ImportError, match=r"pip install 'blendcore\[usd\]'"):
        bc.write_blendshapes(tmp_path / "rig.usda", sample)
    assert list(tmp_path.iterdir()) == []
