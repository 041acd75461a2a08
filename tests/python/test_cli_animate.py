"""`blendcore animate`, `blendcore markers` and `blendcore preview --animation`, run in a
subprocess on the shipped sample rig and sample motion (data/sample/motion, written by
data/sample/make_sample_motion.py with known curves): the animation written and read back
against the curves, the summary, marker solving against the weights the take was made from,
and the exit codes (1 with one line naming the file and the problem)."""

import sys

import numpy as np
import pytest

import blendcore as bc
from conftest import SAMPLE
from test_cli import assert_input_error, run

REFERENCE = SAMPLE / "reference"
MOTION = SAMPLE / "motion"
LIVE_LINK = MOTION / "live_link_face.csv"
PLAIN = MOTION / "weights.csv"
VICON = MOTION / "markers_vicon.csv"
MARKER_VERTICES = MOTION / "marker_vertices.txt"

sys.path.insert(0, str(SAMPLE))
import make_sample_motion  # noqa: E402  (the curves the sample motion was made from)


@pytest.fixture(scope="module")
def rig():
    return bc.read_blendshapes(REFERENCE)


def known_weights(rig) -> np.ndarray:
    """(T, k) the curves the sample motion was made from, in the rig's shape order."""
    curves = make_sample_motion.curves()
    by_rig = {ict: arkit for arkit, ict in make_sample_motion.RIG_SHAPES.items()}
    return np.stack([curves[by_rig[name]] for name in rig.names], axis=1)


@pytest.mark.parametrize("motion, suffix", [(LIVE_LINK, ".glb"), (PLAIN, ".usda"), (LIVE_LINK, ".gltf")])
def test_weights_to_animation(tmp_path, rig, motion, suffix):
    out = tmp_path / f"animated{suffix}"
    result = run("animate", REFERENCE, "--weights", motion, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "wrote 240 frames at 60 fps (4.00 s) of 5 shapes" in result.stdout
    assert "matched 5 rig shapes" in result.stdout
    if motion == LIVE_LINK:  # the ARKit curves the rig has no shape for are named, not dropped
        assert "47 curves drive no rig shape" in result.stdout and "MouthSmileRight" in result.stdout
    animation = bc.read_animation(out)
    assert animation.fps == 60 and animation.frame_count == 240
    assert list(animation.names) == list(rig.names)
    np.testing.assert_allclose(animation.weights, known_weights(rig), atol=1e-6)  # 6 decimals in the CSV
    back = bc.read_blendshapes(out)  # the rig itself is there too
    assert back.names == rig.names and back.vertex_count == rig.vertex_count


def test_preview_of_the_animation(tmp_path):
    out = tmp_path / "animated.glb"
    assert run("animate", REFERENCE, "--weights", PLAIN, "-o", out, "--preview", tmp_path / "sheet.png").returncode == 0
    assert (tmp_path / "sheet.png").stat().st_size > 10_000
    result = run("preview", REFERENCE, "--animation", out, "-o", tmp_path / "again.png")
    assert result.returncode == 0, result.stderr
    assert "frames of 240 at 60 fps" in result.stdout
    from PIL import Image
    with Image.open(tmp_path / "again.png") as image:
        assert image.width > 600 and image.height > 300


def test_out_of_range_weights_are_refused_unless_clipped(tmp_path):
    text = PLAIN.read_text().splitlines()
    header, row = text[0], text[50].split(",")
    row[3] = "1.5"  # jawOpen at frame 49
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([header, *text[1:50], ",".join(row), *text[51:]]) + "\n")
    result = run("animate", REFERENCE, "--weights", bad, "-o", tmp_path / "a.glb")
    assert_input_error(result, str(bad), "line 51", "column 4")
    assert not (tmp_path / "a.glb").exists()
    result = run("animate", REFERENCE, "--weights", bad, "-o", tmp_path / "a.glb", "--clip")
    assert result.returncode == 0, result.stderr
    assert "clipped" in result.stdout
    assert bc.read_animation(tmp_path / "a.glb").weights[49, 2] == 1.0


@pytest.mark.parametrize("args, words", [
    (["--weights", PLAIN, "-o", "{tmp}/rig"], ["cannot hold animation"]),
    (["--weights", PLAIN, "-o", "{tmp}/a.obj"], ["cannot hold animation"]),
    (["-o", "{tmp}/a.glb"], ["give one of --weights", "--markers"]),
    (["--weights", PLAIN, "--markers", VICON, "-o", "{tmp}/a.glb"], ["give one of --weights"]),
    (["--weights", PLAIN, "--key-poses", PLAIN, "-o", "{tmp}/a.glb"], ["--key-poses", "of --markers"]),
    (["--markers", VICON, "-o", "{tmp}/a.glb"], ["--marker-vertices"]),
    (["--weights", "{tmp}/missing.csv", "-o", "{tmp}/a.glb"], ["missing.csv"]),
    (["--markers", VICON, "--marker-vertices", MARKER_VERTICES, "--clip", "-o", "{tmp}/a.glb"], ["--clip"]),
])
def test_bad_usage_is_one_line(tmp_path, args, words):
    args = [str(a).replace("{tmp}", str(tmp_path)) for a in args]
    assert_input_error(run("animate", REFERENCE, *args), *words)


def test_a_rig_without_targets_is_refused(tmp_path):
    assert_input_error(run("animate", SAMPLE / "source_face.obj", "--weights", PLAIN, "-o", tmp_path / "a.glb"),
                       "without targets")


def test_markers_proposes_a_layout(tmp_path, rig):
    out = tmp_path / "layout.txt"
    result = run("markers", REFERENCE, "--count", 30, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "wrote 30 marker vertices" in result.stdout
    from blendcore.cli_animate import read_marker_vertices
    names, vertices = read_marker_vertices(out)
    assert len(names) == 30 and len(set(vertices.tolist())) == 30
    assert vertices.min() >= 0 and vertices.max() < rig.vertex_count
    np.testing.assert_array_equal(
        vertices, bc.propose_marker_layout(rig.neutral, rig.triangles, rig.targets, count=30))
    assert_input_error(run("markers", REFERENCE, "--count", 2, "-o", out), "--count 2")
    # --noise and --spacing are millimetres, whatever the rig's unit (the sample rig is in cm)
    wide = run("markers", REFERENCE, "--count", 30, "--noise", 2, "--spacing", 15, "-o", tmp_path / "wide.txt")
    assert wide.returncode == 0, wide.stderr
    np.testing.assert_array_equal(read_marker_vertices(tmp_path / "wide.txt")[1], bc.propose_marker_layout(
        rig.neutral, rig.triangles, rig.targets, count=30, noise=0.2, spacing=1.5))
    assert_input_error(run("markers", REFERENCE, "--count", 30, "--spacing", 80, "-o", tmp_path / "x.txt"),
                       "markers fit", "--spacing 80 mm")
    assert not (tmp_path / "x.txt").exists()


def test_markers_solved_back_to_the_curves(tmp_path, rig):
    """The sample take: the markers moved by known curves, the head turning up to 15 degrees and
    moving 2 cm, 0.3 mm noise, one marker lost for 10 frames, in mm in a Vicon CSV."""
    out = tmp_path / "solved.glb"
    result = run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", MARKER_VERTICES, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "wrote 240 frames at 60 fps" in result.stdout
    assert "head motion removed: up to 1" in result.stdout  # 15 degrees, reported
    assert "M08" in result.stdout                             # the lost marker, reported
    solved = bc.read_animation(out).weights
    error = solved - known_weights(rig)
    assert np.sqrt(np.mean(error ** 2)) < 0.03 and np.abs(error).max() < 0.15


def test_markers_solved_with_symmetric_smoothing(tmp_path, rig):
    """--smoothing symmetric (at the default temporal and sparsity) on the sample take: the
    weights as close to the curves as the causal solve's (the blinks still close to within 0.15),
    and the option refused with deng2006."""
    out = tmp_path / "symmetric.glb"
    result = run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", MARKER_VERTICES,
                 "--smoothing", "symmetric", "-o", out)
    assert result.returncode == 0, result.stderr
    assert "least-squares, symmetric smoothing" in result.stdout
    solved = bc.read_animation(out).weights
    error = solved - known_weights(rig)
    assert np.sqrt(np.mean(error ** 2)) < 0.03 and np.abs(error).max() < 0.15
    assert_input_error(run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", MARKER_VERTICES,
                           "--method", "deng2006", "--key-poses", VICON, "--smoothing", "symmetric",
                           "-o", tmp_path / "x.glb"), "--smoothing")


def test_marker_vertices_must_name_markers_of_the_take(tmp_path):
    layout = tmp_path / "layout.txt"
    layout.write_text("M01 10\nM02 20\nNOSE 30\n")
    assert_input_error(run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", layout,
                           "-o", tmp_path / "a.glb"), "NOSE", "not in")
    layout.write_text("10\n20\n")
    assert_input_error(run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", layout,
                           "-o", tmp_path / "a.glb"), "2 marker vertices", "40 markers")
    layout.write_text("M01 10\nM02 999999\n")
    assert_input_error(run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", layout,
                           "-o", tmp_path / "a.glb"), "999999", "out of range")
    layout.write_text("M01 ten\n")
    assert_input_error(run("animate", REFERENCE, "--markers", VICON, "--marker-vertices", layout,
                           "-o", tmp_path / "a.glb"), "line 1", "not a vertex index")


def test_deng2006_for_a_performer_of_another_face(tmp_path, rig, ict):
    """A performer whose face is another ICT identity (the rig's markers' rest positions are off
    by millimetres), markers in a Vicon CSV; 24 key poses (every 10th frame, the first neutral)
    in a plain weight CSV. deng2006 recovers the weights of the other frames; least-squares, which
    reads the performer's different face as motion, does worse, unless it is given the
    performer's neutral frame."""
    from blendcore.cli_animate import read_marker_vertices

    names, vertices = read_marker_vertices(MARKER_VERTICES)
    face = slice(0, rig.vertex_count)
    performer = rig.neutral + 1.2 * (ict.identity({3: 1.0})[face] - ict.neutral[face])
    weights = known_weights(rig)
    deltas = rig.targets[:, vertices] - rig.neutral[vertices]
    frames_mm = 10.0 * (performer[vertices][None] + np.einsum("tk,kmc->tmc", weights, deltas))
    take = tmp_path / "performer.csv"
    take.write_text(make_sample_motion.vicon_csv(frames_mm, names))
    keys = np.arange(0, 240, 10)
    key_csv = tmp_path / "keys.csv"
    key_csv.write_text("frame," + ",".join(rig.names) + "\n" + "".join(
        f"{f + 1}," + ",".join(f"{w:.6f}" for w in weights[f]) + "\n" for f in keys))  # Vicon frames count from 1
    assert np.abs(weights[0]).max() == 0.0  # frame 1 of the take is the performer's neutral
    errors = {}
    runs = {"deng2006": ["--method", "deng2006", "--key-poses", key_csv], "least-squares": [],
            "least-squares, performer's neutral": ["--performer-neutral-frame", "1"]}
    for label, extra in runs.items():
        out = tmp_path / f"{len(errors)}.glb"
        result = run("animate", REFERENCE, "--markers", take, "--marker-vertices", MARKER_VERTICES, *extra, "-o", out)
        assert result.returncode == 0, result.stderr
        solved = bc.read_animation(out).weights
        others = np.setdiff1d(np.arange(240), keys)
        errors[label] = float(np.sqrt(np.mean((solved[others] - weights[others]) ** 2)))
    assert errors["deng2006"] < 0.05 and errors["deng2006"] < 0.5 * errors["least-squares"], errors
    # read against the performer's own neutral frame, least squares needs no key poses
    # (measured 0.012 against 0.022; what is left is the regularizers' bias on a clean take)
    assert errors["least-squares, performer's neutral"] < 0.02, errors
    assert errors["least-squares, performer's neutral"] < 0.65 * errors["least-squares"], errors
    assert_input_error(run("animate", REFERENCE, "--markers", take, "--marker-vertices", MARKER_VERTICES,
                           "--performer-neutral-frame", "999", "-o", tmp_path / "x.glb"), "not a frame of")
    held = run("animate", REFERENCE, "--markers", take, "--marker-vertices", MARKER_VERTICES,
               "--performer-neutral-frame", "1:1", "-o", tmp_path / "held.glb")
    assert held.returncode == 0 and "read against the performer's neutral (--performer-neutral-frame 1)" in held.stdout
    np.testing.assert_array_equal(bc.read_animation(tmp_path / "held.glb").weights, solved)  # 1:1 is frame 1
    bad = run("animate", REFERENCE, "--markers", take, "--marker-vertices", MARKER_VERTICES,
              "--performer-neutral-frame", "5:2", "-o", tmp_path / "x.glb")
    assert bad.returncode == 2 and "ends before it starts" in bad.stderr
    assert_input_error(run("animate", REFERENCE, "--markers", take, "--marker-vertices", MARKER_VERTICES,
                           "--method", "deng2006", "-o", tmp_path / "x.glb"), "--key-poses")
