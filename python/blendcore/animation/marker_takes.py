"""Marker takes in: facial motion-capture marker positions per frame, ``(T, m, 3)`` with NaN
where a marker is missing, from Vicon Nexus CSV, OptiTrack Motive CSV, a plain CSV or C3D.

Formats, told apart by their first line:

- **Vicon Nexus CSV** (*Export ▸ CSV*): blocks (``Devices``, ``Trajectories``, ``Model
  Outputs`` …) separated by blank lines; blendcore reads ``Trajectories``::

      Trajectories
      120                                  frame rate
      ,,Face:LBRO,,,Face:RBRO,,,           a Subject:Marker name every 3 columns
      Frame,Sub Frame,X,Y,Z,X,Y,Z
      ,,mm,mm,mm,mm,mm,mm                  units
      1,0,12.5,803.1,1520.2,,,,            data; empty cells: the marker is missing

- **OptiTrack Motive CSV**: a first line of ``key,value`` pairs (``Format Version``, ``Export
  Frame Rate``, ``Length Units`` …), then the rows ``,Type,…`` (``Marker``, ``Rigid Body`` …),
  ``,Name,…``, ``,ID,…`` (and ``,Parent,…`` in newer versions), ``,,Position,…`` and
  ``Frame,Time (Seconds),X,Y,Z,…``; the columns of type ``Marker`` with ``Position`` X/Y/Z are
  read (rigid bodies, their markers and quality columns are left out).
- **Plain CSV**: ``frame,<name>_x,<name>_y,<name>_z,…`` (``_X`` as well), in the unit
  ``units=`` says (required: a plain CSV does not say its unit); empty cells: missing.
- **C3D** (``.c3d``): through the ``c3d`` package (``pip install 'blendcore[mocap]'``); the
  ``POINT:LABELS``, ``POINT:UNITS`` and the point rate; a point with a negative residual (how
  C3D marks an invalid point) is missing.

``units`` (``"mm"``, ``"cm"`` or ``"m"``) is required for plain CSV and must agree with the
unit a file states. Frames must go forward; a missing frame number becomes a row of NaN. A
marker must have all three coordinates or none. Names are kept as the file writes them
(``Subject:Marker``). Errors are one :class:`MotionFileError` (a ValueError)
``"path: line L, column C (name): problem"``. Runs of missing frames are reported per marker
(:meth:`MarkerTake.gaps`, :meth:`MarkerTake.missing_report`); how many a solve tolerates is the
solver's decision.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ._timeline import FrameTimeline, positive_number, unique_names, whole_frame
from ._csv_table import MotionFileError, check_frame_numbers, check_span, parse_float, read_rows, trim_trailing

PathLike = Union[str, Path]

#: Metres per unit of the unit names files and ``units=`` use.
UNIT_METERS: Dict[str, float] = {"mm": 0.001, "millimeters": 0.001, "millimetres": 0.001, "cm": 0.01,
                                 "centimeters": 0.01, "centimetres": 0.01, "m": 1.0, "meters": 1.0, "metres": 1.0}
MOCAP_EXTRA_HINT = "C3D files need the optional extra: pip install 'blendcore[mocap]' (it installs c3d)"


@dataclass(frozen=True, eq=False)
class MarkerGap:
    """A run of frames in which one marker is missing: ``length`` frames from ``start_frame``."""

    marker: str
    start_frame: int
    length: int


@dataclass(frozen=True, eq=False)
class MarkerTake(FrameTimeline):
    """Marker positions over time.

    Attributes:
        names: the m marker names (a tuple, unique).
        positions: float64 ``(T, m, 3)`` in the file's unit, NaN (all three coordinates) where a
            marker is missing; read-only.
        fps: frames per second (> 0).
        meters_per_unit: the length of one unit in metres (0.001: millimetres).
        start_frame: the frame number of the first row.
        source_format: ``"vicon-csv"``, ``"optitrack-csv"``, ``"plain-csv"``, ``"c3d"`` or what built it.
    """

    names: Tuple[str, ...]
    positions: np.ndarray
    fps: float
    meters_per_unit: float
    start_frame: int = 0
    source_format: str = "array"

    def __post_init__(self) -> None:
        names = unique_names(self.names)
        positions = np.array(self.positions, dtype=np.float64, copy=True)
        if positions.ndim != 3 or positions.shape[0] < 1 or positions.shape[2] != 3 or positions.shape[1] != len(names):
            raise ValueError(f"positions must have shape (T, m, 3) with T >= 1 and m = {len(names)} (the names), "
                             f"got {positions.shape}")
        if not names:
            raise ValueError("names: a marker take needs at least one marker")
        if np.isinf(positions).any():
            raise ValueError("positions must be finite or NaN (missing), found inf")
        partial = np.isnan(positions).any(axis=2) & ~np.isnan(positions).all(axis=2)
        if partial.any():
            t, m = (int(x) for x in np.argwhere(partial)[0])
            raise ValueError(f"positions: marker {names[m]!r} at frame row {t} has some coordinates NaN and some not "
                             "(a missing marker is NaN in all three)")
        for what in ("fps", "meters_per_unit"):
            object.__setattr__(self, what, positive_number(getattr(self, what), what))
        start_frame = whole_frame(self.start_frame)
        positions.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "positions", positions)
        object.__setattr__(self, "start_frame", start_frame)

    @property
    def frame_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def marker_count(self) -> int:
        return int(self.positions.shape[1])

    @property
    def missing(self) -> np.ndarray:
        """bool ``(T, m)``: True where a marker is missing."""
        return np.isnan(self.positions[:, :, 0])

    def in_units(self, meters_per_unit: float) -> "MarkerTake":
        """The take with positions in another unit (``0.001``: mm, ``0.01``: cm, ``1``: m)."""
        target = float(meters_per_unit)
        if not (np.isfinite(target) and target > 0):
            raise ValueError(f"meters_per_unit must be a positive number, got {meters_per_unit!r}")
        return MarkerTake(self.names, self.positions * (self.meters_per_unit / target), self.fps, target,
                          self.start_frame, self.source_format)

    def select(self, names: Sequence[str]) -> "MarkerTake":
        """The take of only the named markers, in that order (KeyError naming missing ones)."""
        missing = [n for n in names if n not in self.names]
        if missing:
            raise KeyError(f"no marker called {', '.join(missing)} (the take has {', '.join(self.names[:12])}"
                           f"{' …' if len(self.names) > 12 else ''})")
        rows = [self.names.index(n) for n in names]
        return MarkerTake(tuple(names), self.positions[:, rows], self.fps, self.meters_per_unit, self.start_frame,
                          self.source_format)

    def gaps(self) -> List[MarkerGap]:
        """Every run of consecutive missing frames, marker by marker (in marker order)."""
        out = []
        missing = self.missing
        for m, name in enumerate(self.names):
            edges = np.diff(np.concatenate([[0], missing[:, m].astype(np.int8), [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            out += [MarkerGap(name, self.start_frame + int(s), int(e - s)) for s, e in zip(starts, ends)]
        return out

    def longest_gaps(self) -> Dict[str, int]:
        """``{marker: longest run of missing frames}`` (0 for a marker never missing)."""
        longest = {name: 0 for name in self.names}
        for gap in self.gaps():
            longest[gap.marker] = max(longest[gap.marker], gap.length)
        return longest

    def missing_report(self) -> List[str]:
        """Lines of text: for every marker that is ever missing, its missing frames, runs and
        longest run."""
        missing = self.missing
        lines = []
        by_marker: Dict[str, List[MarkerGap]] = {}
        for gap in self.gaps():
            by_marker.setdefault(gap.marker, []).append(gap)
        for m, name in enumerate(self.names):
            runs = by_marker.get(name)
            if runs:
                longest = max(runs, key=lambda g: g.length)
                lines.append(f"{name}: missing in {int(missing[:, m].sum())} of {self.frame_count} frames, "
                             f"{len(runs)} runs, longest {longest.length} from frame {longest.start_frame}")
        return lines

    def __repr__(self) -> str:
        return (f"MarkerTake({self.source_format}, frames={self.frame_count}, markers={self.marker_count}, "
                f"fps={self.fps:g}, meters_per_unit={self.meters_per_unit:g})")


def _unit(path: Path, text: str, line: Optional[int] = None, column: Optional[int] = None) -> float:
    key = text.strip().lower()
    if key not in UNIT_METERS:
        raise MotionFileError(path, f"unknown length unit {text!r} (known: mm, cm, m)", line, column)
    return UNIT_METERS[key]


def _agree(path: Path, stated: float, units: Optional[str]) -> float:
    if units is None:
        return stated
    given = _units_argument(units)
    if given != stated:
        raise MotionFileError(path, f"units={units!r} disagrees with the file's own unit ({stated:g} m per unit)")
    return given


def _units_argument(units: str) -> float:
    key = str(units).strip().lower()
    if key not in UNIT_METERS:
        raise ValueError(f"units must be 'mm', 'cm' or 'm', got {units!r}")
    return UNIT_METERS[key]


def read_markers(path: PathLike, units: Optional[str] = None, fps: Optional[float] = None) -> MarkerTake:
    """Read a marker take (see the module docstring for the formats). ``units``: the length
    unit of a plain CSV (required there), checked against the unit other files state.
    ``fps``: the frame rate of a plain CSV (default 120, the rate of the paper's Vicon
    capture), checked against the rate other files state. FileNotFoundError for a missing file,
    MotionFileError (a ValueError) naming line and column for everything else, ImportError
    naming ``blendcore[mocap]`` for C3D without the ``c3d`` package."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    if units is not None:
        _units_argument(units)
    if fps is not None and not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    if path.suffix.lower() == ".c3d":
        return _read_c3d(path, units, fps)
    rows = read_rows(path, "marker CSV")
    first = rows[0][1][0].lower() if rows[0][1] else ""
    if any(cells and cells[0].lower() == "trajectories" for _, cells in rows):
        take = _read_vicon(path, rows, units)
    elif first == "format version":
        take = _read_optitrack(path, rows, units)
    elif first == "frame":
        take = _read_plain(path, rows, units, 120.0 if fps is None else float(fps))
        return take
    else:
        raise MotionFileError(path, f"not a marker file blendcore knows (the first cell is {rows[0][1][0]!r}; "
                                    "expected a Vicon 'Trajectories' block, an OptiTrack 'Format Version' line, "
                                    "or a plain CSV starting with 'frame')", rows[0][0], 1)
    if fps is not None and abs(float(fps) - take.fps) > 1e-9 * take.fps:
        raise MotionFileError(path, f"fps={fps:g} disagrees with the file's frame rate {take.fps:g}")
    return take


def _assemble(path: Path, names: List[str], lines: np.ndarray, frames: np.ndarray, coords: np.ndarray,
              fps: float, mpu: float, fmt: str, frame_column_name: str) -> MarkerTake:
    """Rows (T, m, 3) at ``frames`` into a take with every frame from the first to the last
    (missing rows NaN)."""
    step = np.diff(frames)
    if np.any(step <= 0):
        r = int(np.flatnonzero(step <= 0)[0]) + 1
        raise MotionFileError(path, f"frame {int(frames[r])} does not come after frame {int(frames[r - 1])} "
                                    "(frames must go forward)", int(lines[r]), 1, frame_column_name)
    if len(set(names)) != len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise MotionFileError(path, f"marker names repeat: {', '.join(repeated)}")
    try:
        check_span(frames, len(frames), "the take")
    except ValueError as err:
        raise MotionFileError(path, str(err).split(": ", 1)[1]) from None
    full = np.full((int(frames[-1] - frames[0]) + 1, len(names), 3), np.nan)
    full[frames - frames[0]] = coords
    return MarkerTake(tuple(names), full, fps, mpu, int(frames[0]), fmt)


def _parse_points(path: Path, rows, start: int, stop: int, columns: List[Tuple[int, int, int]],
                  header: List[str], names: List[str], frame_column: int = 0):
    """Data rows ``rows[start:stop]``: (lines, frames, coords (T, m, 3)) for markers at the
    (x, y, z) column triples ``columns``."""
    data = rows[start:stop]
    if not data:
        raise MotionFileError(path, "the file has a header but no data rows", rows[start - 1][0])
    lines = np.empty(len(data), np.int64)
    frames = np.empty(len(data), np.int64)
    coords = np.empty((len(data), len(columns), 3))
    for r, (line, cells) in enumerate(data):
        cells = trim_trailing(cells, len(header))
        if len(cells) != len(header):
            raise MotionFileError(path, f"the row has {len(cells)} cells, the header has {len(header)} (a ragged "
                                        "row)", line)
        value = parse_float(path, cells[frame_column], line, frame_column + 1, header[frame_column] or "Frame")
        check_frame_numbers(path, [value], [line], frame_column + 1, header[frame_column] or "Frame")
        if value != round(value):
            raise MotionFileError(path, f"frame {value:g} is not a whole number", line, frame_column + 1,
                                  header[frame_column] or "Frame")
        lines[r], frames[r] = line, int(value)
        for m, triple in enumerate(columns):
            point = [parse_float(path, cells[c], line, c + 1, f"{names[m]} {header[c] or 'XYZ'[k]}", allow_empty=True)
                     for k, c in enumerate(triple)]
            missing = [p != p for p in point]
            if any(missing) and not all(missing):
                c = triple[missing.index(True)]
                raise MotionFileError(path, f"marker {names[m]!r} has an empty coordinate beside filled ones (a "
                                            "missing marker leaves all three cells empty)", line, c + 1, names[m])
            coords[r, m] = point
    return lines, frames, coords


def _read_vicon(path: Path, rows, units: Optional[str]) -> MarkerTake:
    index = next(i for i, (_, cells) in enumerate(rows) if cells and cells[0].lower() == "trajectories")
    if index + 4 >= len(rows):
        raise MotionFileError(path, "the Trajectories block is cut short (it needs a frame-rate line, a marker-name "
                                    "line, a Frame/Sub Frame line, a units line and data)", rows[index][0])
    block = rows[index + 1:index + 5]
    (rate_line, rate_cells), (name_line, name_cells), (head_line, header), (unit_line, unit_cells) = block
    rate = parse_float(path, rate_cells[0], rate_line, 1, "frame rate")
    if rate <= 0:
        raise MotionFileError(path, f"frame rate {rate:g} is not positive", rate_line, 1, "frame rate")
    header = trim_trailing(header, 2)
    if len(header) < 5 or header[0].lower() != "frame" or header[1].lower() != "sub frame":
        raise MotionFileError(path, "expected 'Frame,Sub Frame,X,Y,Z,…' after the marker names", head_line, 1)
    if (len(header) - 2) % 3:
        raise MotionFileError(path, f"{len(header) - 2} coordinate columns are not a whole number of X,Y,Z "
                                    "triples", head_line, len(header))
    names, columns = [], []
    for c in range(2, len(header), 3):
        labels = [h.upper() for h in header[c:c + 3]]
        if labels != ["X", "Y", "Z"]:
            raise MotionFileError(path, f"expected X,Y,Z, got {','.join(header[c:c + 3])}", head_line, c + 1)
        name = name_cells[c] if c < len(name_cells) else ""
        if not name:
            raise MotionFileError(path, "no marker name above this X column (names stand every 3 columns)",
                                  name_line, c + 1)
        extra = [x for x in name_cells[c + 1:c + 3] if x]
        if extra:
            raise MotionFileError(path, f"a name {extra[0]!r} stands above a Y or Z column (names stand every 3 "
                                        "columns, above X)", name_line, c + 2)
        names.append(name)
        columns.append((c, c + 1, c + 2))
    unit_texts = {u for u in unit_cells[2:len(header)] if u}
    if not unit_texts:
        raise MotionFileError(path, "the units line names no unit (expected ',,mm,mm,mm,…')", unit_line)
    if len({_unit(path, u, unit_line) for u in unit_texts}) > 1:
        raise MotionFileError(path, f"the markers come in several units ({', '.join(sorted(unit_texts))})", unit_line)
    mpu = _agree(path, _unit(path, next(iter(unit_texts)), unit_line), units)
    stop = index + 5
    while stop < len(rows) and rows[stop][0] == rows[stop - 1][0] + 1 and rows[stop][1][0].lstrip("-").isdigit():
        stop += 1
    if stop < len(rows) and rows[stop][0] == rows[stop - 1][0] + 1:
        line, cells = rows[stop]
        raise MotionFileError(path, f"{cells[0]!r} is not a frame number", line, 1, "Frame")
    lines, frames, coords = _parse_points(path, rows, index + 5, stop, columns, header, names)
    return _assemble(path, names, lines, frames, coords, rate, mpu, "vicon-csv", "Frame")


def _read_optitrack(path: Path, rows, units: Optional[str]) -> MarkerTake:
    meta_line, meta = rows[0]
    info = {meta[i].lower(): meta[i + 1] for i in range(0, len(meta) - 1, 2)}
    rate_text = info.get("export frame rate") or info.get("capture frame rate")
    if not rate_text:
        raise MotionFileError(path, "the first line has no 'Export Frame Rate'", meta_line)
    rate = parse_float(path, rate_text, meta_line, meta.index(rate_text) + 1, "Export Frame Rate")
    if rate <= 0:
        raise MotionFileError(path, f"frame rate {rate:g} is not positive", meta_line)
    if "length units" in info:
        mpu = _agree(path, _unit(path, info["length units"], meta_line), units)
    elif units is not None:
        mpu = _units_argument(units)
    else:
        raise MotionFileError(path, "the first line has no 'Length Units'; pass units=", meta_line)
    labelled: Dict[str, Tuple[int, List[str]]] = {}
    header_index = None
    for i, (line, cells) in enumerate(rows[1:], start=1):
        if cells and cells[0].lower() == "frame":
            header_index = i
            break
        if len(cells) > 1 and cells[0] == "" and cells[1]:
            labelled[cells[1].lower()] = (line, cells)
        elif len(cells) > 2 and cells[0] == "" and cells[1] == "":
            labelled["kind"] = (line, cells)
    if header_index is None:
        raise MotionFileError(path, "no 'Frame,Time (Seconds),X,Y,Z,…' line")
    for needed in ("type", "name"):
        if needed not in labelled:
            raise MotionFileError(path, f"no ',{needed.capitalize()},…' row above the 'Frame' line",
                                  rows[header_index][0])
    head_line, header = rows[header_index]
    types, names_row = labelled["type"][1], labelled["name"][1]
    # A quality column (Mean Marker Error …) has no axis label: the header is as wide as the Type row.
    header = trim_trailing(header, len(types)) + [""] * max(0, len(types) - len(header))
    kinds = labelled.get("kind", (None, []))[1]
    groups: Dict[str, Dict[str, int]] = {}
    order: List[str] = []
    for c in range(2, len(header)):
        kind = types[c] if c < len(types) else ""
        what = kinds[c] if c < len(kinds) else "Position"
        if kind.lower() != "marker" or what.lower() != "position":
            continue
        name = names_row[c] if c < len(names_row) else ""
        axis = header[c].upper()
        if not name or axis not in ("X", "Y", "Z"):
            raise MotionFileError(path, f"a Marker Position column needs a name and X, Y or Z (got {name!r}, "
                                        f"{header[c]!r})", head_line, c + 1)
        if name not in groups:
            groups[name] = {}
            order.append(name)
        if axis in groups[name]:
            raise MotionFileError(path, f"marker {name!r} has two {axis} columns", head_line, c + 1, name)
        groups[name][axis] = c
    if not order:
        raise MotionFileError(path, "no columns of type Marker with Position X, Y, Z", labelled["type"][0])
    for name in order:
        if set(groups[name]) != {"X", "Y", "Z"}:
            raise MotionFileError(path, f"marker {name!r} lacks a coordinate (has {', '.join(sorted(groups[name]))})",
                                  head_line)
    columns = [(groups[n]["X"], groups[n]["Y"], groups[n]["Z"]) for n in order]
    lines, frames, coords = _parse_points(path, rows, header_index + 1, len(rows), columns, header, order)
    return _assemble(path, order, lines, frames, coords, rate, mpu, "optitrack-csv", "Frame")


_PLAIN_AXIS = re.compile(r"^(.+)_([xyzXYZ])$")


def _read_plain(path: Path, rows, units: Optional[str], fps: float) -> MarkerTake:
    head_line, header = rows[0]
    header = trim_trailing(header, 1)
    if units is None:
        raise MotionFileError(path, "a plain marker CSV does not say its unit; pass units='mm', 'cm' or 'm'")
    mpu = _units_argument(units)
    if (len(header) - 1) % 3 or len(header) < 4:
        raise MotionFileError(path, f"after 'frame' come {len(header) - 1} columns, not a whole number of "
                                    "<name>_x,<name>_y,<name>_z triples", head_line, len(header))
    names, columns = [], []
    for c in range(1, len(header), 3):
        triple = []
        for k, axis in enumerate("xyz"):
            match = _PLAIN_AXIS.match(header[c + k])
            if not match or match.group(2).lower() != axis:
                raise MotionFileError(path, f"expected a column <name>_{axis}, got {header[c + k]!r}", head_line,
                                      c + k + 1, header[c + k] or None)
            triple.append(match.group(1))
        if len(set(triple)) != 1:
            raise MotionFileError(path, f"the columns {', '.join(header[c:c + 3])} name different markers",
                                  head_line, c + 1)
        names.append(triple[0])
        columns.append((c, c + 1, c + 2))
    lines, frames, coords = _parse_points(path, rows, 1, len(rows), columns, header, names)
    return _assemble(path, names, lines, frames, coords, fps, mpu, "plain-csv", header[0])


def _read_c3d(path: Path, units: Optional[str], fps: Optional[float]) -> MarkerTake:
    try:
        import c3d
    except ImportError as err:
        from ..formats.usd import MissingExtraError
        raise MissingExtraError(MOCAP_EXTRA_HINT) from err
    import warnings

    try:
        with open(path, "rb") as handle, warnings.catch_warnings():
            warnings.simplefilter("ignore")  # c3d warns about benign header details
            reader = c3d.Reader(handle)
            labels = [str(s).strip() for s in reader.point_labels]
            rate = float(reader.point_rate)
            group = reader.get("POINT")
            unit_text = group.get("UNITS").string_value.strip() if group is not None and group.get("UNITS") else ""
            first = int(reader.first_frame)
            rows = []
            for _, points, _ in reader.read_frames():
                rows.append(np.array(points[:, :4], dtype=np.float64))
    except Exception as err:  # the c3d package raises many kinds of errors for broken files
        raise MotionFileError(path, f"not a readable C3D file ({type(err).__name__}: {err})") from None
    if not rows:
        raise MotionFileError(path, "the C3D file has no frames")
    data = np.stack(rows)
    if data.shape[1] != len(labels):
        labels = labels[:data.shape[1]] + [f"point_{i}" for i in range(len(labels), data.shape[1])]
    positions = data[:, :, :3].copy()
    positions[data[:, :, 3] < 0] = np.nan
    if unit_text:
        mpu = _agree(path, _unit(path, unit_text), units)
    elif units is not None:
        mpu = _units_argument(units)
    else:
        raise MotionFileError(path, "the C3D file has no POINT:UNITS; pass units=")
    if fps is not None and abs(float(fps) - rate) > 1e-6 * rate:
        raise MotionFileError(path, f"fps={fps:g} disagrees with the file's point rate {rate:g}")
    if len(set(labels)) != len(labels):
        raise MotionFileError(path, "the C3D point labels repeat")
    return MarkerTake(tuple(labels), positions, rate, mpu, first, "c3d")
