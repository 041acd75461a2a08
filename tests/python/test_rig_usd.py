"""USD rigs with UsdSkel blend shapes (usd-core, the `blendcore[usd]` extra, installed for the
tests): the prims and attributes written, reading hand-made and real files, the round trip
OBJ folder -> glTF -> USD -> OBJ folder to float32 precision, and the error naming the extra
when usd-core is missing."""

import sys

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation, Vt

import blendcore as bc
from blendcore.formats import usd as usd_module
from blendcore.rig import Inbetween, Material, RigFileError, RigFormatWarning
from conftest import ICT, SAMPLE

ICT_NEUTRAL = ICT / "obj" / "generic_neutral_mesh.obj"


def assert_float32_precision(back, rig, steps=2):
    """Every coordinate within ``steps`` float32 steps (ulps) of the original: targets are
    stored as float32 deltas on a float32 neutral, so the step is that of the larger of
    |target| and |neutral|. A glTF on the way (metres: scaled by 0.01 into float32, and back)
    costs about one step more."""
    step = np.spacing(np.abs(rig.neutral).astype(np.float32)).astype(np.float64)
    assert np.all(np.abs(back.neutral - rig.neutral) <= (steps - 1) * step + 1e-300)
    scale = np.maximum(np.abs(rig.targets), np.abs(rig.neutral)[None]).astype(np.float32)
    error = np.abs(back.targets - rig.targets) / np.spacing(scale).astype(np.float64)
    assert error.max() <= steps, f"{error.max():.2f} float32 steps"


@pytest.fixture(scope="module")
def sample():
    return bc.read_blendshapes(SAMPLE / "reference")


def blend_shape_query_points(mesh_prim, weights):
    """The mesh's points with the blend-shape ``weights`` applied by UsdSkel itself
    (UsdSkel.BlendShapeQuery: inbetweens included), as float64 (n, 3)."""
    binding = UsdSkel.BindingAPI(mesh_prim)
    query = UsdSkel.BlendShapeQuery(binding)
    sub_weights, shape_indices, sub_indices = query.ComputeSubShapeWeights(Vt.FloatArray(list(map(float, weights))))
    point_indices = query.ComputeBlendShapePointIndices()
    offsets = query.ComputeSubShapePointOffsets()
    points = Vt.Vec3fArray(UsdGeom.Mesh(mesh_prim).GetPointsAttr().Get())
    assert query.ComputeDeformedPoints(sub_weights, shape_indices, sub_indices, point_indices, offsets, points)
    return np.array(points, dtype=np.float64)


def validation_errors(path):
    """Every error of every validator registered with usd-core (the usdchecker checks)."""
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    assert len(validators) >= 25  # usd-core 26.x: geometry, shading, skel, utils … validators
    context = UsdValidation.ValidationContext(validators)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in context.Validate(Usd.Stage.Open(str(path)))]


@pytest.mark.parametrize("suffix", [".usda", ".usdc", ".usd"])
def test_written_rig_is_valid_usdskel(tmp_path, sample, suffix):
    path = tmp_path / f"rig{suffix}"
    bc.write_blendshapes(path, sample)
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.StageHasAuthoredMetersPerUnit(stage) and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    assert not [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]  # Blender would add an armature
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Rig/Mesh"))
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexCountsAttr().Get()), sample.face_counts)  # quads kept
    np.testing.assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()), sample.face_indices)
    normals = np.array(mesh.GetNormalsAttr().Get())
    assert mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex and len(normals) == sample.vertex_count
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-6)
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    assert list(binding.GetBlendShapesAttr().Get()) == sample.names
    targets = binding.GetBlendShapeTargetsRel().GetTargets()
    assert [str(t) for t in targets] == [f"/Rig/Mesh/{n}" for n in sample.names]
    # UsdSkel's own blend-shape query applies each shape at weight 1
    for k, name in enumerate(sample.names):
        weights = np.zeros(len(sample))
        weights[k] = 1
        np.testing.assert_allclose(blend_shape_query_points(mesh.GetPrim(), weights), sample[name], rtol=0, atol=2e-6)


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
    assert_float32_precision(back, sample, steps=3)


def test_round_trip_on_the_real_ict_files(tmp_path):
    rig = bc.read_blendshapes(ICT / "obj", neutral="generic_neutral_mesh")
    bc.write_blendshapes(tmp_path / "rig.gltf", rig)
    bc.write_blendshapes(tmp_path / "rig.usda", bc.read_blendshapes(tmp_path / "rig.gltf"))
    bc.write_blendshapes(tmp_path / "back", bc.read_blendshapes(tmp_path / "rig.usda"))  # no template: plain OBJ
    back = bc.read_blendshapes(tmp_path / "back")
    assert back.names == rig.names and back.same_topology(rig)
    assert_float32_precision(back, rig, steps=3)


def test_missing_usd_core_names_the_extra(tmp_path, sample, monkeypatch):
    for module in [m for m in sys.modules if m == "pxr" or m.startswith("pxr.")]:
        monkeypatch.setitem(sys.modules, module, None)
    monkeypatch.setitem(sys.modules, "pxr", None)
    assert not usd_module.usd_available()
    with pytest.raises(ImportError, match=r"pip install 'blendcore\[usd\]'"):
        bc.write_blendshapes(tmp_path / "rig.usda", sample)
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def ict_rig():
    """The ICT head: quads, UVs with seams, 12 materials, two shapes."""
    return bc.read_blendshapes(ICT / "obj", neutral="generic_neutral_mesh", shapes=["jawOpen", "eyeBlink_L"])


@pytest.mark.parametrize("suffix", [".usda", ".usdc"])
def test_uvs_materials_and_units_of_the_real_head(tmp_path, ict_rig, suffix):
    path = tmp_path / f"ict{suffix}"
    bc.write_blendshapes(path, ict_rig)
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Rig/Mesh"))
    st = UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("st")
    assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying and st.IsIndexed()
    np.testing.assert_allclose(np.array(st.ComputeFlattened()), ict_rig.corner_uvs(), atol=1e-7)
    subsets = UsdGeom.Subset.GetGeomSubsets(mesh, UsdGeom.Tokens.face, "materialBind")
    assert [s.GetPrim().GetName() for s in subsets] == [m.name for m in ict_rig.materials]
    assert UsdGeom.Subset.GetFamilyType(mesh, "materialBind") == UsdGeom.Tokens.partition
    back = bc.read_blendshapes(path)
    assert back.same_topology(ict_rig) and back.meters_per_unit == 0.01
    np.testing.assert_allclose(back.corner_uvs(), ict_rig.corner_uvs(), atol=1e-7)
    np.testing.assert_array_equal(back.face_materials, ict_rig.face_materials)
    # in metres: the same rig, one hundredth of the coordinates, metersPerUnit 1
    bc.write_blendshapes(tmp_path / f"m{suffix}", ict_rig.in_units(1.0))
    metres = bc.read_blendshapes(tmp_path / f"m{suffix}")
    assert metres.meters_per_unit == 1.0
    np.testing.assert_allclose(metres.neutral, ict_rig.neutral / 100, atol=1e-7)


def test_inbetweens_are_written_and_read(tmp_path, sample):
    rig = sample.select(["jawOpen", "eyeBlink_L"])
    half = sample.neutral + 0.3 * (rig["jawOpen"] - sample.neutral) + [0, 0, 0.01]  # not on the line
    rig = rig._replace(inbetweens={"jawOpen": [Inbetween("half", 0.5, half)]})
    path = tmp_path / "rig.usda"
    bc.write_blendshapes(path, rig)
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    mesh = stage.GetPrimAtPath("/Rig/Mesh")
    (inbetween,) = UsdSkel.BlendShape(stage.GetPrimAtPath("/Rig/Mesh/jawOpen")).GetInbetweens()
    assert inbetween.GetWeight() == 0.5
    # UsdSkel at weight 0.5 gives the inbetween; at 0.75 halfway between it and the full shape
    np.testing.assert_allclose(blend_shape_query_points(mesh, [0.5, 0]), half, atol=2e-6)
    np.testing.assert_allclose(blend_shape_query_points(mesh, [0.75, 0]), (half + rig["jawOpen"]) / 2, atol=2e-6)
    back = bc.read_blendshapes(path)
    (b,) = back.inbetweens["jawOpen"]
    assert (b.name, b.weight) == ("half", 0.5) and "eyeBlink_L" not in back.inbetweens
    np.testing.assert_allclose(b.positions, half, atol=2e-6)


def test_textures_are_referenced_and_embedded_ones_left_out(tmp_path, ict_rig):
    (tmp_path / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    materials = list(ict_rig.materials)
    materials[0] = Material("M_Face", texture_path=tmp_path / "skin.png")
    materials[1] = Material("M_BackHead", texture_data=b"\x89PNG\r\n\x1a\n", texture_mime="image/png")
    path = tmp_path / "out" / "rig.usda"
    path.parent.mkdir()
    with pytest.warns(RigFormatWarning, match="texture of material 'M_BackHead' is embedded in the source"):
        bc.write_blendshapes(path, ict_rig._replace(materials=materials))
    assert "@../skin.png@" in path.read_text()  # relative to the USD file
    assert validation_errors(path) == []  # the texture reference resolves
    back = bc.read_blendshapes(path)
    assert back.materials[0].texture_path.resolve() == (tmp_path / "skin.png").resolve()
    assert back.materials[1].texture_path is None


def test_world_transform_is_applied(tmp_path):
    path = tmp_path / "moved.usda"
    path.write_text(HAND.replace('def Mesh "Quad" (', 'def Mesh "Quad" (').replace(
        "int[] faceVertexCounts", 'double3 xformOp:translate = (10, 0, 0)\n        uniform token[] xformOpOrder = '
        '["xformOp:translate"]\n        int[] faceVertexCounts'))
    plain_path = tmp_path / "plain.usda"
    plain_path.write_text(HAND)
    plain, moved = bc.read_blendshapes(plain_path), bc.read_blendshapes(path)
    np.testing.assert_allclose(moved.neutral, plain.neutral + [10, 0, 0])
    np.testing.assert_allclose(moved.deltas, plain.deltas)
    assert plain.meters_per_unit == 0.01  # not authored: USD's fallback, centimetres


def test_several_meshes_with_blend_shapes_are_an_error(tmp_path):
    second = HAND.split('def Mesh "Quad" (', 1)[1].rsplit("}", 1)[0].replace("/Root/Quad/", "/Root/Other/")
    path = tmp_path / "two.usda"
    path.write_text(HAND.rsplit("}", 1)[0] + '    def Mesh "Other" (' + second + "}\n")
    with pytest.raises(RigFileError, match=r"two.usda: the file has 2 meshes with blend shapes \(/Root/Quad, /Root/Other\)"):
        bc.read_blendshapes(path)


def test_z_up_stage_is_turned_to_y_up(tmp_path):
    path = tmp_path / "z.usda"
    path.write_text(HAND.replace('defaultPrim = "Root"', 'defaultPrim = "Root"\n    upAxis = "Z"'))
    plain_path = tmp_path / "plain.usda"
    plain_path.write_text(HAND)
    plain, z_up = bc.read_blendshapes(plain_path), bc.read_blendshapes(path)
    turn = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]])  # (x, y, z) z up is (x, z, -y) y up
    np.testing.assert_allclose(z_up.neutral, plain.neutral @ turn.T)
    np.testing.assert_allclose(z_up.deltas, plain.deltas @ turn.T)
