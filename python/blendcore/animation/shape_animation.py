"""ShapeAnimation: blendshape weights over time, uniformly sampled — what the rig writers take
(``write_blendshapes(path, rig, animation=...)``) and what :func:`read_animation` returns.

Conventions: ``weights`` is float64 ``(T, k)``, row ``i`` is frame ``start_frame + i`` at time
``(start_frame + i) / fps`` seconds; column ``j`` is the weight of the shape ``names[j]``
(usually in [0, 1]; any finite number is allowed, as glTF and USD allow it). Frames are
consecutive: a take with dropped frames is filled before it becomes a ShapeAnimation
(:meth:`blendcore.animation.weight_curves.WeightCurves.match` does it and reports it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np

from ._timeline import FrameTimeline, positive_number, unique_names, whole_frame


@dataclass(frozen=True, eq=False)
class ShapeAnimation(FrameTimeline):
    """Weights ``(T, k)`` of the shapes ``names`` at ``fps`` frames per second, the first row at
    frame ``start_frame``. Validated at construction (ValueError naming the argument); the
    weights array is stored read-only.

    Attributes:
        weights: float64 ``(T, k)``, T >= 1, k >= 1, finite.
        names: the k shape names, unique (a tuple).
        fps: frames per second, a finite number > 0.
        start_frame: the frame number of the first row (an int, may be negative).
    """

    weights: np.ndarray
    names: Tuple[str, ...]
    fps: float
    start_frame: int = 0

    def __post_init__(self) -> None:
        weights = np.array(self.weights, dtype=np.float64, copy=True)
        if weights.ndim != 2 or weights.shape[0] < 1 or weights.shape[1] < 1:
            raise ValueError(f"weights must have shape (T, k) with T >= 1 and k >= 1, got {weights.shape}")
        bad = np.argwhere(~np.isfinite(weights))
        if bad.size:
            row, col = (int(x) for x in bad[0])
            raise ValueError(f"weights must be finite, got {weights[row, col]} at frame row {row}, shape column {col} "
                             f"({bad.shape[0]} non-finite values in all)")
        names = unique_names(self.names)
        if len(names) != weights.shape[1]:
            raise ValueError(f"names has {len(names)} entries for {weights.shape[1]} weight columns")
        fps = positive_number(self.fps, "fps")
        start_frame = whole_frame(self.start_frame)
        weights.setflags(write=False)
        object.__setattr__(self, "weights", weights)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "start_frame", start_frame)

    # -- views --------------------------------------------------------------------------
    @property
    def frame_count(self) -> int:
        """T, the number of frames (rows)."""
        return int(self.weights.shape[0])

    @property
    def shape_count(self) -> int:
        """k, the number of animated shapes (columns)."""
        return int(self.weights.shape[1])

    def curve(self, name: str) -> np.ndarray:
        """The weights ``(T,)`` of the shape ``name`` (KeyError if it is not animated)."""
        if name not in self.names:
            raise KeyError(f"no animated shape called {name!r} (animated: {', '.join(self.names)})")
        return self.weights[:, self.names.index(name)]

    # -- derived animations ---------------------------------------------------------------
    def select(self, names: Sequence[str]) -> "ShapeAnimation":
        """The animation of only the named shapes, in the order given (KeyError naming the
        missing ones)."""
        names = list(names)
        missing = [n for n in names if n not in self.names]
        if missing:
            raise KeyError(f"no animated shape called {', '.join(missing)} (animated: {', '.join(self.names)})")
        columns = [self.names.index(n) for n in names]
        return ShapeAnimation(self.weights[:, columns], tuple(names), self.fps, self.start_frame)

    def weights_for(self, rig_names: Sequence[str]) -> np.ndarray:
        """float64 ``(T, len(rig_names))``: the weights in the order of a rig's targets, 0 for a
        rig shape this animation does not animate. ValueError naming the animated shapes the
        rig does not have (they would be lost)."""
        rig_names = [str(n) for n in rig_names]
        extra = [n for n in self.names if n not in rig_names]
        if extra:
            raise ValueError(f"animation: the rig has no shape called {', '.join(extra)} "
                             f"(the rig has {len(rig_names)} shapes: {', '.join(rig_names[:12])}"
                             f"{' …' if len(rig_names) > 12 else ''})")
        out = np.zeros((self.frame_count, len(rig_names)))
        for column, name in enumerate(self.names):
            out[:, rig_names.index(name)] = self.weights[:, column]
        return out

    def for_rig(self, rig_names: Sequence[str]) -> "ShapeAnimation":
        """This animation with exactly the rig's names, in the rig's order (see :meth:`weights_for`)."""
        return ShapeAnimation(self.weights_for(rig_names), tuple(rig_names), self.fps, self.start_frame)

    def __repr__(self) -> str:
        return (f"ShapeAnimation(frames={self.frame_count}, shapes={self.shape_count}, fps={self.fps:g}, "
                f"start_frame={self.start_frame})")
