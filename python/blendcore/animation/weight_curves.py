"""Weight curves in: ARKit-style blendshape weights per frame from the Live Link Face CSV or a
plain CSV, matched to a rig's shapes by name.

**Live Link Face** (the iPhone app's CSV export) is recognised by its first column,
``Timecode``::

    Timecode,BlendShapeCount,EyeBlinkLeft,EyeLookDownLeft,…,NoseSneerRight,TongueOut,HeadYaw,HeadPitch,HeadRoll,LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll
    12:34:56:07.123,61,0.0123,…

The timecode is ``HH:MM:SS:FF.sub``: ``FF`` counts frames within the second and ``.sub`` is a
fraction of a frame. The timecode's rate is found from where ``FF`` wraps (the largest ``FF``
seen, rounded up to the nearest of 24, 25, 30, 48, 50, 60, 100, 120) or given as ``fps=``; the
take's rate is that rate times the whole number of rows per timecode frame (the app records
60 Hz rows on a 30 fps timecode as frames ``…:10.000``, ``…:10.500``; at most 8 rows a frame). Frames count from the
first row (frame 0); its timecode is kept in ``start_timecode``. A take that crosses midnight
keeps counting. ``BlendShapeCount`` is checked to be a number and left out; the nine head and
eye rotation columns are kept in ``extra_columns`` as ``head_rotation``, ``left_eye_rotation``
and ``right_eye_rotation``, ``(T, 3)`` (yaw, pitch, roll), the file's numbers unconverted (the
file does not state their unit). Every other column is a shape curve.

**Plain CSV**: a first column ``frame`` (integer frame numbers, at ``fps``, default 30) or
``time`` (seconds; the rate is 1 / the median step, snapped to a whole number when within
1e-4 of one, or ``fps=``; every time must then lie within a quarter frame of the grid), then
one column per shape name.

Rows must go forward in time (strictly increasing frames); missing frames are allowed and are
filled linearly by :meth:`WeightCurves.match` (and counted in its report). Weights must lie in
[0, 1]: a value outside is an error naming the line and column unless ``clip=True``, which
clips it and counts it. Every problem in a file is one :class:`MotionFileError` (a ValueError)
``"path: line L, column C (name): problem"``.

**Matching** a rig (:meth:`WeightCurves.match`), for every rig shape in turn:

1. a curve of the same name, compared case-insensitively (``JawOpen`` drives ``jawOpen``);
2. else a curve whose ARKit name is an alias of the rig's name (:data:`ARKIT_TO_ICT`): ARKit's
   ``…Left``/``…Right`` are ICT-FaceKit's ``…_L``/``…_R`` (``EyeBlinkLeft`` drives
   ``eyeBlink_L``), ARKit's one ``browInnerUp`` and ``cheekPuff`` drive ICT's two sides each,
   and the other way round (a rig with ARKit names read against curves with ICT names; two
   side curves driving one ARKit shape are averaged).

Curves no rig shape uses and rig shapes no curve drives (held at weight 0) are listed in the
report, never dropped silently.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np

from ._csv_table import MotionFileError, check_frame_numbers, check_span, parse_float, read_rows, trim_trailing
from ._timeline import positive_number
from .shape_animation import ShapeAnimation

PathLike = Union[str, Path]

#: The 52 ARKit blendshape names (``ARFaceAnchor.BlendShapeLocation``) in the order Live Link
#: Face writes them; Live Link Face capitalises the first letter (``EyeBlinkLeft``).
ARKIT_NAMES: Tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeSquintLeft",
    "eyeWideLeft", "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight", "jawForward", "jawRight", "jawLeft", "jawOpen", "mouthClose", "mouthFunnel",
    "mouthPucker", "mouthRight", "mouthLeft", "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft",
    "mouthFrownRight", "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper", "mouthPressLeft", "mouthPressRight",
    "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft", "mouthUpperUpRight", "browDownLeft",
    "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight", "cheekPuff", "cheekSquintLeft",
    "cheekSquintRight", "noseSneerLeft", "noseSneerRight", "tongueOut",
)

#: ARKit names whose ``Left``/``Right`` is a direction of motion, not a side of the face: the
#: same name in ICT-FaceKit.
_DIRECTION_NAMES = ("jawLeft", "jawRight", "mouthLeft", "mouthRight")


def _ict_names(arkit: str) -> Tuple[str, ...]:
    if arkit in ("browInnerUp", "cheekPuff"):
        return (f"{arkit}_L", f"{arkit}_R")
    if arkit == "tongueOut":
        return ()  # ICT-FaceKit has no tongue
    if arkit not in _DIRECTION_NAMES:
        for side, suffix in (("Left", "_L"), ("Right", "_R")):
            if arkit.endswith(side):
                return (arkit[: -len(side)] + suffix,)
    return (arkit,)


#: ARKit name -> the ICT-FaceKit-style names it drives (ICT-FaceKit's 53 expressions carry the
#: ARKit names with ``_L``/``_R`` sides; ``browInnerUp`` and ``cheekPuff`` are one ARKit shape and
#: two ICT shapes; ICT has no ``tongueOut``).
ARKIT_TO_ICT: Dict[str, Tuple[str, ...]] = {name: _ict_names(name) for name in ARKIT_NAMES}

#: The Live Link Face rotation columns, grouped into ``extra_columns`` (yaw, pitch, roll each).
LIVE_LINK_ROTATIONS: Dict[str, Tuple[str, str, str]] = {
    "head_rotation": ("HeadYaw", "HeadPitch", "HeadRoll"),
    "left_eye_rotation": ("LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll"),
    "right_eye_rotation": ("RightEyeYaw", "RightEyePitch", "RightEyeRoll"),
}
#: Timecode rates the frame field's wrap is rounded up to.
TIMECODE_RATES = (24, 25, 30, 48, 50, 60, 100, 120)
#: At most this many rows per timecode frame: ARKit tracks at up to 60 Hz and timecode runs at
#: 24 fps or more (2.5 rows a frame); 8 leaves room for 120 Hz capture on a 24 fps timecode
#: (5) and refuses subframe noise read as a rate of thousands of frames per second.
MAX_ROWS_PER_TIMECODE_FRAME = 8
_TIMECODE = re.compile(r"^(\d{1,2}):(\d{2}):(\d{2})[:;](\d{1,3})(?:\.(\d+))?$")


def _aliases(name: str) -> List[str]:
    """Lower-cased names ``name`` can drive besides itself, through :data:`ARKIT_TO_ICT` (either way)."""
    key = name.lower()
    out: List[str] = []
    for arkit, ict in ARKIT_TO_ICT.items():
        if key == arkit.lower():
            out += [n.lower() for n in ict]
        elif key in (n.lower() for n in ict):
            out.append(arkit.lower())
    return [a for a in out if a != key]


@dataclass
class NameMatchReport:
    """How curves were matched to a rig's shapes.

    Attributes:
        matched: ``{rig shape: [curve names that drive it]}`` (two names: their mean).
        unmatched_curves: curve names of the file that drive no rig shape.
        unanimated_shapes: rig shapes no curve drives (held at weight 0).
        clipped: weights that were outside [0, 1] and were clipped.
        filled_frames: frames missing in the file, filled by linear interpolation.
    """

    matched: Dict[str, List[str]] = field(default_factory=dict)
    unmatched_curves: List[str] = field(default_factory=list)
    unanimated_shapes: List[str] = field(default_factory=list)
    clipped: int = 0
    filled_frames: int = 0

    def lines(self) -> List[str]:
        """The report as lines of text, for a command-line summary."""
        out = [f"matched {len(self.matched)} rig shapes"]
        renamed = {k: v for k, v in self.matched.items() if v != [k]}
        if renamed:
            out.append("  by alias or case: " + ", ".join(f"{'+'.join(v)} -> {k}" for k, v in renamed.items()))
        if self.unmatched_curves:
            out.append(f"{len(self.unmatched_curves)} curves drive no rig shape: {', '.join(self.unmatched_curves)}")
        if self.unanimated_shapes:
            out.append(f"{len(self.unanimated_shapes)} rig shapes have no curve (held at 0): "
                       f"{', '.join(self.unanimated_shapes)}")
        if self.clipped:
            out.append(f"{self.clipped} weights outside [0, 1] clipped")
        if self.filled_frames:
            out.append(f"{self.filled_frames} missing frames filled by linear interpolation")
        return out


class WeightMatch(NamedTuple):
    """What :meth:`WeightCurves.match` returns: the animation (unpacks as a pair)."""

    animation: ShapeAnimation
    report: NameMatchReport


@dataclass(eq=False)
class WeightCurves:
    """Weight curves as read from a file.

    Attributes:
        names: the curve (shape) names, in file order.
        weights: float64 ``(T, k)``, in [0, 1] after reading.
        fps: frames per second of ``frames``.
        frames: int64 ``(T,)`` strictly increasing frame numbers (gaps are missing frames).
        source_format: ``"live-link-face"`` or ``"plain-csv"`` (or what built it).
        extra_columns: ``{name: float64 array (T,) or (T, 3)}`` of columns that are not shapes.
        clipped: how many weights the reader clipped into [0, 1] (``clip=True``).
        start_timecode: Live Link Face: the first row's timecode (frame 0), else None.
        path: the file it was read from, or None.
    """

    names: List[str]
    weights: np.ndarray
    fps: float
    frames: np.ndarray
    source_format: str = "plain-csv"
    extra_columns: Dict[str, np.ndarray] = field(default_factory=dict)
    clipped: int = 0
    start_timecode: Optional[str] = None
    path: Optional[Path] = None

    def __post_init__(self) -> None:
        self.names = [str(n) for n in self.names]
        self.weights = np.ascontiguousarray(self.weights, dtype=np.float64)
        self.frames = np.ascontiguousarray(self.frames, dtype=np.int64).reshape(-1)
        if self.weights.ndim != 2 or self.weights.shape != (len(self.frames), len(self.names)):
            raise ValueError(f"weights must have shape (frames, names) = ({len(self.frames)}, {len(self.names)}), "
                             f"got {self.weights.shape}")
        if len(self.frames) == 0:
            raise ValueError("frames: a weight curve needs at least one frame")
        if np.any(np.diff(self.frames) <= 0):
            raise ValueError("frames must be strictly increasing")
        if not np.isfinite(self.weights).all():
            raise ValueError("weights must be finite")
        if len({n.lower() for n in self.names}) != len(self.names):
            raise ValueError("names must be unique (compared case-insensitively)")
        self.fps = float(self.fps)
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {self.fps!r}")

    @property
    def frame_count(self) -> int:
        return int(len(self.frames))

    @property
    def times(self) -> np.ndarray:
        """float64 ``(T,)`` seconds of every row, ``frames / fps``."""
        return self.frames / self.fps

    def match(self, rig_names: Sequence[str], clip: bool = False) -> WeightMatch:
        """A :class:`ShapeAnimation` with exactly ``rig_names`` (in that order) and the
        :class:`NameMatchReport` (see the module docstring for the rules). Missing frames are
        filled by linear interpolation, so the animation has every frame from the first to the
        last. Weights outside [0, 1] (possible only for curves built by hand; the reader
        checks files) raise ValueError unless ``clip``. ValueError when no curve matches any
        rig shape, naming both lists."""
        rig_names = [str(n) for n in rig_names]
        if not rig_names:
            raise ValueError("rig_names: the rig has no shapes to animate")
        weights = self.weights
        clipped = self.clipped
        outside = (weights < 0) | (weights > 1)
        if outside.any():
            if not clip:
                row, col = (int(x) for x in np.argwhere(outside)[0])
                raise ValueError(f"weight curve {self.names[col]!r} is {weights[row, col]:g} at frame "
                                 f"{int(self.frames[row])}, outside [0, 1] (clip=True clips)")
            clipped += int(outside.sum())
            weights = np.clip(weights, 0.0, 1.0)
        by_key = {n.lower(): i for i, n in enumerate(self.names)}
        aliases = {i: _aliases(n) for i, n in enumerate(self.names)}
        report = NameMatchReport(clipped=clipped)
        used = set()
        columns = []
        for rig_name in rig_names:
            key = rig_name.lower()
            if key in by_key:
                sources = [by_key[key]]
            else:
                sources = [i for i, a in aliases.items() if key in a]
            if sources:
                report.matched[rig_name] = [self.names[i] for i in sources]
                used.update(sources)
                columns.append(weights[:, sources].mean(axis=1))
            else:
                report.unanimated_shapes.append(rig_name)
                columns.append(np.zeros(len(self.frames)))
        report.unmatched_curves = [n for i, n in enumerate(self.names) if i not in used]
        if not report.matched:
            raise ValueError(f"no weight curve matches a rig shape: curves {', '.join(self.names[:10])}"
                             f"{' …' if len(self.names) > 10 else ''}; rig shapes {', '.join(rig_names[:10])}"
                             f"{' …' if len(rig_names) > 10 else ''}")
        sampled = np.stack(columns, axis=1)
        check_span(self.frames, len(self.frames), "frames")
        every = np.arange(int(self.frames[0]), int(self.frames[-1]) + 1)
        report.filled_frames = int(len(every) - len(self.frames))
        if report.filled_frames:
            sampled = np.stack([np.interp(every, self.frames, sampled[:, j]) for j in range(sampled.shape[1])], axis=1)
        return WeightMatch(ShapeAnimation(sampled, tuple(rig_names), self.fps, int(self.frames[0])), report)

    def __repr__(self) -> str:
        return (f"WeightCurves({self.source_format}, frames={self.frame_count}, curves={len(self.names)}, "
                f"fps={self.fps:g})")


# --- reading -----------------------------------------------------------------------------
def read_weight_curves(path: PathLike, clip: bool = False, fps: Optional[float] = None) -> WeightCurves:
    """Read weight curves from a Live Link Face CSV or a plain CSV (see the module docstring).

    ``fps``: Live Link Face: the timecode's frame rate (default: found from the frame field's
    wrap); plain CSV with a ``frame`` column: the frame rate (default 30); with a ``time``
    column: the rate to put the times on (default: derived from the times). ``clip``: clip
    weights outside [0, 1] (and count them) instead of raising. FileNotFoundError for a missing
    file, MotionFileError (a ValueError) naming the line and column for anything else."""
    path = Path(path)
    if fps is not None:
        fps = positive_number(fps, "fps")
    rows = read_rows(path, "weight-curve CSV")
    header_line, header = rows[0]
    header = trim_trailing(header, 1)
    _check_header(path, header_line, header)
    first = header[0].lower()
    if first == "timecode":
        return _read_live_link(path, rows, clip, fps)
    if first in ("frame", "time"):
        return _read_plain(path, rows, clip, fps)
    raise MotionFileError(path, f"the first column is {header[0]!r}; a weight-curve CSV starts with a column "
                                "'frame' (frame numbers) or 'time' (seconds), or is a Live Link Face CSV "
                                "('Timecode')", header_line, 1, header[0] or None)


def _check_header(path: Path, line: int, header: List[str]) -> None:
    if len(header) < 2:
        raise MotionFileError(path, "the header has no shape columns (a weight-curve CSV has a first column "
                                    "'frame', 'time' or 'Timecode', then one column per shape)", line)
    seen: Dict[str, int] = {}
    for column, name in enumerate(header, start=1):
        if name == "":
            raise MotionFileError(path, "the header has an empty column name", line, column)
        try:
            float(name)
        except ValueError:
            pass
        else:
            raise MotionFileError(path, f"the header is missing: the first line holds the number {name!r} where a "
                                        "column name belongs", line, column)
        key = name.lower()
        if key in seen:
            raise MotionFileError(path, f"duplicate column {name!r} (also column {seen[key]}; names are compared "
                                        "case-insensitively)", line, column, name)
        seen[key] = column


def _data(path: Path, rows, header: List[str], numeric_columns: Sequence[int]):
    """(line numbers, rows of cells) of the data, every row as wide as the header; and the
    float64 array (T, len(numeric_columns)) of the numeric columns (0-based indices)."""
    if len(rows) < 2:
        raise MotionFileError(path, "the file has a header but no data rows", rows[0][0])
    width = len(header)
    lines = np.empty(len(rows) - 1, np.int64)
    values = np.empty((len(rows) - 1, len(numeric_columns)))
    texts = []
    for r, (line, cells) in enumerate(rows[1:]):
        cells = trim_trailing(cells, width)
        if len(cells) != width:
            raise MotionFileError(path, f"the row has {len(cells)} cells, the header has {width} (a ragged row)", line)
        lines[r] = line
        texts.append(cells)
        for j, c in enumerate(numeric_columns):
            values[r, j] = parse_float(path, cells[c], line, c + 1, header[c])
    return lines, texts, values


def _check_range(path: Path, values: np.ndarray, lines: np.ndarray, columns: Sequence[int], header: List[str],
                 clip: bool) -> Tuple[np.ndarray, int]:
    outside = (values < 0) | (values > 1)
    if not outside.any():
        return values, 0
    if not clip:
        row, col = (int(x) for x in np.argwhere(outside)[0])
        raise MotionFileError(path, f"weight {values[row, col]:g} is outside [0, 1] ({int(outside.sum())} such "
                                    "values in the file; clip=True clips them)", int(lines[row]), columns[col] + 1,
                              header[columns[col]])
    return np.clip(values, 0.0, 1.0), int(outside.sum())


def _increasing(path: Path, values: np.ndarray, lines: np.ndarray, what: str) -> None:
    step = np.diff(values)
    if np.any(step <= 0):
        r = int(np.flatnonzero(step <= 0)[0]) + 1
        raise MotionFileError(path, f"{what} {values[r]:g} does not come after {values[r - 1]:g} on line "
                                    f"{int(lines[r - 1])} (rows must go forward in time)", int(lines[r]), 1)


def _read_plain(path: Path, rows, clip: bool, fps: Optional[float]) -> WeightCurves:
    header = trim_trailing(rows[0][1], 1)
    shape_columns = list(range(1, len(header)))
    lines, _, values = _data(path, rows, header, [0] + shape_columns)
    key, weights = values[:, 0], values[:, 1:]
    if header[0].lower() == "frame":
        check_frame_numbers(path, key, lines, 1, header[0])
        bad = np.flatnonzero(key != np.round(key))
        if bad.size:
            raise MotionFileError(path, f"frame {key[bad[0]]:g} is not a whole number", int(lines[bad[0]]), 1,
                                  header[0])
        _increasing(path, key, lines, "frame")
        frames = key.astype(np.int64)
        rate = 30.0 if fps is None else fps
    else:
        _increasing(path, key, lines, "time")
        if fps is None:
            if len(key) < 2:
                raise MotionFileError(path, "one row of times gives no frame rate; pass fps=", int(lines[0]), 1)
            rate = 1.0 / float(np.median(np.diff(key)))
            if abs(rate - round(rate)) <= 1e-4 * rate:
                rate = float(round(rate))
        else:
            rate = fps
        exact = key * rate
        check_frame_numbers(path, exact, lines, 1, header[0])
        frames = np.round(exact).astype(np.int64)
        off = np.abs(exact - frames) > 0.25
        if off.any():
            r = int(np.flatnonzero(off)[0])
            raise MotionFileError(path, f"time {key[r]:g} s is {exact[r] - frames[r]:+.2f} frames off the "
                                        f"{rate:g} fps grid (pass fps= for the take's rate)", int(lines[r]), 1,
                                  header[0])
        if np.any(np.diff(frames) <= 0):
            r = int(np.flatnonzero(np.diff(frames) <= 0)[0]) + 1
            raise MotionFileError(path, f"time {key[r]:g} s falls on the same {rate:g} fps frame as the row before",
                                  int(lines[r]), 1, header[0])
    weights, clipped = _check_range(path, weights, lines, shape_columns, header, clip)
    _check_span(path, frames)
    return WeightCurves([header[c] for c in shape_columns], weights, rate, frames, "plain-csv", clipped=clipped,
                        path=path)


def _check_span(path: Path, frames: np.ndarray) -> None:
    try:
        check_span(frames, len(frames), "the take")
    except ValueError as err:
        raise MotionFileError(path, str(err).split(": ", 1)[1]) from None


def _timecode_rate(max_frame_field: int) -> Optional[int]:
    return next((r for r in TIMECODE_RATES if r > max_frame_field), None)


def _read_live_link(path: Path, rows, clip: bool, fps: Optional[float]) -> WeightCurves:
    header = trim_trailing(rows[0][1], 1)
    lower = [h.lower() for h in header]
    rotation_columns = {name: [lower.index(c.lower()) for c in cols] for name, cols in LIVE_LINK_ROTATIONS.items()
                        if all(c.lower() in lower for c in cols)}
    taken = {c for cols in rotation_columns.values() for c in cols}
    count_column = lower.index("blendshapecount") if "blendshapecount" in lower else None
    shape_columns = [c for c in range(1, len(header)) if c not in taken and c != count_column]
    numeric = ([count_column] if count_column is not None else []) + shape_columns + sorted(taken)
    lines, texts, values = _data(path, rows, header, numeric)
    offset = 1 if count_column is not None else 0
    weights = values[:, offset:offset + len(shape_columns)]
    extra_values = {c: values[:, offset + len(shape_columns) + i] for i, c in enumerate(sorted(taken))}

    # Timecodes: (seconds of the day, frame field with its fraction).
    seconds = np.empty(len(lines))
    frame_field = np.empty(len(lines))
    for r, (line, cells) in enumerate(zip(lines, texts)):
        match = _TIMECODE.match(cells[0])
        if not match:
            raise MotionFileError(path, f"{cells[0]!r} is not a timecode HH:MM:SS:FF or HH:MM:SS:FF.sub", int(line),
                                  1, header[0])
        h, m, s, f = (int(match.group(i)) for i in range(1, 5))
        if m > 59 or s > 59 or h > 23:
            raise MotionFileError(path, f"{cells[0]!r} is not a valid timecode", int(line), 1, header[0])
        seconds[r] = h * 3600 + m * 60 + s
        frame_field[r] = f + (float("0." + match.group(5)) if match.group(5) else 0.0)
    # A take that crosses midnight keeps counting.
    seconds += 86400 * np.cumsum(np.concatenate([[0], np.diff(seconds) < -43200]))
    order = seconds * 1000.0 + frame_field  # the frame field has at most 3 digits
    back = np.flatnonzero(np.diff(order) <= 0)
    if back.size:
        r = int(back[0]) + 1
        raise MotionFileError(path, f"timecode {texts[r][0]} does not come after {texts[r - 1][0]} on line "
                                    f"{int(lines[r - 1])} (rows must go forward in time)", int(lines[r]), 1, header[0])
    if fps is None:
        largest = int(np.floor(frame_field.max()))
        rate = _timecode_rate(largest)
        if rate is None:
            raise MotionFileError(path, f"the timecode's frame field reaches {largest}, beyond the rates blendcore "
                                        f"knows ({', '.join(map(str, TIMECODE_RATES))}); pass fps=")
        if not np.any(np.diff(seconds) > 0):
            raise MotionFileError(path, "the take never crosses a second of its timecode, so its frame rate cannot "
                                        "be found from the frame field; pass fps= (the timecode's rate)")
        tc_rate = float(rate)
    else:
        bad = np.flatnonzero(frame_field >= fps)
        if bad.size:
            r = int(bad[0])
            raise MotionFileError(path, f"frame field {frame_field[r]:g} is not below fps={fps:g}", int(lines[r]), 1,
                                  header[0])
        tc_rate = fps
    tc_frames = (seconds - seconds[0]) * tc_rate + frame_field - frame_field[0]
    _increasing(path, tc_frames, lines, "timecode frame")
    # Rows per timecode frame: a whole number, from the median step (60 Hz rows on 30 fps: 2).
    per_frame = max(1, int(round(1.0 / float(np.median(np.diff(tc_frames)))))) if len(tc_frames) > 1 else 1
    if per_frame > MAX_ROWS_PER_TIMECODE_FRAME:
        raise MotionFileError(path, f"the rows are {1 / per_frame:.3g} timecode frames apart (median); a take has at "
                                    f"most {MAX_ROWS_PER_TIMECODE_FRAME} rows per timecode frame (pass fps= for the "
                                    "timecode's rate)")
    exact = tc_frames * per_frame
    frames = np.round(exact).astype(np.int64)
    if np.any(np.diff(frames) <= 0):
        r = int(np.flatnonzero(np.diff(frames) <= 0)[0]) + 1
        raise MotionFileError(path, f"the row falls on the same {tc_rate * per_frame:g} fps frame as the row before",
                              int(lines[r]), 1, header[0])
    weights, clipped = _check_range(path, weights, lines, shape_columns, header, clip)
    _check_span(path, frames)
    extra = {name: np.stack([extra_values[c] for c in cols], axis=1) for name, cols in rotation_columns.items()}
    return WeightCurves([header[c] for c in shape_columns], weights, tc_rate * per_frame, frames, "live-link-face",
                        extra_columns=extra, clipped=clipped, start_timecode=texts[0][0], path=path)
