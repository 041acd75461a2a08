"""Units: glTF is metres, USD says its unit, OBJ does not (`--units` says it, else the
correspondence fit's scale or, with no correspondence, the mesh's size). `blendcore transfer`
brings the reference to the source's unit and writes the new rig in the source's unit, which glTF
stores as metres."""

import numpy as np
import pygltflib
import pytest

import blendcore as bc
from blendcore.cli import main
from conftest import SAMPLE


def glb_positions(path):
    g = pygltflib.GLTF2().load(str(path))
    accessor = g.accessors[g.meshes[0].primitives[0].attributes.POSITION]
    view = g.bufferViews[accessor.bufferView]
    blob = g.binary_blob()
    return np.frombuffer(blob, np.float32, accessor.count * 3, (view.byteOffset or 0)).reshape(-1, 3), g


def transfer(tmp_path, capsys, reference, output, *options):
    code = main(["transfer", str(reference), str(SAMPLE / "source_face.obj"), "-o", str(output), "--method", "delta",
                 *options])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    return captured.out


def test_obj_input_is_centimetres_and_glb_output_metres(tmp_path, capsys):
    source = bc.read_blendshapes(SAMPLE / "source_face.obj")
    out = transfer(tmp_path, capsys, SAMPLE / "reference", tmp_path / "cm.glb")
    # the sample face has the rig's topology: its unit from the similarity between the two neutrals;
    # the reference's from its size
    assert "units: source centimetres (from its similarity to the reference, 0.8642 units per cm; --units " in out
    assert "reference centimetres (from its size, 37.9 units across; --reference-units to override)" in out
    positions, g = glb_positions(tmp_path / "cm.glb")
    np.testing.assert_array_equal(positions, (source.neutral * 0.01).astype(np.float32))  # a 25 cm wide face
    assert 0.1 < np.ptp(positions[:, 0]) < 0.3
    assert g.meshes[0].extras["blendcoreMetersPerUnit"] == 0.01
    transfer(tmp_path, capsys, SAMPLE / "reference", tmp_path / "m.glb", "--units", "m")
    positions_m, _ = glb_positions(tmp_path / "m.glb")
    np.testing.assert_array_equal(positions_m, source.neutral.astype(np.float32))
    # USD keeps the unit and says it
    transfer(tmp_path, capsys, SAMPLE / "reference", tmp_path / "mm.usda", "--units", "mm")
    assert bc.read_blendshapes(tmp_path / "mm.usda").meters_per_unit == 0.001


def test_reference_in_metres_is_brought_to_the_source_unit(tmp_path, capsys):
    reference = bc.read_blendshapes(SAMPLE / "reference")
    bc.write_blendshapes(tmp_path / "ref_m.glb", reference.in_units(1.0))  # a rig in metres
    assert bc.read_blendshapes(tmp_path / "ref_m.glb").meters_per_unit == 1.0
    out = transfer(tmp_path, capsys, tmp_path / "ref_m.glb", tmp_path / "from_m")
    # the source's unit from the similarity between the two neutrals (scale 86: cm against m; a smaller face)
    assert "units: source centimetres (from its similarity to the reference, 86.42" in out
    assert "units per m; --units to override), reference metres (the file says), brought to centimetres" in out
    transfer(tmp_path, capsys, SAMPLE / "reference", tmp_path / "from_cm")
    from_m, from_cm = bc.read_blendshapes(tmp_path / "from_m"), bc.read_blendshapes(tmp_path / "from_cm")
    assert from_m.names == from_cm.names
    np.testing.assert_allclose(from_m.targets, from_cm.targets, rtol=0, atol=1e-5)  # float32 metres on the way
    assert np.abs(from_cm.deltas).max() > 0.5  # centimetre-sized displacements, not metre-sized ones


def test_in_units_validates_and_scales_everything():
    rig = bc.read_blendshapes(SAMPLE / "reference").select(["jawOpen"])
    metres = rig.in_units(1.0)
    assert metres.meters_per_unit == 1.0 and rig.meters_per_unit is None
    np.testing.assert_allclose(metres.targets, rig.targets / 100)
    np.testing.assert_allclose(metres.in_units(0.01).neutral, rig.neutral)
    with pytest.raises(ValueError, match="meters_per_unit must be a positive number"):
        rig.in_units(0)
    with pytest.raises(ValueError, match="meters_per_unit must be a positive number"):
        rig._replace(meters_per_unit=float("nan"))


def test_inbetweens_are_transferred_into_usd(tmp_path, capsys):
    from blendcore.rig import Inbetween

    reference = bc.read_blendshapes(SAMPLE / "reference").select(["jawOpen", "eyeBlink_L"])
    half = reference.neutral + 0.4 * reference.deltas[0]
    reference = reference._replace(inbetweens={"jawOpen": [Inbetween("half", 0.5, half)]})
    bc.write_blendshapes(tmp_path / "ref.usda", reference)
    transfer(tmp_path, capsys, tmp_path / "ref.usda", tmp_path / "out.usda")
    out = bc.read_blendshapes(tmp_path / "out.usda")
    source = bc.read_blendshapes(SAMPLE / "source_face.obj")
    (b,) = out.inbetweens["jawOpen"]
    assert (b.name, b.weight) == ("half", 0.5)
    # delta transfer copies displacements: the inbetween's displacement lands on the source
    np.testing.assert_allclose(b.positions - source.neutral, 0.4 * reference.deltas[0], atol=1e-5)
    code = main(["transfer", str(tmp_path / "ref.usda"), str(SAMPLE / "source_face.obj"), "-o",
                 str(tmp_path / "out.glb"), "--method", "delta"])
    assert code == 0 and "only USD can hold them; they are left out" in capsys.readouterr().err


def test_info_shows_units_uvs_and_materials(tmp_path, capsys):
    import json

    from conftest import ICT

    head = ICT / "obj" / "generic_neutral_mesh.obj"
    assert main(["info", str(head), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    text = head.read_text()
    assert shown["meters_per_unit"] is None and shown["uvs"] == text.count("\nvt ")
    assert len(shown["materials"]) == text.count("\nusemtl ") == 12
    bc.write_blendshapes(tmp_path / "sample.glb", bc.read_blendshapes(SAMPLE / "reference"))
    assert main(["info", str(tmp_path / "sample.glb")]) == 0
    out = capsys.readouterr().out
    assert "units           0.01 m per unit" in out and "UVs             none" in out
