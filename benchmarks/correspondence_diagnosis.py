#!/usr/bin/env python3
"""Where the automatic correspondence goes wrong: per-region error of bc.fit_correspondence on
user-like sources built from several ICT identities (benchmarks/user_sources.py), per stage.

Sources: ``neutral + N(0, 1)`` weights (seed s) on identity modes 0-19 (paper_tables.model_source;
seed 1 is ``identity_A``, seed 6 ``identity_B``), remeshed by pymeshlab at a density, optionally
cropped to the central 55 % like ``cropped_shuffled_mm``, shuffled. Cached under --cache.

Stages, each a fit with the later stages switched off (force=True): ``rigid`` (similarity only),
``graph`` (the deformation graph, no vertex stage), ``full`` (the defaults, or --option overrides).

Measures, in mm on the reference (cm ×10):
  corr   the correspondence error of Table 8: |corr point − true point| over the covered source
         vertices, split by the region of the true point;
  fitted the fitted reference against the identity itself (same topology, so reference vertex i
         should land on identity vertex i): |X_i − identity_i| in the reference frame, split by
         the region of reference vertex i (what a transfer through the fitted reference sees).
Regions: the 68 landmarks' groups (jaw, brows, nose, eyes, mouth) within 1 cm of their nearest
landmark; ``inner`` (the rest of the central 55 % around the landmarks' centre), ``outer``.

    python benchmarks/correspondence_diagnosis.py --seeds 1 6 --density 2 --stages rigid graph full
    python benchmarks/correspondence_diagnosis.py --seeds 6 --crop --option vertex_stiffness=3,1,0.3
    python benchmarks/correspondence_diagnosis.py --table 2 3 5 4 7   # Table 8's sources + identities

``--table``: the automatic fit's Table 8 row (mean, p95, covered, seconds, accepted without
force) on the seven sources of docs/evaluation.md's Table 8 (user_sources.make_user_sources,
identity_A and identity_B), then on the identities of the given seeds built the same way as
identity_B's two sources (remeshed 2x and shuffled; remeshed 1x, cropped to the central 55 %,
rotated 30°, mm, shuffled).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blendcore as bc  # noqa: E402
import paper_tables as pt  # noqa: E402
import user_sources as us  # noqa: E402

GROUPS = {"jaw": range(0, 17), "brows": range(17, 27), "nose": range(27, 36), "eyes": range(36, 48),
          "mouth": range(48, 68)}
REGIONS = list(GROUPS) + ["inner", "outer"]


def regions_of(points: np.ndarray, rig) -> np.ndarray:
    """Region index (into REGIONS) of reference-frame points (n, 3)."""
    L = rig.neutral[rig.landmarks]
    centre = L.mean(axis=0)
    d_centre = np.linalg.norm(rig.neutral - centre, axis=1)
    inner_radius = np.quantile(d_centre, 0.55)
    d = np.linalg.norm(points[:, None, :] - L[None], axis=2)      # (n, 68)
    nearest = d.argmin(axis=1)
    out = np.where(np.linalg.norm(points - centre, axis=1) <= inner_radius, REGIONS.index("inner"),
                   REGIONS.index("outer"))
    close = d.min(axis=1) <= 1.0
    for g, (name, idx) in enumerate(GROUPS.items()):
        out[close & np.isin(nearest, list(idx))] = g
    return out


def build(rig, seed: int, density: float, crop: bool, cache: Path) -> us.UserSource:
    cache.mkdir(parents=True, exist_ok=True)
    path = cache / f"seed{seed}_d{density:g}{'_crop' if crop else ''}.npz"
    identity = pt.model_source(rig, f"seed{seed}", "", pt.identity_weights(seed))
    if path.exists():
        z = np.load(path)
        remeshed = (z["W"], z["G"], z["tri"], z["bary"])
    else:
        remeshed = us.isotropic_remesh(identity.V, identity.F, density)
        np.savez(path, W=remeshed[0], G=remeshed[1], tri=remeshed[2], bary=remeshed[3])
    src = us.make_user_source(rig, identity, path.stem, "", density, np.eye(3), 1.0, np.zeros(3),
                              crop_fraction=0.55 if crop else None, shuffle_seed=5, remeshed=remeshed)
    src.extra["identity_V"] = identity.V
    return src


def stage_options(stage: str, options: dict) -> dict:
    o = dict(options, force=True)
    if stage == "rigid":
        o.update(graph_iterations=0, vertex_iterations=0)
    elif stage == "graph":
        o.update(vertex_iterations=0)
    return o


def measure(src: us.UserSource, rig, options: dict):
    start = time.perf_counter()
    corr = bc.fit_correspondence(src.V, src.F, rig.neutral, rig.F, **options)
    seconds = time.perf_counter() - start
    found = us.sample(rig.neutral, rig.F, corr.reference_triangles, corr.barycentric)
    true = us.sample(rig.neutral, rig.F, src.true_triangles, src.true_barycentric)
    err = np.linalg.norm(found - true, axis=1) * 10.0
    cov = np.asarray(corr.covered, bool)
    reg = regions_of(true, rig)
    X = (np.asarray(corr.fitted_reference) - src.translation) @ src.rotation / src.scale
    fit_err = np.linalg.norm(X - src.extra["identity_V"], axis=1) * 10.0
    ref_reg = regions_of(rig.neutral, rig)
    return corr, seconds, err, cov, reg, fit_err, ref_reg


def row(values: np.ndarray, labels: np.ndarray) -> str:
    cells = []
    for r in range(len(REGIONS)):
        v = values[labels == r]
        cells.append(f"{v.mean():5.2f}/{np.percentile(v, 95):5.2f}" if len(v) else "    -/    -")
    return " ".join(cells)


def parse_option(text: str):
    key, value = text.split("=", 1)
    if "," in value:
        return key, [float(x) for x in value.split(",") if x]
    for kind in (int, float):
        try:
            return key, kind(value)
        except ValueError:
            pass
    return key, {"true": True, "false": False}.get(value.lower(), value)


def table(rig, seeds) -> None:
    """Table 8 rows of the automatic fit (see the module docstring)."""
    a = pt.model_source(rig, "identity_A", "", pt.identity_weights(1))
    b = pt.model_source(rig, "identity_B", "", pt.identity_weights(6))
    sources = us.make_user_sources(rig, a, b)
    R30 = pt.rotation_matrix([0.3, 1.0, 0.2], 30.0)
    for seed in seeds:
        identity = pt.model_source(rig, f"seed{seed}", "", pt.identity_weights(seed))
        sources.append(us.make_user_source(rig, identity, f"seed{seed}_2x_shuffled", "", 2.0, np.eye(3), 1.0,
                                           np.zeros(3), shuffle_seed=5))
        sources.append(us.make_user_source(rig, identity, f"seed{seed}_cropped_shuffled_mm", "", 1.0, R30, 10.0,
                                           np.array([-5.0, 12.0, 3.0]), crop_fraction=0.55, shuffle_seed=11))
    print("| source | mean mm | p95 mm | covered | s | accepted |\n|---|---|---|---|---|---|")
    for src in sources:
        start = time.perf_counter()
        corr = bc.fit_correspondence(src.V, src.F, rig.neutral, rig.F, force=True)
        seconds = time.perf_counter() - start
        e = us.correspondence_error_mm(corr.reference_triangles, corr.barycentric, src, rig, corr.covered)
        print(f"| `{src.name}` ({len(src.V)} v) | {e['mean']:.3f} | {e['p95']:.2f} | {100 * e['covered']:.1f}% "
              f"| {seconds:.2f} | {'yes' if corr.report['accepted'] else 'refused'} |", flush=True)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 6])
    p.add_argument("--density", type=float, default=2.0)
    p.add_argument("--crop", action="store_true")
    p.add_argument("--stages", nargs="+", default=["full"], choices=["rigid", "graph", "full"])
    p.add_argument("--option", action="append", default=[], help="FitOptions field=value (lists: a,b,c)")
    p.add_argument("--cache", type=Path, default=Path("/tmp/blendcore_diagnosis"))
    p.add_argument("--fitted", action="store_true", help="also print the fitted reference's error per region")
    p.add_argument("--table", type=int, nargs="*", metavar="SEED",
                   help="Table 8 rows of the automatic fit, then these identities' (see above)")
    args = p.parse_args()
    rig = pt.load_rig()
    if args.table is not None:
        table(rig, args.table)
        return 0
    options = dict(parse_option(o) for o in args.option)
    print(f"options {options}; cells: mean/p95 mm; regions {' '.join(REGIONS)}")
    summary = []
    for seed in args.seeds:
        src = build(rig, seed, args.density, args.crop, args.cache)
        for stage in args.stages:
            corr, seconds, err, cov, reg, fit_err, ref_reg = measure(src, rig, stage_options(stage, options))
            rep = corr.report
            e = err[cov]
            print(f"seed {seed} {len(src.V)} v {stage:5s}: mean {e.mean():.3f} p95 {np.percentile(e, 95):.3f} "
                  f"covered {cov.mean():.3f} {seconds:.2f} s accepted {rep['accepted']} "
                  f"align {rep['alignment_score']:.4f} matched {rep['matched_fraction']:.3f} "
                  f"p95res/h {rep['residual_p95'] / rep['scale'] / rep['reference_edge_length']:.3f}")
            print(f"    corr   {row(err[cov], reg[cov])}")
            if args.fitted:
                print(f"    fitted {row(fit_err, ref_reg)}")
            if stage == args.stages[-1]:
                summary.append((seed, e.mean(), np.percentile(e, 95), seconds, rep["accepted"]))
    print("summary: " + "; ".join(f"seed {s}: {m:.3f}/{q:.3f} mm {t:.2f} s{'' if a else ' REFUSED'}"
                                  for s, m, q, t, a in summary))
    worst = max(summary, key=lambda x: x[1])
    print(f"worst mean {worst[1]:.3f} (seed {worst[0]}), worst p95 {max(x[2] for x in summary):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
