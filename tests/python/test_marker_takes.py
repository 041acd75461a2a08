"""Marker takes in (blendcore.animation.marker_takes): Vicon Nexus and OptiTrack Motive CSV
exports written here in their layouts, plain CSVs, C3D files written by the `c3d` package's own
writer, positions against the arrays they were written from (markers on the ICT face, mm), the
missing-marker runs per marker, and every bad input as one error naming file, line and column."""

import sys
import warnings

import numpy as np
import pytest

import blendcore as bc
from blendcore.animation import MarkerTake, MotionFileError, read_markers

MISSING = {1: range(3, 7), 2: [0, 9]}  # marker -> frames where it is missing


@pytest.fixture
def markers(ict):
    """(names, positions (T, m, 3) in mm, NaN where missing): 5 vertices of the ICT face moving
    with jawOpen over 12 frames."""
    vertices = [1234, 2345, 3456, 4567, 5678]
    jaw = ict.expression("jawOpen")
    weights = 0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, 12))
    positions = (ict.neutral[vertices][None] + weights[:, None, None] * (jaw - ict.neutral)[vertices][None]) * 10.0
    for m, frames in MISSING.items():
        positions[list(frames), m] = np.nan
    return [f"Face:M{i}" for i in range(len(vertices))], positions


def cell(x):
    return "" if np.isnan(x) else f"{x:.6f}"


def vicon_text(names, positions, first_frame=1, rate=120, unit="mm"):
    lines = ["Devices", "1000", ",,Force Plate 1 - Force,,", "Frame,Sub Frame,Fx,Fy,Fz", ",,N,N,N", "1,0,1,2,3", "",
             "Trajectories", str(rate), ",," + ",".join(f"{n},," for n in names),
             "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in names), ",," + ",".join(f"{unit},{unit},{unit}" for _ in names)]
    for t, frame in enumerate(positions):
        lines.append(f"{first_frame + t},0," + ",".join(cell(x) for x in frame.reshape(-1)))
    lines += ["", "Model Outputs", "120", ",,Face:Angle,,", "Frame,Sub Frame,X,Y,Z", ",,deg,deg,deg", "1,0,1,2,3"]
    return "\n".join(lines) + "\n"


def optitrack_text(names, positions, rate=120.0, unit="Millimeters", parent_row=True):
    m = len(names)
    meta = (f"Format Version,1.25,Take Name,face_take,Capture Frame Rate,{rate:.6f},Export Frame Rate,{rate:.6f},"
            "Capture Start Time,2026-12-18 01.00.00.000 AM,Total Frames in Take,12,Total Exported Frames,12,"
            f"Rotation Type,Quaternion,Length Units,{unit},Coordinate Space,Global")
    # a rigid body (rotation and position) before the markers, and a marker-quality column after
    types = ",Type," + ",".join(["Rigid Body"] * 7) + "," + ",".join(["Marker"] * (3 * m)) + ",Rigid Body"
    name_row = ",Name," + ",".join(["Head"] * 7) + "," + ",".join(n for n in names for _ in range(3)) + ",Head"
    ids = ",ID," + ",".join(["1"] * 7) + "," + ",".join(f"{i + 10}" for i in range(m) for _ in range(3)) + ",1"
    parent = ",Parent," + ",".join([""] * (7 + 3 * m + 1))
    kinds = ",," + ",".join(["Rotation"] * 4 + ["Position"] * 3) + "," + ",".join(["Position"] * (3 * m)) + \
        ",Mean Marker Error"
    header = "Frame,Time (Seconds)," + ",".join("XYZW") + ",X,Y,Z," + ",".join("X,Y,Z" for _ in names) + ","
    lines = [meta, "", types, name_row, ids] + ([parent] if parent_row else []) + [kinds, header]
    for t, frame in enumerate(positions):
        rigid = "0,0,0,1,0,0,0"
        lines.append(f"{t},{t / rate:.6f},{rigid}," + ",".join(cell(x) for x in frame.reshape(-1)) + ",0.0001")
    return "\n".join(lines) + "\n"


def test_vicon_csv(tmp_path, markers):
    names, positions = markers
    path = tmp_path / "vicon.csv"
    path.write_text(vicon_text(names, positions, first_frame=101))
    take = read_markers(path)
    assert take.source_format == "vicon-csv" and take.names == tuple(names)
    assert take.fps == 120 and take.meters_per_unit == 0.001 and take.start_frame == 101
    np.testing.assert_allclose(take.positions, np.round(positions, 6), atol=1e-9)  # NaN where missing
    assert np.isnan(take.positions[3:7, 1]).all() and not np.isnan(take.positions[:, 0]).any()
    gaps = [(g.marker, g.start_frame, g.length) for g in take.gaps()]
    assert gaps == [("Face:M1", 104, 4), ("Face:M2", 101, 1), ("Face:M2", 110, 1)]
    assert take.longest_gaps() == {"Face:M0": 0, "Face:M1": 4, "Face:M2": 1, "Face:M3": 0, "Face:M4": 0}
    assert take.missing_report() == ["Face:M1: missing in 4 of 12 frames, 1 runs, longest 4 from frame 104",
                                     "Face:M2: missing in 2 of 12 frames, 2 runs, longest 1 from frame 101"]
    metres = take.in_units(1.0)
    np.testing.assert_allclose(metres.positions, take.positions / 1000)


@pytest.mark.parametrize("parent_row", [True, False])
def test_optitrack_csv(tmp_path, markers, parent_row):
    names, positions = markers
    path = tmp_path / "motive.csv"
    path.write_text(optitrack_text(names, positions / 1000.0, unit="Meters", parent_row=parent_row))
    take = read_markers(path)
    assert take.source_format == "optitrack-csv" and take.names == tuple(names)  # the rigid body is left out
    assert take.fps == 120 and take.meters_per_unit == 1.0 and take.start_frame == 0
    np.testing.assert_allclose(take.positions, np.round(positions / 1000, 6), atol=1e-9)
    assert read_markers(path, units="m").meters_per_unit == 1.0
    with pytest.raises(ValueError, match="units='mm' disagrees with the file's own unit"):
        read_markers(path, units="mm")


def test_plain_csv(tmp_path, markers):
    names, positions = markers
    short = [n.split(":")[1] for n in names]
    path = tmp_path / "plain.csv"
    header = "frame," + ",".join(f"{n}_x,{n}_y,{n}_z" for n in short)
    rows = [f"{t}," + ",".join(cell(x) for x in p.reshape(-1)) for t, p in enumerate(positions)]
    path.write_text("\n".join([header] + rows) + "\n")
    with pytest.raises(ValueError, match="does not say its unit; pass units="):
        read_markers(path)
    take = read_markers(path, units="mm", fps=60)
    assert take.names == tuple(short) and take.fps == 60 and take.meters_per_unit == 0.001
    np.testing.assert_allclose(take.positions, np.round(positions, 6), atol=1e-9)
    assert read_markers(path, units="cm").fps == 120  # the default rate


def test_missing_frame_rows_become_nan(tmp_path, markers):
    names, positions = markers
    path = tmp_path / "vicon.csv"
    text = vicon_text(names, positions)
    text = "\n".join(line for line in text.split("\n") if not line.startswith("5,0,"))  # frame 5 dropped
    path.write_text(text)
    take = read_markers(path)
    assert take.frame_count == 12 and np.isnan(take.positions[4]).all()


def test_c3d_written_by_the_c3d_package(tmp_path, markers):
    import c3d  # blendcore[mocap]; requirements-test.txt installs it
    names, positions = markers
    writer = c3d.Writer(point_rate=120.0, point_units="mm  ")
    frames = []
    for frame in positions:
        points = np.zeros((len(names), 5), np.float32)
        missing = np.isnan(frame[:, 0])
        points[:, :3] = np.where(missing[:, None], 0, frame)
        points[:, 3] = np.where(missing, -1.0, 0.25)  # C3D: a negative residual marks an invalid point
        frames.append((points, np.zeros((0, 0), np.float32)))
    with warnings.catch_warnings():  # the writer warns that the file has no analog data
        warnings.simplefilter("ignore")
        writer.add_frames(frames)
        writer.set_point_labels(names)
        writer.set_start_frame(7)
        with open(tmp_path / "take.c3d", "wb") as handle:
            writer.write(handle)
    take = read_markers(tmp_path / "take.c3d")
    assert take.source_format == "c3d" and take.names == tuple(names)
    assert take.fps == 120 and take.meters_per_unit == 0.001 and take.start_frame == 7
    np.testing.assert_allclose(take.positions, positions, rtol=0, atol=1e-4)  # float32 in the file
    assert np.array_equal(np.isnan(take.positions), np.isnan(positions))


def test_not_a_c3d_file(tmp_path):
    path = tmp_path / "broken.c3d"
    path.write_bytes(b"\x02\x50" + b"\x00" * 100)
    with pytest.raises(ValueError, match="broken.c3d: not a readable C3D file"):
        read_markers(path)


def test_marker_take_validation():
    with pytest.raises(ValueError, match=r"positions must have shape \(T, m, 3\)"):
        MarkerTake(["a"], np.zeros((3, 2, 3)), 120, 0.001)
    with pytest.raises(ValueError, match="some coordinates NaN"):
        MarkerTake(["a"], [[[np.nan, 0, 0]]], 120, 0.001)
    with pytest.raises(ValueError, match="inf"):
        MarkerTake(["a"], [[[np.inf, 0, 0]]], 120, 0.001)
    with pytest.raises(ValueError, match="fps must be a finite number > 0"):
        MarkerTake(["a"], np.zeros((1, 1, 3)), 0, 0.001)
    with pytest.raises(ValueError, match="names must be unique"):
        MarkerTake(["a", "a"], np.zeros((1, 2, 3)), 120, 0.001)
    take = MarkerTake(["a", "b"], np.arange(12.0).reshape(2, 2, 3), 120, 0.001)
    assert take.select(["b"]).positions[1, 0].tolist() == [9.0, 10.0, 11.0]
    with pytest.raises(KeyError, match="no marker called c"):
        take.select(["c"])
    with pytest.raises(ValueError, match="units must be"):
        read_markers(__file__, units="inch")


VICON_HEAD = "Trajectories\n100\n,,A,,,B,,\nFrame,Sub Frame,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm\n"


@pytest.mark.parametrize("text, message", [
    ("", "empty"),
    ("hello,world\n1,2\n", r"line 1, column 1: not a marker file blendcore knows"),
    (VICON_HEAD + "1,0,1,2,3,4,5,6\n2,0,1,2,x,4,5,6\n", r"line 7, column 5 \(A Z\): 'x' is not a number"),
    (VICON_HEAD + "1,0,1,2,3,4,5,6\n2,0,1,,3,4,5,6\n", r"line 7, column 4 \(A\): marker 'A' has an empty coordinate"),
    (VICON_HEAD + "1,0,1,2,3,4,5,6\n2,0,1,2,3,4,5\n", r"line 7: the row has 7 cells, the header has 8"),
    (VICON_HEAD + "2,0,1,2,3,4,5,6\n1,0,1,2,3,4,5,6\n", r"line 7, column 1 \(Frame\): frame 1 does not come after frame 2"),
    (VICON_HEAD + "1,0,1,2,3,4,5,6\nabc,0,1,2,3,4,5,6\n", r"line 7, column 1 \(Frame\): 'abc' is not a frame number"),
    ("Trajectories\n100\n,,A,,\nFrame,Sub Frame,X,Y,Z\n,,in,in,in\n1,0,1,2,3\n", r"line 5: unknown length unit 'in'"),
    ("Trajectories\n100\n,,A,B,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,3\n",
     r"line 3, column 4: a name 'B' stands above a Y or Z column"),
    ("Trajectories\nfast\n,,A,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,3\n",
     r"line 2, column 1 \(frame rate\): 'fast' is not a number"),
    ("Trajectories\n100\n,,A,,\nFrame,Sub Frame,X,Y,W\n,,mm,mm,mm\n1,0,1,2,3\n", r"line 4, column 3: expected X,Y,Z"),
    ("Trajectories\n100\n,,A,,\n", r"line 1: the Trajectories block is cut short"),
    ("frame,a_x,a_y,a_z\n0,1,2,3\n1e300,1,2,3\n", r"line 3, column 1 \(frame\): frame 1e\+300 is beyond"),
    (VICON_HEAD + "1,0,1,2,3,4,5,6\n100000,0,1,2,3,4,5,6\n", r"the frames run from 1 to 100000 \(100000 frames\) for 2"),
    ("Trajectories\n100\n,,A,,,A,,\nFrame,Sub Frame,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm\n1,0,1,2,3,4,5,6\n",
     r"marker names repeat: A"),
    ("Format Version,1.23,Export Frame Rate,120,Length Units,Meters\n,Type,Marker,Marker\n,Name,A,A\n"
     "Frame,Time (Seconds),X,Y\n0,0,1,2\n", r"marker 'A' lacks a coordinate"),
    ("Format Version,1.23,Length Units,Meters\n", r"line 1: the first line has no 'Export Frame Rate'"),
    ("frame,a_x,a_y\n0,1,2\n", r"line 1, column 3: after 'frame' come 2 columns"),
    ("frame,a_x,a_y,b_z\n0,1,2,3\n", r"line 1, column 4 \(b_z\)|name different markers"),
    ("frame,a_x,a_z,a_y\n0,1,2,3\n", r"line 1, column 3 \(a_z\): expected a column <name>_y"),
])
def test_bad_marker_files(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MotionFileError, match=message) as err:
        read_markers(path, units="mm" if text.startswith("frame") else None)
    assert str(err.value).startswith(f"{path}: ")


def test_exported_from_the_package_root():
    assert bc.read_markers is read_markers and bc.MarkerTake is MarkerTake


def test_c3d_without_the_extra_names_it(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "c3d", None)  # as if the c3d package were not installed
    path = tmp_path / "take.c3d"
    path.write_bytes(b"\x02\x50" + b"\x00" * 510)
    with pytest.raises(ImportError, match=r"pip install 'blendcore\[mocap\]'"):
        read_markers(path)
