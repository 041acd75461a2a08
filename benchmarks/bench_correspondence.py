#!/usr/bin/env python3
"""Benchmark of the automatic correspondence (issue 11): blendcore's fit_correspondence against
trimesh's nricp_amberg (Amberg et al. 2007, Python) on the same sources, in the same run.

Reference: the ICT-FaceKit face region neutral (9,409 vertices). Sources: an ICT identity face
(benchmarks/correspondence_sources.py, IDENTITY_MID) remeshed to other topologies with
pymeshlab's isotropic remeshing (about 15.8k, 20k and 100k vertices), the 15.8k one also
rotated 30° and in millimetres, cropped (no chin and neck), with shuffled vertices, and the
whole identity head remeshed (56 parts: skin, eyeballs, teeth…). The true point of every
source vertex is known (its closest point on the identity before remeshing), so the error is
|corr.sample(reference neutral) − truth| in mm on the reference, over the covered vertices
whose truth is known.

Contenders, each fit in its own subprocess (time = the fit call; peak RSS = that process's
high-water mark counted from after loading, via /proc/self/clear_refs):
  blendcore   bc.fit_correspondence(source, reference), defaults, no landmarks, no alignment;
  trimesh     trimesh.registration.nricp_amberg(reference, source) with its default steps and
              distance_threshold = 1 mm; it needs the source already aligned, so it is given
              the source in the reference's frame (the TRUE similarity undone: an advantage),
              and runs on the sources in the reference's own pose and units only. Its
              correspondence is the projection of the source onto its fitted reference.

    python benchmarks/bench_correspondence.py --quick     # 15.8k source only, trimesh once
    python benchmarks/bench_correspondence.py             # every source; trimesh on 15.8k, 20k
    python benchmarks/bench_correspondence.py --json out.json --no-trimesh
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(REPO / "data" / "ict"))
import ict_facekit  # noqa: E402  (the repository's ICT-FaceKit subset, data/ict)

FACE_VERTICES, FACE_POLYGONS = 9409, 9230

TARGETS = "targets (issue 11): mean ≤ 0.8 mm, p95 ≤ 2.0 mm; 20k source ≤ 1.5 s, 100k ≤ 5 s; ≥ 20× trimesh"


def reset_peak_rss() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_rss_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def rss_mb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def load_ict():
    data = ict_facekit.load()  # the repository's subset (20 identity modes)
    neutral = data["neutral"].astype(np.float64)
    polygons = data["polygons"].astype(np.int64)
    identities = data["identities"].astype(np.float64)
    return neutral, ict_facekit.triangulate(polygons), ict_facekit.triangulate(polygons[:FACE_POLYGONS]), identities


def build_sources(cache: Path, quick: bool) -> list:
    """Builds (or reads from `cache`) the sources; returns their .npz paths."""
    import correspondence_sources as cs

    cache.mkdir(parents=True, exist_ok=True)
    names = ["remeshed 0.8x"] if quick else None
    index = cache / ("index_quick.json" if quick else "index.json")
    if index.exists():
        return [Path(p) for p in json.loads(index.read_text())]
    neutral, head_F, face_F, identities = load_ict()
    head = neutral.copy()
    for k, w in cs.IDENTITY_MID.items():
        head += w * (identities[k] - neutral)
    RV = neutral[:FACE_VERTICES]
    if quick:
        sources = [cs.identity_source(head[:FACE_VERTICES], face_F, 0.8, name="remeshed 0.8x")]
    else:
        sources = cs.standard_sources(RV, face_F, head[:FACE_VERTICES], head, head_F, len(face_F),
                                      densities=(0.8, 0.71, 0.32))
    paths = []
    for k, s in enumerate(sources):
        if names and s.name not in names:
            continue
        p = cache / f"source_{k}.npz"
        np.savez(p, V=s.V, F=s.F, truth_faces=s.truth_faces, truth_barycentric=s.truth_barycentric,
                 known=s.known, scale=s.scale, rotation=s.rotation, translation=s.translation,
                 name=np.array(s.name))
        paths.append(p)
    index.write_text(json.dumps([str(p) for p in paths]))
    return paths


def worker(contender: str, path: str) -> dict:
    """One fit in this process; prints a JSON line."""
    import blendcore as bc
    import correspondence_sources as cs

    neutral, _, face_F, _ = load_ict()
    RV, RF = np.ascontiguousarray(neutral[:FACE_VERTICES]), face_F
    d = np.load(path)
    s = cs.Source(d["V"], d["F"], d["truth_faces"], d["truth_barycentric"], d["known"], float(d["scale"]),
                  d["rotation"], d["translation"], str(d["name"]))
    base_rss = rss_mb()
    note = "" if reset_peak_rss() else "peak RSS includes loading"
    if contender == "blendcore":
        t = time.perf_counter()
        corr = bc.fit_correspondence(s.V, s.F, RV, RF)
        seconds = time.perf_counter() - t
        extra = {"report_seconds": corr.report["seconds"], "residual_p95": corr.report["residual_p95"]}
    else:
        import trimesh
        from trimesh.registration import nricp_amberg

        # the source in the reference's frame (the true similarity undone)
        V = (s.V - s.translation) @ s.rotation / s.scale
        t = time.perf_counter()
        X = nricp_amberg(trimesh.Trimesh(RV, RF, process=False), trimesh.Trimesh(V, s.F, process=False),
                         distance_threshold=0.1)
        seconds = time.perf_counter() - t
        f, b, _, _ = bc.closest_points(X, RF, V)
        corr = bc.Correspondence(f, b, np.ones(len(V), bool), 1.0, np.eye(3), np.zeros(3), X, RF)
        extra = {}
    e = cs.correspondence_error(corr, s, RV, RF)
    out = {"contender": contender, "source": s.name, "vertices": int(len(s.V)), "seconds": seconds,
           "mean_mm": e["mean_mm"], "p95_mm": e["p95_mm"], "max_mm": e["max_mm"],
           "covered_fraction": e["covered_fraction"], "peak_rss_mb": peak_rss_mb(),
           "base_rss_mb": base_rss, "note": note, **extra}
    print(json.dumps(out))
    return out


def run(contender: str, path: Path, threads: str) -> dict:
    env = dict(os.environ)
    if threads:
        env["OMP_NUM_THREADS"] = threads
    proc = subprocess.run([sys.executable, __file__, "--worker", contender, str(path)], env=env,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return {"contender": contender, "source": str(path), "error": proc.stderr.strip().splitlines()[-1:]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="the 15.8k source only")
    parser.add_argument("--no-trimesh", action="store_true", help="skip the peer (about 30 s+ a fit)")
    parser.add_argument("--json", type=Path, help="write the rows here")
    parser.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "blendcore_bench_correspondence")
    parser.add_argument("--worker", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(*args.worker)
        return
    paths = build_sources(args.cache, args.quick)
    rows = []
    for p in paths:
        row = run("blendcore", p, "")
        rows.append(row)
        name = row.get("source", "")
        if not args.no_trimesh and name in ("remeshed 0.8x", "remeshed 0.71x"):
            rows.append(run("trimesh", p, ""))
    print(f"\nblendcore fit_correspondence vs trimesh nricp_amberg — {platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores; reference: ICT face region, 9,409 vertices; errors in mm on covered vertices")
    print(TARGETS)
    print("| source | vertices | contender | fit time | mean | p95 | max | covered | peak RSS (extra) | × time | × mean | × p95 |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    by = {(r.get("source"), r.get("contender")): r for r in rows}
    for r in rows:
        if "error" in r:
            print(f"| {r['source']} | | {r['contender']} | failed: {r['error']} | | | | | | | | |")
            continue
        ours = by.get((r["source"], "blendcore"))
        peer = by.get((r["source"], "trimesh"))
        ratios = "| | |"
        if r["contender"] == "trimesh" and ours and "error" not in ours:
            ratios = (f"| {r['seconds'] / ours['seconds']:.1f}× slower | {r['mean_mm'] / ours['mean_mm']:.2f}× "
                      f"| {r['p95_mm'] / ours['p95_mm']:.2f}×")
        elif r["contender"] == "blendcore" and peer and "error" not in peer:
            ratios = "| 1 | 1 | 1"
        print(f"| {r['source']} | {r['vertices']:,} | {r['contender']} | {r['seconds']:.2f} s | {r['mean_mm']:.2f} "
              f"| {r['p95_mm']:.2f} | {r['max_mm']:.1f} | {100 * r['covered_fraction']:.1f} % "
              f"| {r['peak_rss_mb']:.0f} MB (+{r['peak_rss_mb'] - r['base_rss_mb']:.0f}) {ratios} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
