"""``bc.transfer_rig``: the one pipeline of a rig transfer, which the command line, the Blender
add-on and the batch command all call.

A transfer, step by step:

1. **Units.** A file that says its unit keeps it (glTF: metres; USD: metersPerUnit). A source
   whose file does not (OBJ, PLY …) is in ``units``, or else in the unit the correspondence
   fit's scale implies (a face is about the reference's size: :func:`blendcore.units.unit_from_scale`),
   or, for a method with no correspondence, the one its size implies. A reference whose file
   does not say is in ``reference_units`` or the unit its size implies (ICT-FaceKit: cm). The
   reference is brought to the source's unit when that is known before the transfer; when it
   is found by the fit, the reference stays in its own and the fit's similarity relates the
   two. The new rig is in the source's unit.
2. **Correspondence** (methods that map vertex to vertex): a saved one, or the reference's own
   topology in another pose or unit, or a fit of the reference's skin onto the source's skin.
3. **Contact shapes** (the default contact-aware method): the reference targets that close
   the lids or lips, found in the rig unless given.
4. **Transfer** every shape (and USD inbetween) onto the source's skin, in blocks.
5. **Parts** (a character of several parts: eyeballs, teeth, lashes …): each part classified
   by where it sits against the fitted face (:mod:`blendcore.parts`) and moved the way a rigger
   would make it: riding the skin, following the jaw, staying with the skull or the eyes.

Everything a caller reports comes back in :class:`TransferReport`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import methods as registry
from .character import Character, Part
from .rig import BlendshapeSet, Inbetween
from .units import FoundUnit, unit_from_scale, unit_from_size

#: ``progress(stage, done, total)``: stage is ``"fit"``, ``"transfer"`` or ``"parts"``; called
#: with done = 0 when a stage starts and done = total when it ends.
Progress = Callable[[str, int, int], None]
#: ``log(line)``: a line of what the pipeline is doing (the command line prints them).
Log = Callable[[str], None]

RigLike = Union[str, Path, BlendshapeSet, Character, "PreparedReference"]
SourceLike = Union[str, Path, Sequence[Union[str, Path]], BlendshapeSet, Character]
Landmarks = Union[None, Mapping[str, int], Sequence[int], np.ndarray]


class TransferRigError(ValueError):
    """A rig transfer that cannot be done: the message names the input and the problem."""


@dataclass
class TransferReport:
    """What :func:`transfer_rig` did.

    Attributes:
        method: the transfer method's name.
        shapes: the shape names transferred.
        correspondence: the correspondence used (fitted, loaded or of the reference's own
            topology), or None (the reference's topology and pose, or a method without one).
        correspondence_origin: ``"fitted"``, ``"loaded"``, ``"reference frame"`` (the
            reference's topology in another pose or unit) or ``"none"``.
        fit_summary: the fit's quality paragraph (:func:`blendcore.correspondence_steps.describe_fit`),
            empty when nothing was fitted.
        source_unit / reference_unit: the units and how each was found.
        converted_reference: the reference was brought to the source's unit.
        reference_meters_per_unit: the unit the reference was in for the transfer and the
            correspondence (the correspondence's scale is source units per this unit).
        contact_shapes: the contact-aware method's contact shapes.
        parts: ``{part name: kind}`` of the new character (:data:`blendcore.character.PART_KINDS`);
            kind None: left unkeyed (see ``warnings``).
        part_sources: ``{part name: how its kind was found}`` (``"given"``, ``"name"``, ``"place"`` …).
        part_nearest: ``{part name: (the nearest reference part, its median distance as a share of
            the reference face's size)}`` for the parts placed against the reference's.
        warnings: what a user should know (a part that could not be placed …).
        seconds: ``{"read", "fit", "setup", "transfer", "parts"}`` wall times.
        source_vertices / source_triangles / reference_vertices: the skins' sizes.
        inbetweens: how many USD inbetween shapes were transferred.
    """

    method: str
    shapes: List[str]
    correspondence: Optional[Any] = None
    correspondence_origin: str = "none"
    fit_summary: str = ""
    source_unit: Optional[FoundUnit] = None
    reference_unit: Optional[FoundUnit] = None
    converted_reference: bool = False
    reference_meters_per_unit: Optional[float] = None
    contact_shapes: List[str] = field(default_factory=list)
    parts: Dict[str, Optional[str]] = field(default_factory=dict)
    part_sources: Dict[str, str] = field(default_factory=dict)
    part_nearest: Dict[str, Tuple[str, float]] = field(default_factory=dict)
    warnings: List[str] = field(default_factory=list)
    seconds: Dict[str, float] = field(default_factory=dict)
    source_vertices: int = 0
    source_triangles: int = 0
    reference_vertices: int = 0
    inbetweens: int = 0

    def as_dict(self) -> Dict[str, Any]:
        """A JSON-ready summary (the batch report's row): figures, not arrays."""
        report = dict(getattr(self.correspondence, "report", {}) or {}) if self.correspondence is not None else {}
        fit = {k: v for k, v in report.items() if isinstance(v, (int, float, str, bool))}
        return {
            "method": self.method, "shapes": list(self.shapes), "correspondence": self.correspondence_origin,
            "fit": fit, "source_meters_per_unit": None if self.source_unit is None else self.source_unit.meters_per_unit,
            "source_unit_origin": None if self.source_unit is None else self.source_unit.origin,
            "reference_meters_per_unit": None if self.reference_unit is None else self.reference_unit.meters_per_unit,
            "contact_shapes": list(self.contact_shapes), "parts": dict(self.parts),
            "part_sources": dict(self.part_sources),
            "part_nearest": {k: [v[0], float(v[1])] for k, v in self.part_nearest.items()},
            "warnings": list(self.warnings),
            "seconds": dict(self.seconds), "source_vertices": self.source_vertices,
            "source_triangles": self.source_triangles, "reference_vertices": self.reference_vertices,
        }


# --- inputs ----------------------------------------------------------------------------------
def _as_character(value: Any, what: str, neutral: Optional[str] = None) -> Character:
    if isinstance(value, Character):
        return value
    if isinstance(value, BlendshapeSet):
        return Character.of_mesh(value)
    if isinstance(value, (str, Path)):
        path = Path(value)
        if what == "reference" and not path.exists() and str(value) in _reference_names():
            from .reference_rigs import reference_rig
            return reference_rig(str(value))
        return _read_character([path], neutral)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, (str, Path)) for v in value):
        return _read_character([Path(v) for v in value], neutral)
    raise TypeError(f"{what}: expected a path, a BlendshapeSet or a Character, got {type(value).__name__}")


def _reference_names() -> Sequence[str]:
    from .reference_rigs import REFERENCE_RIGS

    return tuple(REFERENCE_RIGS)


def _read_character(paths: Sequence[Path], neutral: Optional[str]) -> Character:
    from .formats.character_io import read_character

    return read_character(paths if len(paths) > 1 else paths[0], neutral=neutral)


def _label(value: Any, default: str) -> str:
    if isinstance(value, (str, Path)):
        return str(value)
    if isinstance(value, (list, tuple)) and value:
        return ", ".join(str(v) for v in value)
    return default


def _found(unit: Optional[float], origin: str, option: str = "--units") -> Optional[FoundUnit]:
    if unit is None:
        return None
    unit = float(unit)
    if not (math.isfinite(unit) and unit > 0):
        raise ValueError(f"{option.lstrip('-').replace('-', '_')}: a unit is a positive number of metres, got {unit!r}")
    return FoundUnit(unit, origin, option=option)


# --- a reference read once, for many transfers ------------------------------------------------
class PreparedReference:
    """A reference rig read once for many :func:`transfer_rig` calls (the batch's workers keep
    one per process): the character, and the contact shapes found in it, remembered for each
    unit the reference was brought to. Passing it as ``reference`` gives exactly the result the
    reference itself gives: the same arrays, the same contact-shape search, only not repeated.

    What is kept: the reference read (and parsed), its contact shapes, and the correspondence
    fit's reference side (:func:`blendcore.prepare_fit_reference`: its checked mesh, moments,
    deformation graph and mirror plane), once for each unit the reference was brought to. What
    is not: the source's factorization (it depends on the source).

    Attributes:
        label: the reference's path or name, for messages.
        character: the reference as read.
        contact_searches: how many times contact shapes were searched (once per unit and
            ``contact_unit_mm`` asked for; the batch's tests count it).
        fit_preparations: how many times the fit's reference side was prepared (once per
            reference mesh the fit was given: per unit).
    """

    def __init__(self, reference: Union[str, Path, BlendshapeSet, Character], neutral: Optional[str] = None) -> None:
        self.label = _label(reference, "the reference")
        self.character = _as_character(reference, "reference", neutral)
        self.contact_searches = 0
        self.fit_preparations = 0
        self._contact: Dict[Tuple[float, float, Optional[float]], List[str]] = {}
        self._fit: Dict[bytes, Any] = {}

    def _fit_reference(self, rig: BlendshapeSet) -> Any:
        """The fit's reference side (a ``blendcore.FitReference``) of this rig's neutral, made
        once per neutral (the reference in each unit asked for), keyed by its exact arrays."""
        from .correspondence import prepare_fit_reference

        vertices = np.ascontiguousarray(rig.neutral, dtype=np.float64)
        faces = np.ascontiguousarray(rig.triangles, dtype=np.int64)
        key = hashlib.blake2b(vertices.tobytes() + b"|" + faces.tobytes(), digest_size=16).digest()
        if key not in self._fit:
            self.fit_preparations += 1
            self._fit[key] = prepare_fit_reference(vertices, faces)
        return self._fit[key]

    def _contact_shapes(self, rig: BlendshapeSet, key: Tuple[float, float, Optional[float]],
                        unit_mm: Optional[float]) -> List[str]:
        if key not in self._contact:
            self.contact_searches += 1
            self._contact[key] = _contact_shapes(rig, None, unit_mm, self.label)
        return list(self._contact[key])

    def __repr__(self) -> str:
        return f"PreparedReference({self.label!r}, {self.character!r})"


# --- the pipeline ----------------------------------------------------------------------------
def transfer_rig(reference: RigLike, source: SourceLike, *, method: str = registry.DEFAULT_METHOD,
                 shapes: Optional[Sequence[str]] = None, correspondence: Union[None, str, Path, Any] = None,
                 landmarks: Landmarks = None, reference_landmarks: Landmarks = None,
                 units: Optional[float] = None, reference_units: Optional[float] = None, force: bool = False,
                 contact_shapes: Optional[Sequence[str]] = None, contact_unit_mm: Optional[float] = None,
                 lam: Optional[float] = None, weighting: Optional[str] = None, ordering: Optional[str] = None,
                 absolute: bool = False, source_keys: Optional[RigLike] = None,
                 parts: Optional[Mapping[str, str]] = None, neutral: Optional[str] = None,
                 align_same_topology: bool = True, split_components: bool = True, batch: int = 8,
                 progress: Optional[Progress] = None, log: Optional[Log] = None) -> Tuple[Character, TransferReport]:
    """Transfer a reference rig's shapes onto a new character, every part of it.

    Args:
        reference: the reference rig: a path (any rig format, or an OBJ folder), a shipped
            reference by name (``"ict"``: :func:`blendcore.reference_rig`), a BlendshapeSet, a
            Character (with its parts), or a :class:`PreparedReference` (read once for many
            calls).
        source: the new character: a path, several paths (their parts together), a
            BlendshapeSet or a Character. Its targets, if any, are ignored.
        method: a name of :func:`blendcore.methods.available_methods` (default contact-aware).
        shapes: only these reference shapes, in this order.
        correspondence: a saved correspondence (``.npz`` path or a ``bc.Correspondence``) of
            this source's skin onto this reference's skin; None: fit one when needed.
        landmarks: the fit's landmarks: named (``{"nose_tip": 1234, …}``, the reference's from
            ``reference_landmarks`` or, for ICT's face, the shipped ones) or vertex indices
            (with ``reference_landmarks`` the reference's indices, or the same indices). Also
            the landmarks of expression-cloning.
        units / reference_units: metres per unit of a source / reference whose file does not say.
        force: accept a correspondence fit that measures poor.
        contact_shapes: contact-aware: the reference shapes in which lids and lips touch
            (default: found in the rig; ``[]``: none).
        contact_unit_mm: contact-aware: millimetres per unit of the reference for finding the
            contact shapes (default: guessed from its size, :mod:`blendcore.contact_shapes`).
        lam, weighting, ordering, absolute: the paper's method (structure-aware) only.
        source_keys: example-based: key shapes sculpted for the source.
        parts: ``{part name: kind}`` overriding the classification of the source's parts
            (:data:`blendcore.character.PART_KINDS`).
        neutral: OBJ-folder inputs: the neutral's file name.
        split_components: a source of one mesh with small separate components (eyeballs,
            teeth, lashes in the head's mesh) is transferred as parts: the fit on its skin alone,
            the components moved as parts, all joined back into the one mesh
            (:mod:`blendcore.parts.components`). False fits and transfers the mesh whole.
        align_same_topology: a source with the reference's topology in another pose or unit is
            transferred in the reference's frame (the motion turns and scales with the source);
            False takes both meshes as given (the Blender add-on's world space).
        batch: shapes solved together between two progress calls.
        progress, log: see :data:`Progress` and :data:`Log`.

    Returns:
        ``(rig, report)``: the new character with the reference's shapes on every part that
        could be placed, in the source's unit, and a :class:`TransferReport`.

    Raises:
        FileNotFoundError: a missing file. ValueError (:class:`TransferRigError` or the
        correspondence's) naming the argument and the problem. KeyError for an unknown method
        or shape.
    """
    from . import correspondence_steps as steps

    say: Log = log or (lambda line: None)
    report_progress: Progress = progress or (lambda stage, done, total: None)
    if batch < 1:
        raise ValueError(f"batch must be at least 1, got {batch}")
    available = registry.available_methods()
    if method not in available:
        raise KeyError(f"unknown method {method!r} (available: {', '.join(available)})")
    entry = available[method]
    source_label = _label(source, "the source")
    prepared = reference if isinstance(reference, PreparedReference) else None
    reference_label = prepared.label if prepared is not None else _label(reference, "the reference")
    paper_only = [name for name, given in (("lam", lam is not None), ("weighting", weighting is not None),
                                           ("ordering", ordering is not None), ("absolute", absolute)) if given]
    if paper_only and method != "structure-aware":
        raise TransferRigError(f"{', '.join(paper_only)}: options of the structure-aware method (the paper's), "
                               f"not of {method}")
    if (contact_shapes is not None or contact_unit_mm is not None) and method != "contact-aware":
        raise TransferRigError(f"contact_shapes: an option of the contact-aware method, not of {method}")
    if correspondence is not None and not entry.uses_correspondence:
        raise TransferRigError(f"correspondence: the {method} method takes none (the ones that do: "
                               f"{', '.join(m.name for m in available.values() if m.uses_correspondence)})")

    seconds: Dict[str, float] = {"read": 0.0, "fit": 0.0, "setup": 0.0, "transfer": 0.0, "parts": 0.0}
    start = time.perf_counter()
    reference_character = prepared.character if prepared is not None else _as_character(reference, "reference",
                                                                                         neutral)
    source_character = _as_character(source, "source", neutral).without_targets()
    seconds["read"] = time.perf_counter() - start
    join = None
    if split_components:
        from .parts.components import split_components as split

        pieces = split(source_character)
        if pieces is not None and _matches_whole(correspondence, source_character):
            pieces = None  # a correspondence of the whole mesh: transfer it whole, as it was fitted
        if pieces is not None:
            from .parts.components import skin_indices

            whole_count = source_character.parts[0].vertex_count
            source_character, join, skin_used = pieces
            if landmarks is not None:  # the source's landmarks are the whole mesh's vertices
                landmarks = skin_indices(dict(landmarks) if isinstance(landmarks, Mapping) else landmarks,
                                         skin_used, whole_count)
    if parts:
        from .character import check_kind

        for name, kind in dict(parts).items():
            check_kind(kind, f"parts[{name!r}]")
            if name not in source_character.part_names:
                raise TransferRigError(f"parts: the character has no part called {name!r} (it has "
                                       f"{', '.join(source_character.part_names)})")
        source_character = source_character.with_kinds(dict(parts))
    source_skin_index = source_character.skin_index
    source_mesh = source_character.parts[source_skin_index].mesh
    if source_mesh.meters_per_unit is None and source_character.meters_per_unit is not None:
        source_mesh = source_mesh._replace(meters_per_unit=source_character.meters_per_unit)
    whole_rig = reference_character.skin.mesh
    if whole_rig.meters_per_unit is None and reference_character.meters_per_unit is not None:
        whole_rig = whole_rig._replace(meters_per_unit=reference_character.meters_per_unit)

    # 1. units
    if whole_rig.meters_per_unit is not None:
        reference_unit = FoundUnit(whole_rig.meters_per_unit, "file")
    elif reference_units is not None:
        reference_unit = _found(reference_units, "--units", option="--reference-units")
    else:
        reference_unit = dataclasses.replace(unit_from_size(whole_rig.neutral), option="--reference-units")
    source_found: Optional[FoundUnit] = None
    if source_mesh.meters_per_unit is not None:
        source_found = FoundUnit(source_mesh.meters_per_unit, "file")
    elif units is not None:
        source_found = _found(units, "--units")
    elif not entry.uses_correspondence:
        source_found = unit_from_size(source_mesh.neutral)
    elif correspondence is None and registry.same_topology(source_mesh, whole_rig):
        # the reference's mesh: the similarity between the two neutrals says the unit (and the
        # reference is then converted, so a source of the reference's size and pose is
        # transferred directly, not through a correspondence)
        source_found = unit_from_scale(steps.similarity(whole_rig.neutral, source_mesh.neutral)[0],
                                       reference_unit.meters_per_unit, origin="similarity")
    # until the fit says, the source is taken in the reference's unit (nothing is converted)
    source_mesh = source_mesh._replace(meters_per_unit=(source_found or reference_unit).meters_per_unit)
    reference_character = _reference_in(reference_character, reference_unit.meters_per_unit,
                                        source_mesh.meters_per_unit)
    whole_rig = reference_character.skin.mesh
    try:
        rig = whole_rig.select(list(shapes)) if shapes is not None else whole_rig
    except KeyError as err:
        raise KeyError(f"{reference_label}: {err.args[0]}") from None
    if len(rig) == 0:
        raise TransferRigError(f"{reference_label}: the reference rig has no blendshapes")

    # 2. options and the correspondence
    options = registry.TransferOptions(lam=1.0 if lam is None else float(lam), weighting=weighting or "uniform",
                                       absolute=bool(absolute), ordering=ordering or "auto")
    fit_landmarks = _landmark_arrays(landmarks, reference_landmarks, source_mesh, rig)
    options.source_landmarks, options.reference_landmarks = fit_landmarks
    origin = "none"
    fit_summary = ""
    corr = None
    if entry.uses_correspondence:
        if correspondence is not None:
            if isinstance(correspondence, (str, Path)):
                corr = steps.load(Path(correspondence), source_mesh, rig, whole_rig.meters_per_unit)
            else:
                corr = _checked_correspondence(correspondence, source_mesh, rig)
            origin = "loaded"
        elif registry.same_topology(source_mesh, rig):
            corr = steps.same_topology_correspondence(source_mesh, rig) if align_same_topology else None
            if corr is not None:
                angle = np.degrees(np.arccos(np.clip((np.trace(corr.rotation) - 1) / 2, -1, 1)))
                say(f"the source has the reference's topology but another pose or unit (scale {corr.scale:.4g}, "
                    f"rotated {angle:.1f} deg): transferring in the reference's frame")
                origin = "reference frame"
        else:
            report_progress("fit", 0, 1)
            start = time.perf_counter()
            corr = steps.fit(rig, source_mesh, options.source_landmarks, options.reference_landmarks, force=force,
                             label=source_label, stream=_LogStream(say),
                             prepared=prepared._fit_reference(rig) if prepared is not None else None)
            seconds["fit"] = time.perf_counter() - start
            fit_summary = steps.describe_fit(corr, source_mesh.neutral, source_found, reference_unit.meters_per_unit)
            say(fit_summary)
            origin = "fitted"
            report_progress("fit", 1, 1)
        options.correspondence = corr
    if source_found is None:  # the correspondence's scale says the source's unit
        source_found = (steps.source_unit(corr, reference_unit.meters_per_unit) if corr is not None
                        else FoundUnit(reference_unit.meters_per_unit, "reference"))
        source_mesh = source_mesh._replace(meters_per_unit=source_found.meters_per_unit)

    # 3. contact shapes
    contact_names: List[str] = []
    if method == "contact-aware":
        if prepared is not None and contact_shapes is None:  # the same search, once per unit
            key = (reference_unit.meters_per_unit, float(whole_rig.meters_per_unit), contact_unit_mm)
            contact_names = prepared._contact_shapes(whole_rig, key, contact_unit_mm)
        else:
            contact_names = _contact_shapes(whole_rig, contact_shapes, contact_unit_mm, reference_label)
        if contact_names:
            options.contact_shapes = whole_rig.select(contact_names).targets
    if source_keys is not None:
        keys = _as_character(source_keys, "source_keys").skin.mesh
        # keys sculpted for the source are in its unit unless their file says otherwise
        keys = keys._replace(meters_per_unit=keys.meters_per_unit or source_mesh.meters_per_unit).in_units(
            source_mesh.meters_per_unit)
        common = [n for n in keys.names if n in rig.names]
        if not common:
            raise TransferRigError("source_keys: no key shape is named like a reference shape")
        options.extra["source_keys"] = keys.select(common).targets
        options.extra["reference_keys"] = rig.select(common).targets

    # 4. the skin's transfer
    start = time.perf_counter()
    try:
        transfer = registry.build_transfer(method, source_mesh, rig, options)
    except ValueError as err:
        raise TransferRigError(f"{source_label}: {err}") from err
    seconds["setup"] = time.perf_counter() - start
    # USD inbetweens are shapes too: transferred after the targets, then put back on their target.
    inbetween_of = [(name, b) for name in rig.names for b in rig.inbetweens.get(name, [])]
    all_shapes = rig.targets
    if inbetween_of:
        all_shapes = np.concatenate([all_shapes, np.stack([b.positions for _, b in inbetween_of])])
    outputs = np.empty((len(all_shapes), source_mesh.vertex_count, 3))
    start = time.perf_counter()
    report_progress("transfer", 0, len(all_shapes))
    for first in range(0, len(all_shapes), batch):
        block = slice(first, min(first + batch, len(all_shapes)))
        outputs[block] = transfer(all_shapes[block])
        report_progress("transfer", block.stop, len(all_shapes))
    seconds["transfer"] = time.perf_counter() - start
    if not np.isfinite(outputs).all():
        raise TransferRigError(f"{source_label}: the {method} transfer produced non-finite vertices")
    inbetweens: Dict[str, List[Inbetween]] = {}
    for (name, b), positions in zip(inbetween_of, outputs[len(rig):]):
        inbetweens.setdefault(name, []).append(Inbetween(b.name, b.weight, positions))
    skin_rig = source_mesh.with_targets(rig.names, outputs[:len(rig)], inbetweens)

    report = TransferReport(method=method, shapes=list(rig.names), correspondence=corr,
                            correspondence_origin=origin, fit_summary=fit_summary, source_unit=source_found,
                            reference_unit=reference_unit,
                            converted_reference=not math.isclose(reference_unit.meters_per_unit,
                                                                 whole_rig.meters_per_unit, rel_tol=1e-12),
                            reference_meters_per_unit=whole_rig.meters_per_unit,
                            contact_shapes=contact_names, seconds=seconds,
                            source_vertices=source_mesh.vertex_count, source_triangles=len(source_mesh.triangles),
                            reference_vertices=rig.vertex_count, inbetweens=len(inbetween_of))

    # 5. the other parts
    new_parts: List[Part] = []
    skin_part = source_character.parts[source_skin_index]
    if len(source_character) > 1:
        from .parts import move_parts

        start = time.perf_counter()
        report_progress("parts", 0, len(source_character) - 1)
        moved = move_parts(reference_character.select(rig.names) if len(reference_character) > 1 else None,
                           source_character, source_skin_index, skin_rig, rig, corr, parts or {}, report)
        seconds["parts"] = time.perf_counter() - start
        report_progress("parts", len(source_character) - 1, len(source_character) - 1)
        new_parts = moved
    else:
        new_parts = [dataclasses.replace(skin_part, mesh=skin_rig, kind="skin")]
        report.parts = {skin_part.name: "skin"}
        report.part_sources = {skin_part.name: "skin"}
    rig_out = Character(new_parts, source_found.meters_per_unit)
    if join is not None:
        rig_out = join(rig_out)
    return rig_out, report


def _matches_whole(correspondence: Any, character: Character) -> bool:
    """Whether a given correspondence maps every vertex of the character's one mesh."""
    if correspondence is None:
        return False
    if isinstance(correspondence, (str, Path)):
        if not Path(correspondence).is_file():
            return False
        import blendcore as bc

        correspondence = bc.load_correspondence(correspondence)
    return len(np.asarray(correspondence.barycentric)) == character.parts[0].vertex_count


class _LogStream:
    """A text stream that hands whole lines to a :data:`Log` (for the fit's progress lines)."""

    def __init__(self, log: Log) -> None:
        self._log = log
        self._pending = ""

    def write(self, text: str) -> int:
        self._pending += text
        while "\n" in self._pending:
            line, self._pending = self._pending.split("\n", 1)
            self._log(line)
        return len(text)

    def flush(self) -> None:
        if self._pending:
            self._log(self._pending)
            self._pending = ""


def _reference_in(character: Character, reference_mpu: float, target_mpu: float) -> Character:
    """The reference character in ``target_mpu``, its unit taken as ``reference_mpu``."""
    parts = [dataclasses.replace(p, mesh=p.mesh._replace(meters_per_unit=reference_mpu).in_units(target_mpu))
             for p in character.parts]
    return Character(parts, target_mpu, character.linings)


def _landmark_arrays(landmarks: Landmarks, reference_landmarks: Landmarks, source: BlendshapeSet,
                     reference: BlendshapeSet) -> Tuple[Optional[np.ndarray], Optional[np.ndarray]]:
    """(source indices, reference indices) for the fit from named or bare landmarks."""
    if landmarks is None:
        if reference_landmarks is not None:
            raise TransferRigError("reference_landmarks needs landmarks (the source's)")
        return None, None
    if isinstance(landmarks, Mapping):
        from .named_landmarks import landmark_pairs

        if reference_landmarks is not None and not isinstance(reference_landmarks, Mapping):
            raise TransferRigError("landmarks are named and reference_landmarks are bare indices; name both or "
                                   "neither")
        return landmark_pairs(landmarks, source.vertex_count, reference.neutral, reference_landmarks)
    src = np.asarray(landmarks, dtype=np.int64).reshape(-1)
    if isinstance(reference_landmarks, Mapping):
        raise TransferRigError("reference_landmarks are named and landmarks are bare indices; name both or neither")
    ref = src if reference_landmarks is None else np.asarray(reference_landmarks, dtype=np.int64).reshape(-1)
    if src.shape != ref.shape:
        raise TransferRigError(f"landmarks: {len(src)} source landmarks but {len(ref)} reference landmarks")
    return src, ref


def _checked_correspondence(corr: Any, source: BlendshapeSet, reference: BlendshapeSet) -> Any:
    n = len(np.asarray(corr.barycentric))
    n_r = len(np.asarray(corr.fitted_reference))
    if n != source.vertex_count or n_r != reference.vertex_count:
        raise TransferRigError(f"correspondence: it maps {n} source vertices onto {n_r} reference vertices, but "
                               f"the source has {source.vertex_count} and the reference {reference.vertex_count}")
    return corr


def _contact_shapes(rig: BlendshapeSet, given: Optional[Sequence[str]], unit_mm: Optional[float],
                    label: str) -> List[str]:
    from .contact_shapes import find_contact_shapes

    if given is not None:
        missing = [n for n in given if n not in rig.names]
        if missing:
            raise TransferRigError(f"{label}: contact_shapes names {', '.join(missing)}, which the rig does not have "
                                   f"(it has {', '.join(rig.names)})")
        return list(given)
    if len(rig) == 0:
        return []
    return list(find_contact_shapes(rig.neutral, rig.triangles, rig.targets, rig.names, unit_mm=unit_mm).names)
