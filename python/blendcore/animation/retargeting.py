"""Facial marker capture to blendshape weights, over the C++ ``animation/`` subsystem.

:class:`MarkerRetargeter` is built once per rig and marker layout and turns takes of marker
positions ``(T, m, 3)`` (NaN where a marker is missing) into weights ``(T, k)`` in [0, 1]:

- ``method="least-squares"`` — markers on a face shaped like the rig: per frame, bounded least
  squares on the rig's own marker displacements, ``‖A w − b‖² + λ_t ‖w − w_prev‖² + λ_s Σ w``,
  ``0 ≤ w ≤ 1``, with ``λ_t = temporal · s`` and ``λ_s = sparsity · s``, ``s = trace(AᵀA) / k``
  (so the options mean the same in any unit). Missing markers drop their rows. With
  ``smoothing="symmetric"`` the temporal term is symmetric instead and the take is one problem,
  ``Σ_t ‖A_t w_t − b_t‖² + λ_t Σ_{t≥1} ‖w_t − w_{t−1}‖² + λ_s Σ_t Σ_i w_{t,i}``, ``0 ≤ w ≤ 1``,
  with ``A_t, b_t`` each frame's present rows at the head motion of the causal pass, solved
  exactly (block principal pivoting with a block-tridiagonal Cholesky factorization), in chunks
  of ``chunk_frames`` frames with 64 frames of overlap on both sides.
- ``method="deng2006"`` — Deng et al. 2006's cross-mapping, for a performer whose face is not
  the rig's: the performer's marker displacements (from the performer's neutral) are reduced by
  PCA (the components explaining ``variance_kept`` = 99.9 % of the key poses' variance) and
  mapped to weights by RBF regression learned from ``key_poses=(frames (K, m, 3), weights (K, k))``:
  a Gaussian kernel ``exp(−r² / 2σ²)`` with σ the mean nearest-neighbour distance of the key poses
  in PCA space, plus an affine part, with a ridge ``ridge`` = 1e-6 on the kernel's unit diagonal.
  Output weights are clipped to [0, 1]. Missing markers are filled from the PCA basis (the
  coefficients are fitted to the present coordinates).

Both first remove the head's rigid motion: a robust (Welsch IRLS) rigid fit of the stable
markers onto their rest positions (the rig's marker vertices, or the performer's neutral);
least-squares then takes ``rigid_refinements`` Gauss–Newton steps (1) that solve the head's
motion and the weights together on all markers (stable markers move a little with ICT's
expressions, and a 0.3° tilt reads as 0.1 of weight). The stable markers are ``stable_markers``
or the least-moving quarter (at least 4) over the rig's targets.

:func:`propose_marker_layout` proposes ``count`` marker vertices on a rig.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np
import numpy.typing as npt

from .. import _core
from ._timeline import positive_number

__all__ = ["MarkerRetargeter", "MarkerSolution", "propose_marker_layout"]


@dataclass(frozen=True)
class MarkerSolution:
    """What :meth:`MarkerRetargeter.solve_detailed` returns, one row per frame.

    ``weights`` (T, k) in [0, 1]; ``head_rotation`` (T, 3, 3) and ``head_translation`` (T, 3),
    the head's rigid motion with ``frame ≈ R · rest + t`` (rest: the rig's marker vertices for
    least-squares, the performer's neutral for deng2006); ``residual`` (T,), the RMS over the
    present markers of the distance the fit leaves, in rig units (least-squares: ``|A w − b|``
    per marker; deng2006: the PCA fit's residual); ``missing`` (T,), markers missing (NaN) per
    frame; ``rejected`` (T,), with ``reject_outliers``: markers present but dropped as outliers (a
    residual above 5 × the MAD scale of the frame's residuals; the frame is solved without them).
    """

    weights: npt.NDArray[np.float64]
    head_rotation: npt.NDArray[np.float64]
    head_translation: npt.NDArray[np.float64]
    residual: npt.NDArray[np.float64]
    missing: npt.NDArray[np.int64]
    rejected: npt.NDArray[np.int64]


class MarkerRetargeter(_core._MarkerRetargeterBase):
    """Marker positions per frame to rig weights (the module docstring has the methods).

    ``MarkerRetargeter(neutral, targets, marker_vertices, method="least-squares", key_poses=None,
    performer_neutral=None, stable_markers=None, temporal=0.003, sparsity=0.0003, min_markers=None)``:
    neutral (n, 3) and targets (k, n, 3), full positions, k ≥ 1; marker_vertices (m,), m ≥ 4,
    distinct vertex indices (the vertex each marker sits on, in marker order); key_poses
    ``(frames (K, m, 3), weights (K, k))`` with K ≥ 2 and weights in [0, 1], for deng2006 only;
    performer_neutral (m, 3), the performer's markers at rest — deng2006: default the key pose
    whose weights are all zero; least-squares: for a performer whose face is not the rig's, the
    frames are read against it and the rig's marker motion is carried onto it by the similarity
    from it to the rig's markers (``performer_scale`` is that similarity's scale; without it the
    markers are taken to sit on the rig's own face); stable_markers, indices into the markers (≥ 3; default: the least-moving
    quarter, at least 4); temporal, sparsity ≥ 0 (least-squares, relative to trace(AᵀA)/k);
    min_markers, the fewest markers a frame may have present (default ⌈m/2⌉). Keyword-only:
    smoothing (least-squares: ``"causal"``, the default, pulls each frame towards the previous one;
    ``"symmetric"`` solves the take at once with the pull between neighbouring frames, at the head
    motion of the causal pass — see the module docstring), rigid_refinements (1), variance_kept
    (0.999), ridge (1e-6), reject_outliers (False: when True,
    least-squares drops markers whose residual exceeds 5 × the MAD scale of the frame's residuals
    and solves the frame again — for takes with mislabelled markers), chunk_frames (256: the take
    is solved in chunks of that many frames, in parallel; 0: as one chunk). Bad input: ValueError
    naming the argument. Immutable; ``solve`` may run from several threads (the GIL is released).
    """

    def __init__(self, neutral: Any, targets: Any, marker_vertices: Any, method: str = "least-squares",
                 key_poses: Optional[Tuple[Any, Any]] = None, performer_neutral: Any = None,
                 stable_markers: Any = None, temporal: float = 0.003, sparsity: float = 0.0003,
                 min_markers: Optional[int] = None, *, smoothing: str = "causal", rigid_refinements: int = 1,
                 variance_kept: float = 0.999, ridge: float = 1e-6, reject_outliers: bool = False,
                 chunk_frames: int = 256) -> None:
        key_frames = key_weights = None
        if key_poses is not None:
            if not isinstance(key_poses, (tuple, list)) or len(key_poses) != 2:
                raise ValueError("key_poses must be a pair (frames (K, m, 3), weights (K, k))")
            key_frames, key_weights = key_poses
        if min_markers is not None and (isinstance(min_markers, bool) or not isinstance(min_markers, (int, np.integer))):
            raise ValueError(f"min_markers must be an integer, got {min_markers!r}")
        if not isinstance(smoothing, str):
            raise ValueError(f"smoothing must be \"causal\" or \"symmetric\", got {smoothing!r}")
        if isinstance(chunk_frames, bool) or not isinstance(chunk_frames, (int, np.integer)):
            raise ValueError(f"chunk_frames must be an integer, got {chunk_frames!r}")
        super().__init__(neutral, targets, marker_vertices, method, key_frames, key_weights, performer_neutral,
                         stable_markers, float(temporal), float(sparsity),
                         None if min_markers is None else int(min_markers), int(rigid_refinements),
                         float(variance_kept), float(ridge), bool(reject_outliers), smoothing, int(chunk_frames))

    def solve(self, frames: Any, threads: int = 0) -> npt.NDArray[np.float64]:
        """(T, m, 3) marker positions (NaN: missing) -> (T, k) weights in [0, 1].

        threads: 0 uses every core; the result is bit-identical for any value. A frame with
        fewer than min_markers markers (or 3 stable markers) present is a ValueError naming it.
        """
        return self._solve(frames, threads)["weights"]

    def solve_detailed(self, frames: Any, threads: int = 0) -> MarkerSolution:
        """:meth:`solve` with the head's motion, the fit residual and the missing counts per frame."""
        return MarkerSolution(**self._solve(frames, threads))


def propose_marker_layout(neutral: Any, faces: Any, targets: Any, count: int = 60, *,
                          meters_per_unit: float = 0.01, noise: Optional[float] = None,
                          spacing: Optional[float] = None) -> npt.NDArray[np.int64]:
    """``count`` marker vertices on a rig: stable anchors, then the markers that tell its
    blendshapes apart best.

    neutral (n, 3), faces (f, 3) triangles, targets (k, n, 3) full positions; count ≥ 5. The rule
    (deterministic, straight-line distances on the neutral): candidates are the vertices off the
    mesh's boundary; ``max(4, count // 6)`` stable markers are spread by farthest-point sampling
    over the least-moving tenth of them (a vertex's motion: its largest displacement over the
    targets), from the least-moving one; then, one at a time, the candidate at least ``spacing``
    from every marker so far that most lowers the weights' summed posterior variance
    ``trace((AᵀA/σ² + I/v)⁻¹)`` (Bayesian A-optimal design: A the targets' displacements at the
    markers, σ = ``noise`` per coordinate, v = 1/30 the weights' prior variance).
    ``noise`` and ``spacing`` are in the rig's units; by default 1 mm and 8 mm in the unit
    ``meters_per_unit`` says (centimetres unless told).
    Returns (count,) int64 vertex indices, the stable markers first.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise ValueError(f"count must be an integer, got {count!r}")
    unit = positive_number(meters_per_unit, "meters_per_unit")
    noise = 0.001 / unit if noise is None else float(noise)
    spacing = 0.008 / unit if spacing is None else float(spacing)
    return _core._propose_marker_layout(neutral, faces, targets, int(count), noise, spacing)
