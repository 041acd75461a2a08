"""What a take sampled at a fixed rate shares, marker positions and shape weights alike: the
checks of its rate, first frame and names, and the frame numbers and times of its rows.

``FrameTimeline`` is a mixin for the frozen dataclasses :class:`~.shape_animation.ShapeAnimation`
and :class:`~.marker_takes.MarkerTake`: a class that has ``frame_count``, ``start_frame`` and
``fps`` gets ``frames``, ``times``, ``end_frame`` and ``duration`` from it.
"""

from __future__ import annotations

from typing import Iterable, Tuple

import numpy as np


def positive_number(value, what: str) -> float:
    """``value`` as a finite float > 0, or a ValueError naming ``what``."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number > 0, got {value!r}") from None
    if not (np.isfinite(number) and number > 0):
        raise ValueError(f"{what} must be a finite number > 0, got {value!r}")
    return number


def whole_frame(value, what: str = "start_frame") -> int:
    """``value`` as an int (a float with no fraction is accepted; a bool is not), or a ValueError."""
    try:
        whole = not isinstance(value, bool) and float(value).is_integer()
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole:
        raise ValueError(f"{what} must be an integer, got {value!r}")
    return int(value)


def unique_names(names: Iterable, what: str = "names") -> Tuple[str, ...]:
    """``names`` as a tuple of strings, or a ValueError naming the repeated ones (or a lone string)."""
    if isinstance(names, str):
        raise ValueError(f"{what} must be a sequence of names, not one string")
    names = tuple(str(n) for n in names)
    if len(set(names)) != len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise ValueError(f"{what} must be unique, repeated: {', '.join(repeated)}")
    return names


class FrameTimeline:
    """Frame numbers and times of a take's rows (row ``i`` is frame ``start_frame + i``)."""

    frame_count: int
    start_frame: int
    fps: float

    @property
    def frames(self) -> np.ndarray:
        """int64 ``(T,)``: the frame numbers ``start_frame … start_frame + T - 1``."""
        return self.start_frame + np.arange(self.frame_count, dtype=np.int64)

    @property
    def times(self) -> np.ndarray:
        """float64 ``(T,)``: the time of every frame in seconds, ``frame / fps``."""
        return self.frames / self.fps

    @property
    def end_frame(self) -> int:
        """The frame number of the last row."""
        return self.start_frame + self.frame_count - 1

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last, ``(T - 1) / fps`` (0 for one frame)."""
        return (self.frame_count - 1) / self.fps

    def __len__(self) -> int:
        return self.frame_count
