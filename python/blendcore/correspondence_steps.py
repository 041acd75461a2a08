"""The command line's steps around a correspondence (``blendcore.fit_correspondence``): fit one
with progress lines and a one-paragraph quality report, or load a saved one and check that it
belongs to this source and this reference.

Units: the fit's residuals are in the source's units; the report also gives them in millimetres
with the unit guessed from the source's size (:func:`blendcore.contact_shapes.guess_unit_mm`),
and says so.
"""

from __future__ import annotations

import inspect
import sys
import time
from pathlib import Path
from typing import Any, Callable, Optional, TextIO

import numpy as np

from .contact_shapes import guess_unit_mm
from .rig import BlendshapeSet

UNIT_NAMES = {1.0: "millimetres", 10.0: "centimetres", 100.0: "decimetres", 1000.0: "metres"}


class CorrespondenceError(ValueError):
    """The correspondence could not be fitted, or a saved one does not fit these meshes."""


def _accepts(function: Callable[..., Any], keyword: str) -> bool:
    try:
        parameters = inspect.signature(function).parameters
    except (TypeError, ValueError):  # a pybind11 function: look at its docstring
        return f"{keyword}:" in (getattr(function, "__doc__", "") or "")
    return keyword in parameters or any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())


def _figure(report: dict, key: str) -> float:
    try:
        return float(report[key])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def describe_fit(corr: Any, source_V: np.ndarray) -> str:
    """Two lines on a fit's quality: residual median and 95th percentile in source units and in
    mm (unit guessed from the source's size), the covered fraction, flipped triangles, the
    similarity's scale, the seconds it took."""
    report = dict(getattr(corr, "report", {}) or {})
    unit = guess_unit_mm(source_V)
    median, p95 = _figure(report, "residual_median"), _figure(report, "residual_p95")
    covered = _figure(report, "covered_fraction")
    if not np.isfinite(covered):
        covered = float(np.mean(np.asarray(corr.covered, dtype=bool)))
    flipped = report.get("flipped_triangles", "?")
    seconds = _figure(report, "seconds")
    unit_name = UNIT_NAMES.get(unit, f"units of {unit:g} mm")
    return (f"  fit quality: residual median {median:.3g}, 95th percentile {p95:.3g} (source units; "
            f"{median * unit:.2g} / {p95 * unit:.2g} mm taking the source as {unit_name}, from its size)\n"
            f"  {covered:.1%} of the source covered by the reference, {flipped} flipped triangles, "
            f"scale {float(corr.scale):.4g} source units per reference unit"
            + (f", {seconds:.2f} s" if np.isfinite(seconds) else ""))


def fit(reference: BlendshapeSet, source: BlendshapeSet, source_landmarks: Optional[np.ndarray] = None,
        reference_landmarks: Optional[np.ndarray] = None, force: bool = False, stream: TextIO = sys.stderr,
        label: str = "source") -> Any:
    """``bc.fit_correspondence`` of the reference neutral onto the source neutral, with progress
    lines on ``stream``. Raises CorrespondenceError with the fit's reason (and its figures) when
    the fit fails or is poor and ``force`` is off."""
    import blendcore as bc

    if not hasattr(bc, "fit_correspondence"):
        raise CorrespondenceError("this build of blendcore has no fit_correspondence: the source's topology "
                                  "differs from the reference's, so a correspondence is needed")
    kwargs: dict = {}
    if source_landmarks is not None or reference_landmarks is not None:
        kwargs["source_landmarks"] = source_landmarks
        kwargs["reference_landmarks"] = reference_landmarks if reference_landmarks is not None else source_landmarks
    if force:
        kwargs["force"] = True
    start = time.perf_counter()
    if _accepts(bc.fit_correspondence, "progress"):
        last = [""]

        def progress(*args: Any, **_: Any) -> None:
            text = " ".join(str(a) for a in args if isinstance(a, str)) or " ".join(f"{a:.0%}" if isinstance(
                a, float) else str(a) for a in args)
            if text and text != last[0]:
                last[0] = text
                print(f"  … {text} ({time.perf_counter() - start:.1f} s)", file=stream, flush=True)
        kwargs["progress"] = progress
    landmarks = "" if "source_landmarks" not in kwargs else f", {len(kwargs['source_landmarks'])} landmarks"
    print(f"fitting a correspondence: the reference ({reference.vertex_count} vertices) onto the {label} "
          f"({source.vertex_count} vertices{landmarks}) …", file=stream, flush=True)
    try:
        corr = bc.fit_correspondence(source.neutral, source.triangles, reference.neutral, reference.triangles,
                                     **kwargs)
    except ValueError as err:
        hint = "" if force else " (--force accepts a poor fit)"
        raise CorrespondenceError(f"the correspondence fit failed: {' '.join(str(err).split())}{hint}") from err
    print(f"fitted in {time.perf_counter() - start:.2f} s", file=stream, flush=True)
    return corr


def load(path: Path, source: BlendshapeSet, reference: BlendshapeSet) -> Any:
    """A saved correspondence (``bc.load_correspondence``), checked against the source's and the
    reference's vertex counts (CorrespondenceError naming the file otherwise)."""
    import blendcore as bc

    if not Path(path).is_file():
        raise FileNotFoundError(f"{path}: no such file")
    corr = bc.load_correspondence(path)
    n = len(np.asarray(corr.barycentric))
    n_r = len(np.asarray(corr.fitted_reference))
    if n != source.vertex_count or n_r != reference.vertex_count:
        raise CorrespondenceError(f"{path}: the correspondence maps {n} source vertices onto {n_r} reference "
                                  f"vertices, but the source has {source.vertex_count} and the reference "
                                  f"{reference.vertex_count} (was it fitted for these meshes?)")
    return corr
