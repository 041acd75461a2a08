"""The real-heads benchmark (issue 20): what a user sees when the sample rig is transferred onto a
head that ICT-FaceKit's model never made.

For every head of the development set (data/realheads/realheads.py), one row:

1. **Fit.** ``bc.fit_correspondence(V, F, ref_V, ref_F)`` with no landmarks and no options,
   what ``blendcore transfer`` fits: accepted, or refused (the reason's first line); a refused
   fit is retried with ``force=True`` (what ``--force`` gives) so the transfer can still be
   measured.
2. **Transfer** the five reference shapes (``data/sample/reference``) the way a user does: the
   ``blendcore transfer`` command itself, in a subprocess, on the head written as OBJ, with the
   default method (contact-aware, the rig's contact shapes found by the command) and the
   correspondence of step 1 (``--correspondence``); the new rig is an OBJ folder (in the head's
   own unit), read back with ``bc.read_blendshapes``.
3. **Measure** (benchmarks/real_head_measures.py) against the reference rig's own values at its
   own measurement points: blink lid opening per eye (fraction of neutral), jawOpen's lip gap over
   the face size (eye distance), jawOpen + mouthClose's lip gap (mm), the nose tip's motion on
   jawOpen (mm), the largest edge stretch, flipped triangles, roughness; and the issue's targets as
   pass/fail.

Writes benchmarks/results/real_heads.md and .csv (the CSV also has every shape's figures and the
used fit's own report: residuals in mm, covered fraction, flipped triangles), and front views (neutral, eyeBlink_L, jawOpen) of
each new rig's face in docs/images/real_heads/ (``blendcore.preview.render_preview``).

    python benchmarks/real_heads.py                    # every head (about 5 minutes on 2 cores)
    python benchmarks/real_heads.py --quick            # without the 200k-vertex scan
    python benchmarks/real_heads.py --heads mh-head,mediapipe-face --no-images
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "data" / "realheads"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import real_head_measures as measure  # noqa: E402
import realheads  # noqa: E402

REFERENCE = ROOT / "data" / "sample" / "reference"
RESULTS = ROOT / "benchmarks" / "results"
IMAGES = ROOT / "docs" / "images" / "real_heads"
SHAPES = ("eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthClose", "mouthSmile_L")
PICTURED = ("eyeBlink_L", "jawOpen")
# the targets
BLINK_MAX = 0.2                # lid opening on a blink, fraction of neutral
JAW_RELATIVE_TOLERANCE = 0.25  # jawOpen's lip gap / face size within 25 % of the reference's
LIPS_MARGIN_MM = 1.0           # jawOpen + mouthClose lip gap at most the reference's + 1 mm
NOSE_MARGIN_MM = 1.0           # nose tip motion on jawOpen at most the reference's + 1 mm
ROUGHNESS_FACTOR = 1.5         # roughness at most 1.5 x the reference's, every shape


@dataclass
class Figures:
    """The measurements of one rig (the reference's, or a transferred one), lengths in mm."""

    blink: Dict[str, float] = field(default_factory=dict)     # "left"/"right": opening on eyeBlink_L/_R
    jaw_relative: float = float("nan")                        # lip gap on jawOpen / face size
    jaw_close_mm: float = float("nan")                        # lip gap on jawOpen + mouthClose
    nose_mm: float = float("nan")                             # nose tip motion on jawOpen
    stretch: Dict[str, float] = field(default_factory=dict)   # per shape
    flips: Dict[str, int] = field(default_factory=dict)
    roughness: Dict[str, float] = field(default_factory=dict)


@dataclass
class Row:
    head: str
    kind: str
    vertices: int
    unit_mm: float
    fit: str = ""                  # accepted / refused / failed
    reason: str = ""
    fit_s: float = float("nan")
    forced_fit_s: float = float("nan")
    transfer: str = ""             # ok, or the error
    fit_quality: Dict[str, float] = field(default_factory=dict)   # the used fit's report, residuals in mm
    figures: Optional[Figures] = None
    passes: Dict[str, bool] = field(default_factory=dict)


def measure_rig(neutral: np.ndarray, F: np.ndarray, targets: Dict[str, np.ndarray], lids, lips, nose: int,
                mm_per_unit: float) -> Figures:
    """The figures of a rig whose targets (full positions) are named as SHAPES."""
    size = measure.face_size(neutral, lids)
    out = Figures()
    out.blink = {"left": measure.opening_ratio(neutral, targets["eyeBlink_L"], lids["left"]),
                 "right": measure.opening_ratio(neutral, targets["eyeBlink_R"], lids["right"])}
    out.jaw_relative = measure.mean_pair_distance(targets["jawOpen"], lips) / size
    both = targets["jawOpen"] + targets["mouthClose"] - neutral
    out.jaw_close_mm = measure.mean_pair_distance(both, lips) * mm_per_unit
    out.nose_mm = float(np.linalg.norm(targets["jawOpen"][nose] - neutral[nose])) * mm_per_unit
    for name in SHAPES:
        out.stretch[name] = measure.max_edge_stretch(neutral, targets[name], F)
        out.flips[name] = measure.flipped_triangles(neutral, targets[name], F)
        out.roughness[name] = measure.roughness(neutral, targets[name], F, size)
    return out


def reference_figures(bc) -> Figures:
    rig = bc.read_blendshapes(REFERENCE)
    lids, lips, nose = realheads.reference_points()
    return measure_rig(rig.neutral, np.asarray(rig.triangles), {n: rig[n] for n in SHAPES}, lids, lips, nose,
                       realheads.REFERENCE_MM_PER_UNIT)


def judge(head: Figures, ref: Figures) -> Dict[str, bool]:
    """The issue's targets, pass or fail."""
    return {
        "blink": all(head.blink[e] <= BLINK_MAX for e in ("left", "right")),
        "jaw": abs(head.jaw_relative / ref.jaw_relative - 1.0) <= JAW_RELATIVE_TOLERANCE,
        "lips": head.jaw_close_mm <= ref.jaw_close_mm + LIPS_MARGIN_MM,
        "nose": head.nose_mm <= ref.nose_mm + NOSE_MARGIN_MM,
        "flips": all(head.flips[s] <= ref.flips[s] for s in SHAPES),
        "rough": all(head.roughness[s] <= ROUGHNESS_FACTOR * ref.roughness[s] for s in SHAPES),
    }


def first_line(err: BaseException, limit: int = 400) -> str:
    text = (str(err).strip().splitlines() or [type(err).__name__])[0]
    return text if len(text) <= limit else text[:limit - 1] + "…"


def write_obj(path: Path, V: np.ndarray, F: np.ndarray) -> None:
    """A plain OBJ (9 significant digits), written as a scanner would: with whatever non-manifold
    bits the head has (``bc.write_mesh`` refuses those, through OpenMesh)."""
    with open(path, "w", encoding="ascii") as f:
        np.savetxt(f, V, fmt="v %.9g %.9g %.9g")
        np.savetxt(f, np.asarray(F, dtype=np.int64) + 1, fmt="f %d %d %d")


def transfer_with_cli(head: realheads.Head, corr, folder: Path):
    """(neutral (n, 3), shapes (5, n, 3) in SHAPES order) of the rig ``blendcore transfer`` (default
    method) writes for ``head``."""
    import blendcore as bc

    mesh, corr_path, out = folder / f"{head.name}.obj", folder / f"{head.name}_corr.npz", folder / f"{head.name}_rig"
    write_obj(mesh, head.vertices, head.triangles)
    corr.save(corr_path)
    cmd = [sys.executable, "-m", "blendcore.cli", "transfer", str(REFERENCE), str(mesh), "-o", str(out),
           "--correspondence", str(corr_path), "--no-progress"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or [""])[-1].replace(f"{folder}/", "")
        raise RuntimeError(f"blendcore transfer exited {done.returncode}: {last}")
    rig = bc.read_blendshapes(out)
    if rig.vertex_count != head.vertex_count:
        raise RuntimeError(f"the new rig has {rig.vertex_count} vertices, the head {head.vertex_count}")
    # the OBJ round trip keeps 6 decimals or so: measure on what the rig holds
    return rig.neutral, np.stack([rig[n] for n in SHAPES])


def canonical(head: realheads.Head, X: np.ndarray) -> np.ndarray:
    """Positions of ``head`` (or one of its shapes) in its base head's frame: y up, facing +z."""
    if head.transform is None:
        return X
    return X @ np.linalg.inv(head.transform).T


def render(head: realheads.Head, neutral: np.ndarray, shapes: np.ndarray, path: Path) -> None:
    """Front views of the face: neutral and PICTURED, the triangles within 1.4 face sizes of the nose tip."""
    from blendcore.preview import render_preview
    from blendcore.rig import BlendshapeSet

    N = canonical(head, neutral)
    F = np.asarray(head.triangles)   # a mirrored head mirrored back has its triangles facing out again
    radius = 1.4 * measure.face_size(N, head.lids)
    near = np.linalg.norm(N - N[head.nose_tip], axis=1) < radius
    F = F[near[F].all(axis=1)]
    used = np.unique(F)
    remap = np.full(len(N), -1)
    remap[used] = np.arange(len(used))
    targets = np.stack([canonical(head, shapes[SHAPES.index(n)])[used] for n in PICTURED])
    rig = BlendshapeSet.from_triangles(N[used], remap[F], list(PICTURED), targets)
    path.parent.mkdir(parents=True, exist_ok=True)
    render_preview(path, rig, shapes=list(PICTURED), dpi=100)


def run_head(bc, name: str, ref_V, ref_F, ref: Figures, folder: Path, images: Optional[Path]) -> Row:
    head = realheads.build(name)
    row = Row(name, head.kind, head.vertex_count, head.mm_per_unit)
    # what `blendcore transfer` fits: a mesh's skin, its small separate components (eyes, teeth,
    # lashes) being parts (blendcore.parts.components)
    from blendcore.parts.components import split_components

    pieces = split_components(bc.Character.of_mesh(bc.BlendshapeSet.from_triangles(head.vertices, head.triangles)))
    skin = pieces[0].skin.mesh if pieces is not None else None
    fit_V, fit_F = (skin.neutral, skin.triangles) if skin is not None else (head.vertices, head.triangles)
    start = time.perf_counter()
    try:
        corr = bc.fit_correspondence(fit_V, fit_F, ref_V, ref_F)
        row.fit = "accepted"
        row.fit_s = time.perf_counter() - start
    except ValueError as err:
        row.fit_s = time.perf_counter() - start
        row.fit, row.reason = "refused", first_line(err)
        start = time.perf_counter()
        try:
            corr = bc.fit_correspondence(fit_V, fit_F, ref_V, ref_F, force=True)
        except ValueError as err2:
            row.fit, row.reason = "failed", first_line(err2)
            return row
        finally:
            row.forced_fit_s = time.perf_counter() - start
    report = corr.report
    for key, scale in (("residual_median", head.mm_per_unit), ("residual_p95", head.mm_per_unit),
                       ("covered_fraction", 1.0), ("flipped_triangles", 1.0)):
        try:
            row.fit_quality[key] = float(report[key]) * scale
        except (KeyError, TypeError, ValueError):
            row.fit_quality[key] = float("nan")
    try:
        neutral, shapes = transfer_with_cli(head, corr, folder)
    except (RuntimeError, ValueError) as err:
        row.transfer = first_line(err)
        return row
    row.transfer = "ok"
    F = np.asarray(head.triangles)
    row.figures = measure_rig(neutral, F, dict(zip(SHAPES, shapes)), head.lids, head.lips, head.nose_tip,
                              head.mm_per_unit)
    row.passes = judge(row.figures, ref)
    if images is not None:
        render(head, neutral, shapes, images / f"{name}.png")
    return row


def _f(x: float, digits: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


TARGET_NAMES = {"blink": f"blink ≤ {BLINK_MAX}", "jaw": f"jaw ±{JAW_RELATIVE_TOLERANCE:.0%}",
                "lips": f"lips ≤ ref+{LIPS_MARGIN_MM:g}", "nose": f"nose ≤ ref+{NOSE_MARGIN_MM:g}",
                "flips": "flips ≤ ref", "rough": f"rough ≤ {ROUGHNESS_FACTOR}×ref"}


def markdown(rows: Sequence[Row], ref: Figures, machine: str) -> str:
    lines = ["# Real heads: the sample rig transferred onto heads ICT-FaceKit never made", "",
             f"`python benchmarks/real_heads.py` ({machine}). One row per head of data/realheads "
             "(docs/real_heads.md); the fit is `bc.fit_correspondence` with no landmarks (a refused fit is "
             "retried with `force=True` and still measured, marked *forced*); the transfer is `blendcore transfer` "
             "with its default method (contact-aware). Ratios are of the transferred rig; *ref* is the reference rig "
             "measured the same way at its own points.", "",
             "Columns: blink L/R = lid opening on eyeBlink_L/_R (fraction of neutral); jaw = lip gap on jawOpen "
             "over the face size (eye distance), as a multiple of the reference's; lips = lip gap on jawOpen + "
             "mouthClose (mm); nose = nose-tip motion on jawOpen (mm); stretch = largest edge stretch over the "
             "five shapes; flips = flipped triangles summed over the five shapes; rough = the largest "
             "roughness over the five shapes as a multiple of the reference's for that shape. ✓/✗: the issue's "
             "targets.", ""]
    ref_rough = max(ref.roughness.values())
    head_cols = ["head", "vertices", "fit", "fit s", "blink L", "blink R", "jaw ×ref", "lips mm", "nose mm",
                 "stretch", "flips", "rough ×ref"] + list(TARGET_NAMES.values())
    lines.append("| " + " | ".join(head_cols) + " |")
    lines.append("|" + "---|" * len(head_cols))
    lines.append("| **reference** | 9409 | – | – | " + " | ".join([
        _f(ref.blink["left"]), _f(ref.blink["right"]), "1.00", _f(ref.jaw_close_mm, 1), _f(ref.nose_mm, 1),
        _f(max(ref.stretch.values())), str(sum(ref.flips.values())), "1.00"]) + " |" + " |" * len(TARGET_NAMES))
    for r in rows:
        fit = r.fit + (" (forced)" if r.fit == "refused" else "")
        seconds = _f(r.fit_s, 1) + (f" + {_f(r.forced_fit_s, 1)}" if np.isfinite(r.forced_fit_s) else "")
        if r.figures is None:
            cells = [r.head, str(r.vertices), fit, seconds] + [f"no transfer: {r.transfer or r.reason}"] + \
                    [""] * (len(head_cols) - 5)
        else:
            g = r.figures
            rough = max(g.roughness[s] / ref.roughness[s] for s in SHAPES)
            cells = [r.head, str(r.vertices), fit, seconds, _f(g.blink["left"]), _f(g.blink["right"]),
                     _f(g.jaw_relative / ref.jaw_relative), _f(g.jaw_close_mm, 1), _f(g.nose_mm, 1),
                     _f(max(g.stretch.values())), str(sum(g.flips.values())), _f(rough)] + \
                    ["✓" if r.passes[k] else "✗" for k in TARGET_NAMES]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Per shape, the reference's own values: "
              + "; ".join(f"{s}: stretch {_f(ref.stretch[s])}, flips {ref.flips[s]}, roughness {_f(ref.roughness[s])}"
                          for s in SHAPES)
              + f". Reference jawOpen lip gap / face size {_f(ref.jaw_relative, 3)}; reference roughness max "
              f"{_f(ref_rough)}.", "", "Why a fit was refused (the first line of its ValueError):", ""]
    lines += [f"- `{r.head}`: {r.reason}" for r in rows if r.reason] or ["- none"]
    return "\n".join(lines) + "\n"


def write_csv(path: Path, rows: Sequence[Row], ref: Figures) -> None:
    columns = ["head", "kind", "vertices", "mm_per_unit", "fit", "fit_s", "forced_fit_s", "transfer", "blink_left",
               "blink_right", "jaw_relative", "jaw_relative_over_ref", "jaw_close_mm", "nose_mm"] + \
              [f"{what}_{s}" for what in ("stretch", "flips", "roughness") for s in SHAPES] + \
              [f"pass_{k}" for k in TARGET_NAMES] + \
              ["fit_residual_median_mm", "fit_residual_p95_mm", "fit_covered_fraction", "fit_flipped_triangles",
               "reason"]
    quality = ("residual_median", "residual_p95", "covered_fraction", "flipped_triangles")

    def values(name, kind, n, mm, fit, fit_s, forced, transfer, g: Optional[Figures], passes, fit_quality,
               reason):
        def seconds(x):
            return f"{x:.2f}" if np.isfinite(x) else ""
        out = [name, kind, n, mm, fit, seconds(fit_s), seconds(forced), transfer]
        if g is None:
            out += [""] * (len(columns) - len(out) - len(quality) - 1)
        else:
            out += [f"{g.blink['left']:.4f}", f"{g.blink['right']:.4f}", f"{g.jaw_relative:.4f}",
                    f"{g.jaw_relative / ref.jaw_relative:.4f}", f"{g.jaw_close_mm:.3f}", f"{g.nose_mm:.3f}"]
            out += [f"{g.stretch[s]:.4f}" for s in SHAPES] + [str(g.flips[s]) for s in SHAPES] + \
                   [f"{g.roughness[s]:.4f}" for s in SHAPES]
            out += [("pass" if passes[k] else "fail") if passes else "" for k in TARGET_NAMES]
        out += [f"{fit_quality[k]:.4g}" if np.isfinite(fit_quality.get(k, float("nan"))) else "" for k in quality]
        return out + [reason]

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        w.writerow(values("reference", "ICT-FaceKit face region", 9409, 10.0, "", float("nan"), float("nan"), "",
                          ref, {}, {}, ""))
        for r in rows:
            w.writerow(values(r.head, r.kind, r.vertices, r.unit_mm, r.fit, r.fit_s, r.forced_fit_s, r.transfer,
                              r.figures, r.passes, r.fit_quality, r.reason))


def print_table(rows: Sequence[Row], ref: Figures) -> None:
    print(f"{'head':30s} {'verts':>7s} {'fit':>9s} {'s':>5s} {'blinkL':>6s} {'blinkR':>6s} {'jaw/r':>6s} "
          f"{'lipsmm':>6s} {'nosemm':>6s} {'flips':>5s}  targets")
    print(f"{'reference':30s} {9409:7d} {'':>9s} {'':>5s} {ref.blink['left']:6.2f} {ref.blink['right']:6.2f} "
          f"{1.0:6.2f} {ref.jaw_close_mm:6.1f} {ref.nose_mm:6.1f} {sum(ref.flips.values()):5d}")
    for r in rows:
        g = r.figures
        if g is None:
            print(f"{r.head:30s} {r.vertices:7d} {r.fit:>9s} {r.fit_s:5.1f}  no transfer: {r.transfer or r.reason}")
            continue
        marks = " ".join(f"{k}{'+' if v else '-'}" for k, v in r.passes.items())
        print(f"{r.head:30s} {r.vertices:7d} {r.fit:>9s} {r.fit_s:5.1f} {g.blink['left']:6.2f} {g.blink['right']:6.2f} "
              f"{g.jaw_relative / ref.jaw_relative:6.2f} {g.jaw_close_mm:6.1f} {g.nose_mm:6.1f} "
              f"{sum(g.flips.values()):5d}  {marks}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--heads", help="comma-separated head names (default: all); one of " + ", ".join(realheads.HEAD_NAMES))
    p.add_argument("--quick", action="store_true", help="leave out the 200k-vertex dense scan")
    p.add_argument("--no-images", action="store_true", help="write no pictures")
    p.add_argument("--results", type=Path, default=RESULTS, help="where real_heads.md/.csv go")
    p.add_argument("--images", type=Path, default=IMAGES, help="where the pictures go")
    args = p.parse_args(argv)
    names: List[str] = list(realheads.QUICK_NAMES if args.quick else realheads.HEAD_NAMES)
    if args.heads:
        names = [n.strip() for n in args.heads.split(",") if n.strip()]
        unknown = [n for n in names if n not in realheads.HEAD_NAMES]
        if unknown:
            p.error(f"--heads: unknown head(s) {', '.join(unknown)} (known: {', '.join(realheads.HEAD_NAMES)})")
        if args.quick:
            names = [n for n in names if n in realheads.QUICK_NAMES]

    import blendcore as bc

    ref_V, ref_F = bc.read_mesh(str(REFERENCE / "neutral.obj"))
    ref = reference_figures(bc)
    rows: List[Row] = []
    with tempfile.TemporaryDirectory(prefix="real_heads_") as tmp:
        for name in names:
            start = time.perf_counter()
            try:
                row = run_head(bc, name, ref_V, ref_F, ref, Path(tmp), None if args.no_images else args.images)
            except Exception as err:  # one broken head must not hide the others' rows
                head = realheads.build(name)
                row = Row(name, head.kind, head.vertex_count, head.mm_per_unit, fit="error",
                          reason=f"{type(err).__name__}: {first_line(err)}")
            rows.append(row)
            print(f"  {name}: fit {row.fit} ({time.perf_counter() - start:.1f} s in all)", file=sys.stderr, flush=True)
    print_table(rows, ref)
    import os
    import platform
    machine = f"blendcore {getattr(bc, '__version__', '?')}, {platform.processor() or platform.machine()}, " \
              f"{os.cpu_count()} cores"
    args.results.mkdir(parents=True, exist_ok=True)
    (args.results / "real_heads.md").write_text(markdown(rows, ref, machine), encoding="utf-8")
    write_csv(args.results / "real_heads.csv", rows, ref)
    print(f"wrote {args.results / 'real_heads.md'} and .csv", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
