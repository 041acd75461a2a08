"""The CSV reading that motion files share (weight curves, marker takes): rows with their line
numbers, and errors that name the file, the line and the column
(``"take.csv: line 12, column 5 (JawOpen): 'abc' is not a number"``). Lines and columns are
1-based, as a text editor and a spreadsheet count them."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import List, Optional, Tuple, Union

from ..rig import RigFileError

PathLike = Union[str, Path]
Row = Tuple[int, List[str]]


class MotionFileError(RigFileError):
    """A motion file (weight curves, marker take) that cannot be read as asked: the message is
    ``"path: line L, column C (name): problem"`` (line and column where they are known). A
    ValueError."""

    def __init__(self, path: object, problem: str, line: Optional[int] = None, column: Optional[int] = None,
                 column_name: Optional[str] = None) -> None:
        self.line, self.column, self.column_name = line, column, column_name
        where = []
        if line is not None:
            where.append(f"line {line}")
        if column is not None:
            where.append(f"column {column}" + (f" ({column_name})" if column_name else ""))
        super().__init__(path, (", ".join(where) + ": " if where else "") + problem)


def read_rows(path: PathLike, what: str) -> List[Row]:
    """Every line of the CSV file ``path`` as ``(line number, cells)``, cells stripped of
    surrounding white space, blank lines left out. FileNotFoundError for a missing file,
    MotionFileError for an empty file or one that is not UTF-8 text (``what`` names the kind
    of file in the message)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    data = path.read_bytes()
    if b"\0" in data[:4096]:
        raise MotionFileError(path, f"not a {what} (a binary file)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise MotionFileError(path, f"not a {what} (not UTF-8 text at byte {err.start})") from None
    rows: List[Row] = []
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        for cells in reader:
            line = reader.line_num
            stripped = [c.strip() for c in cells]
            if any(stripped):
                rows.append((line, stripped))
    except csv.Error as err:
        raise MotionFileError(path, f"not a readable CSV ({err})", line=reader.line_num) from None
    if not rows:
        raise MotionFileError(path, f"the file is empty (a {what} needs a header line and data)")
    return rows


def trim_trailing(cells: List[str], width: int) -> List[str]:
    """``cells`` without empty cells beyond ``width`` (exporters often end lines with commas)."""
    end = len(cells)
    while end > width and cells[end - 1] == "":
        end -= 1
    return cells[:end]


def parse_float(path: PathLike, text: str, line: int, column: int, name: Optional[str],
                allow_empty: bool = False) -> float:
    """``text`` as a finite float; ``nan`` for an empty cell when ``allow_empty``; otherwise a
    MotionFileError naming the line and column."""
    if text == "":
        if allow_empty:
            return float("nan")
        raise MotionFileError(path, "the cell is empty", line, column, name)
    try:
        value = float(text)
    except ValueError:
        raise MotionFileError(path, f"{text!r} is not a number", line, column, name) from None
    if value != value or value in (float("inf"), float("-inf")):
        raise MotionFileError(path, f"{text!r} is not a finite number", line, column, name)
    return value


#: Frame numbers a motion file may use (|frame| <= this): far beyond any take (a 120 Hz take of a
#: year is 3.8e9 frames at most), small enough to stay exact in int64 and float64.
MAX_FRAME = 10**12


def check_frame_numbers(path: PathLike, values, lines, column: int, name: Optional[str]) -> None:
    """MotionFileError for the first frame number (or frame position) beyond :data:`MAX_FRAME`."""
    import numpy as np

    big = np.flatnonzero(~(np.abs(np.asarray(values, dtype=np.float64)) <= MAX_FRAME))
    if big.size:
        r = int(big[0])
        raise MotionFileError(path, f"frame {float(values[r]):g} is beyond ±{MAX_FRAME:.0e}", int(lines[r]), column,
                              name)


def check_span(frames, rows: int, where: str) -> None:
    """ValueError when filling the missing frames between the first and last of ``frames`` would
    make a take more than 4 times (plus 1,000 frames) as long as the ``rows`` it was read from:
    a jump like that is a broken frame column or two takes in one file, not dropped frames, and
    filling it would take memory out of all proportion to the file."""
    span = int(frames[-1]) - int(frames[0]) + 1
    if span > 4 * rows + 1000:
        raise ValueError(f"{where}: the frames run from {int(frames[0])} to {int(frames[-1])} ({span} frames) for "
                         f"{rows} rows; a gap that long is not dropped frames (split the take, or check the frame "
                         "column)")
