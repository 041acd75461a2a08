#!/usr/bin/env python3
"""The rig factory's benchmark (issue 22): `bc.batch` over a set of heads made at run time, on
the local process pool and on a Dask LocalCluster, with 1 and 2 workers.

Heads (each at most 20k vertices), written into a temporary folder with a CSV manifest:
  ict        ICT-FaceKit identities (random mixes of the 20 identity modes in data/ict, weights in
             [-1, 1]) on the reference's own face topology (9,409 vertices): no fit;
  ict-remesh the same kind of identity in another topology: data/sample/new_head.obj's vertices
             (an ICT identity remeshed to 7,911 vertices by pymeshlab) fitted once onto the
             reference, and each new identity's face sampled at those barycentric coordinates:
             a remeshed ICT head, fitted like any new topology;
  makehuman  MakeHuman's head (4,328 vertices, decimetres: the manifest's `units` column says dm)
             with a random mix of its four macro targets (data/realheads), fitted.
Half are `ict`, a quarter each of the others. Reference: the shipped `ict` rig, all 53 shapes.

Reported: heads per minute for each engine and worker count, the per-head cost split into read,
fit, transfer (set-up + solve) and write (rig, correspondence), the Dask overhead against the
pool at the same worker count, the speed-up from 1 to 2 workers, the heads per hour that 100
workers would give (projected from the measured per-head cost, assuming perfect scaling), the
driver's peak memory over a 10,000-row manifest (a dry run through the pool), and a check that
batch outputs are byte-identical to single `blendcore transfer` runs.

    python benchmarks/bench_batch.py            # 200 heads (~30 minutes on 2 shared cores)
    python benchmarks/bench_batch.py --quick    # 12 heads (CI-sized)
    python benchmarks/bench_batch.py --workers 2 --repeat 2 --results benchmarks/results/bench_batch_overhead.md
                                                # pool, Dask, pool, Dask at 2 workers:
                                                # the overhead from interleaved runs (their medians)

Writes benchmarks/results/bench_batch.md (unless --no-write).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "data" / "ict"))
sys.path.insert(0, str(REPO / "data" / "realheads"))

import blendcore as bc  # noqa: E402
import ict_facekit  # noqa: E402
import realheads  # noqa: E402

RESULTS = REPO / "benchmarks" / "results" / "bench_batch.md"


def make_heads(folder: Path, count: int, seed: int = 22) -> Path:
    """The heads (see the module docstring) and their manifest; returns the manifest's path."""
    rng = np.random.default_rng(seed)
    data = ict_facekit.load()
    neutral = data["neutral"].astype(np.float64)
    identities = data["identities"].astype(np.float64)
    face_n = ict_facekit.FACE_VERTICES
    reference = bc.read_blendshapes(REPO / "data" / "sample" / "reference" / "neutral.obj")
    F_ref = np.asarray(reference.triangles, np.int64)
    remesh = bc.read_blendshapes(REPO / "data" / "sample" / "new_head.obj")
    corr = bc.fit_correspondence(remesh.neutral, remesh.triangles, reference.neutral, reference.triangles)
    corners = F_ref[np.asarray(corr.reference_triangles)]
    bary = np.asarray(corr.barycentric)
    mh_base, _ = realheads.makehuman_base()
    targets = [realheads.read_target(c) for c in realheads.CHARACTERS]
    rows = ["head,id,units"]
    for i in range(count):
        kind = "ict" if i % 2 == 0 else ("ict-remesh" if i % 4 == 1 else "makehuman")
        name = f"{kind}-{i:04d}"
        path = folder / f"{name}.obj"
        units = ""
        if kind == "makehuman":
            V = np.array(mh_base)
            for index, offsets in targets:
                V[index] += rng.uniform(0.0, 0.6) * offsets
            head = realheads.makehuman_head(V=V, name=name)
            bc.write_mesh(str(path), np.asarray(head.vertices, np.float64), np.asarray(head.triangles, np.int64))
            units = "dm"
        else:
            w = rng.uniform(-1, 1, len(identities))
            face = (neutral + np.tensordot(w, identities - neutral, axes=1))[:face_n]
            if kind == "ict":
                bc.write_mesh(str(path), face, F_ref)
            else:
                V = np.einsum("nk,nkd->nd", bary, face[corners])
                bc.write_mesh(str(path), V, np.asarray(remesh.triangles, np.int64))
        rows.append(f"{path.name},{name},{units}")
    manifest = folder / "heads.csv"
    manifest.write_text("\n".join(rows) + "\n")
    return manifest


def run(manifest: Path, out: Path, engine: str, workers: int, shapes) -> dict:
    kwargs = {"scheduler": f"local:{workers}"} if engine == "dask" else {"workers": workers}
    start = time.perf_counter()
    report = bc.batch("ict", manifest, out, shapes=shapes, resume=False, **kwargs)
    wall = time.perf_counter() - start
    done = [r for r in report.rows if r["status"] == "done"]
    return {"engine": engine, "workers": workers, "heads": len(report.rows), "done": len(done),
            "failed": [(r["id"], r["error"]) for r in report.rows if r["status"] == "failed"],
            "wall": wall, "batch_seconds": report.summary["seconds"],
            "heads_per_minute": 60.0 * len(done) / wall, "mean": report.summary["mean_seconds"],
            "prepare": sum(float(r["seconds_prepare"] or 0) for r in report.rows),
            "preparations": sorted({(r["worker"], r["worker_preparations"]) for r in report.rows}),
            "out": str(out)}


def driver_memory(folder: Path, rows: int) -> float:
    head = next(folder.glob("ict-*.obj"))
    manifest = folder / "memory.csv"
    with open(manifest, "w") as f:
        f.write("head,id,units\n")
        for i in range(rows):
            f.write(f"{head},m{i:06d},cm\n")
    out = folder / "memory-out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(Path(bc.__file__).parents[1]),
                                                                    os.environ.get("PYTHONPATH")])))
    subprocess.run([sys.executable, "-m", "blendcore.cli", "batch", "ict", str(manifest), "-o", str(out),
                    "--dry-run", "--workers", "2"], check=True, env=env, capture_output=True)
    return float(json.loads((out / "batch_report.json").read_text())["summary"]["driver_peak_rss_mb"])


def identical_to_single_runs(folder: Path, out: Path, shapes, count: int = 3) -> str:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(Path(bc.__file__).parents[1]),
                                                                    os.environ.get("PYTHONPATH")])))
    names = ["ict-0000", "ict-remesh-0001", "makehuman-0003"][:count]
    same = []
    for name in names:
        single = folder / f"single-{name}.glb"
        args = [sys.executable, "-m", "blendcore.cli", "transfer", "ict", str(folder / f"{name}.obj"), "-o",
                str(single)]
        if name.startswith("makehuman"):
            args += ["--units", "dm"]
        if shapes:
            args += ["--shapes", ",".join(shapes)]
        subprocess.run(args, check=True, env=env, capture_output=True)
        same.append(single.read_bytes() == (out / f"{name}.glb").read_bytes())
    return f"{sum(same)} of {len(same)} ({', '.join(names)})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--heads", type=int, default=200)
    parser.add_argument("--quick", action="store_true", help="12 heads, 1,000 manifest rows for the memory figure")
    parser.add_argument("--engines", default="pool,dask")
    parser.add_argument("--workers", default="1,2", help="worker counts, comma-separated (default 1,2)")
    parser.add_argument("--repeat", type=int, default=1,
                        help="run every engine and worker count this many times, interleaved; the figures "
                             "are the runs' medians (a shared machine drifts between runs)")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--results", type=Path, default=RESULTS, help=f"where the table goes (default {RESULTS})")
    args = parser.parse_args()
    count = 12 if args.quick else args.heads
    memory_rows = 1_000 if args.quick else 10_000
    engines = [e for e in args.engines.split(",") if e]
    worker_counts = [int(w) for w in args.workers.split(",") if w]
    if args.repeat < 1 or not worker_counts or min(worker_counts) < 1:
        parser.error("--repeat and every --workers count must be at least 1")
    if "dask" in engines:
        try:
            import distributed  # noqa: F401
        except ImportError:
            print("bench_batch: no dask[distributed] (pip install 'blendcore[dask]'): the pool only", file=sys.stderr)
            engines = [e for e in engines if e != "dask"]
    shapes = None  # all 53
    with tempfile.TemporaryDirectory(prefix="bench_batch_") as tmp:
        folder = Path(tmp)
        start = time.perf_counter()
        manifest = make_heads(folder, count)
        sizes = [len(bc.read_blendshapes(p).neutral) for p in folder.glob("*.obj")]
        assert max(sizes) <= 20_000, max(sizes)
        print(f"{count} heads made in {time.perf_counter() - start:.1f} s ({min(sizes)}-{max(sizes)} vertices)",
              flush=True)
        results = []
        for repeat in range(args.repeat):
            for engine in engines:
                for workers in worker_counts:
                    r = run(manifest, folder / f"out-{engine}-{workers}-{repeat}", engine, workers, shapes)
                    r["repeat"] = repeat
                    results.append(r)
                    print(f"{engine:5s} {workers} worker(s), run {repeat + 1}: {r['done']}/{r['heads']} done in "
                          f"{r['wall']:.1f} s, {r['heads_per_minute']:.1f} heads/min, preparations "
                          f"{r['preparations']}", flush=True)
        identical = identical_to_single_runs(folder, Path(results[0]["out"]), shapes)
        memory = driver_memory(folder, memory_rows)
    lines = report_lines(results, identical, memory, memory_rows, count, sizes)
    print("\n".join(lines))
    if not args.no_write:
        args.results.parent.mkdir(parents=True, exist_ok=True)
        args.results.write_text("\n".join(lines) + "\n")
        print(f"wrote {args.results}")
    return 0


def median_run(runs):
    """The figures of several runs of one engine and worker count: each the runs' median."""
    if len(runs) == 1:
        return runs[0]
    out = dict(runs[0])
    for key in ("wall", "heads_per_minute"):
        out[key] = float(np.median([r[key] for r in runs]))
    out["mean"] = {k: float(np.median([r["mean"].get(k, 0.0) for r in runs])) for k in runs[0]["mean"]}
    return out


def report_lines(results, identical, memory, memory_rows, count, sizes):
    grouped = {}
    for r in results:
        grouped.setdefault((r["engine"], r["workers"]), []).append(r)
    by = {key: median_run(runs) for key, runs in grouped.items()}
    repeats = max(len(runs) for runs in grouped.values())
    cpu = platform.processor() or platform.machine()
    lines = ["# Batch benchmark (benchmarks/bench_batch.py)", "",
             f"{count} heads ({min(sizes)}-{max(sizes)} vertices; half ICT identities on the reference topology, "
             "a quarter remeshed ICT identities, a quarter MakeHuman macro mixes), reference `ict`, all 53 shapes, "
             f"glb. Machine: {os.cpu_count()} CPUs ({cpu}), shared with other work: timings are noisy.", "",
             "| engine | workers | run | heads done | wall s | heads/min | read s | fit s | transfer s | write s | "
             "total s/head | reference preparations |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        m = r["mean"]
        lines.append(f"| {r['engine']} | {r['workers']} | {r.get('repeat', 0) + 1} | {r['done']}/{r['heads']} | "
                     f"{r['wall']:.1f} | "
                     f"{r['heads_per_minute']:.1f} | {m.get('read', 0):.3f} | {m.get('fit', 0):.3f} | "
                     f"{m.get('transfer', 0):.3f} | {m.get('write', 0):.3f} | {m.get('total', 0):.3f} | "
                     f"{len(r['preparations'])} worker(s), {max(p for _, p in r['preparations'])} each |")
    lines.append("")
    if repeats > 1:
        lines.append(f"Each engine and worker count ran {repeats} times, interleaved; the figures below are the "
                     "medians of its runs.")
        lines.append("")
    for engine in ("pool", "dask"):
        if (engine, 1) in by and (engine, 2) in by:
            lines.append(f"- {engine}: {by[(engine, 2)]['heads_per_minute'] / by[(engine, 1)]['heads_per_minute']:.2f}x "
                         "heads per minute from 1 worker to 2 (target >= 1.8x).")
    for workers in (1, 2):
        if ("pool", workers) in by and ("dask", workers) in by:
            overhead = by[("dask", workers)]["wall"] / by[("pool", workers)]["wall"] - 1.0
            lines.append(f"- Dask overhead against the pool at {workers} worker(s): {100 * overhead:+.1f} % of the wall "
                         "time (target <= 5 %).")
    base = by.get(("pool", 1)) or by[(results[0]["engine"], results[0]["workers"])]
    per_head = base["mean"].get("total") or (base["wall"] / max(base["done"], 1))
    lines.append(f"- 100 workers, projected from the measured per-head cost ({per_head:.2f} s, {base['engine']}, "
                 f"{base['workers']} worker(s), "
                 f"perfect scaling): {100 * 3600 / per_head:,.0f} heads per hour.")
    lines.append(f"- Driver peak memory over a {memory_rows:,}-row manifest (dry run, pool of 2): {memory:.0f} MB "
                 "(target <= 200 MB for 10,000).")
    lines.append(f"- Batch outputs byte-identical to single `blendcore transfer` runs: {identical}.")
    failed = [f for r in results for f in r["failed"]]
    if failed:
        lines.append(f"- Heads that failed: {len(failed)} in all runs, e.g. {failed[0][0]}: {failed[0][1][:160]}")
    return lines


if __name__ == "__main__":
    sys.exit(main())
