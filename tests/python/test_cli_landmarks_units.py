"""`blendcore transfer` / `correspond` with named landmarks (`--landmarks nose_tip=…,chin=…` or a
file of `name index` lines) and with sources in any unit (`--units` any name or factor, or the unit
found from the correspondence fit's scale), on the sample head of another topology
(data/sample/new_head.obj, 7,911 vertices, centimetres, with its Multi-PIE landmarks)."""

import json

import numpy as np
import pytest

import blendcore as bc
from blendcore import named_landmarks as nl
from blendcore.cli import main
from conftest import SAMPLE

REFERENCE = SAMPLE / "reference"


@pytest.fixture(scope="module")
def head():
    return bc.read_blendshapes(SAMPLE / "new_head.obj")


@pytest.fixture(scope="module")
def named(head):
    return nl.from_multi_pie(np.array((SAMPLE / "new_head_landmarks.txt").read_text().split(), dtype=np.int64))


@pytest.fixture(scope="module")
def heads(head, tmp_path_factory):
    """new_head.obj written in micrometres, millimetres and metres (OBJ: no unit in the file)."""
    folder = tmp_path_factory.mktemp("units")
    out = {}
    for name, per_cm in (("um", 1e4), ("mm", 10.0), ("cm", 1.0), ("m", 0.01)):
        out[name] = folder / f"head_{name}.obj"
        bc.write_mesh(out[name], head.neutral * per_cm, head.triangles)
    return out


def cli(capsys, *args):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def error_line(err):
    lines = [line for line in err.strip().splitlines() if line.startswith("blendcore")]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def physical_extent(path):
    """The bounding-box size of a written rig's neutral in metres."""
    rig = bc.read_blendshapes(path)
    return np.ptp(rig.neutral, axis=0) * rig.meters_per_unit


def inline(landmarks):
    return ",".join(f"{name}={index}" for name, index in landmarks.items())


# --- named landmarks ---------------------------------------------------------------------
def test_correspond_with_named_landmarks_puts_the_reference_points_on_them(capsys, heads, head, named, tmp_path):
    code, out, err = cli(capsys, "correspond", REFERENCE, heads["cm"], "-o", tmp_path / "corr.npz",
                         "--landmarks", inline(named))
    assert code == 0, err
    assert "(7911 vertices, 8 landmarks)" in err and "source unit: centimetres (from the fit's scale" in out
    corr = bc.load_correspondence(tmp_path / "corr.npz")
    ict = nl.ict_reference_landmarks()
    miss = [np.linalg.norm(corr.fitted_reference[ict[n]] - head.neutral[named[n]]) for n in nl.LANDMARK_NAMES]
    assert max(miss) < 0.1, miss  # under 1 mm (centimetres)
    # the same from a file of `name index` lines (comments allowed), and from SRC_FILE:REF_FILE
    (tmp_path / "head.txt").write_text("# the sample head\n" + "".join(f"{n} {i}\n" for n, i in named.items()))
    (tmp_path / "ict.txt").write_text("".join(f"{n} {i}\n" for n, i in ict.items()))
    for given in (str(tmp_path / "head.txt"), f"{tmp_path / 'head.txt'}:{tmp_path / 'ict.txt'}"):
        code, _, err = cli(capsys, "correspond", REFERENCE, heads["cm"], "-o", tmp_path / "again.npz",
                           "--landmarks", given)
        assert code == 0, err
        again = bc.load_correspondence(tmp_path / "again.npz")
        np.testing.assert_array_equal(again.reference_triangles, corr.reference_triangles)
        np.testing.assert_array_equal(again.barycentric, corr.barycentric)


def test_any_three_names_do(capsys, heads, named, tmp_path):
    some = {n: named[n] for n in ("nose_tip", "chin", "eye_outer_left")}
    code, _, err = cli(capsys, "transfer", REFERENCE, heads["cm"], "-o", tmp_path / "rig.glb", "--landmarks",
                       inline(some))
    assert code == 0, err
    assert "3 landmarks" in err


@pytest.mark.parametrize("given, words", [
    ("nose=1,chin=2,eye_outer_left=3", ["unknown landmark name 'nose'", "eye_outer_right", "mouth_corner_left"]),
    ("nose_tip=1,chin=99999,eye_outer_left=3", ["landmarks['chin']", "vertex 99999 is out of range", "7911"]),
    ("nose_tip=1,chin=2", ["2 landmarks given, at least 3"]),
    ("nose_tip=1,chin=two,eye_outer_left=3", ["'chin=two' is not 'name=index'"]),
])
def test_bad_named_landmarks_exit_1_naming_them(capsys, heads, tmp_path, given, words):
    code, _, err = cli(capsys, "transfer", REFERENCE, heads["cm"], "-o", tmp_path / "rig.glb", "--landmarks", given)
    assert code == 1
    line = error_line(err)
    for word in words:
        assert word in line, line
    assert not (tmp_path / "rig.glb").exists()


def test_a_bad_name_in_a_file_names_the_file(capsys, heads, tmp_path):
    (tmp_path / "marks.txt").write_text("nose_tip 1\nchin 2\nleft_eye 3\n")
    code, _, err = cli(capsys, "correspond", REFERENCE, heads["cm"], "-o", tmp_path / "c.npz", "--landmarks",
                       tmp_path / "marks.txt")
    assert code == 1
    line = error_line(err)
    assert "marks.txt" in line and "unknown landmark name 'left_eye'" in line


def test_named_landmarks_onto_a_reference_other_than_ict_need_the_references(capsys, heads, named, tmp_path):
    bc.write_blendshapes(tmp_path / "other_ref", bc.read_blendshapes(heads["cm"]).with_targets(
        ["up"], bc.read_blendshapes(heads["cm"]).neutral[None] + [0, 0.1, 0]))
    code, _, err = cli(capsys, "correspond", tmp_path / "other_ref", heads["mm"], "-o", tmp_path / "c.npz",
                       "--landmarks", inline(named))
    assert code == 1
    line = error_line(err)
    assert "not ICT-FaceKit's face region" in line and "--reference-landmarks" in line
    (tmp_path / "ref.txt").write_text("".join(f"{n} {i}\n" for n, i in named.items()))
    (tmp_path / "src.txt").write_text("".join(f"{n} {i}\n" for n, i in named.items()))
    code, _, err = cli(capsys, "correspond", tmp_path / "other_ref", heads["mm"], "-o", tmp_path / "c.npz",
                       "--source-landmarks", tmp_path / "src.txt", "--reference-landmarks", tmp_path / "ref.txt")
    assert code == 0, err
    assert abs(bc.load_correspondence(tmp_path / "c.npz").scale - 10.0) < 1e-3  # itself, in mm


def test_named_and_bare_index_files_do_not_mix(capsys, heads, named, tmp_path):
    (tmp_path / "src.txt").write_text("".join(f"{n} {i}\n" for n, i in named.items()))
    (tmp_path / "ref.txt").write_text(" ".join(str(i) for i in nl.ict_reference_landmarks().values()))
    code, _, err = cli(capsys, "correspond", REFERENCE, heads["cm"], "-o", tmp_path / "c.npz",
                       "--source-landmarks", tmp_path / "src.txt", "--reference-landmarks", tmp_path / "ref.txt")
    assert code == 1 and "name both or neither" in error_line(err)


def test_bare_index_files_still_work(capsys, heads, named, tmp_path):
    """The index-list files of before: SRC:REF pairs (and one file for both, tested with
    expression cloning in test_cli.py)."""
    (tmp_path / "src.txt").write_text(" ".join(str(i) for i in named.values()))
    (tmp_path / "ref.txt").write_text(",".join(str(i) for i in nl.ict_reference_landmarks().values()))
    code, _, err = cli(capsys, "correspond", REFERENCE, heads["cm"], "-o", tmp_path / "c.npz",
                       "--landmarks", f"{tmp_path / 'src.txt'}:{tmp_path / 'ref.txt'}")
    assert code == 0, err
    assert "8 landmarks" in err


# --- units -------------------------------------------------------------------------------
def test_a_source_in_micrometres_or_metres_makes_a_rig_of_the_right_size(capsys, heads, tmp_path):
    """With no unit in the file and none given, the fit's scale says it: the glTF (metres) is
    the same size whether the head was in µm, cm or m, and the report names the unit."""
    code, out, err = cli(capsys, "transfer", REFERENCE, heads["cm"], "-o", tmp_path / "cm.glb")
    assert code == 0, err
    size = physical_extent(tmp_path / "cm.glb")
    assert 0.15 < size[0] < 0.2  # an 18 cm wide face
    for unit, words in (("um", "micrometres"), ("m", "metres")):
        code, out, err = cli(capsys, "transfer", REFERENCE, heads[unit], "-o", tmp_path / f"{unit}.glb")
        assert code == 0, err
        assert f"source unit: {words} (from the fit's scale " in err
        assert f"units: source {words} (from the fit's scale" in out and "--units to override" in out
        np.testing.assert_allclose(physical_extent(tmp_path / f"{unit}.glb"), size, rtol=1e-5)
    assert "units per cm" in out


@pytest.mark.parametrize("units", ["um", "µm", "1e-6", "0.000001"])
def test_units_takes_names_and_factors(capsys, heads, tmp_path, units):
    code, out, err = cli(capsys, "transfer", REFERENCE, heads["um"], "-o", tmp_path / "rig.glb", "--units", units)
    assert code == 0, err
    assert "units: source micrometres (--units)" in out
    assert 0.15 < physical_extent(tmp_path / "rig.glb")[0] < 0.2


def test_units_as_a_factor_other_than_a_named_unit(capsys, heads, tmp_path):
    # the mm head taken as 2 mm units: written twice as large, and the report says the factor
    code, out, err = cli(capsys, "transfer", REFERENCE, heads["mm"], "-o", tmp_path / "rig.glb", "--units", "0.002")
    assert code == 0, err
    assert "units: source units of 2 mm (--units)" in out
    assert 0.3 < physical_extent(tmp_path / "rig.glb")[0] < 0.4


@pytest.mark.parametrize("units", ["furlong", "0", "-1", "nan"])
def test_bad_units_are_usage_errors(capsys, heads, tmp_path, units):
    with pytest.raises(SystemExit) as exit_:
        main(["transfer", str(REFERENCE), str(heads["um"]), "-o", str(tmp_path / "rig.glb"), "--units", units])
    assert exit_.value.code == 2
    assert "--units" in capsys.readouterr().err


def test_a_method_without_a_correspondence_takes_the_unit_from_the_size(capsys, heads, tmp_path):
    code, out, err = cli(capsys, "transfer", REFERENCE, heads["um"], "-o", tmp_path / "rig.glb", "--method",
                         "structure-aware", "--shapes", "jawOpen")
    assert code == 0, err
    assert "units: source micrometres (from its size, " in out
    assert 0.15 < physical_extent(tmp_path / "rig.glb")[0] < 0.2


def test_the_help_says_what_a_number_means(capsys):
    with pytest.raises(SystemExit):
        main(["transfer", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "METRES PER UNIT (1e-6 for micrometres" in text and "um (or µm), mm, cm, dm, m, in, ft" in text
    assert "nose_tip=" in text


def test_info_says_the_size_suggests_a_unit(capsys, heads):
    code, out, _ = cli(capsys, "info", heads["um"])
    assert code == 0 and "not given (its size suggests micrometres" in out
    code, out, _ = cli(capsys, "info", heads["um"], "--json")
    assert json.loads(out)["meters_per_unit"] is None


def test_a_saved_correspondence_is_reused_whatever_the_units_given(capsys, heads, tmp_path):
    """A correspondence records the reference's unit when it was fitted, so reusing it with a
    reference brought to another unit (--units mm here brings the cm rig to mm) converts its scale:
    the rig is the one of the run that takes the unit from the fit."""
    code, _, err = cli(capsys, "correspond", REFERENCE, heads["mm"], "-o", tmp_path / "c.npz")
    assert code == 0, err
    assert bc.load_correspondence(tmp_path / "c.npz").report["reference_meters_per_unit"] == 0.01
    rigs = {}
    for name, extra in (("found", []), ("given", ["--units", "mm"])):
        code, out, err = cli(capsys, "transfer", REFERENCE, heads["mm"], "-o", tmp_path / f"{name}.glb",
                             "--correspondence", tmp_path / "c.npz", "--method", "delta", *extra)
        assert code == 0, err
        rigs[name] = bc.read_blendshapes(tmp_path / f"{name}.glb")
    assert rigs["found"].meters_per_unit == rigs["given"].meters_per_unit == 0.001
    motion = np.abs(rigs["found"].deltas).max()
    assert motion > 1.0  # millimetre-sized motion
    np.testing.assert_allclose(rigs["given"].targets, rigs["found"].targets, rtol=0, atol=1e-4 * motion)
