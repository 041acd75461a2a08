"""Dense correspondence between a source mesh of any topology and a reference mesh.

:class:`Correspondence` (a thin layer over the C++ ``_core._CorrespondenceBase``) holds, for every
source vertex, a point on the reference surface — ``reference_triangles`` (n,) and
``barycentric`` (n, 3) — whether the reference ``covered`` it, the similarity with
``source ≈ scale · rotation · reference + translation``, and ``fitted_reference``, the
reference neutral fitted onto the source (source frame, reference topology). It adds the fit's
``report`` and ``.npz`` files: :meth:`Correspondence.save` and :func:`load_correspondence`.

:func:`fit_correspondence` computes one from the two meshes alone (see its docstring).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

import numpy as np

from . import _core
from ._atomic import atomic_path

PathLike = Union[str, "os.PathLike[str]"]

#: The arrays of a saved correspondence, with their dtype kinds and ndim.
_FIELDS = {
    "reference_triangles": ("iu", 1),
    "barycentric": ("f", 2),
    "covered": ("b", 1),
    "scale": ("f", 0),
    "rotation": ("f", 2),
    "translation": ("f", 1),
    "fitted_reference": ("f", 2),
    "reference_faces": ("iu", 2),
}
_FORMAT = "blendcore.correspondence/1"


def _json_value(value: Any) -> Any:
    """numpy scalars and arrays in a report, as plain JSON values."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise ValueError(f"report: a correspondence report holds only JSON values, got {type(value).__name__}")


class Correspondence(_core._CorrespondenceBase):
    """For every source vertex, a point on the reference surface.

    ``Correspondence(reference_triangles, barycentric, covered, scale, rotation, translation,
    fitted_reference, reference_faces)`` builds one from arrays (every argument is checked;
    ValueError names the bad one): reference_triangles (n,) ints in [0, m_r); barycentric
    (n, 3), ≥ 0, rows summing to 1; covered (n,) bool; scale > 0; rotation (3, 3) proper;
    translation (3,); fitted_reference (n_r, 3) in the source frame; reference_faces (m_r, 3).

    Read-only properties: the arrays above, ``source_vertex_count``, ``reference_vertex_count``
    and ``report`` (the fit's quality figures, a dict; empty for one built by hand).
    ``sample(X)`` evaluates reference-vertex data (n_r, 3) or (k, n_r, 3) at the source
    vertices' points: (n, 3) or (k, n, 3).
    """

    def __init__(self, reference_triangles: Any, barycentric: Any, covered: Any, scale: float,
                 rotation: Any, translation: Any, fitted_reference: Any, reference_faces: Any,
                 report: Optional[Dict[str, Any]] = None) -> None:
        super().__init__(reference_triangles, barycentric, covered, float(scale), rotation,
                         translation, fitted_reference, reference_faces)
        self._report: Dict[str, Any] = dict(report or {})

    @classmethod
    def _from_core(cls, core: _core._CorrespondenceBase, report: Optional[Dict[str, Any]] = None) -> "Correspondence":
        """Wrap a correspondence computed in C++ (a copy) with its report."""
        out = cls.__new__(cls)
        _core._CorrespondenceBase.__init__(out, core)
        out._report = dict(report or {})
        return out

    @property
    def report(self) -> Dict[str, Any]:
        """The fit's quality figures (a copy): residual_median, residual_p95 (source units),
        covered_fraction, flipped_triangles, seconds, iterations, fitted/left components…;
        empty for a correspondence built by hand."""
        return dict(self._report)

    def save(self, path: PathLike) -> None:
        """Write the correspondence (and its report) to ``path`` as an uncompressed ``.npz``,
        atomically: a failed write leaves no partial file and never damages an existing one."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"{path}: a correspondence is saved as .npz, got suffix {path.suffix!r}")
        arrays = {name: getattr(self, name) for name in _FIELDS}
        arrays["scale"] = np.float64(self.scale)
        arrays["format"] = np.array(_FORMAT)
        arrays["report"] = np.array(json.dumps(self._report, sort_keys=True, default=_json_value))
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)
                f.flush()
                os.fsync(f.fileno())

    def __repr__(self) -> str:
        return (f"Correspondence(source_vertex_count={self.source_vertex_count}, "
                f"reference_vertex_count={self.reference_vertex_count}, "
                f"covered={int(np.count_nonzero(self.covered))}, scale={self.scale:.6g})")


def load_correspondence(path: PathLike) -> Correspondence:
    """Read a correspondence written by :meth:`Correspondence.save`. Every field is checked
    (present, dtype, shape, values); a problem raises ValueError naming the file and the field.
    A missing file raises FileNotFoundError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such correspondence file")
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as e:  # not a zip / npz
        raise ValueError(f"{path}: not a correspondence .npz file ({e})") from None
    with data:
        names = set(data.files)
        if "format" not in names or str(data["format"]) != _FORMAT:
            raise ValueError(f"{path}: field 'format' must be {_FORMAT!r} (not a blendcore "
                             f"correspondence file)")
        fields: Dict[str, np.ndarray] = {}
        for name, (kinds, ndim) in _FIELDS.items():
            if name not in names:
                raise ValueError(f"{path}: field {name!r} is missing")
            try:
                value = data[name]
            except Exception as e:
                raise ValueError(f"{path}: field {name!r} cannot be read ({e})") from None
            if value.dtype.kind not in kinds or value.ndim != ndim:
                raise ValueError(f"{path}: field {name!r} has dtype {value.dtype} and shape "
                                 f"{value.shape}; expected kind {kinds!r} with {ndim} dimension(s)")
            fields[name] = value
        report: Dict[str, Any] = {}
        if "report" in names:
            try:
                report = json.loads(str(data["report"]))
            except ValueError:
                raise ValueError(f"{path}: field 'report' is not valid JSON") from None
            if not isinstance(report, dict):
                raise ValueError(f"{path}: field 'report' must be a JSON object")
    try:
        return Correspondence(fields["reference_triangles"], fields["barycentric"], fields["covered"],
                              float(fields["scale"]), fields["rotation"], fields["translation"],
                              fields["fitted_reference"], fields["reference_faces"], report=report)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None


def fit_correspondence(source_V: Any, source_F: Any, reference_V: Any, reference_F: Any,
                       source_landmarks: Any = None, reference_landmarks: Any = None, *,
                       landmarks: Optional[Mapping[str, int]] = None, prepared: Any = None,
                       **options: Any) -> Correspondence:
    """Fit the reference neutral (reference_V (n_r, 3), reference_F (m_r, 3)) onto a source mesh
    of any topology, pose and units (source_V (n, 3), source_F (m, 3)); no input beyond the two
    meshes is needed.

    Stages (C++, the GIL released; see cpp/include/blendcore/correspondence/fit.hpp): a
    similarity (scale, rotation, translation) from principal axes with every sign choice, each
    refined by a scaled trimmed ICP; an embedded deformation graph (Sumner et al. 2007), then a
    per-vertex fit (Amberg et al. 2007), stiffness annealed, with robust matching (Welsch
    weights, normal and boundary rejection); every source vertex projected onto the fitted
    reference.

    ``source_landmarks`` / ``reference_landmarks``: optional equal-length integer lists of
    vertex indices, pair k = (source_landmarks[k], reference_landmarks[k]), used as soft
    constraints (and, from 3 pairs, for the initial similarity).

    ``landmarks``: the same by name, the fallback for a face the fit alone gets wrong (a
    stylized one): ``{"nose_tip": 1234, "chin": 56, ...}``, the source's vertex for any 3 or more
    of :data:`blendcore.named_landmarks.LANDMARK_NAMES` (eye corners, nose tip, mouth corners,
    chin; right and left the character's own). The reference's vertices for those names are the
    shipped ICT-FaceKit ones when the reference is ICT's face region (9,409 vertices, any unit
    or pose); for another reference pass ``reference_landmarks`` as a dict of the same names.
    ValueError for an unknown name (listing the valid ones), an index out of range (naming the
    landmark), fewer than 3 names, or ``landmarks`` together with ``source_landmarks``.

    ``prepared``: a :func:`prepare_fit_reference` of this very reference mesh (ValueError for
    another's), for fitting one reference onto many sources: the reference's own work (its
    mirror plane, moments, deformation graph) is then done once, not per source. The result is
    bit-identical to the fit without it.

    ``**options``: the fields of
    the C++ FitOptions (cpp/include/blendcore/correspondence/fit.hpp): node_count,
    graph_smoothness, rigidity_ratio, graph_iterations, settled_motion, graph_extrapolation, graph_min_sigma,
    graph_samples,
    vertex_stiffness, vertex_iterations, point_to_point, min_normal_cosine, landmark_weight,
    match_rims, rim_weight, reverse_share, reverse_samples, coverage_factor,
    min_coverage_distance, min_component_coverage, force, max_alignment_score,
    min_matched_fraction, max_residual_p95, max_flipped_fraction, max_deformation, profile_starts, threads.

    Returns a :class:`Correspondence` whose ``report`` holds residual_median and residual_p95
    (source units), covered_fraction, flipped_triangles, seconds, iterations, alignment_score,
    matched_fraction, deformation, scale, accepted, source_reoriented, the source's ``components`` (vertex_count, covered_fraction,
    fitted) with ``fitted_components`` / ``left_components`` (indices, largest component
    first: eyeballs, teeth… are usually left), and ``quality`` (the figures in words).

    Raises ValueError for bad arrays or landmarks (naming them) and for a source the reference
    cannot be fitted onto (not face-like, a sphere, a plane, most of it missing), with the
    fit-quality figures, unless ``force=True``. The result is bit-identical across runs and
    thread counts.
    """
    if landmarks is not None:
        from .named_landmarks import landmark_pairs

        if source_landmarks is not None:
            raise ValueError("landmarks (by name) and source_landmarks (indices) both given: give one")
        if reference_landmarks is not None and not isinstance(reference_landmarks, Mapping):
            raise ValueError("reference_landmarks must be a dict {name: vertex index} when landmarks names the "
                             f"source's, got {type(reference_landmarks).__name__}")
        source_landmarks, reference_landmarks = landmark_pairs(
            landmarks, len(np.asarray(source_V)), reference_V, reference_landmarks)
    elif isinstance(reference_landmarks, Mapping) or isinstance(source_landmarks, Mapping):
        raise ValueError("landmarks by name go in landmarks={name: source vertex} (with reference_landmarks="
                         "{name: reference vertex} for a reference other than ICT's); source_landmarks and "
                         "reference_landmarks alone are index lists")
    core, report = _core._fit_correspondence(source_V, source_F, reference_V, reference_F,
                                            source_landmarks, reference_landmarks, prepared=prepared, **options)
    return Correspondence._from_core(core, report)


#: The prepared reference side of the fit (C++ ``blendcore::FitReference``): made by
#: :func:`prepare_fit_reference`, passed as ``fit_correspondence(..., prepared=)``.
FitReference = _core.FitReference


def prepare_fit_reference(reference_V: Any, reference_F: Any, *, node_count: Optional[int] = None,
                          threads: int = 0) -> Any:
    """The reference's side of :func:`fit_correspondence`, prepared once for fitting it onto many
    sources (``fit_correspondence(..., prepared=...)``; the batch's workers keep one each).

    It holds the checked reference mesh (copied), its mean edge length and moments, its
    deformation graph for ``node_count`` nodes (default: the fit's; a fit with another
    ``node_count`` builds its own) and, from the first fit that needs it, its mirror plane (the
    start found from the source's own geometry; about a fifth of a fit at 10k vertices). Raises
    ValueError naming ``reference_V`` / ``reference_F`` for a bad mesh. Safe to share between
    threads.
    """
    kwargs: dict = {"threads": threads}
    if node_count is not None:
        kwargs["node_count"] = node_count
    return _core.FitReference(reference_V, reference_F, **kwargs)
