"""Regenerate the sample motion in data/sample/motion/: what `blendcore animate` reads.

Writes
  motion/live_link_face.csv   ARKit weight curves in the Live Link Face app's CSV layout: 4 s at
                              60 fps, every one of the 52 ARKit columns and the 9 head and eye
                              rotation columns; two blinks, a jaw opening with the lips held
                              together (mouthClose), a left smile (with a weaker right one, which
                              the sample rig has no shape for), a brow raise.
  motion/weights.csv          the same curves in the plain layout (a time column in seconds, one
                              column per shape of the sample rig, by its own names)
  motion/marker_vertices.txt  a 40-marker layout on the sample rig (`blendcore markers`)
  motion/markers_vicon.csv    those markers moving with the plain curves on the sample rig, with
                              the head turning (up to 15 degrees) and moving (up to 2 cm), 0.3 mm
                              of noise and a marker lost for 10 frames, in the Vicon Nexus CSV
                              layout, in millimetres, 60 fps

The numbers are made here (curves of known shape), not captured: they exercise the readers and
the solver on data with a known answer (the plain curves are what solving the markers should
give back). Needs numpy and blendcore (for the marker layout). Run from the repository root:
    python data/sample/make_sample_motion.py
tests/python/test_sample_motion.py checks that the committed files are what this script writes.
"""

from pathlib import Path
from typing import Dict, List

import numpy as np

from blendcore.animation.weight_curves import ARKIT_NAMES

HERE = Path(__file__).resolve().parent
FPS = 60
FRAMES = 240
MARKERS = 40

#: the 52 ARKit blendshape columns of a Live Link Face CSV, in the app's order (the reader's
#: ARKIT_NAMES, first letter capitalised as the app writes them)
ARKIT_COLUMNS = [name[0].upper() + name[1:] for name in ARKIT_NAMES]
ROTATION_COLUMNS = ["HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                    "RightEyeYaw", "RightEyePitch", "RightEyeRoll"]
#: the sample rig's shapes (data/sample/reference) by their ARKit column
RIG_SHAPES = {"EyeBlinkLeft": "eyeBlink_L", "EyeBlinkRight": "eyeBlink_R", "JawOpen": "jawOpen",
              "MouthClose": "mouthClose", "MouthSmileLeft": "mouthSmile_L"}


def bump(t: np.ndarray, start: float, length: float, height: float) -> np.ndarray:
    """A smooth rise and fall (sin²) from `start` over `length` seconds, peaking at `height`."""
    phase = np.clip((t - start) / length, 0.0, 1.0)
    return height * np.sin(np.pi * phase) ** 2


def curves() -> Dict[str, np.ndarray]:
    """The ARKit curves, (FRAMES,) each, in [0, 1]."""
    t = np.arange(FRAMES) / FPS
    blink = bump(t, 0.5, 0.25, 1.0) + bump(t, 2.1, 0.3, 1.0) + bump(t, 3.4, 0.25, 0.9)
    out = {name: np.zeros(FRAMES) for name in ARKIT_COLUMNS}
    out["EyeBlinkLeft"] = blink
    out["EyeBlinkRight"] = 0.96 * blink
    out["JawOpen"] = bump(t, 0.9, 1.0, 0.55)
    out["MouthClose"] = bump(t, 1.1, 0.6, 0.45)
    out["MouthSmileLeft"] = bump(t, 2.3, 1.5, 0.8)
    out["MouthSmileRight"] = bump(t, 2.3, 1.5, 0.5)
    out["BrowInnerUp"] = bump(t, 0.2, 1.2, 0.3)
    return {name: np.clip(values, 0.0, 1.0) for name, values in out.items()}


def timecode(frame: int, start_seconds: int = 10 * 3600 + 24 * 60 + 13) -> str:
    """HH:MM:SS:FF.mmm, the Live Link Face timecode (FF: the frame within the second)."""
    seconds, ff = divmod(frame, FPS)
    s = start_seconds + seconds
    return f"{s // 3600:02d}:{s // 60 % 60:02d}:{s % 60:02d}:{ff:02d}.000"


def live_link_face_csv(values: Dict[str, np.ndarray]) -> str:
    t = np.arange(FRAMES) / FPS
    rotations = {"HeadYaw": 0.12 * np.sin(2 * np.pi * t / 4.0), "HeadPitch": 0.05 * np.sin(2 * np.pi * t / 3.0),
                 "HeadRoll": 0.03 * np.sin(2 * np.pi * t / 5.0)}
    header = ["Timecode", "BlendshapeCount", *ARKIT_COLUMNS, *ROTATION_COLUMNS]
    lines = [",".join(header)]
    for f in range(FRAMES):
        row = [timecode(f), str(len(ARKIT_COLUMNS) + len(ROTATION_COLUMNS))]
        row += [f"{values[name][f]:.6f}" for name in ARKIT_COLUMNS]
        row += [f"{rotations.get(name, np.zeros(FRAMES))[f]:.6f}" for name in ROTATION_COLUMNS]
        lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def plain_csv(values: Dict[str, np.ndarray]) -> str:
    names = list(RIG_SHAPES.values())
    lines = [",".join(["time", *names])]
    for f in range(FRAMES):
        lines.append(",".join([f"{f / FPS:.6f}"] + [f"{values[arkit][f]:.6f}" for arkit in RIG_SHAPES]))
    return "\n".join(lines) + "\n"


def rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def vicon_csv(positions_mm: np.ndarray, names: List[str]) -> str:
    """Nexus's Trajectories export: the block name, the rate, Subject:Marker names every three
    columns, the X/Y/Z row, the units row, then one row a frame (frames from 1; empty cells: lost)."""
    lines = ["Trajectories", str(FPS),
             ",," + ",".join(f"Sample:{n},," for n in names).rstrip(","),
             "Frame,Sub Frame," + ",".join("X,Y,Z" for _ in names),
             ",," + ",".join("mm,mm,mm" for _ in names)]
    for f, frame in enumerate(positions_mm):
        cells = ["" if not np.isfinite(v) else f"{v:.3f}" for v in frame.reshape(-1)]
        lines.append(",".join([str(f + 1), "0", *cells]))
    return "\n".join(lines) + "\n"


def main(here: Path = HERE) -> None:
    import blendcore as bc

    out = here / "motion"
    out.mkdir(exist_ok=True)
    values = curves()
    (out / "live_link_face.csv").write_text(live_link_face_csv(values))
    (out / "weights.csv").write_text(plain_csv(values))

    rig = bc.read_blendshapes(here / "reference")
    vertices = np.asarray(bc.propose_marker_layout(rig.neutral, rig.triangles, rig.targets, count=MARKERS))
    names = [f"M{i + 1:02d}" for i in range(MARKERS)]
    (out / "marker_vertices.txt").write_text(
        "# blendcore markers: 40 marker vertices on reference (9409 vertices); NAME VERTEX, one marker a line\n"
        + "".join(f"{n} {int(v)}\n" for n, v in zip(names, vertices)))

    weights = np.stack([values[arkit] for arkit in RIG_SHAPES if RIG_SHAPES[arkit] in rig.names], axis=1)
    order = [rig.names.index(RIG_SHAPES[a]) for a in RIG_SHAPES]
    deltas = rig.targets[order][:, vertices] - rig.neutral[vertices]          # (k, m, 3), cm
    faces = rig.neutral[vertices] + np.einsum("tk,kmc->tmc", weights, deltas)  # (T, m, 3), cm
    t = np.arange(FRAMES) / FPS
    centre = rig.neutral.mean(axis=0)
    rng = np.random.default_rng(2006)
    frames = np.empty_like(faces)
    for f in range(FRAMES):
        R = rotation(np.array([0.2, 1.0, 0.1]), np.radians(15.0) * np.sin(2 * np.pi * t[f] / 4.0))
        move = np.array([2.0 * np.sin(2 * np.pi * t[f] / 3.0), 0.5 * np.sin(2 * np.pi * t[f] / 2.0), 0.0])
        frames[f] = (faces[f] - centre) @ R.T + centre + move
    positions_mm = frames * 10.0 + rng.normal(scale=0.3, size=frames.shape)
    positions_mm[100:110, 7] = np.nan   # a marker lost for 10 frames
    (out / "markers_vicon.csv").write_text(vicon_csv(positions_mm, names))


if __name__ == "__main__":
    main()
