#!/usr/bin/env python3
"""How the correspondence fit's time grows with the source's size, on real heads (issue 20's
targets: at most 2 s at 50k vertices and 10 s at 500k on 2 cores, 3 s for MakeHuman's body).

The sources are MakeHuman's (CC0, data/realheads), made denser the way a scan or a sculpt is:
- ``mh-body``: the whole body as it ships (13,380 vertices);
- ``mh-head-dense-2``: the head Loop-subdivided twice with 0.1 mm noise, five small holes, a
  dangling non-manifold triangle and a shard (``realheads.makehuman_dense(2)``, about 69k);
- ``mh-dense-scan``: the same subdivided three times (the real-heads benchmark's scan, about 275k);
- ``mh-upper-body-dense``: the whole body Loop-subdivided three times and cut below the chest
  (about 500k vertices; the cut is a plane of y, open there).

Each fit is ``bc.fit_correspondence(V, F, ref_V, ref_F)`` with its defaults (both cores, no
landmarks) onto the sample rig's reference (9,409 vertices), in a subprocess of its own so that
its peak memory (the process's high-water mark from after the mesh is built) is its own. Best of
``--repeat`` runs. The "× target" column is the time over the issue's target for that size
(below 1 meets it). There is no other implementation to compare with at these sizes:
trimesh's nricp_amberg takes minutes at 20k (benchmarks/bench_correspondence.py).

    python benchmarks/fit_scaling.py                 # every size, about 3 minutes on 2 cores
    python benchmarks/fit_scaling.py --sizes mh-body,mh-head-dense-2 --repeat 3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "data" / "realheads"))

import realheads  # noqa: E402

REFERENCE = ROOT / "data" / "sample" / "reference" / "neutral.obj"
SIZES = ("mh-body", "mh-head-dense-2", "mh-dense-scan", "mh-upper-body-dense")
#: the share of the dense body's vertices kept above the cut: about 500k of its 856k
UPPER_BODY_SHARE = 0.585


def build(name: str):
    """(V, F) of the source called ``name`` (see the module's docstring)."""
    if name == "mh-body":
        head = realheads.build("mh-body")
        return head.vertices, head.triangles
    if name == "mh-head-dense-2":
        head = realheads.makehuman_dense(2)
        return head.vertices, head.triangles
    if name == "mh-dense-scan":
        head = realheads.build("mh-dense-scan")
        return head.vertices, head.triangles
    if name == "mh-upper-body-dense":
        body = realheads.build("mh-body")
        V, F = body.vertices, body.triangles
        for _ in range(3):
            V, F = realheads.loop_subdivide(V, F)
        cut = np.quantile(V[:, 1], 1.0 - UPPER_BODY_SHARE)
        F = F[(V[F][:, :, 1] > cut).all(axis=1)]
        V, F, _ = realheads.compact(V, F)
        return V, F
    raise ValueError(f"size must be one of {', '.join(SIZES)}, got {name!r}")


def target_seconds(name: str, vertices: int) -> float:
    """The issue's target for this source: 3 s for the body, else 2 s up to 50k and 10 s up to
    500k vertices, linear in between (and beyond, at 10 s per 500k)."""
    if name == "mh-body":
        return 3.0
    if vertices <= 50_000:
        return 2.0
    if vertices <= 500_000:
        return 2.0 + 8.0 * (vertices - 50_000) / 450_000
    return 10.0 * vertices / 500_000


def peak_rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def measure_one(name: str) -> Dict[str, object]:
    """Runs in the child: builds the source, fits it once, reports seconds, peak memory, verdict."""
    import blendcore as bc
    rV, rF = bc.read_mesh(str(REFERENCE))
    V, F = build(name)
    reset_peak()
    start = time.perf_counter()
    try:
        corr = bc.fit_correspondence(V, F, rV, rF)
        verdict = "accepted"
        covered = float(np.mean(np.asarray(corr.covered)))
    except ValueError as e:
        verdict = "refused: " + str(e).splitlines()[0][:120]
        covered = float("nan")
    seconds = time.perf_counter() - start
    return {"name": name, "vertices": int(len(V)), "triangles": int(len(F)), "seconds": seconds,
            "peak_mb": peak_rss_mb(), "verdict": verdict, "covered": covered}


def measure(name: str, repeat: int) -> Dict[str, object]:
    runs = []
    for _ in range(repeat):
        done = subprocess.run([sys.executable, __file__, "--child", name], capture_output=True, text=True,
                              env=dict(os.environ, PYTHONWARNINGS="ignore"))
        if done.returncode != 0:
            raise RuntimeError(f"{name}: the fit's process exited {done.returncode}: {done.stderr.strip()[-400:]}")
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    best = min(runs, key=lambda r: r["seconds"])
    best["all_seconds"] = [r["seconds"] for r in runs]
    return best


def table(rows: List[Dict[str, object]]) -> str:
    import blendcore as bc
    lines = [f"`python benchmarks/fit_scaling.py` (blendcore {bc.__version__}, {platform.machine()}, "
             f"{os.cpu_count()} cores): `bc.fit_correspondence` onto the sample reference (9,409 vertices), "
             "defaults, no landmarks, best of the runs; peak memory of the fit's process from after the mesh "
             "was built.", "",
             "| source | vertices | fit | fit s (best) | runs | peak MB | target s | × target |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        target = target_seconds(str(r["name"]), int(r["vertices"]))
        runs = ", ".join(f"{s:.1f}" for s in r["all_seconds"])
        lines.append(f"| {r['name']} | {r['vertices']:,} | {str(r['verdict'])[:60]} | {r['seconds']:.2f} | {runs} | "
                     f"{r['peak_mb']:.0f} | {target:.1f} | {r['seconds'] / target:.2f} |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default=",".join(SIZES), help=f"comma-separated, of {', '.join(SIZES)}")
    parser.add_argument("--repeat", type=int, default=1, help="runs per source (the best is reported)")
    parser.add_argument("--results", type=Path, default=None, help="also write the table to this file")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(measure_one(args.child)))
        return 0
    if args.repeat < 1:
        parser.error(f"--repeat must be at least 1, got {args.repeat}")
    names = [s for s in args.sizes.split(",") if s]
    for name in names:
        if name not in SIZES:
            parser.error(f"--sizes: {name!r} is not one of {', '.join(SIZES)}")
    rows = []
    for name in names:
        r = measure(name, args.repeat)
        print(f"{name:22s} {r['vertices']:8d} v  {r['seconds']:6.2f} s  {r['peak_mb']:6.0f} MB  {r['verdict'][:50]}",
              flush=True)
        rows.append(r)
    text = table(rows)
    print()
    print(text)
    if args.results:
        args.results.parent.mkdir(parents=True, exist_ok=True)
        partial = args.results.with_name(args.results.name + ".partial")
        partial.write_text("# Fit time against the source's size (issue 20)\n\n" + text)
        partial.replace(args.results)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
