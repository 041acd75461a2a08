"""The reference rig shipped with blendcore, ``ict`` (python/blendcore/data/ict_reference.npz, made
by data/ict/make_reference_rig.py): ICT-FaceKit's whole head, bit for bit the repository's subset,
with its 18 named parts, each of the 53 shapes on every part; written as a multi-mesh glTF and USD
that read back (and validate), and taken by name wherever a reference rig is taken."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "data" / "ict"))
import ict_facekit  # noqa: E402
import make_reference_rig  # noqa: E402


@pytest.fixture(scope="module")
def ict():
    return bc.reference_rig("ict")


def test_the_shipped_rig_is_the_subset_bit_for_bit(ict):
    model = ict_facekit.load()
    neutral, expressions = model["neutral"], model["expressions"]
    names = list(model["expression_names"])
    assert ict.names == names and len(names) == 53
    polygons = model["polygons"]
    counts = (polygons >= 0).sum(axis=1)
    _, _, polygon_parts = make_reference_rig.part_table(model)
    seen = np.zeros(len(neutral), bool)
    for index, part in enumerate(ict.parts):
        rows = np.flatnonzero(polygon_parts == index)
        vertices = np.unique(np.concatenate([polygons[r, :counts[r]] for r in rows]))
        seen[vertices] = True
        np.testing.assert_array_equal(part.mesh.neutral, neutral[vertices].astype(np.float64))
        np.testing.assert_array_equal(part.mesh.targets, expressions[:, vertices].astype(np.float64))
        assert part.mesh.uvs is not None and part.mesh.meters_per_unit == 0.01
    assert seen.all()  # every vertex of the head is in a part
    assert ict.skin.name == "face" and ict.skin.vertex_count == 9409
    sample = bc.read_blendshapes(REPO / "data" / "sample" / "reference")
    assert ict.skin.mesh.same_topology(sample)
    np.testing.assert_allclose(ict.skin.mesh.neutral, sample.neutral, atol=1e-6)  # the sample's OBJ: 6 decimals


def test_the_parts_and_their_kinds(ict):
    kinds = ict.kinds()
    assert kinds["lower_teeth"] == "jaw" and kinds["upper_teeth"] == "skull"
    assert kinds["eyeball_left"] == "eye_left" and kinds["eyeball_right"] == "eye_right"
    assert kinds["eyelashes_left"] == "surface" and kinds["lower_gums_and_tongue"] == "jaw"
    assert set(ict.linings) == {"head_and_neck", "mouth_socket", "eye_sockets"}
    # the left eyeball is the character's left: +x, where eyeBlink_L closes the lid
    assert ict.part("eyeball_left").mesh.neutral[:, 0].mean() > 0
    jaw = ict.part("lower_teeth").mesh
    assert np.linalg.norm(jaw["jawOpen"] - jaw.neutral, axis=1).max() > 4.0  # 4.1 cm
    upper = ict.part("upper_teeth").mesh
    assert np.abs(upper.targets - upper.neutral).max() < 1e-5  # (the model's float noise: 5e-7 cm)


def test_the_builder_writes_the_same_bytes(tmp_path):
    out = tmp_path / "ict_reference.npz"
    make_reference_rig.write(out)
    assert out.read_bytes() == (REPO / "python" / "blendcore" / "data" / "ict_reference.npz").read_bytes()


def test_it_writes_as_a_multi_mesh_gltf_and_usd_that_read_back(ict, tmp_path):
    small = ict.select(["jawOpen", "eyeBlink_L"])
    bc.write_character(tmp_path / "ict.glb", small)
    back = bc.read_character(tmp_path / "ict.glb")
    assert back.part_names == ict.part_names and back.names == ["jawOpen", "eyeBlink_L"]
    for part in ict.parts:
        mesh = back.part(part.name).mesh.in_units(0.01)  # centimetres, as the rig
        np.testing.assert_allclose(mesh["jawOpen"], part.mesh["jawOpen"], atol=1e-4)
    pytest.importorskip("pxr")
    from pxr import Usd, UsdValidation

    bc.write_character(tmp_path / "ict.usda", small)
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) >= 25
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(tmp_path / "ict.usda")))
    assert [f"{e.GetName()}: {e.GetMessage()}" for e in errors] == []
    stage = Usd.Stage.Open(str(tmp_path / "ict.usda"))
    meshes = [p for p in stage.Traverse() if p.GetTypeName() == "Mesh"]
    assert len(meshes) == len(ict.parts)
    assert bc.read_character(tmp_path / "ict.usda").part_names == ict.part_names


def test_ict_is_taken_by_name_and_other_names_are_refused(tmp_path):
    with pytest.raises(ValueError, match="name: no shipped reference rig called 'nope'"):
        bc.reference_rig("nope")
    out = tmp_path / "corr.npz"
    done = subprocess.run([sys.executable, "-m", "blendcore.cli", "correspond", "ict",
                           str(REPO / "data" / "sample" / "source_face.obj"), "-o", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert bc.load_correspondence(out).reference_vertex_count == 9409
    done = subprocess.run([sys.executable, "-m", "blendcore.cli", "transfer", "icty",
                           str(REPO / "data" / "sample" / "source_face.obj"), "-o", str(tmp_path / "x.glb")],
                          capture_output=True, text=True)
    assert done.returncode == 1 and "icty" in done.stderr and "ict" in done.stderr
