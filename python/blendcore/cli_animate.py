"""The ``blendcore animate`` and ``blendcore markers`` commands: motion onto a rig, written as
animation, and a marker layout for users without one.

``animate`` takes either weight curves (a Live Link Face CSV or a plain CSV of one column per
shape, matched to the rig's shapes by name) or a marker capture (Vicon / OptiTrack / plain CSV, or
C3D) with the rig vertex each marker sits on, solves the weights (``bc.MarkerRetargeter``) and
writes the rig with the animation to a ``.glb``/``.gltf`` or ``.usd``/``.usda``/``.usdc``.

Registered by :func:`blendcore.cli.build_parser`; errors are ``CliError``/``ValueError`` and exit
code 1, as for every command.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import List, Optional, Tuple

import numpy as np

ANIMATION_SUFFIXES = (".glb", ".gltf", ".usd", ".usda", ".usdc")
PREVIEW_SUFFIXES = (".png", ".jpg", ".gif", ".mp4")


def _cli():
    from . import cli
    return cli


def _frame_range(text: str) -> Tuple[int, int]:
    """'N' or 'N:M' (N <= M), whole frame numbers: the argument type of --performer-neutral-frame."""
    parts = text.split(":")
    try:
        if len(parts) not in (1, 2):
            raise ValueError
        first, last = int(parts[0]), int(parts[-1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a frame number N or a range N:M, got {text!r}") from None
    if last < first:
        raise argparse.ArgumentTypeError(f"the range {text!r} ends before it starts")
    return first, last


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value >= 0 and np.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def _positive(text: str) -> float:
    value = _non_negative(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text}")
    return value


def read_marker_vertices(path: Path) -> Tuple[Optional[List[str]], np.ndarray]:
    """A marker-vertex file: one marker a line, ``INDEX`` or ``NAME INDEX`` (what ``blendcore
    markers`` writes); ``#`` starts a comment. Returns (names or None, indices (m,) int64).
    ValueError naming the file and line for anything else."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    names: List[str] = []
    indices: List[int] = []
    named = None
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.split("#", 1)[0].replace(",", " ").split()
        if not text:
            continue
        if len(text) not in (1, 2) or (named is not None and (len(text) == 2) != named):
            raise ValueError(f"{path}: line {number}: expected 'INDEX' or 'NAME INDEX' on every line, got {line.strip()!r}")
        named = len(text) == 2
        try:
            index = int(text[-1])
        except ValueError:
            raise ValueError(f"{path}: line {number}: {text[-1]!r} is not a vertex index") from None
        if index < 0:
            raise ValueError(f"{path}: line {number}: vertex index {index} is negative")
        indices.append(index)
        if named:
            if text[0].lower() in (n.lower() for n in names):
                raise ValueError(f"{path}: line {number}: marker {text[0]!r} is named twice")
            names.append(text[0])
    if not indices:
        raise ValueError(f"{path}: no marker vertices in the file")
    return (names if named else None), np.asarray(indices, dtype=np.int64)


def _markers_in_file_order(take, names: Optional[List[str]], vertices: np.ndarray, vertices_path: Path,
                           markers_path: Path) -> Tuple[np.ndarray, np.ndarray, List[str]]:
    """The take's positions and the marker vertices in one order. A named vertex file is matched
    to the take's marker names (case-insensitively, a marker file's ``Subject:`` prefix ignored);
    an unnamed one goes by position and must have one index per marker. Markers of the take with
    no vertex are left out and returned by name."""
    positions = take.positions
    if names is None:
        if len(vertices) != positions.shape[1]:
            raise ValueError(f"{vertices_path}: {len(vertices)} marker vertices, but {markers_path} has "
                             f"{positions.shape[1]} markers (give one index per marker, in the file's order, or "
                             "NAME INDEX lines)")
        return positions, vertices, []

    def key(name: str) -> str:
        return name.split(":")[-1].strip().lower()

    in_take = {key(n): i for i, n in enumerate(take.names)}
    missing = [n for n in names if key(n) not in in_take]
    if missing:
        raise ValueError(f"{vertices_path}: marker(s) {', '.join(missing[:8])} are not in {markers_path} "
                         f"(it has {', '.join(list(take.names)[:8])}{' …' if len(take.names) > 8 else ''})")
    columns = [in_take[key(n)] for n in names]
    unused = [n for i, n in enumerate(take.names) if i not in set(columns)]
    return positions[:, columns, :], vertices, unused


def _rig_for_animation(args: argparse.Namespace):
    from .formats.rig_io import read_blendshapes

    rig = read_blendshapes(args.rig, neutral=args.neutral)
    if len(rig) == 0:
        raise _cli().CliError(f"{args.rig}: a rig without targets (blendshapes) cannot be animated")
    if rig.meters_per_unit is None:
        rig = rig._replace(meters_per_unit=_cli().UNITS[args.units])
    return rig


def _check_output(path: Path) -> None:
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise _cli().CliError(f"{path}: animation is written to {', '.join(ANIMATION_SUFFIXES)} "
                              "(an OBJ folder or a mesh file cannot hold animation)")
    if suffix in (".usd", ".usda", ".usdc"):
        from .formats.usd import _pxr
        _pxr()  # MissingExtraError naming blendcore[usd] before the work, not after


def _solve_markers(args: argparse.Namespace, rig) -> Tuple[object, List[str]]:
    """(ShapeAnimation, summary lines) from --markers and --marker-vertices."""
    import blendcore as bc

    from .animation import read_markers, read_weight_curves
    from .animation.shape_animation import ShapeAnimation

    cli = _cli()
    if args.marker_vertices is None:
        raise cli.CliError("--markers needs --marker-vertices FILE (the rig vertex under each marker; "
                           "`blendcore markers RIG -o FILE` proposes a layout)")
    take = read_markers(args.markers, units=args.marker_units)
    names, vertices = read_marker_vertices(args.marker_vertices)
    if vertices.max() >= rig.vertex_count:
        raise cli.CliError(f"{args.marker_vertices}: vertex index {int(vertices.max())} is out of range "
                           f"(the rig {args.rig} has {rig.vertex_count} vertices)")
    positions, vertices, unused = _markers_in_file_order(take, names, vertices, args.marker_vertices, args.markers)
    # The take's unit to the rig's: least-squares compares marker motion with the rig's own.
    scale = float(take.meters_per_unit) / float(rig.meters_per_unit)
    frames = positions * scale
    fps = args.fps or take.fps
    regularizers = {}
    if args.method == "least-squares":
        regularizers = {"temporal": args.temporal, "sparsity": args.sparsity, "smoothing": args.smoothing}
    elif args.temporal is not None or args.sparsity is not None or args.smoothing is not None:
        raise cli.CliError("--temporal, --sparsity, --smoothing: options of --method least-squares")
    key_poses = None
    performer_neutral = None
    if args.method == "deng2006":
        if args.key_poses is None:
            raise cli.CliError("--method deng2006 needs --key-poses FILE: a CSV of frame numbers of the take and "
                               "the rig weights each shows (a frame column, then one column per shape)")
        curves = read_weight_curves(args.key_poses)
        matched, _ = curves.match(rig.names)
        key_weights = np.asarray(matched.weights)[np.asarray(curves.frames, dtype=np.int64) - int(curves.frames[0])]
        index = np.asarray(curves.frames, dtype=np.int64) - int(take.start_frame)
        if index.min() < 0 or index.max() >= len(frames):
            raise cli.CliError(f"{args.key_poses}: key frame numbers run {int(curves.frames[0])}..{int(curves.frames[-1])}, "
                               f"outside the take's frames")
        key_poses = (frames[index], key_weights)
    elif args.key_poses is not None:
        raise cli.CliError("--key-poses: an option of --method deng2006")
    if args.performer_neutral_frame is not None:
        first, last = args.performer_neutral_frame
        what = f"--performer-neutral-frame {first}" + ("" if last == first else f":{last}")
        rows = np.arange(first, last + 1) - int(take.start_frame)
        if rows[0] < 0 or rows[-1] >= len(frames):
            raise cli.CliError(f"{what}: not a frame of {args.markers} (its frames are {int(take.start_frame)}.."
                               f"{int(take.start_frame) + len(frames) - 1})")
        held = frames[rows]
        seen = ~np.isnan(held[:, :, 0])
        if not seen.any(axis=0).all():
            lost = [str(i) for i in np.flatnonzero(~seen.any(axis=0))[:8]]
            raise cli.CliError(f"{what}: marker(s) {', '.join(lost)} (in the file's order) are missing in every "
                               "frame of the neutral; it needs every marker")
        # the mean over the frames where each marker is present: a longer hold averages the noise
        performer_neutral = np.nansum(held, axis=0) / seen.sum(axis=0)[:, None]
    retargeter = bc.MarkerRetargeter(rig.neutral, rig.targets, vertices, method=args.method, key_poses=key_poses,
                                     performer_neutral=performer_neutral,
                                     **{k: v for k, v in regularizers.items() if v is not None})
    start = time.perf_counter()
    solved = retargeter.solve_detailed(frames)
    seconds = time.perf_counter() - start
    mm = float(rig.meters_per_unit) * 1000.0
    residual = np.asarray(solved.residual) * mm
    angles = np.degrees(np.arccos(np.clip((np.trace(np.asarray(solved.head_rotation), axis1=1, axis2=2) - 1) / 2, -1, 1)))
    moved = np.linalg.norm(np.asarray(solved.head_translation) - np.asarray(solved.head_translation)[:1], axis=1) * mm
    missing = np.asarray(solved.missing)
    animation = ShapeAnimation(np.asarray(solved.weights), tuple(rig.names), fps, int(take.start_frame))
    method = args.method if args.method != "least-squares" else f"least-squares, {retargeter.smoothing} smoothing"
    lines = [f"  markers: {frames.shape[1]} of {args.markers} on rig vertices ({method}); solved "
             f"{len(frames)} frames in {seconds:.3f} s ({len(frames) / max(seconds, 1e-9):,.0f} frames/s)",
             f"  marker fit residual (RMS per frame): median {np.median(residual):.3g} mm, 95th percentile "
             f"{np.percentile(residual, 95):.3g} mm, max {residual.max():.3g} mm",
             f"  head motion removed: up to {angles.max():.1f} deg, {moved.max():.1f} mm",
             f"  missing markers: {int((missing > 0).sum())} frame(s) with any, at most {int(missing.max())} in a frame"]
    if performer_neutral is not None and args.method == "least-squares":
        lines.append(f"  read against the performer's neutral ({what}): the rig is {retargeter.performer_scale:.3g} "
                     "times the performer's size")
    if unused:
        lines.append(f"  markers in the file with no rig vertex (not used): {', '.join(unused)}")
    lines += [f"  {line}" for line in take.missing_report()]
    return animation, lines


def _weights_animation(args: argparse.Namespace, rig) -> Tuple[object, List[str]]:
    """(ShapeAnimation, summary lines) from --weights: the curves matched to the rig's shapes by
    name (case-insensitively, ARKit and ICT-style names as aliases); what matched nothing on
    either side is listed, never dropped silently."""
    from .animation import read_weight_curves

    curves = read_weight_curves(args.weights, clip=args.clip, fps=args.fps)
    animation, report = curves.match(rig.names, clip=args.clip)
    lines = [f"  weights: {len(curves.names)} curve(s) in {args.weights} ({curves.source_format}, {curves.fps:g} fps)"]
    lines += [f"  {line}" for line in report.lines()]
    return animation, lines


def cmd_animate(args: argparse.Namespace) -> int:
    from .formats.rig_io import write_blendshapes

    cli = _cli()
    _check_output(args.output)
    if (args.weights is None) == (args.markers is None):
        raise cli.CliError("give one of --weights FILE (weight curves) or --markers FILE (a marker capture)")
    if args.preview is not None and args.preview.suffix.lower() not in PREVIEW_SUFFIXES:
        raise cli.CliError(f"--preview {args.preview}: write {', '.join(PREVIEW_SUFFIXES)}")
    if args.weights is not None:
        for flag, given in (("--marker-vertices", args.marker_vertices), ("--key-poses", args.key_poses),
                            ("--marker-units", args.marker_units),
                            ("--performer-neutral-frame", args.performer_neutral_frame)):
            if given is not None:
                raise cli.CliError(f"{flag}: an option of --markers, not of --weights")
    if args.markers is not None and args.clip:
        raise cli.CliError("--clip: an option of --weights (solved weights are in [0, 1] already)")
    from tqdm import tqdm

    stages = ["read the rig", "read the weights" if args.weights is not None else "solve the markers",
              "write " + args.output.name] + (["write the preview"] if args.preview is not None else [])
    show = not args.no_progress and sys.stderr.isatty()
    start = time.perf_counter()
    with tqdm(total=len(stages), disable=not show, file=sys.stderr, unit="step", desc="animate") as bar:
        def step(done: int) -> None:
            bar.update(1)
            if done + 1 < len(stages):
                bar.set_postfix_str(stages[done + 1])

        bar.set_postfix_str(stages[0])
        rig = _rig_for_animation(args)
        step(0)
        if args.weights is not None:
            animation, lines = _weights_animation(args, rig)
        else:
            animation, lines = _solve_markers(args, rig)
        step(1)
        write_blendshapes(args.output, rig, animation=animation)
        step(2)
        if args.preview is not None:
            from .preview import write_animation_preview
            write_animation_preview(rig, animation, args.preview)
            step(3)
    seconds = time.perf_counter() - start
    frames = animation.frame_count
    print(f"wrote {frames} frame{'s' if frames != 1 else ''} at {animation.fps:g} fps ({frames / animation.fps:.2f} s) "
          f"of {len(rig)} shapes to {args.output} in {seconds:.2f} s")
    for line in lines:
        print(line)
    if args.preview is not None:
        print(f"  preview: {args.preview}")
    return cli.EXIT_OK


def cmd_markers(args: argparse.Namespace) -> int:
    import blendcore as bc

    from ._atomic import write_text_atomic

    cli = _cli()
    if args.count < 4:
        raise cli.CliError(f"--count {args.count}: at least 4 markers (the head's rigid fit needs 4 steady ones)")
    rig = _rig_for_animation(args)
    if args.count > rig.vertex_count:
        raise cli.CliError(f"--count {args.count}: the rig {args.rig} has only {rig.vertex_count} vertices")
    per_mm = 0.001 / float(rig.meters_per_unit)  # rig units in a millimetre
    try:
        vertices = np.asarray(bc.propose_marker_layout(rig.neutral, rig.triangles, rig.targets, count=args.count,
                                                       noise=args.noise * per_mm, spacing=args.spacing * per_mm))
    except ValueError as err:
        raise cli.CliError(f"{args.rig}: {err} (--noise {args.noise:g} mm, --spacing {args.spacing:g} mm: "
                           f"{args.noise * per_mm:g} and {args.spacing * per_mm:g} in the rig's units)") from None
    width = len(str(len(vertices)))
    lines = [f"# blendcore markers: {len(vertices)} marker vertices on {Path(args.rig).name} "
             f"({rig.vertex_count} vertices); NAME VERTEX, one marker a line",
             *(f"M{i + 1:0{width}d} {int(v)}" for i, v in enumerate(vertices))]
    write_text_atomic(args.output, "\n".join(lines) + "\n")
    motion = np.linalg.norm(rig.targets[:, vertices] - rig.neutral[vertices], axis=2).max(axis=0)
    mm = float(rig.meters_per_unit) * 1000.0
    print(f"wrote {len(vertices)} marker vertices to {args.output}")
    print(f"  largest motion over the rig's {len(rig)} shapes at the markers: median {np.median(motion) * mm:.3g} mm, "
          f"min {motion.min() * mm:.3g} mm (the steadiest anchor the head's rigid fit), max {motion.max() * mm:.3g} mm")
    return cli.EXIT_OK


def add_parsers(sub, formats: str) -> None:
    """Register ``animate`` and ``markers`` on the ``blendcore`` sub-command parser."""
    cli = _cli()
    p = sub.add_parser("animate", help="animate a rig from weight curves or a marker capture; write .glb/.usda",
                       description="Animate RIG's blendshapes and write the rig with the animation to OUTPUT "
                                   "(.glb/.gltf: a morph-target weights channel; .usd/.usda/.usdc: a UsdSkel "
                                   "animation with blendShapeWeights time samples). The motion is either weight "
                                   "curves (--weights: a Live Link Face CSV or a plain CSV with a frame column and "
                                   "one column per shape, matched by name, case-insensitively) or a marker capture "
                                   "(--markers: Vicon or OptiTrack CSV, a plain CSV, or C3D, with "
                                   "--marker-vertices naming the rig vertex under each marker), solved into "
                                   "weights after the head's rigid motion is removed.")
    p.add_argument("rig", type=Path, metavar="RIG", help=f"the rig to animate ({formats})")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUTPUT", help="a .glb/.gltf or .usd/.usda/.usdc")
    motion = p.add_argument_group("motion (one of)")
    motion.add_argument("--weights", type=Path, metavar="CSV", help="weight curves: Live Link Face CSV or plain CSV")
    motion.add_argument("--markers", type=Path, metavar="FILE", help="marker positions per frame: .csv (Vicon, "
                                                                     "OptiTrack, plain) or .c3d")
    p.add_argument("--marker-vertices", type=Path, metavar="FILE",
                   help="--markers: the rig vertex under each marker, 'NAME INDEX' lines (matched to the file's "
                        "marker names) or one 'INDEX' a line in the file's marker order")
    p.add_argument("--method", choices=["least-squares", "deng2006"], default="least-squares",
                   help="--markers: least-squares (default; bounded least squares on the rig's own marker motion, "
                        "for markers on the rig's face, or on another performer's with --performer-neutral-frame) "
                        "or deng2006 (a performer whose face differs: "
                        "PCA + RBF regression learned from --key-poses, Deng et al. 2006)")
    p.add_argument("--key-poses", type=Path, metavar="CSV",
                   help="deng2006: a plain weight CSV whose frame column names frames of the take and whose "
                        "shape columns give the rig weights each shows (20-40 poses; include a neutral frame "
                        "with every weight 0, or give --performer-neutral-frame)")
    p.add_argument("--performer-neutral-frame", type=_frame_range, metavar="N[:M]",
                   help="the take's frame (or frames N to M, averaged: a held neutral averages the marker "
                        "noise) where the performer holds a neutral face. least-squares: for a performer whose "
                        "face is not the rig's, the take is read against it (the rig's marker motion carried "
                        "onto the performer's size and pose); deng2006: default the key pose whose weights "
                        "are all 0")
    p.add_argument("--temporal", type=_non_negative, metavar="X",
                   help="least-squares: the pull towards the previous frame's weights, relative to the rig's "
                        "marker motion (default 0.003; 0.03 for noisy capture, which lags fast shapes)")
    p.add_argument("--sparsity", type=_non_negative, metavar="X",
                   help="least-squares: the L1 weight that keeps shapes the markers barely see at 0 "
                        "(default 0.0003; 0.003 for noisy capture)")
    p.add_argument("--smoothing", choices=["causal", "symmetric"], default=None,
                   help="least-squares: the temporal term pulls each frame towards the previous one (causal, "
                        "default) or neighbouring frames towards each other over the whole take (symmetric: no "
                        "lag, more accurate, about a third of the speed; for noisy capture with --temporal 0.3 "
                        "--sparsity 0.001, which flattens fast blinks)")
    p.add_argument("--marker-units", choices=list(cli.UNITS), default=None,
                   help="--markers: the unit of a marker file that does not say (plain CSV; Vicon and OptiTrack "
                        "files say it)")
    p.add_argument("--fps", type=cli._positive, metavar="FPS", help="frame rate (default: the file's)")
    p.add_argument("--clip", action="store_true", help="--weights: clip values outside [0, 1] instead of refusing them")
    p.add_argument("--preview", type=Path, metavar="FILE", help="also write a preview: .png (a contact sheet of "
                                                                "frames), .gif, or .mp4 (with ffmpeg)")
    p.add_argument("--units", choices=list(cli.UNITS), default="cm",
                   help="the rig's unit when its format does not say (OBJ; default cm)")
    p.add_argument("--neutral", metavar="NAME", help="OBJ-folder rig: the neutral's file (default neutral.obj)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (it is off anyway when stderr is "
                                                              "not a terminal)")
    p.set_defaults(run=cmd_animate)

    p = sub.add_parser("markers", help="propose a facial marker layout on a rig (rig vertex per marker)",
                       description="Propose COUNT marker positions on RIG, spread over the regions its blendshapes "
                                   "move plus steady anchors (forehead, nose bridge) for the head's rigid fit, and "
                                   "write them as 'NAME VERTEX' lines, the --marker-vertices file of "
                                   "`blendcore animate`.")
    p.add_argument("rig", type=Path, metavar="RIG", help=f"the rig ({formats})")
    p.add_argument("--count", type=int, default=60, metavar="N", help="how many markers (default 60)")
    p.add_argument("--noise", type=_positive, default=1.0, metavar="MM",
                   help="the capture's noise per coordinate, in mm, that the layout is designed for (default 1)")
    p.add_argument("--spacing", type=_non_negative, default=8.0, metavar="MM",
                   help="the least distance between two moving markers, in mm (default 8)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FILE", help="where to write the layout")
    p.add_argument("--units", choices=list(cli.UNITS), default="cm",
                   help="the rig's unit when its format does not say (OBJ; default cm)")
    p.add_argument("--neutral", metavar="NAME", help="OBJ-folder rig: the neutral's file (default neutral.obj)")
    p.set_defaults(run=cmd_markers)
