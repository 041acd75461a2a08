"""Weight curves in (blendcore.animation.weight_curves): Live Link Face CSVs written here in the
app's layout (its header: Timecode, BlendShapeCount, the 52 ARKit names, the nine head and eye
rotations), plain CSVs indexed by frame or time, matching to ICT-FaceKit's 53 expression names
through the ARKit alias table, and every bad input as one error naming the file, line and
column."""

import numpy as np
import pytest

import blendcore as bc
from blendcore.animation import ARKIT_NAMES, ARKIT_TO_ICT, MotionFileError, WeightCurves, read_weight_curves

ROTATIONS = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll", "RightEyeYaw",
             "RightEyePitch", "RightEyeRoll"]
LIVE_LINK_HEADER = ["Timecode", "BlendShapeCount"] + [n[0].upper() + n[1:] for n in ARKIT_NAMES] + ROTATIONS


def live_link_rows(weights, rotations, rate=60, start=(12, 34, 56, 7), per_frame=1, sub=".000", drop=()):
    """Rows of a Live Link Face CSV: row i at timecode frame start + i / per_frame (rate fps)."""
    h, m, s, f = start
    first = ((h * 60 + m) * 60 + s) * rate + f
    lines = [",".join(LIVE_LINK_HEADER)]
    for i, (w, r) in enumerate(zip(weights, rotations)):
        if i in drop:
            continue
        whole, half = divmod(i, per_frame)
        total = first + whole
        ff = total % rate
        sec = total // rate
        fraction = f"{half / per_frame:.3f}"[1:] if per_frame > 1 else sub
        code = f"{sec // 3600 % 24:02d}:{sec // 60 % 60:02d}:{sec % 60:02d}:{ff:02d}{fraction}"
        lines.append(",".join([code, "61"] + [f"{x:.6f}" for x in w] + [f"{x:.6f}" for x in r]))
    return "\n".join(lines) + "\n"


@pytest.fixture
def take():
    rng = np.random.default_rng(14)
    T = 150  # 2.5 s at 60 fps: crosses two seconds of timecode
    weights = rng.uniform(0, 1, (T, 52))
    rotations = rng.uniform(-0.5, 0.5, (T, 9))
    return weights, rotations


def test_live_link_face_csv(tmp_path, take):
    weights, rotations = take
    path = tmp_path / "MySlate_3_iPhone.csv"
    path.write_text(live_link_rows(weights, rotations, sub=".123"))
    curves = read_weight_curves(path)
    assert curves.source_format == "live-link-face" and curves.fps == 60
    assert curves.names == LIVE_LINK_HEADER[2:54]  # BlendShapeCount and the rotations are not shapes
    np.testing.assert_array_equal(curves.frames, np.arange(150))
    np.testing.assert_allclose(curves.weights, np.round(weights, 6), atol=1e-12)
    assert curves.start_timecode == "12:34:56:07.123"
    assert sorted(curves.extra_columns) == ["head_rotation", "left_eye_rotation", "right_eye_rotation"]
    np.testing.assert_allclose(curves.extra_columns["head_rotation"], np.round(rotations[:, :3], 6), atol=1e-12)
    np.testing.assert_allclose(curves.extra_columns["right_eye_rotation"], np.round(rotations[:, 6:], 6), atol=1e-12)
    np.testing.assert_allclose(curves.times, np.arange(150) / 60)


def test_live_link_rate_from_the_frame_field_wrap(tmp_path, take):
    weights, rotations = take
    for rate in (24, 25, 30, 50):
        path = tmp_path / f"take{rate}.csv"
        path.write_text(live_link_rows(weights, rotations, rate=rate))
        curves = read_weight_curves(path)
        assert curves.fps == rate
        np.testing.assert_array_equal(curves.frames, np.arange(150))


def test_live_link_two_rows_per_timecode_frame_and_dropped_frames(tmp_path, take):
    weights, rotations = take
    path = tmp_path / "take.csv"
    # 60 Hz rows on a 30 fps timecode (frame .000, .500), frames 40-42 dropped by the phone
    path.write_text(live_link_rows(weights, rotations, rate=30, per_frame=2, drop=(40, 41, 42)))
    curves = read_weight_curves(path)
    assert curves.fps == 60
    expected = np.array([i for i in range(150) if i not in (40, 41, 42)])
    np.testing.assert_array_equal(curves.frames, expected)
    animation, report = curves.match(["eyeBlinkLeft"])
    assert animation.frame_count == 150 and report.filled_frames == 3
    # filled linearly between frames 39 and 43
    np.testing.assert_allclose(animation.weights[41, 0], np.round((weights[39, 0] + weights[43, 0]) / 2, 6), atol=2e-6)


def test_live_link_across_midnight(tmp_path, take):
    weights, rotations = take
    path = tmp_path / "late.csv"
    path.write_text(live_link_rows(weights, rotations, rate=60, start=(23, 59, 59, 0)))
    curves = read_weight_curves(path)
    np.testing.assert_array_equal(curves.frames, np.arange(150))


def test_live_link_short_take_needs_fps(tmp_path, take):
    weights, rotations = take
    path = tmp_path / "short.csv"
    path.write_text(live_link_rows(weights[:20], rotations[:20], rate=60, start=(1, 0, 0, 0)))
    with pytest.raises(ValueError, match="never crosses a second.*pass fps="):
        read_weight_curves(path)
    curves = read_weight_curves(path, fps=60)
    assert curves.fps == 60 and curves.frame_count == 20


def test_matching_to_the_ict_expressions_through_the_alias_table(tmp_path, take, ict):
    weights, rotations = take
    path = tmp_path / "take.csv"
    path.write_text(live_link_rows(weights, rotations))
    animation, report = read_weight_curves(path).match(ict.expression_names)
    assert animation.names == tuple(ict.expression_names) and animation.fps == 60
    # every one of ICT-FaceKit's 53 expressions is driven; ARKit's tongueOut has no ICT shape
    assert report.unanimated_shapes == [] and report.unmatched_curves == ["TongueOut"]
    assert len(report.matched) == 53
    column = {n: i for i, n in enumerate(LIVE_LINK_HEADER[2:54])}
    expected = {"eyeBlink_L": "EyeBlinkLeft", "eyeBlink_R": "EyeBlinkRight", "jawLeft": "JawLeft",
                "mouthLeft": "MouthLeft", "browInnerUp_L": "BrowInnerUp", "browInnerUp_R": "BrowInnerUp",
                "cheekPuff_R": "CheekPuff", "mouthSmile_L": "MouthSmileLeft", "noseSneer_R": "NoseSneerRight"}
    for ict_name, arkit in expected.items():
        assert report.matched[ict_name] == [arkit]
        np.testing.assert_allclose(animation.curve(ict_name), np.round(weights[:, column[arkit]], 6), atol=1e-12)
    # the table: 52 ARKit names, 49 one-to-one, two one-to-two, tongueOut to none
    assert len(ARKIT_TO_ICT) == 52
    driven = sorted(n for names in ARKIT_TO_ICT.values() for n in names)
    assert driven == sorted(ict.expression_names)


def test_matching_reports_unmatched_names_both_ways(tmp_path):
    path = tmp_path / "plain.csv"
    path.write_text("frame,jawOpen,EYEBLINK_L,mystery\n0,0.5,0.1,0.2\n1,0.6,0.2,0.3\n")
    curves = read_weight_curves(path)
    assert curves.fps == 30 and curves.source_format == "plain-csv"
    animation, report = curves.match(["jawOpen", "eyeBlink_L", "mouthClose"])
    assert report.matched == {"jawOpen": ["jawOpen"], "eyeBlink_L": ["EYEBLINK_L"]}  # case-insensitive
    assert report.unmatched_curves == ["mystery"] and report.unanimated_shapes == ["mouthClose"]
    np.testing.assert_array_equal(animation.weights, [[0.5, 0.1, 0.0], [0.6, 0.2, 0.0]])
    text = "\n".join(report.lines())
    assert "mystery" in text and "mouthClose" in text
    with pytest.raises(ValueError, match="no weight curve matches"):
        curves.match(["browDown_L"])


def test_an_arkit_rig_from_ict_style_curves_averages_the_two_sides(tmp_path):
    path = tmp_path / "ict_curves.csv"
    path.write_text("frame,browInnerUp_L,browInnerUp_R,eyeBlink_L\n0,0.2,0.4,1\n")
    animation, report = read_weight_curves(path).match(["browInnerUp", "eyeBlinkLeft"])
    assert report.matched == {"browInnerUp": ["browInnerUp_L", "browInnerUp_R"], "eyeBlinkLeft": ["eyeBlink_L"]}
    np.testing.assert_allclose(animation.weights, [[0.3, 1.0]])


def test_plain_csv_by_time(tmp_path):
    path = tmp_path / "timed.csv"
    times = np.arange(10) / 24 + 1.0
    path.write_text("time,jawOpen\n" + "".join(f"{t:.6f},{i / 10}\n" for i, t in enumerate(times)))
    curves = read_weight_curves(path)
    assert curves.fps == 24
    np.testing.assert_array_equal(curves.frames, np.arange(24, 34))
    animation, _ = curves.match(["jawOpen"])
    assert animation.start_frame == 24 and animation.times[0] == pytest.approx(1.0)
    # an explicit rate puts the times on that grid; one the times are not on is an error
    assert read_weight_curves(path, fps=48).frames[1] == 50
    with pytest.raises(ValueError, match=r"line 3, column 1 \(time\).*off the 10 fps grid"):
        read_weight_curves(path, fps=10)


def test_plain_csv_frame_rate_argument(tmp_path):
    path = tmp_path / "frames.csv"
    path.write_text("frame,jawOpen\n1,0\n2,1\n")
    assert read_weight_curves(path, fps=120).fps == 120
    with pytest.raises(ValueError, match="fps must be"):
        read_weight_curves(path, fps=0)


def test_values_outside_0_1(tmp_path):
    path = tmp_path / "loud.csv"
    path.write_text("frame,jawOpen,mouthClose\n0,0.5,0.1\n1,1.25,0.2\n2,-0.5,0.3\n")
    with pytest.raises(MotionFileError, match=r"loud.csv: line 3, column 2 \(jawOpen\): weight 1.25 is outside "
                                              r"\[0, 1\] \(2 such values.*clip=True"):
        read_weight_curves(path)
    curves = read_weight_curves(path, clip=True)
    assert curves.clipped == 2
    np.testing.assert_array_equal(curves.weights[:, 0], [0.5, 1.0, 0.0])
    animation, report = curves.match(["jawOpen"])
    assert report.clipped == 2 and "2 weights outside [0, 1] clipped" in report.lines()
    # hand-built curves are checked by match itself
    hand = WeightCurves(["jawOpen"], [[2.0]], 30, [0])
    with pytest.raises(ValueError, match="outside \\[0, 1\\].*clip=True"):
        hand.match(["jawOpen"])
    assert hand.match(["jawOpen"], clip=True).animation.weights[0, 0] == 1.0


@pytest.mark.parametrize("text, message", [
    ("", r"empty"),
    ("\n\n", r"empty"),
    ("0,0.5,0.2\n1,0.1,0.3\n", r"line 1, column 1: the header is missing"),
    ("frame,jawOpen\n", r"line 1: the file has a header but no data rows"),
    ("frame\n0\n", r"line 1: the header has no shape columns"),
    ("pose,jawOpen\n0,1\n", r"line 1, column 1 \(pose\): the first column is 'pose'"),
    ("frame,jawOpen,JawOpen\n0,1,1\n", r"line 1, column 3 \(JawOpen\): duplicate column 'JawOpen' \(also column 2"),
    ("frame,,jawOpen\n0,1,1\n", r"line 1, column 2: the header has an empty column name"),
    ("frame,jawOpen,eyeBlink_L\n0,0.1,0.2\n1,abc,0.2\n", r"line 3, column 2 \(jawOpen\): 'abc' is not a number"),
    ("frame,jawOpen,eyeBlink_L\n0,0.1,0.2\n1,0.2\n", r"line 3: the row has 2 cells, the header has 3"),
    ("frame,jawOpen\n0,0.1\n1,0.2,0.3\n", r"line 3: the row has 3 cells"),
    ("frame,jawOpen\n0,0.1\n1,\n", r"line 3, column 2 \(jawOpen\): the cell is empty"),
    ("frame,jawOpen\n0,0.1\n1,nan\n", r"line 3, column 2 \(jawOpen\): 'nan' is not a finite number"),
    ("frame,jawOpen\n0,0.1\n2,0.2\n1,0.3\n", r"line 4, column 1: frame 1 does not come after 2 on line 3"),
    ("frame,jawOpen\n0,0.1\n0,0.2\n", r"line 3, column 1: frame 0 does not come after 0"),
    ("frame,jawOpen\n0.5,0.1\n", r"line 2, column 1 \(frame\): frame 0.5 is not a whole number"),
    ("time,jawOpen\n0.5,0.1\n0.4,0.1\n", r"line 3, column 1: time 0.4 does not come after 0.5"),
    ("frame,jawOpen\n0,0.1\n9e93,0.2\n", r"line 3, column 1 \(frame\): frame 9e\+93 is beyond"),
    ("frame,jawOpen\n0,0.1\n1,0.2\n5000,0.2\n", r"the frames run from 0 to 5000 \(5001 frames\) for 3 rows"),
    ("Timecode,BlendShapeCount,JawOpen\n01:00:00:00.000,61,0.1\n01:00:00:00.010,61,0.1\n01:00:01:00.000,61,0.1\n"
     "01:00:01:00.010,61,0.1\n", r"the rows are 0.01 timecode frames apart \(median\); a take has at most 8 rows"),
    ("Timecode,BlendShapeCount,JawOpen\n01:00:00:00,61,0.1\n01:00:01:00,61,0.1\n23:00:00:00,61,0.2\n",
     r"for 3 rows; a gap that long is not dropped frames"),
    ("Timecode,BlendShapeCount,JawOpen\n12:00:00:01,61,0.1\nnoon,61,0.2\n",
     r"line 3, column 1 \(Timecode\): 'noon' is not a timecode"),
    ("Timecode,BlendShapeCount,JawOpen\n12:00:00:01,61,0.1\n12:00:00:00,61,0.2\n",
     r"line 3, column 1 \(Timecode\): timecode 12:00:00:00 does not come after 12:00:00:01 on line 2"),
])
def test_bad_files_name_line_and_column(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MotionFileError, match=message) as err:
        read_weight_curves(path)
    assert str(err.value).startswith(f"{path}: ")
    assert isinstance(err.value, ValueError)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such file"):
        read_weight_curves(tmp_path / "none.csv")
    binary = tmp_path / "take.csv"
    binary.write_bytes(b"\x00\x01\x02PK")
    with pytest.raises(MotionFileError, match="binary"):
        read_weight_curves(binary)
    latin = tmp_path / "latin.csv"
    latin.write_bytes("frame,mâchoire\n0,1\n".encode("latin-1"))
    with pytest.raises(MotionFileError, match="not UTF-8"):
        read_weight_curves(latin)


def test_exported_from_the_package_root():
    assert bc.read_weight_curves is read_weight_curves and bc.WeightCurves is WeightCurves
