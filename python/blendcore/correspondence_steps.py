"""The command line's steps around a correspondence (``blendcore.fit_correspondence``): fit one
with progress lines and a one-paragraph quality report, or load a saved one and check that it
belongs to this source and this reference.

Units: the fit's residuals are in the source's units; the report also gives them in millimetres,
with the source's unit as its file or ``--units`` says, or else as the fit's similarity scale
implies it (:func:`blendcore.units.unit_from_scale`: a face is about the reference's size), and
says which.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path
from typing import Any, Optional, TextIO

import numpy as np

from .rig import BlendshapeSet
from .units import FoundUnit, describe_unit, unit_from_scale


class CorrespondenceError(ValueError):
    """The correspondence could not be fitted, or a saved one does not fit these meshes."""


def _figure(report: dict, key: str) -> float:
    try:
        return float(report[key])
    except (KeyError, TypeError, ValueError):
        return float("nan")


def source_unit(corr: Any, reference_meters_per_unit: Optional[float], given: Optional[FoundUnit] = None) -> FoundUnit:
    """The source's unit: ``given`` (its file's, or ``--units``) when there is one, else the one
    the fit's similarity scale implies (:func:`blendcore.units.unit_from_scale`), the reference
    taken as centimetres (ICT-FaceKit's) when its unit is unknown."""
    if given is not None:
        return given
    return unit_from_scale(float(corr.scale), reference_meters_per_unit or 0.01)


def describe_fit(corr: Any, source_V: np.ndarray, unit: Optional[FoundUnit] = None,
                 reference_meters_per_unit: Optional[float] = None) -> str:
    """A few lines on a fit's quality: residual median and 95th percentile in source units and in
    mm, the source's unit (``unit``, else from the fit's scale: :func:`source_unit`), the covered
    fraction, flipped triangles, the similarity's scale, the seconds it took."""
    report = dict(getattr(corr, "report", {}) or {})
    found = source_unit(corr, reference_meters_per_unit, unit)
    mm = found.meters_per_unit * 1e3
    median, p95 = _figure(report, "residual_median"), _figure(report, "residual_p95")
    covered = _figure(report, "covered_fraction")
    if not np.isfinite(covered):
        covered = float(np.mean(np.asarray(corr.covered, dtype=bool)))
    flipped = report.get("flipped_triangles", "?")
    seconds = _figure(report, "seconds")
    lines = [f"  fit quality: residual median {median:.3g}, 95th percentile {p95:.3g} (source units; "
             f"{median * mm:.2g} / {p95 * mm:.2g} mm in {describe_unit(found.meters_per_unit)})",
             f"  {covered:.1%} of the source covered by the reference, {flipped} flipped triangle"
             f"{'' if flipped == 1 else 's'}, "
             f"scale {float(corr.scale):.4g} source units per reference unit"
             + (f", {seconds:.2f} s" if np.isfinite(seconds) else ""),
             f"  source unit: {found.sentence()}"]
    fitted, left = report.get("fitted_components"), report.get("left_components")
    if isinstance(fitted, (list, tuple)) and isinstance(left, (list, tuple)) and left:
        components = report.get("components") or []
        left_vertices = sum(int(components[i].get("vertex_count", 0)) for i in left
                            if isinstance(i, int) and i < len(components) and isinstance(components[i], dict))
        lines.append(f"  fitted {len(fitted)} of {len(fitted) + len(left)} connected components; left "
                     f"{len(left)} ({left_vertices} vertices: eyeballs, teeth, lashes … do not move)")
    quality = report.get("quality")
    if isinstance(quality, str) and quality.strip():
        lines.append(f"  {' '.join(quality.split())}")
    return "\n".join(lines)


def fit(reference: BlendshapeSet, source: BlendshapeSet, source_landmarks: Optional[np.ndarray] = None,
        reference_landmarks: Optional[np.ndarray] = None, force: bool = False, stream: Optional[TextIO] = None,
        label: str = "source", prepared: Any = None) -> Any:
    """``bc.fit_correspondence`` of the reference neutral onto the source neutral, with progress
    lines on ``stream``. Raises CorrespondenceError with the fit's reason (and its figures) when
    the fit fails or is poor and ``force`` is off. ``stream``: None for the sys.stderr of the call
    (not of the import: a test's captured stream, a redirected one). ``prepared``: the
    reference's ``bc.prepare_fit_reference`` (a :class:`blendcore.PreparedReference` keeps one)."""
    import blendcore as bc

    stream = sys.stderr if stream is None else stream

    kwargs: dict = {}
    if source_landmarks is not None or reference_landmarks is not None:
        kwargs["source_landmarks"] = source_landmarks
        kwargs["reference_landmarks"] = reference_landmarks if reference_landmarks is not None else source_landmarks
    if force:
        kwargs["force"] = True
    if prepared is not None:
        kwargs["prepared"] = prepared
    start = time.perf_counter()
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


#: The report key under which the command line records the reference's unit at fit time.
REFERENCE_UNIT_KEY = "reference_meters_per_unit"


def with_reference_unit(corr: Any, reference_meters_per_unit: float) -> Any:
    """A copy of ``corr`` whose report records the unit the reference was in when it was fitted
    (its ``scale`` is in source units per that unit), so that :func:`load` can rescale it for a
    reference brought to another unit."""
    import blendcore as bc

    report = dict(corr.report)
    report[REFERENCE_UNIT_KEY] = float(reference_meters_per_unit)
    return bc.Correspondence(corr.reference_triangles, corr.barycentric, corr.covered, corr.scale, corr.rotation,
                             corr.translation, corr.fitted_reference, corr.reference_faces, report=report)


def load(path: Path, source: BlendshapeSet, reference: BlendshapeSet,
         reference_meters_per_unit: Optional[float] = None) -> Any:
    """A saved correspondence (``bc.load_correspondence``), checked against the source's and the
    reference's vertex counts (CorrespondenceError naming the file otherwise). When it records
    the reference's unit at fit time (:func:`with_reference_unit`) and ``reference_meters_per_unit``
    (the unit the reference is in now) differs, its scale is converted: source units per reference
    unit now."""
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
    then = corr.report.get(REFERENCE_UNIT_KEY)
    if reference_meters_per_unit is not None and isinstance(then, (int, float)) and then > 0 and \
            not math.isclose(then, reference_meters_per_unit, rel_tol=1e-12):
        # source ≈ s·R·ref_then + t and ref_then = ref_now · (now / then)
        scale = float(corr.scale) * reference_meters_per_unit / then
        report = {**corr.report, REFERENCE_UNIT_KEY: float(reference_meters_per_unit)}
        corr = bc.Correspondence(corr.reference_triangles, corr.barycentric, corr.covered, scale, corr.rotation,
                                 corr.translation, corr.fitted_reference, corr.reference_faces, report=report)
    return corr


def similarity(reference_V: np.ndarray, source_V: np.ndarray):
    """(scale, R, t) of the least-squares similarity source ≈ scale·R·reference + t between two
    meshes with the same vertices (Umeyama 1991: SVD of the cross-covariance, det(R) = +1)."""
    X = np.asarray(reference_V, np.float64)
    Y = np.asarray(source_V, np.float64)
    mx, my = X.mean(axis=0), Y.mean(axis=0)
    A, B = X - mx, Y - my
    U, S, Vt = np.linalg.svd(B.T @ A / len(X))
    D = np.eye(3)
    D[2, 2] = np.sign(np.linalg.det(U @ Vt)) or 1.0
    R = U @ D @ Vt
    var = (A ** 2).sum() / len(X)
    scale = float((S * np.diag(D)).sum() / var) if var > 0 else 1.0
    return scale, R, my - scale * R @ mx


def posed_like_the_reference(scale: float, R: np.ndarray, tolerance_degrees: float = 10.0,
                             tolerance_scale: float = 1.5) -> bool:
    """Whether a similarity is close enough to the identity to be a face of another shape in the
    same pose and unit: rotated by at most ``tolerance_degrees`` and scaled by at most a factor
    ``tolerance_scale`` either way (heads differ in size; a unit change is a factor of 10)."""
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))
    return 1.0 / tolerance_scale <= scale <= tolerance_scale and angle <= tolerance_degrees


def same_topology_correspondence(source: BlendshapeSet, reference: BlendshapeSet) -> Optional[Any]:
    """For a source with the reference's vertices and triangles but another pose or unit (a
    copy in millimetres, rotated): the vertex-to-vertex correspondence with the rotation that
    aligns the two neutrals (Umeyama) and the power of ten nearest to their scale ratio (the
    unit), so the motion is applied in the reference's frame and rotates and scales with the
    source. None when the source is posed and scaled like the reference (the
    methods then work on it directly)."""
    import blendcore as bc

    scale, R, t = similarity(reference.neutral, source.neutral)
    if posed_like_the_reference(scale, R):
        return None
    # keep the unit, not the size: a smaller head in millimetres is scaled by 10, not by 8.6 (the
    # methods map the reference's motion back through the scale, and a head's size is its own)
    unit = 10.0 ** round(math.log10(scale))
    t = source.neutral.mean(axis=0) - unit * R @ reference.neutral.mean(axis=0)
    scale = unit
    F = np.asarray(reference.triangles, np.int64)
    n = reference.vertex_count
    triangle = np.zeros(n, np.int64)
    corner = np.zeros(n, np.int64)
    seen = np.zeros(n, bool)
    for k in range(3):  # the first triangle of each vertex, and which corner it is there
        first = np.full(n, -1)
        order = np.arange(len(F))[::-1]
        first[F[order, k]] = order
        new = (first >= 0) & ~seen
        triangle[new], corner[new] = first[new], k
        seen |= new
    barycentric = np.zeros((n, 3))
    barycentric[np.arange(n), corner] = 1.0
    return bc.Correspondence(triangle, barycentric, seen, scale, R, t, source.neutral, F)
