"""The ``blendcore`` command line: ``transfer``, ``correspond``, ``info``, ``preview`` and ``evaluate``
(here), ``animate`` and ``markers`` (cli_animate.py), ``batch`` (cli_batch.py: exit code 3 when
some heads failed).

Exit codes: 0 success; 2 bad usage (argparse); 1 bad input, with one line on stderr naming
the file and the problem (a Python traceback only with ``--debug``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

EXIT_OK, EXIT_INPUT, EXIT_USAGE = 0, 1, 2


class CliError(Exception):
    """A problem with the command's input, reported as one line and exit code 1."""


def _shape_list(text: str) -> List[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list of shape names")
    return names


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value > 0 or not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return value


def _units(text: str) -> float:
    """``--units``: metres per unit from a unit name or a number (:func:`blendcore.units.parse_units`)."""
    from .units import parse_units

    try:
        return parse_units(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err).replace("--units: ", "")) from None


def _read_indices(path: Path) -> np.ndarray:
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    text = path.read_text().replace(",", " ")
    try:
        return np.array([int(t) for t in text.split() if not t.startswith("#")], dtype=np.int64)
    except ValueError:
        raise CliError(f"{path}: landmark files hold whitespace- or comma-separated vertex indices, or "
                       "'name index' lines of named landmarks") from None


def _read_landmark_file(path: Path) -> Union[np.ndarray, Dict[str, int]]:
    """A landmark file: bare vertex indices (an array), or ``name index`` lines (a dict of named
    landmarks, :mod:`blendcore.named_landmarks`), told apart by their content."""
    from .named_landmarks import looks_named, parse_landmarks

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    text = path.read_text()
    if looks_named(text):
        try:
            return parse_landmarks(text, where=str(path))
        except ValueError as err:
            raise CliError(str(err)) from None
    return _read_indices(path)


def _landmarks(args: argparse.Namespace, source_vertex_count: Optional[int] = None, reference_V=None):
    """(source indices or None, reference indices or None) from --landmarks and
    --source-landmarks / --reference-landmarks.

    --landmarks takes named landmarks inline (``nose_tip=4857,chin=966``: the source's vertices;
    the reference's are the shipped ICT ones when the reference is ICT's face), a FILE (bare
    indices for both meshes, or ``name index`` lines naming the source's), or SRC_FILE:REF_FILE.
    Each file may hold bare indices or named lines; named ones are paired by name."""
    from .named_landmarks import landmark_pairs

    source, reference = _landmark_arguments(args)
    if isinstance(source, dict):
        if reference_V is None or source_vertex_count is None:  # pragma: no cover (callers pass both)
            raise CliError("named landmarks need the meshes")
        try:
            return landmark_pairs(source, source_vertex_count, reference_V, reference)
        except ValueError as err:
            hint = (" (give the reference's with --reference-landmarks FILE of 'name index' lines)"
                    if "reference_landmarks:" in str(err) and reference is None else "")
            raise CliError(f"{str(err)}{hint}") from None
    return source, reference


def _read_source(path: Path):
    from .formats.rig_io import read_blendshapes

    rig = read_blendshapes(path)
    return rig.with_targets([], np.zeros((0, rig.vertex_count, 3)))


def _contact_shapes(args: argparse.Namespace, reference) -> List[str]:
    """The reference targets that close lids or lips: --contact-shapes, or found in the rig."""
    from .contact_shapes import find_contact_shapes

    if args.contact_shapes is not None:
        if args.contact_shapes == ["none"]:
            return []
        missing = [n for n in args.contact_shapes if n not in reference.names]
        if missing:
            raise CliError(f"{args.reference_rig}: --contact-shapes names {', '.join(missing)}, which the rig "
                           f"does not have (it has {', '.join(reference.names)})")
        return list(args.contact_shapes)
    if len(reference) == 0:
        return []
    found = find_contact_shapes(reference.neutral, reference.triangles, reference.targets, reference.names,
                                unit_mm=args.units_mm)
    return found.names


# --- correspond --------------------------------------------------------------------------
def _cmd_correspond(args: argparse.Namespace) -> int:
    from . import correspondence_steps as steps
    from .formats.rig_io import read_blendshapes

    if args.output.suffix.lower() != ".npz":
        raise CliError(f"{args.output}: a correspondence is saved as .npz")
    shipped = _reference_argument(args.reference_rig)
    if isinstance(shipped, str):  # a reference shipped with blendcore (ict): its skin is what is fitted
        reference = _reference_rig_object(shipped).skin.mesh
    else:
        reference = read_blendshapes(args.reference_rig, neutral=args.neutral)
    source = _read_source(args.source_mesh)
    # as transfer does: a mesh with small separate components (eyes, teeth …) is fitted on its skin
    from .character import Character
    from .parts.components import split_components

    pieces = split_components(Character.of_mesh(source))
    skin_used = None
    if pieces is not None:
        whole = source.vertex_count
        source, skin_used = pieces[0].skin.mesh, pieces[2]
        print(f"fitting the skin: {source.vertex_count} of the mesh's {whole} vertices ({len(pieces[0]) - 1} small "
              "separate components are parts; `blendcore transfer` treats them alike)", file=sys.stderr)
    source_landmarks, reference_landmarks = _landmarks(args, whole if skin_used is not None else source.vertex_count,
                                                       reference.neutral)
    if skin_used is not None and source_landmarks is not None:  # the whole mesh's vertices, on its skin
        from .parts.components import skin_indices

        try:
            source_landmarks = skin_indices(source_landmarks, skin_used, whole)
        except ValueError as err:
            raise CliError(f"{args.source_mesh}: {err}") from None
    try:
        corr = steps.fit(reference, source, source_landmarks, reference_landmarks, force=args.force,
                         label=str(args.source_mesh))
    except steps.CorrespondenceError as err:
        raise CliError(f"{args.source_mesh}: {err}") from err
    from .units import FoundUnit, unit_from_size

    reference_unit = reference.meters_per_unit or unit_from_size(reference.neutral).meters_per_unit
    given = None if source.meters_per_unit is None else FoundUnit(source.meters_per_unit, "file")
    print(steps.describe_fit(corr, source.neutral, given, reference_unit))
    args.output.parent.mkdir(parents=True, exist_ok=True)
    steps.with_reference_unit(corr, reference_unit).save(args.output)
    print(f"wrote {args.output} (reuse it: blendcore transfer REFERENCE_RIG SOURCE --correspondence {args.output})")
    return EXIT_OK


# --- transfer ----------------------------------------------------------------------------
#: ``animate``'s ``--units`` choices: metres per unit of the inputs whose format does not say.
#: (``transfer --units`` takes any unit: :mod:`blendcore.units`.)
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


def _cmd_transfer(args: argparse.Namespace) -> int:
    from . import methods as registry
    from .formats.rig_io import rig_format
    from .rig_transfer import transfer_rig

    available = registry.available_methods()
    if args.method not in available:  # the choices list is built at import; re-check for safety
        raise CliError(f"unknown method {args.method!r} (available: {', '.join(available)})")
    out_kind = rig_format(args.output, for_writing=True)  # unknown extension: fail before any work
    if out_kind == "mesh":
        raise CliError(f"{args.output}: a single mesh file cannot hold blendshapes; "
                       "write a folder, .gltf/.glb or .usd/.usda/.usdc")
    if args.save_correspondence is not None and args.save_correspondence.suffix.lower() != ".npz":
        raise CliError(f"{args.save_correspondence}: a correspondence is saved as .npz")
    if out_kind == "usd":
        from .formats.usd import _pxr
        _pxr()  # MissingExtraError naming blendcore[usd] before the work, not after
    paper_only = [flag for flag, given in (("--lam", args.lam is not None), ("--weighting", args.weighting is not None),
                                           ("--ordering", args.ordering is not None), ("--absolute", args.absolute))
                  if given]
    if paper_only and args.method != "structure-aware":
        raise CliError(f"{', '.join(paper_only)}: options of --method structure-aware (the paper's method), "
                       f"not of {args.method}")
    if args.contact_shapes is not None and args.method != "contact-aware":
        raise CliError(f"--contact-shapes: an option of --method contact-aware, not of {args.method}")
    if args.correspondence is not None and not available[args.method].uses_correspondence:
        raise CliError(f"--method {args.method} takes no correspondence (the ones that do: "
                       f"{', '.join(m.name for m in available.values() if m.uses_correspondence)})")
    if args.correspondence is not None and not args.correspondence.is_file():
        raise FileNotFoundError(f"{args.correspondence}: no such file")
    reference = _reference_argument(args.reference_rig)
    sources = list(args.source_mesh)
    for path in sources:
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file or folder")
    source = sources[0] if len(sources) == 1 else sources
    landmarks, reference_landmarks = _landmark_arguments(args)
    contact = None if args.contact_shapes is None else ([] if args.contact_shapes == ["none"] else args.contact_shapes)

    from tqdm import tqdm

    show = not args.no_progress and sys.stderr.isatty()
    try:  # a terminal that reports no size (0 x 0) would hide the bar
        size = os.get_terminal_size(sys.stderr.fileno())
        columns, lines = size.columns or 80, size.lines or 24
    except (OSError, ValueError):
        columns, lines = 80, 24
    bars: Dict[str, Any] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if stage != "transfer" or not show:
            return
        if "bar" not in bars:
            bars["bar"] = tqdm(total=total, file=sys.stderr, unit="shape", desc="transfer", ncols=columns,
                               nrows=lines)
        bar = bars["bar"]
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    try:
        result, report = transfer_rig(
            reference, source, method=args.method, shapes=args.shapes, correspondence=args.correspondence,
            landmarks=landmarks, reference_landmarks=reference_landmarks, units=args.units,
            reference_units=args.reference_units, force=args.force, contact_shapes=contact,
            contact_unit_mm=args.units_mm if args.method == "contact-aware" else None, lam=args.lam,
            weighting=args.weighting, ordering=args.ordering, absolute=args.absolute,
            source_keys=args.source_keys, parts=_parts_argument(args), neutral=args.neutral, batch=args.batch,
            progress=progress, log=log)
    except KeyError as err:  # --shapes names a target the rig does not have
        raise CliError(_message(err)) from err
    except ValueError as err:
        text = " ".join(str(err).split())
        text = _as_flags(text)
        if "reference_landmarks:" in text and args.reference_landmarks is None:
            text += " (give the reference's with --reference-landmarks FILE of 'name index' lines)"
        label = ", ".join(str(p) for p in sources)
        raise CliError(text if text.startswith(label) or text.startswith(str(args.reference_rig))
                       else f"{label}: {text}") from err
    finally:
        if "bar" in bars:
            bars["bar"].close()
    if report.correspondence_origin == "fitted" and args.save_correspondence is not None:
        from . import correspondence_steps as steps

        steps.with_reference_unit(report.correspondence, report.reference_unit.meters_per_unit).save(
            args.save_correspondence)
        print(f"  saved the correspondence to {args.save_correspondence} (reuse it with --correspondence)",
              file=sys.stderr)
    for warning in report.warnings:
        print(f"blendcore transfer: warning: {warning}", file=sys.stderr)

    start = time.perf_counter()
    if report.inbetweens and out_kind != "usd":
        print(f"blendcore transfer: warning: {args.output}: {report.inbetweens} inbetween shape(s) were transferred, "
              "but only USD can hold them; they are left out", file=sys.stderr)
    sparse_modes: Dict[str, Union[bool, str]] = {"auto": "auto", "on": True, "off": False}
    from .formats.rig_io import write_rig

    write_rig(args.output, result, sparse_modes[args.sparse])
    write_time = time.perf_counter() - start

    skin = result.skin.mesh
    if out_kind == "obj-folder":
        stale = sorted(p.name for p in Path(args.output).glob("*.obj")
                       if p.stem not in skin.names and p.stem != "neutral")
        if stale:
            print(f"note: {args.output} also holds {', '.join(stale[:5])}{' …' if len(stale) > 5 else ''}, "
                  "which this rig does not (left as they were)", file=sys.stderr)
    how = {"loaded": f", correspondence {args.correspondence}", "reference frame": ", in the reference's frame",
           "fitted": ", correspondence fitted"}.get(report.correspondence_origin, "")
    if args.method == "structure-aware":
        how = f", {'absolute' if args.absolute else 'relative'}, lam={args.lam or 1.0:g}, " \
              f"{args.weighting or 'uniform'} weighting"
    k = len(report.shapes)
    print(f"wrote {k} shape{'s' if k != 1 else ''} to {args.output} ({args.method}{how})")
    print(f"  source {report.source_vertices} vertices, {report.source_triangles} triangles; "
          f"reference {report.reference_vertices} vertices")
    if len(result) > 1:
        kinds = ", ".join(f"{name} ({kind or 'unkeyed'})" for name, kind in report.parts.items())
        print(f"  parts: {kinds}")
    if args.method == "contact-aware":
        origin = "given" if args.contact_shapes is not None else "found in the rig"
        print(f"  contact shapes ({origin}): {', '.join(report.contact_shapes) if report.contact_shapes else 'none'}")
    seconds = report.seconds
    if seconds.get("fit"):
        print(f"  correspondence fit {seconds['fit']:.2f} s")
    from .units import describe_unit

    source_unit, reference_unit = report.source_unit, report.reference_unit
    line = f"  units: source {source_unit.sentence()}, reference {reference_unit.sentence()}"
    if report.converted_reference:
        line += f", brought to {describe_unit(source_unit.meters_per_unit)}"
    print(line)
    parts_time = f", parts {seconds['parts']:.3f} s" if seconds.get("parts") else ""
    print(f"  set-up {seconds['setup']:.3f} s; transfer {seconds['transfer'] / k * 1e3:.2f} ms per shape "
          f"({seconds['transfer']:.3f} s in all){parts_time}; reading {seconds['read']:.3f} s, "
          f"writing {write_time:.3f} s")
    return EXIT_OK


#: transfer_rig's argument names as the command line's options, for its error messages
_FLAGS = {"contact_shapes": "--contact-shapes", "source_keys": "--source-keys", "reference_units": "--reference-units",
          "units": "--units", "parts": "--parts"}


def _as_flags(text: str) -> str:
    import re

    return re.sub(r"(?<![\w-])(" + "|".join(_FLAGS) + r")(?=[: ])", lambda m: _FLAGS[m.group(1)], text)


def _reference_argument(path: Path):
    """REFERENCE_RIG: a path, or the name of a reference rig shipped with blendcore (``ict``)."""
    from .reference_rigs import REFERENCE_RIGS

    if not path.exists() and str(path) in REFERENCE_RIGS:
        return str(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file or folder (or give a shipped reference rig by name: "
                                f"{', '.join(REFERENCE_RIGS)})")
    return path


def _landmark_arguments(args: argparse.Namespace):
    """(landmarks, reference_landmarks) for transfer_rig from --landmarks, --source-landmarks,
    --reference-landmarks: named (dicts) or bare indices, checked like the command line does."""
    source = reference = None
    text = None if args.landmarks is None else str(args.landmarks)
    from .named_landmarks import parse_landmarks

    if text is not None:
        if "=" in text and not Path(text).is_file():
            try:
                source = parse_landmarks(text, where="--landmarks")
            except ValueError as err:
                raise CliError(str(err)) from None
        elif ":" in text and not Path(text).is_file():
            first, second = text.split(":", 1)
            source, reference = _read_landmark_file(Path(first)), _read_landmark_file(Path(second))
        else:
            source = _read_landmark_file(Path(text))
            reference = None if isinstance(source, dict) else source
    if getattr(args, "source_landmarks", None) is not None:
        source = _read_landmark_file(args.source_landmarks)
    if getattr(args, "reference_landmarks", None) is not None:
        reference = _read_landmark_file(args.reference_landmarks)
    if reference is not None and source is None:
        raise CliError("--reference-landmarks needs --source-landmarks (or --landmarks SRC_FILE:REF_FILE)")
    named = [isinstance(x, dict) for x in (source, reference) if x is not None]
    if any(named) and not all(named):
        raise CliError("landmarks: one side is named (name index lines) and the other is bare indices; "
                       "name both or neither")
    return source, reference


def _parts_argument(args: argparse.Namespace) -> Optional[Dict[str, str]]:
    """--parts NAME=KIND,…: the classification of the source's parts, overridden by name."""
    text = getattr(args, "parts", None)
    if not text:
        return None
    from .character import check_kind

    out: Dict[str, str] = {}
    for item in str(text).split(","):
        if not item.strip():
            continue
        if "=" not in item:
            raise CliError(f"--parts: {item!r} is not NAME=KIND (kinds: skin, surface, jaw, skull, eye_left, "
                           "eye_right, static)")
        name, kind = (x.strip() for x in item.split("=", 1))
        try:
            out[name] = check_kind(kind, f"--parts {name}")
        except ValueError as err:
            raise CliError(str(err)) from None
    return out


def _size_unit(V) -> str:
    from .units import describe_unit, unit_from_size

    try:
        return describe_unit(unit_from_size(V).meters_per_unit)
    except ValueError:
        return "no unit"


# --- info --------------------------------------------------------------------------------
def _cmd_parts(args: argparse.Namespace) -> int:
    """The classification of a character's parts against the reference (fitted on its skin)."""
    from .rig_transfer import transfer_rig

    reference = _reference_argument(args.reference)
    sources = list(args.character)
    for path in sources:
        if not path.exists():
            raise FileNotFoundError(f"{path}: no such file or folder")
    landmarks, reference_landmarks = _landmark_arguments(args)
    from .formats.character_io import read_character

    character = read_character(sources if len(sources) > 1 else sources[0])
    rig = _reference_rig_object(reference)
    try:
        _, report = transfer_rig(rig, character, shapes=rig.names[:1], landmarks=landmarks,
                                 reference_landmarks=reference_landmarks, units=args.units, force=args.force,
                                 parts=_parts_argument(args), log=lambda line: print(line, file=sys.stderr))
    except ValueError as err:
        raise CliError(f"{', '.join(str(p) for p in sources)}: {' '.join(str(err).split())}") from err
    counts = {p.name: p.vertex_count for p in character.parts}
    rows = [{"part": name, "vertices": counts[name], "kind": kind, "found_by": report.part_sources.get(name, ""),
             "nearest": report.part_nearest.get(name, (None, None))[0],
             "nearest_share": report.part_nearest.get(name, (None, None))[1]}
            for name, kind in report.parts.items()]
    if args.json:
        print(json.dumps({"parts": rows, "warnings": report.warnings}, indent=2))
        return EXIT_OK
    width = max(len(r["part"]) for r in rows)
    print(f"{'part':{width}}  {'vertices':>8}  {'kind':10}  {'found by':18}  nearest reference part")
    for r in rows:
        nearest = f"{r['nearest']} ({r['nearest_share']:.1%} of the face)" if r["nearest"] else "–"
        print(f"{r['part']:{width}}  {r['vertices']:>8}  {r['kind'] or 'unkeyed':10}  {r['found_by']:18}  {nearest}")
    for warning in report.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print("override a kind with --parts NAME=KIND (in transfer too)")
    return EXIT_OK


def _reference_rig_object(reference):
    """A reference argument (a path or a shipped name) as a Character."""
    from .reference_rigs import REFERENCE_RIGS, reference_rig

    if isinstance(reference, str) and reference in REFERENCE_RIGS:
        return reference_rig(reference)
    from .formats.character_io import read_character

    return read_character(reference)


def _cmd_info(args: argparse.Namespace) -> int:
    from .mesh_info import mesh_info
    from .formats.rig_io import read_blendshapes, rig_format

    rig = read_blendshapes(args.file, neutral=args.neutral)
    info = mesh_info(rig)
    carried = {"meters_per_unit": rig.meters_per_unit,
               "uvs": None if rig.uvs is None else len(rig.uvs),
               "normals": None if rig.normals is None else len(rig.normals),
               "materials": [m.name for m in rig.materials],
               "inbetweens": {name: [b.weight for b in shapes] for name, shapes in rig.inbetweens.items()}}
    if args.json:
        print(json.dumps({"file": str(args.file), "format": rig_format(args.file), **info.as_dict(), **carried},
                         indent=2))
        return EXIT_OK
    sizes = ", ".join(f"{c} {({3: 'triangles', 4: 'quads'}).get(s, f'{s}-gons')}" for s, c in info.polygon_sizes.items())
    print(f"{args.file} ({rig_format(args.file)})")
    print(f"  vertices        {info.vertices}" + (f" ({info.unused_vertices} in no face)" if info.unused_vertices else ""))
    print(f"  polygons        {info.polygons} ({sizes}); {info.triangles} triangles for the solver")
    print(f"  components      {info.components}")
    print(f"  boundary loops  {info.boundary_loops} ({info.boundary_edges} boundary edges)")
    lo, hi = info.bounding_box_min, info.bounding_box_max
    print(f"  bounding box    [{lo[0]:.4g}, {lo[1]:.4g}, {lo[2]:.4g}] .. [{hi[0]:.4g}, {hi[1]:.4g}, {hi[2]:.4g}]")
    unit = (f"not given (its size suggests {_size_unit(rig.neutral)}; transfer takes it from the fit or --units)"
            if rig.meters_per_unit is None else f"{rig.meters_per_unit:g} m per unit")
    print(f"  units           {unit}")
    print("  UVs             " + ("none" if rig.uvs is None else f"{len(rig.uvs)} values, indexed per polygon corner"))
    if rig.materials:
        shown = ", ".join(m.name for m in rig.materials[:6]) + (" …" if len(rig.materials) > 6 else "")
        print(f"  materials       {len(rig.materials)}: {shown}")
    print(f"  shapes          {len(info.shapes)}" + (": " + ", ".join(info.shapes) if info.shapes else ""))
    for name in info.shapes:
        between = "".join(f", inbetween at {b.weight:g}" for b in rig.inbetweens.get(name, []))
        print(f"    {name:<24} max displacement {info.max_displacement[name]:.4g}{between}")
    return EXIT_OK


# --- preview -----------------------------------------------------------------------------
def _cmd_preview(args: argparse.Namespace) -> int:
    from .preview import render_preview
    from .formats.rig_io import read_blendshapes

    rig = read_blendshapes(args.rig, neutral=args.neutral)
    if args.correspondence is not None:
        return _preview_fit(args, rig)
    if args.animation is not None:
        return _preview_animation(args, rig)
    other = read_blendshapes(args.compare) if args.compare is not None else None
    if other is not None and other.vertex_count != rig.vertex_count:
        raise CliError(f"{args.compare}: has {other.vertex_count} vertices, {args.rig} has {rig.vertex_count} "
                       "(--compare needs the same vertices)")
    shown = render_preview(args.output, rig, other, shapes=args.shapes, max_shapes=args.max_shapes, view=args.view,
                           displacement=args.displacement, labels=(Path(args.rig).name, Path(args.compare).name if args.compare else ""))
    print(f"wrote {args.output} ({', '.join(shown)})")
    return EXIT_OK


def _preview_animation(args: argparse.Namespace, rig) -> int:
    """preview --animation FILE: the animation of FILE (a .glb/.usda written by `blendcore
    animate`, or a weight CSV, matched to RIG's shapes by name) played on RIG."""
    from .formats.rig_io import read_animation
    from .preview import write_animation_preview

    if args.compare is not None:
        raise CliError("--animation and --compare show different things; give one")
    if args.animation.suffix.lower() == ".csv":
        from .animation import read_weight_curves
        animation, report = read_weight_curves(args.animation).match(rig.names)
        notes = report.lines()
    else:
        animation = read_animation(args.animation)
        missing = [n for n in animation.names if n not in rig.names]
        if missing:
            raise CliError(f"{args.animation}: animates {', '.join(missing[:6])}, which {args.rig} does not have")
        notes = []
    shown = write_animation_preview(rig, animation, args.output, view=args.view)
    print(f"wrote {args.output} ({len(shown)} frames of {animation.frame_count} at {animation.fps:g} fps: "
          f"{shown[0]}..{shown[-1]})")
    for line in notes:
        print(f"  {line}")
    return EXIT_OK


def _preview_fit(args: argparse.Namespace, source) -> int:
    import blendcore as bc

    from .preview import render_fit_preview

    if args.compare is not None:
        raise CliError("--correspondence and --compare show different things; give one")
    if not args.correspondence.is_file():
        raise FileNotFoundError(f"{args.correspondence}: no such file")
    corr = bc.load_correspondence(args.correspondence)
    stats = render_fit_preview(args.output, source, corr, view=args.view, label=Path(args.rig).name)
    print(f"wrote {args.output} (fitted reference over {args.rig}: distance to its surface median "
          f"{stats['median']:.3g}, 95th percentile {stats['p95']:.3g}, max {stats['max']:.3g} source units)")
    return EXIT_OK


# --- evaluate ----------------------------------------------------------------------------
def _find_evaluation(explicit: Optional[Path]) -> Optional[Path]:
    if explicit is not None:
        return explicit if explicit.is_file() else None
    candidates = [Path.cwd() / "benchmarks" / "paper_tables.py",
                  Path(__file__).resolve().parents[2] / "benchmarks" / "paper_tables.py"]
    return next((c for c in candidates if c.is_file()), None)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    script = _find_evaluation(args.script)
    if script is None:
        where = args.script or "benchmarks/paper_tables.py"
        raise CliError(f"{where}: the evaluation script is not there (it comes with the baselines of the "
                       "paper's comparison); run from a blendcore source checkout or pass --script PATH")
    extra = list(args.args)
    if extra[:1] == ["--"]:
        extra = extra[1:]
    return subprocess.call([sys.executable, str(script), *extra])


# --- parser ------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``blendcore`` command (all sub-commands)."""
    from . import __version__
    from .methods import DEFAULT_METHOD, available_methods

    formats = "OBJ folder, .gltf/.glb, .usd/.usda/.usdc (with blendcore[usd])"
    parser = argparse.ArgumentParser(
        prog="blendcore",
        description="Transfer facial blendshapes onto a new character, and inspect and preview rigs. "
                    f"Rig formats (by extension; a path without one is an OBJ folder): {formats}.",
        epilog="exit codes: 0 success, 1 bad input (one line naming the file), 2 bad usage")
    parser.add_argument("--version", action="version", version=f"blendcore {__version__}")
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    methods = list(available_methods())
    p = sub.add_parser("transfer", help="transfer a reference rig's blendshapes onto a source mesh",
                       description="Transfer every blendshape of REFERENCE_RIG onto SOURCE_MESH and write the new "
                                   f"rig to OUTPUT, in the format its extension names ({formats}). The output has "
                                   "the source's topology (an OBJ source's UVs, normals and groups are kept).")
    p.add_argument("reference_rig", type=Path, metavar="REFERENCE_RIG", help="the reference rig (neutral + targets), or `ict`: the one shipped with blendcore (ICT-FaceKit with its parts)")
    p.add_argument("source_mesh", type=Path, metavar="SOURCE_MESH", nargs="+",
                   help="the new character: a mesh (.obj/.ply/.off/.stl, or a rig whose neutral is used), a "
                        "multi-part character (an OBJ with groups, a glTF/USD with several meshes), or several "
                        "files whose parts go together")
    p.add_argument("--parts", metavar="NAME=KIND,…",
                   help="override the classification of the character's parts (kinds: skin, surface, jaw, skull, "
                        "eye_left, eye_right, static; see `blendcore parts`)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTPUT", help="where to write the new rig")
    default = DEFAULT_METHOD if DEFAULT_METHOD in methods else "structure-aware"
    p.add_argument("--method", choices=methods, default=default,
                   help=f"transfer method (default {default}, the most accurate in docs/evaluation.md); " +
                        "; ".join(f"{m.name}: {m.description}" for m in available_methods().values()))
    p.add_argument("--lam", type=_positive, default=None,
                   help="structure-aware: lambda, weight of gradient maintenance (default 1)")
    p.add_argument("--weighting", choices=["uniform", "area"], default=None,
                   help="structure-aware: gradient weighting (default uniform, the paper's)")
    p.add_argument("--ordering", choices=["auto", "amd", "metis"], default=None,
                   help="structure-aware: fill-reducing ordering of the factorization (default auto: "
                        "AMD below 150,000 vertices, METIS above; the result is the same to rounding)")
    p.add_argument("--shapes", type=_shape_list, metavar="a,b,c", help="only these blendshapes, in this order")
    p.add_argument("--absolute", action="store_true",
                   help="structure-aware: the paper's plain mode (ignore the reference neutral)")
    p.add_argument("--neutral", metavar="NAME", help="OBJ-folder reference: the neutral's file (default neutral.obj)")
    _correspondence_options(p)
    p.add_argument("--correspondence", type=Path, metavar="CORR.npz",
                   help="reuse a correspondence saved by `blendcore correspond` (or --save-correspondence) "
                        "instead of fitting one")
    p.add_argument("--save-correspondence", type=Path, metavar="CORR.npz",
                   help="save the correspondence this run fits, to reuse for the character's other rigs")
    p.add_argument("--contact-shapes", type=_shape_list, metavar="a,b",
                   help="contact-aware: the reference targets that close lids or lips ('none': no contact "
                        "rows; default: found in the rig, the targets that bring vertex pairs within 0.8 mm "
                        "that the neutral holds 6 mm apart)")
    p.add_argument("--units-mm", type=_positive, metavar="MM",
                   help="millimetres per unit of the reference rig for finding contact shapes (default: "
                        "guessed from its size; 10 for centimetres, 1000 for metres)")
    p.add_argument("--source-keys", type=Path, metavar="RIG", help="example-based: key shapes sculpted for the source")
    p.add_argument("--sparse", choices=["auto", "on", "off"], default="auto",
                   help="glTF output: sparse morph-target accessors (default auto: when smaller)")
    p.add_argument("--units", type=_units, default=None, metavar="UNIT",
                   help="the source's unit when its file does not say (OBJ, PLY, OFF, STL): um (or µm), mm, cm, dm, "
                        "m, in, ft, or any positive number of METRES PER UNIT (1e-6 for micrometres, 0.0254 for "
                        "inches). Default: the unit the correspondence fit's scale implies (a face is about the "
                        "reference's size; the report says which and why), or, for a method with no "
                        "correspondence, the one its size implies. glTF inputs are metres, USD ones say it "
                        "(metersPerUnit). The new rig is in the source's unit (glTF output: in metres)")
    p.add_argument("--reference-units", type=_units, default=None, metavar="UNIT",
                   help="the reference rig's unit when its file does not say, as --units (default: the one its "
                        "size implies; ICT-FaceKit's is cm)")
    p.add_argument("--batch", type=int, default=8, metavar="K", help="blendshapes solved together (default 8)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway when stderr is "
                                                              "not a terminal)")
    p.set_defaults(run=_cmd_transfer)

    p = sub.add_parser("correspond", help="fit a correspondence of a reference onto a source of another topology",
                       description="Fit the reference rig's neutral onto SOURCE_MESH (any rotation, scale and "
                                   "translation; a face of any topology) and save the correspondence as .npz, "
                                   "to reuse with `blendcore transfer --correspondence` for every rig of the "
                                   "character. Prints the fit's quality; a poor fit exits 1 unless --force.")
    p.add_argument("reference_rig", type=Path, metavar="REFERENCE_RIG", help="the reference rig or mesh, or `ict` (shipped with blendcore)")
    p.add_argument("source_mesh", type=Path, metavar="SOURCE_MESH", help="the new character's neutral")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="CORR.npz", help="where to save it")
    p.add_argument("--neutral", metavar="NAME", help="OBJ-folder reference: the neutral's file (default neutral.obj)")
    _correspondence_options(p)
    p.set_defaults(run=_cmd_correspond)

    p = sub.add_parser("parts", help="how each part of a character moves (skin, lashes, jaw, skull, eyes)",
                       description="Fit the reference's face onto the character's skin and classify every other "
                                   "part (a glTF mesh, a USD prim, an OBJ group) by where it sits against the "
                                   "fitted face, its name a hint: surface (rides the skin: lashes, brows), jaw "
                                   "(lower teeth, tongue), skull (upper teeth), eye_left/eye_right, static. "
                                   "`blendcore transfer` does the same; --parts overrides it in both.")
    p.add_argument("character", type=Path, nargs="+", metavar="CHARACTER",
                   help="the character: a multi-part file, or several files whose parts go together")
    p.add_argument("--reference", type=Path, default=Path("ict"), metavar="REFERENCE_RIG",
                   help="the reference rig with its parts (default: ict, the one shipped with blendcore)")
    p.add_argument("--parts", metavar="NAME=KIND,…", help="override kinds (see above)")
    p.add_argument("--units", type=_units, default=None, metavar="UNIT",
                   help="the character's unit when its file does not say (m, cm, mm, um or a factor in metres)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _correspondence_options(p)
    p.set_defaults(run=_cmd_parts)

    p = sub.add_parser("info", help="what a mesh or rig holds",
                       description="Print what a mesh or rig holds: vertices, polygons, connected components, "
                                   "boundary loops, bounding box and blendshape names.")
    p.add_argument("file", type=Path, metavar="FILE", help="a mesh or rig (any supported format, or an OBJ folder)")
    p.add_argument("--neutral", metavar="NAME", help="OBJ folder: the neutral's file (default neutral.obj)")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(run=_cmd_info)

    p = sub.add_parser("preview", help="a PNG grid of a rig's shapes (and error heat maps with --compare, "
                                       "or a correspondence fit with --correspondence)",
                       description="Render the neutral and the targets of a rig or mesh headlessly into one image; "
                                   "with --compare OTHER also OTHER's shapes and a per-vertex error heat map with a "
                                   "colour bar.")
    p.add_argument("rig", type=Path, metavar="RIG_OR_MESH", help="the rig or mesh to show")
    p.add_argument("--compare", type=Path, metavar="OTHER", help="a rig or mesh with the same vertices to compare")
    p.add_argument("--correspondence", type=Path, metavar="CORR.npz",
                   help="show this correspondence's fitted reference over RIG_OR_MESH (the source it was "
                        "fitted to), coloured by its distance to the source surface")
    p.add_argument("--animation", type=Path, metavar="FILE",
                   help="show an animation played on RIG_OR_MESH: a .glb/.usda written by `blendcore animate`, "
                        "or a weight CSV; a contact sheet of frames (.png), or every frame (.gif; .mp4 with ffmpeg)")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="image to write (.png, .jpg, .pdf, .svg; with --animation also .gif, .mp4)")
    p.add_argument("--displacement", action="store_true",
                   help="with --compare: map the difference of the displacements from each rig's own neutral "
                        "(for a transferred rig against its reference) instead of the distance between vertices")
    p.add_argument("--shapes", type=_shape_list, metavar="a,b,c", help="only these targets")
    p.add_argument("--max-shapes", type=int, default=7, metavar="K", help="at most K targets (default 7)")
    p.add_argument("--view", choices=["front", "side", "top"], default="front", help="camera (default front)")
    p.add_argument("--neutral", metavar="NAME", help="OBJ folder: the neutral's file (default neutral.obj)")
    p.set_defaults(run=_cmd_preview)

    p = sub.add_parser("evaluate", help="run the paper's comparison (benchmarks/paper_tables.py)",
                       description="Run benchmarks/paper_tables.py (the evaluation of the transfer methods against "
                                   "each other) with any further arguments; it lives in a source checkout.")
    p.add_argument("--script", type=Path, metavar="PATH", help="the evaluation script (default: "
                                                               "benchmarks/paper_tables.py)")
    p.add_argument("args", nargs="*", metavar="ARG", help="arguments passed on to the script (put -- before "
                                                         "options meant for it, e.g. evaluate -- --quick)")
    p.set_defaults(run=_cmd_evaluate)

    from .cli_animate import add_parsers as add_animation_parsers
    add_animation_parsers(sub, formats)
    from .cli_batch import add_parser as add_batch_parser
    add_batch_parser(sub, formats)
    return parser


def _correspondence_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--landmarks", metavar="NAME=INDEX,…|FILE|SRC_FILE:REF_FILE",
                   help="landmarks for the correspondence fit (optional; a fallback for faces the fit alone gets "
                        "wrong, stylized ones) and for expression-cloning. By name, the source's vertices: "
                        "nose_tip=4857,chin=966,… (any 3 or more of eye_outer_right, eye_inner_right, "
                        "eye_inner_left, eye_outer_left, nose_tip, mouth_corner_right, mouth_corner_left, chin; "
                        "right and left the character's own), or a FILE of 'name index' lines; the reference's "
                        "are ICT-FaceKit's own when the reference is its face, else give --reference-landmarks "
                        "FILE of 'name index' lines. Or bare vertex indices (whitespace- or comma-separated): one "
                        "FILE for both meshes, or SRC_FILE:REF_FILE")
    p.add_argument("--source-landmarks", type=Path, metavar="FILE",
                   help="landmarks on the source: vertex indices, or 'name index' lines")
    p.add_argument("--reference-landmarks", type=Path, metavar="FILE",
                   help="landmarks on the reference: vertex indices, or 'name index' lines")
    p.add_argument("--force", action="store_true", help="accept a correspondence fit that measures poor")


def _message(err: BaseException) -> str:
    if isinstance(err, KeyError) and err.args:
        return str(err.args[0])
    text = str(err) or type(err).__name__
    return " ".join(text.split())  # one line


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``blendcore`` console script; returns the exit code."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        if getattr(args, "command", None) != "evaluate":
            parser.error(f"unrecognized arguments: {' '.join(unknown)}")
        args.args = list(args.args) + unknown  # evaluate passes unknown options on to the script
    if getattr(args, "batch", 1) < 1:
        parser.error("--batch must be at least 1")
    from .rig import RigFileError
    from .formats.usd import MissingExtraError

    import warnings

    def show_warning(message, category, filename, lineno, file=None, line=None) -> None:
        # What a format left out (a missing texture …) as one line, not Python's warning format.
        print(f"blendcore {args.command}: warning: {message}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = show_warning
            return args.run(args)
    except BrokenPipeError:  # `blendcore info … | head`: the reader left, not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except (CliError, RigFileError, MissingExtraError, FileNotFoundError, ValueError, KeyError, OSError,
            RuntimeError) as err:
        if args.debug:
            raise
        print(f"blendcore {args.command}: error: {_message(err)}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("blendcore: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
