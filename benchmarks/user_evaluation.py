"""Tables 8-11 of benchmarks/paper_tables.py: the methods on sources as users meet them
(benchmarks/user_sources.py: remeshed, moved to mm or m, cropped, shuffled), each through three
correspondences measured in the same run:

* **automatic** -- ``bc.fit_correspondence`` with no input but the two meshes (what
  ``blendcore transfer`` does);
* **exact** -- built from the true points (the ceiling: what a perfect fit would give);
* **nricp (peer)** -- trimesh's ``nricp_amberg`` (Amberg et al. 2007), given the true pose
  (full run only: ~15-30 s a source).

Table 8: correspondence error in mm against the true points and fit time. Table 9: error
against the exact answer (median over shapes of the per-shape relative error, and pooled).
Table 10: lid and lip gaps at the reference's contact pairs, over the exact answer's. Table 11:
equivariance of the moved copies. Methods without a correspondence (the paper's structure-aware
transfer, expression cloning with its 68 landmarks) are listed for comparison.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

import user_sources as us

CORRESPONDENCES = ("automatic", "exact", "nricp (peer)")
#: (name, bc class, takes a correspondence)
METHODS: Sequence[Tuple[str, str, bool]] = (
    ("contact-aware transfer", "ContactAwareTransfer", True),
    ("deformation transfer", "DeformationTransfer", True),
    ("delta transfer", "DeltaTransfer", True),
    ("structure-aware, relative, uniform", "StructureAwareTransfer", False),
    ("expression cloning", "ExpressionCloning", False),
)
GAP_SHAPES = ("eyeBlink_L", "eyeBlink_R", "mouthClose")
TARGET_MEAN_MM, TARGET_P95_MM, TARGET_GAP_MM, TARGET_MEDIAN_GAIN = 0.8, 2.0, 0.5, 0.02


@dataclass
class UserResult:
    """One (source, method, correspondence) run."""

    source: str
    method: str
    correspondence: str
    status: str = "ok"
    reason: str = ""
    setup_s: float = float("nan")
    median_relative: float = float("nan")
    pooled_relative: float = float("nan")
    gaps: Dict[str, Tuple[float, float]] = field(default_factory=dict)   # shape: (method mm, truth mm)
    equivariance: float = float("nan")


@dataclass
class FitResult:
    """One correspondence on one source: its error against the truth and its time."""

    source: str
    correspondence: str
    status: str = "ok"
    reason: str = ""
    seconds: float = float("nan")
    error: Dict[str, float] = field(default_factory=dict)
    report: Dict[str, Any] = field(default_factory=dict)
    refused: str = ""     # the fit's ValueError when it refused the source (then measured with force=True)


def short_reason(exc: BaseException, limit: int = 240) -> str:
    """``Type: message`` on one line, at most ``limit`` characters."""
    text = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
    return text if len(text) <= limit else text[: limit - 1] + "…"


def fit_in_subprocess(V: np.ndarray, F: np.ndarray, rig, timeout: float = 600.0) -> Dict[str, float]:
    """Time bc.fit_correspondence in a fresh process and report its peak memory: {"seconds",
    "peak_mb" (the process's peak resident set, VmHWM, over its resident set just before the fit;
    not getrusage's ru_maxrss, which Linux carries over exec from the forking parent, so it read
    the evaluation process's own 1.4 GB),
    "refused" (the reason when the fit refused the source; it is then timed with force=True)}."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "meshes.npz"
        np.savez(path, V=V, F=F, RV=rig.neutral, RF=rig.F)
        code = (
            "import json, sys, time, numpy as np, blendcore as bc\n"
            "z = np.load(sys.argv[1]); V, F, RV, RF = z['V'], z['F'], z['RV'], z['RF']\n"
            "def status_mb(key):\n"
            "    for line in open('/proc/self/status'):\n"
            "        if line.startswith(key): return int(line.split()[1]) / 1024\n"
            "before = status_mb('VmRSS:'); t = time.perf_counter()\n"
            "try:\n"
            "    bc.fit_correspondence(V, F, RV, RF); refused = ''\n"
            "except ValueError as e:\n"
            "    refused = str(e).split(':')[1][:80]; t = time.perf_counter()\n"
            "    bc.fit_correspondence(V, F, RV, RF, force=True)\n"
            "s = time.perf_counter() - t\n"
            "peak = status_mb('VmHWM:')\n"
            "print(json.dumps({'seconds': s, 'peak_mb': peak - before, 'refused': refused}))\n")
        out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True,
                             timeout=timeout, check=False, env=dict(os.environ))
        if out.returncode != 0:
            raise RuntimeError(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "fit failed")
        return json.loads(out.stdout.strip().splitlines()[-1])


def _build(bc, name: str, src: us.UserSource, rig, corr, contact_targets):
    """The method on this source (through ``corr`` where it takes one)."""
    if name == "contact-aware transfer":
        return bc.ContactAwareTransfer(src.V, src.F, rig.neutral, rig.F, contact_shapes=contact_targets,
                                       correspondence=corr)
    if name == "deformation transfer":
        return bc.DeformationTransfer(src.V, src.F, rig.neutral, rig.F, correspondence=corr)
    if name == "delta transfer":
        return bc.DeltaTransfer(src.V, src.F, rig.neutral, correspondence=corr)
    if name == "structure-aware, relative, uniform":
        solver = bc.StructureAwareTransfer(src.V, src.F)

        class Relative:
            def transfer_many(self, R):
                return solver.transfer_many(R, reference_neutral=rig.neutral)
        return Relative()
    if name == "expression cloning":
        return bc.ExpressionCloning(src.V, src.F, rig.neutral, rig.F, src.landmarks, rig.landmarks)
    raise KeyError(name)


def evaluate_user_sources(bc, rig, sources: Sequence[us.UserSource], identities: Dict[str, Any],
                          contact_shapes: Sequence[str], contact_pairs: Dict[str, np.ndarray],
                          peer: bool = True, log: Callable[[str], None] = print):
    """Run every correspondence and method on every source. ``identities``: source name -> the
    paper_tables.Source (reference topology) it was made from. Returns (fit results, results)."""
    fits: List[FitResult] = []
    results: List[UserResult] = []
    contact_targets = np.stack([rig.expressions[rig.index(c)] for c in contact_shapes]) if contact_shapes else None
    kept: Dict[Tuple[str, str, str], np.ndarray] = {}
    moved = {s.base for s in sources if s.base}
    by_name = {s.name: s for s in sources}
    for src in sources:
        if src.timing_only:   # fit time and memory only, measured in a fresh process by the caller
            continue
        corrs: Dict[str, Any] = {}
        for kind in CORRESPONDENCES:
            fit = FitResult(src.name, kind)
            try:
                start = time.perf_counter()
                if kind == "automatic":
                    if not hasattr(bc, "fit_correspondence"):
                        raise NotImplementedError("bc.fit_correspondence is not in this build of blendcore")
                    try:
                        corr = bc.fit_correspondence(src.V, src.F, rig.neutral, rig.F)
                    except ValueError as exc:
                        # refused as a poor fit (`blendcore transfer` would exit 1): measured anyway,
                        # as --force would give it
                        fit.refused = short_reason(exc)
                        start = time.perf_counter()
                        corr = bc.fit_correspondence(src.V, src.F, rig.neutral, rig.F, force=True)
                    fit.seconds = time.perf_counter() - start
                    fit.report = dict(getattr(corr, "report", {}) or {})
                elif kind == "exact":
                    corr = us.exact_correspondence(bc, src, rig, identities[src.name])
                    fit.seconds = float("nan")
                else:
                    if not peer:
                        raise NotImplementedError("the peer runs in the full evaluation only (15-30 s a source)")
                    corr, fit.seconds = us.nricp_correspondence(bc, src, rig)
                fit.error = us.correspondence_error_mm(corr.reference_triangles, corr.barycentric, src, rig,
                                                       corr.covered)
                corrs[kind] = corr
            except NotImplementedError as exc:
                fit.status, fit.reason = "not run", str(exc)
            except Exception as exc:  # a failed fit is a result too
                fit.status, fit.reason = "failed", short_reason(exc)
            fits.append(fit)
            note = fit.reason if fit.status != "ok" else (
                f"mean {fit.error['mean']:.3f} mm, p95 {fit.error['p95']:.3f} mm, covered {fit.error['covered']:.1%}, "
                f"{fit.seconds:.2f} s" + (f" (REFUSED, measured with force=True: {fit.refused[:120]})"
                                          if fit.refused else ""))
            log(f"  {src.name:22s} correspondence {kind:14s} {fit.status:8s} {note}")
        index, _ = us.reference_vertex_on_source(src, rig)
        pairs_on_source = {c: index[p] for c, p in contact_pairs.items()}
        for name, class_name, takes in METHODS:
            kinds = [k for k in CORRESPONDENCES if k in corrs] if takes else ["(none)"]
            for kind in kinds:
                res = UserResult(src.name, name, kind)
                try:
                    if not hasattr(bc, class_name):
                        raise NotImplementedError(f"bc.{class_name} is not in this build")
                    start = time.perf_counter()
                    method = _build(bc, name, src, rig, corrs.get(kind), contact_targets)
                    res.setup_s = time.perf_counter() - start
                    outputs = np.asarray(method.transfer_many(rig.shapes), dtype=np.float64)
                    if not np.isfinite(outputs).all():
                        raise FloatingPointError("non-finite output")
                except NotImplementedError as exc:
                    res.status, res.reason = "not available", str(exc)
                except Exception as exc:
                    res.status, res.reason = "failed", short_reason(exc)
                if res.status == "ok":
                    per_shape, res.pooled_relative = us.relative_errors(outputs, src.truth, src.V)
                    res.median_relative = float(np.nanmedian(per_shape))
                    for c in GAP_SHAPES:
                        if c in rig.shape_names and c in pairs_on_source:
                            j = rig.shape_names.index(c)
                            res.gaps[c] = us.gaps_over_truth_mm(outputs[j], src.truth[j], pairs_on_source[c],
                                                                src.mm_per_unit)
                    if src.name in moved or src.base:
                        kept[(src.name, name, kind)] = outputs
                results.append(res)
                note = res.reason if res.status != "ok" else (
                    f"median rel {res.median_relative:.3f}, pooled {res.pooled_relative:.3f}, "
                    + ", ".join(f"{c} {g[0]:.2f} mm (truth {g[1]:.2f})" for c, g in res.gaps.items()))
                log(f"  {src.name:22s} {name:36s} via {kind:14s} {res.status:8s} {note}")
    from paper_tables import equivariance_error

    for res in results:
        src = by_name[res.source]
        if src.base and res.status == "ok":
            a, b = kept.get((src.name, res.method, res.correspondence)), kept.get((src.base, res.method,
                                                                                  res.correspondence))
            base = by_name[src.base]
            if a is not None and b is not None:
                # moved copy of the base (same vertices): x -> s R x + t relative to the base frame
                s = src.scale / base.scale
                R = src.rotation @ base.rotation.T
                t = src.translation - s * base.translation @ R.T
                res.equivariance = equivariance_error(a, b, base.V, R, s, t)
    return fits, results


# ----------------------------------------------------------------------------------------------
# tables


def _f(x, digits=3):
    from paper_tables import fmt
    return fmt(x, digits)


def user_tables(fits: Sequence[FitResult], results: Sequence[UserResult], sources: Sequence[us.UserSource],
                contact_shapes: Sequence[str], pair_counts: Dict[str, int], timing: Sequence[Dict[str, Any]] = ()):
    """Markdown for Tables 8-11 and {csv name: (header, rows)}."""
    from paper_tables import markdown_table

    md: List[str] = []
    csvs: Dict[str, Tuple[List[str], List[List[Any]]]] = {}
    F = {(f.source, f.correspondence): f for f in fits}
    names = [s.name for s in sources if not s.timing_only]
    by = {s.name: s for s in sources}

    rows = []
    for s in [x for x in sources if not x.timing_only]:
        row = [f"`{s.name}` ({len(s.V)} v)"]
        for kind in ("automatic", "nricp (peer)"):
            f = F.get((s.name, kind))
            if f is None or f.status != "ok":
                row += [f.status if f else "–", "", "", ""]
            else:
                row += [_f(f.error["mean"]) + (" (refused; forced)" if f.refused else ""), _f(f.error["p95"]),
                        f"{f.error['covered']:.1%}", f"{f.seconds:.2f}"]
        a, p = F.get((s.name, "automatic")), F.get((s.name, "nricp (peer)"))
        ratio = p.seconds / a.seconds if a and p and a.status == p.status == "ok" and a.seconds > 0 else float("nan")
        row.append(_f(ratio, 3))
        rows.append(row)
    md.append(f"### Table 8 — correspondence error (mm, on the reference, against the true point; over the "
              f"vertices each correspondence covers) and fit time (s); targets: mean ≤ {TARGET_MEAN_MM} mm, "
              f"95th percentile ≤ {TARGET_P95_MM} mm\n")
    md.append(markdown_table(["source", "automatic: mean", "p95", "covered", "s", "nricp: mean", "p95", "covered",
                              "s", "nricp s / automatic s"], rows))
    csvs["table8_correspondence.csv"] = (
        ["source", "correspondence", "status", "mean_mm", "p95_mm", "max_mm", "covered", "seconds", "refused", "reason"],
        [[f.source, f.correspondence, f.status, f.error.get("mean"), f.error.get("p95"), f.error.get("max"),
          f.error.get("covered"), f.seconds, f.refused, f.reason] for f in fits])
    if timing:
        md.append("\nFit time and peak memory, each fit in a fresh process (`fit_in_subprocess`): "
                  + "; ".join(f"{t['source']} ({t['vertices']} vertices): {t['status'] if t['status'] != 'ok' else ''}"
                              f"{_f(t.get('seconds', float('nan')))} s, {_f(t.get('peak_mb', float('nan')))} MB"
                              + (" (refused; timed with force=True)" if t.get("refused") else "")
                              for t in timing) + ". Targets: 20k vertices ≤ 1.5 s, 100k ≤ 5 s on the 2-core machine.")
        csvs["table8_fit_time.csv"] = (["source", "vertices", "status", "seconds", "peak_mb"],
                                       [[t["source"], t["vertices"], t["status"], t.get("seconds"), t.get("peak_mb")]
                                        for t in timing])

    R = {(r.source, r.method, r.correspondence): r for r in results}
    combos = list(dict.fromkeys((r.method, r.correspondence) for r in results))
    rows = []
    for m, kind in combos:
        row = [m, kind]
        for s in names:
            r = R.get((s, m, kind))
            row.append("–" if r is None else (r.status if r.status != "ok" else
                                              f"{_f(r.median_relative)} ({_f(r.pooled_relative)})"))
        rows.append(row)
    md.append("\n### Table 9 — error against the exact answer: median over the blendshapes of the per-shape "
              "relative error ‖o − t‖ / ‖t − s‖ (pooled in brackets); 0 = exact, 1 = no motion. Target: through the "
              f"automatic correspondence within +{TARGET_MEDIAN_GAIN} of the same method through the exact one\n")
    md.append(markdown_table(["method", "correspondence"] + names, rows))
    csvs["table9_user_truth.csv"] = (
        ["source", "method", "correspondence", "status", "median_relative", "pooled_relative", "setup_s", "reason"],
        [[r.source, r.method, r.correspondence, r.status, r.median_relative, r.pooled_relative, r.setup_s, r.reason]
         for r in results])

    present = [c for c in GAP_SHAPES if any(c in r.gaps for r in results)]
    if present:
        rows = []
        truth_row = ["(exact answer)", ""]
        for s in names:
            r = next((r for r in results if r.source == s and r.gaps), None)
            truth_row.append(" / ".join(_f(r.gaps[c][1], 2) for c in present) if r else "–")
        for m, kind in combos:
            row = [m, kind]
            for s in names:
                r = R.get((s, m, kind))
                row.append("–" if r is None else (r.status if r.status != "ok" else
                                                  " / ".join(_f(r.gaps[c][0] - r.gaps[c][1], 2) for c in present)))
            rows.append(row)
        counts = ", ".join(f"{c}: {pair_counts.get(c, 0)} pairs" for c in present)
        md.append(f"\n### Table 10 — gap over the exact answer's (mm), {' / '.join(present)}, at the vertex pairs "
                  f"the reference closes ({counts}), carried to the source vertices nearest to them; target ≤ "
                  f"{TARGET_GAP_MM} mm for contact-aware transfer. The first row is the exact answer's own gap (mm)\n")
        md.append(markdown_table(["method", "correspondence"] + names, [truth_row] + rows))
        csvs["table10_user_gaps.csv"] = (
            ["source", "method", "correspondence", "status", "shape", "gap_mm", "truth_gap_mm"],
            [[r.source, r.method, r.correspondence, r.status, c, *r.gaps.get(c, (float("nan"), float("nan")))]
             for r in results for c in present])

    moved = [s for s in sources if s.base and not s.timing_only]
    if moved:
        rows = []
        for m, kind in combos:
            rows.append([m, kind] + [_f(R[(s.name, m, kind)].equivariance) if (s.name, m, kind) in R else "–"
                                     for s in moved])
        md.append("\n### Table 11 — equivariance of the moved copies: ‖M(sR·x+t) − (sR·M(x)+t)‖ / ‖sR·(M(x) − x)‖ "
                  "over all blendshapes (target ≤ 1e-6 through a correspondence)\n")
        md.append(markdown_table(["method", "correspondence"] + [f"{s.name} vs {s.base}" for s in moved], rows))
        csvs["table11_user_equivariance.csv"] = (
            ["source", "base", "method", "correspondence", "relative_change"],
            [[s.name, s.base, m, kind, R[(s.name, m, kind)].equivariance if (s.name, m, kind) in R else ""]
             for s in moved for m, kind in combos])

    notes = sorted({f"- {r.method} via {r.correspondence}: {r.status}: {r.reason}" for r in results
                    if r.status != "ok"} | {f"- {f.correspondence} correspondence: {f.status}: {f.reason}"
                                            for f in fits if f.status != "ok"})
    refused = [f for f in fits if f.refused]
    if refused:
        md.append("\n**Refused fits.** `bc.fit_correspondence` refused these sources as poor fits (`blendcore "
                  "transfer` would exit 1 without `--force`); their rows are measured with `force=True`: "
                  + "; ".join(f"`{f.source}` ({f.refused})" for f in refused))
    if notes:
        md.append("\nNot run or failed (first reason of each):\n\n" + "\n".join(notes))
    md.append("\n" + targets_summary(fits, results, names))
    md.append(f"\nContact shapes (found in the rig, as `blendcore transfer` does): {', '.join(contact_shapes)}.")
    return "\n".join(md) + "\n", csvs


def targets_summary(fits: Sequence[FitResult], results: Sequence[UserResult], names: Sequence[str]) -> str:
    """The issue's targets, met or not, from the measured numbers."""
    lines = ["**Targets, as measured in this run:**", ""]
    auto = [f for f in fits if f.correspondence == "automatic" and f.status == "ok" and f.source in names]
    refused = [f.source for f in auto if f.refused]
    if auto:
        lines.append(f"- the automatic fit accepted {len(auto) - len(refused)} of {len(auto)} sources without "
                     f"--force" + (f" (refused: {', '.join(refused)})" if refused else ""))
        worst_mean = max(f.error["mean"] for f in auto)
        worst_p95 = max(f.error["p95"] for f in auto)
        lines.append(f"- correspondence error, no landmarks: worst mean {_f(worst_mean)} mm (target ≤ {TARGET_MEAN_MM}: "
                     f"{'met' if worst_mean <= TARGET_MEAN_MM else 'NOT met'}), worst 95th percentile {_f(worst_p95)} "
                     f"mm (target ≤ {TARGET_P95_MM}: {'met' if worst_p95 <= TARGET_P95_MM else 'NOT met'})")
    else:
        lines.append("- correspondence error: the automatic correspondence did not run")
    R = {(r.source, r.method, r.correspondence): r for r in results}
    gains = []
    for (s, m, kind), r in R.items():
        e = R.get((s, m, "exact"))
        if kind == "automatic" and r.status == "ok" and e is not None and e.status == "ok":
            gains.append((r.median_relative - e.median_relative, s, m))
    if gains:
        worst = max(gains)
        lines.append(f"- transfer error through the automatic correspondence: worst {_f(worst[0])} over the exact "
                     f"correspondence's ({worst[2]} on {worst[1]}; target ≤ +{TARGET_MEDIAN_GAIN}: "
                     f"{'met' if worst[0] <= TARGET_MEDIAN_GAIN else 'NOT met'})")
    gaps = [(g[0] - g[1], s, c) for (s, m, kind), r in R.items() if m == "contact-aware transfer"
            and kind == "automatic" and r.status == "ok" for c, g in r.gaps.items()]
    if gaps:
        worst = max(gaps)
        lines.append(f"- contact-aware lids and lips: worst gap over the exact answer's {_f(worst[0], 2)} mm ({worst[2]} "
                     f"on {worst[1]}; target ≤ {TARGET_GAP_MM}: {'met' if worst[0] <= TARGET_GAP_MM else 'NOT met'})")
    return "\n".join(lines)
