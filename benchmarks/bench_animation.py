#!/usr/bin/env python3
"""Benchmark of marker solving (issue 14): bc.MarkerRetargeter on takes synthesized from the
ICT-FaceKit linear model (the repository's subset, data/ict) with known weights, against the
issue's four targets, with scipy.optimize.lsq_linear per frame as the reference measured in
the same run.

The rig is the ICT face region (9,409 vertices, 53 ARKit expressions, centimetres); the markers
are bc.propose_marker_layout(…, 60). A take's weights are smooth pulses per shape (0.2–1.0
high, 10–40 frames wide, about one per 200 frames per shape, capped at 1), so frames mix several
shapes and many weights are 0. Marker noise is Gaussian, 1 mm standard deviation per
coordinate (0.1 units). Head motion is a smooth rotation within ±30° about each axis and a
translation within ±10 cm.

1. weights, markers on the rig's own face, 1 mm noise, 60 markers: RMS and max error.
2. a performer of another identity (ICT identity modes 0, 2, 5 at 1.5, −1.2, 1.0; the model's
   expression deltas on that face), deng2006 with 20 and 40 key poses (the all-zero pose plus
   frames of the take with their weights; scored on the other frames), least-squares beside it,
   on the rig's markers and against the performer's neutral (``performer_neutral``).
3. the same take with and without head motion: RMS change of the weights.
4. frames per second, 53 shapes and 60 markers, 2 threads and 1, against lsq_linear (bvls) per
   frame on the same frames' right-hand sides (without the rigid fit, the solver's cost alone).
5. smoothing: the causal pull (towards the previous frame) against the symmetric smoother (the
   take as one problem), RMS / max at the defaults and a grid of (temporal, sparsity) on the
   1 mm take, the 0.58 mm take (1 mm as the 3-D RMS) and the clean take; the symmetric
   smoother's chunks against one whole-take solve; frames/s of both.

    python benchmarks/bench_animation.py            # writes benchmarks/results/animation.md
    python benchmarks/bench_animation.py --quick    # shorter takes, no file
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import lsq_linear
from scipy.spatial.transform import Rotation

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO / "data" / "ict"))
import ict_facekit  # noqa: E402  (the repository's ICT-FaceKit subset, data/ict)

import blendcore as bc  # noqa: E402
from blendcore._atomic import atomic_path  # noqa: E402

FACE_VERTICES, FACE_POLYGONS = ict_facekit.FACE_VERTICES, ict_facekit.FACE_POLYGONS
NOISE = 0.1  # cm: 1 mm per coordinate
PERFORMER = {0: 1.5, 2: -1.2, 5: 1.0}


#: a take that uses 12 of the 53 shapes (jaw, mouth, brows, blinks: speech-like), by ICT index
SUBSET = [0, 1, 2, 3, 10, 11, 26, 33, 39, 45, 46, 28]


def smooth_weights(T: int, k: int, seed: int, shapes=None) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(T)
    W = np.zeros((T, k))
    for j in (range(k) if shapes is None else shapes):
        for _ in range(rng.poisson(T / 200)):
            centre, width, height = rng.uniform(0, T), rng.uniform(10, 40), rng.uniform(0.2, 1.0)
            W[:, j] += height * np.exp(-0.5 * ((t - centre) / (width / 2.5)) ** 2)
    return np.clip(W, 0.0, 1.0)


def head_motion(T: int, seed: int):
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / T
    phase = rng.uniform(0, 2 * np.pi, (2, 3))
    angles = np.radians(30.0) * np.sin(2 * np.pi * t * np.array([1.0, 1.3, 0.7]) + phase[0])
    shifts = 10.0 * np.sin(2 * np.pi * t * np.array([0.8, 1.1, 1.7]) + phase[1])
    return Rotation.from_euler("xyz", angles).as_matrix(), shifts


def markers_of(neutral, targets, idx, W, R=None, shift=None, noise=0.0, seed=0):
    base = neutral[idx]
    X = base[None] + np.einsum("tk,kmc->tmc", W, targets[:, idx] - base)
    if R is not None:
        X = np.einsum("tij,tmj->tmi", R, X) + shift[:, None, :]
    if noise:
        X = X + np.random.default_rng(seed).normal(0.0, noise, X.shape)
    return X


def rms(a, b) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)))


def frames_per_second(solver, X, threads: int, repeats: int = 2) -> float:
    """The best of `repeats` timed solves of the take X."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        solver.solve(X, threads=threads)
        best = min(best, time.perf_counter() - t0)
    return len(X) / best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="shorter takes; print only")
    parser.add_argument("--output", type=Path, default=HERE / "results" / "animation.md")
    args = parser.parse_args()
    T = 600 if args.quick else 3000
    speed_frames = 4000 if args.quick else 24000
    scipy_frames = 200 if args.quick else 600

    data = ict_facekit.load()
    neutral = data["neutral"][:FACE_VERTICES].astype(np.float64)
    targets = data["expressions"][:, :FACE_VERTICES].astype(np.float64)
    faces = ict_facekit.triangulate(data["polygons"][:FACE_POLYGONS].astype(np.int64))
    k = len(targets)
    t0 = time.perf_counter()
    idx = bc.propose_marker_layout(neutral, faces, targets, 60)
    layout_s = time.perf_counter() - t0
    solver = bc.MarkerRetargeter(neutral, targets, idx)
    rows = []

    # 1. weights on the rig's own face, 1 mm noise
    W = smooth_weights(T, k, seed=1)
    X = markers_of(neutral, targets, idx, W, noise=NOISE, seed=2)
    still = solver.solve(X)
    e_rms, e_max = rms(still, W), float(np.abs(still - W).max())
    rows.append(("weights, rig's own face, 1 mm noise, 60 markers: RMS", f"{e_rms:.4f}", "≤ 0.02", e_rms <= 0.02))
    rows.append(("  … max", f"{e_max:.4f}", "≤ 0.1", e_max <= 0.1))
    seen = np.linalg.norm(targets[:, idx] - neutral[idx], axis=2).max(axis=1) > 1.0
    rows.append((f"  … RMS over the {seen.sum()} shapes that move a marker by > 1 cm", f"{rms(still[:, seen], W[:, seen]):.4f}", "(reported)", None))
    worst = np.argsort(-np.sqrt(((still - W) ** 2).mean(axis=0)))[:5]
    rows.append(("  … worst shapes (their RMS; largest marker motion)", ", ".join(
        f"{data['expression_names'][j]} {np.sqrt(((still[:, j] - W[:, j]) ** 2).mean()):.2f} "
        f"({10 * np.linalg.norm(targets[j, idx] - neutral[idx], axis=1).max():.1f} mm)" for j in worst), "", None))
    for label, noise in (("1 mm as the 3-D RMS (0.58 mm per coordinate)", NOISE / np.sqrt(3)), ("no noise", 0.0)):
        Xn = markers_of(neutral, targets, idx, W, noise=noise, seed=2)
        wn = solver.solve(Xn)
        rows.append((f"  … {label}: RMS / max", f"{rms(wn, W):.4f} / {np.abs(wn - W).max():.3f}", "(reported)", None))
    # The regularizers trade noise for bias: ten times the defaults (the best of a grid at 1 mm
    # noise) halve the noisy error and triple the clean one (a causal pull towards the previous
    # frame lags fast shapes, a blink most).
    noisy_tuned = bc.MarkerRetargeter(neutral, targets, idx, temporal=0.03, sparsity=0.003)
    wt = noisy_tuned.solve(X)
    wc = noisy_tuned.solve(markers_of(neutral, targets, idx, W, noise=0.0, seed=2))
    rows.append(("  … temporal 0.03, sparsity 0.003 (tuned for 1 mm noise): RMS / max; no noise: RMS",
                 f"{rms(wt, W):.4f} / {np.abs(wt - W).max():.3f}; {rms(wc, W):.4f}", "(reported)", None))

    # 3. rigid head motion
    R, shift = head_motion(T, seed=3)
    moved = solver.solve(np.einsum("tij,tmj->tmi", R, X) + shift[:, None, :])
    change = rms(moved, still)
    rows.append(("head motion ±30°, ±10 cm: RMS change of the weights", f"{change:.1e}", "≤ 0.005", change <= 0.005))

    # 2. a performer of another identity
    performer = neutral + sum(w * (data["identities"][i][:FACE_VERTICES].astype(np.float64) - neutral)
                              for i, w in PERFORMER.items())
    P = markers_of(performer, performer + (targets - neutral), idx, W, R, shift, noise=NOISE, seed=4)
    ls_rms = rms(solver.solve(P), W)
    rng = np.random.default_rng(5)
    zero = markers_of(performer, performer + (targets - neutral), idx, np.zeros((1, k)), noise=NOISE, seed=6)
    for K in (20, 40):
        keys = np.sort(rng.choice(T, K - 1, replace=False))
        deng = bc.MarkerRetargeter(neutral, targets, idx, method="deng2006",
                                   key_poses=(np.concatenate([zero, P[keys]]), np.concatenate([np.zeros((1, k)), W[keys]])))
        test = np.setdiff1d(np.arange(T), keys)
        d_rms = rms(deng.solve(P)[test], W[test])
        rows.append((f"other identity, deng2006, {K} key poses ({deng.pca_components} PCA components): RMS",
                     f"{d_rms:.4f}", "≤ 0.05", d_rms <= 0.05))
    rows.append(("  … least-squares on the same take (the rig's markers, not the performer's)", f"{ls_rms:.4f}", "(reported)", None))
    # least-squares read against the performer's neutral (`blendcore animate
    # --performer-neutral-frame N[:M]`): no key poses; one noisy frame, or the mean of a held
    # neutral of 60 frames (half a second at 120 Hz)
    held = markers_of(performer, performer + (targets - neutral), idx, np.zeros((60, k)), noise=NOISE, seed=11).mean(axis=0)
    performer_one = bc.MarkerRetargeter(neutral, targets, idx, performer_neutral=zero[0])
    performer_ls = bc.MarkerRetargeter(neutral, targets, idx, performer_neutral=held)
    rows.append(("  … least-squares against the performer's neutral (no key poses): one noisy frame / a 60-frame hold",
                 f"{rms(performer_one.solve(P), W):.4f} / {rms(performer_ls.solve(P), W):.4f}", "(reported)", None))
    # the same on a take that uses 12 shapes (what key poses can cover)
    Wsub = smooth_weights(T, k, seed=9, shapes=SUBSET)
    Psub = markers_of(performer, performer + (targets - neutral), idx, Wsub, R, shift, noise=NOISE, seed=10)
    for K in (20, 40):
        keys = np.sort(rng.choice(T, K - 1, replace=False))
        deng = bc.MarkerRetargeter(neutral, targets, idx, method="deng2006",
                                   key_poses=(np.concatenate([zero, Psub[keys]]), np.concatenate([np.zeros((1, k)), Wsub[keys]])))
        test = np.setdiff1d(np.arange(T), keys)
        d_rms = rms(deng.solve(Psub)[test], Wsub[test])
        rows.append((f"  … a take of 12 shapes (speech-like), deng2006, {K} key poses: RMS", f"{d_rms:.4f}", "≤ 0.05", d_rms <= 0.05))
    rows.append(("  … least-squares on the 12-shape take", f"{rms(solver.solve(Psub), Wsub):.4f}", "(reported)", None))
    rows.append(("  … least-squares against the performer's neutral (60-frame hold), 12-shape take",
                 f"{rms(performer_ls.solve(Psub), Wsub):.4f}", "(reported)", None))

    # 4. speed
    Ws = smooth_weights(speed_frames, k, seed=7)
    Xs = markers_of(neutral, targets, idx, Ws, noise=NOISE, seed=8)
    solver.solve(Xs[:500], threads=2)  # warm up
    rates = {}
    speed_stable = bc.MarkerRetargeter(neutral, targets, idx, rigid_refinements=0)
    t0 = time.perf_counter()
    speed_stable.solve(Xs, threads=2)
    stable_rate = speed_frames / (time.perf_counter() - t0)
    for threads in (2, 1):
        rates[threads] = frames_per_second(solver, Xs, threads)
    base = neutral[idx]
    A = (targets[:, idx] - base).reshape(k, -1).T
    B = (Xs[:scipy_frames] - base).reshape(scipy_frames, -1)
    t0 = time.perf_counter()
    for b in B:
        lsq_linear(A, b, bounds=(0.0, 1.0), method="bvls")
    scipy_rate = scipy_frames / (time.perf_counter() - t0)
    rows.append(("frames/s, 53 shapes, 60 markers, 2 threads", f"{rates[2]:,.0f}", "≥ 20,000", rates[2] >= 20000))
    rows.append(("frames/s, 1 thread", f"{rates[1]:,.0f}", "(reported)", None))
    rows.append(("frames/s, 2 threads, rigid_refinements=0 (stable markers only, less accurate)", f"{stable_rate:,.0f}", "(reported)", None))
    rows.append(("scipy lsq_linear (bvls) per frame, 1 thread, the solve alone", f"{scipy_rate:,.0f}", "(reference)", None))
    rows.append(("ratio blendcore 2 threads / scipy", f"{rates[2] / scipy_rate:,.0f}×", "", None))
    rows.append(("ratio blendcore 1 thread / scipy", f"{rates[1] / scipy_rate:,.0f}×", "", None))

    # 5. smoothing: causal against symmetric, on three takes of the same weights
    takes = {"1 mm": X, "0.58 mm": markers_of(neutral, targets, idx, W, noise=NOISE / np.sqrt(3), seed=2),
             "clean": markers_of(neutral, targets, idx, W, noise=0.0, seed=2)}
    grid = [("causal", 0.003, 0.0003), ("causal", 0.03, 0.003), ("symmetric", 0.003, 0.0003),
            ("symmetric", 0.01, 0.0003), ("symmetric", 0.03, 0.0003), ("symmetric", 0.03, 0.003),
            ("symmetric", 0.1, 0.0003), ("symmetric", 0.1, 0.001), ("symmetric", 0.3, 0.001),
            ("symmetric", 0.3, 0.003), ("symmetric", 1.0, 0.003)]
    smoothing_rows = []
    for smoothing, temporal, sparsity in grid:
        s = bc.MarkerRetargeter(neutral, targets, idx, temporal=temporal, sparsity=sparsity, smoothing=smoothing)
        cells = []
        for Xn in takes.values():
            wn = s.solve(Xn)
            cells.append(f"{rms(wn, W):.4f} / {np.abs(wn - W).max():.3f}")
        smoothing_rows.append((smoothing, temporal, sparsity, cells))
    # the setting recommended for noisy capture (the best of the grid at 1 mm), and the defaults
    sym = bc.MarkerRetargeter(neutral, targets, idx, temporal=0.3, sparsity=0.001, smoothing="symmetric")
    sym_whole = bc.MarkerRetargeter(neutral, targets, idx, temporal=0.3, sparsity=0.001, smoothing="symmetric",
                                    chunk_frames=0)
    chunked, whole = sym.solve(X), sym_whole.solve(X)
    chunk_gap = (rms(chunked, whole), float(np.abs(chunked - whole).max()), rms(whole, W))
    sym_default = bc.MarkerRetargeter(neutral, targets, idx, smoothing="symmetric")
    for label, s in (("defaults (0.003 / 0.0003)", sym_default), ("0.3 / 0.001", sym)):
        for threads in (2, 1):
            rows.append((f"frames/s, symmetric smoothing at {label}, {threads} thread{'s' if threads > 1 else ''}",
                         f"{frames_per_second(s, Xs, threads):,.0f}", "(reported)", None))

    lines = [
        "# Marker solving (issue 14)",
        "",
        f"`python benchmarks/bench_animation.py` — ICT face region (9,409 vertices, {k} expressions, cm), "
        f"60 markers from `bc.propose_marker_layout` ({layout_s * 1000:.0f} ms), takes of {T} frames "
        f"(speed: {speed_frames}), 1 mm noise per coordinate; defaults (temporal 0.003, sparsity 0.0003, "
        "one Gauss–Newton step of the head with the weights). "
        f"Load average (1 min) at the end: {os.getloadavg()[0]:.1f} (the machine's cores were shared with other jobs). "
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}.",
        "",
        "| measure | measured | target | met |",
        "|---|---|---|---|",
    ]
    for name, value, target, met in rows:
        lines.append(f"| {name} | {value} | {target} | {'' if met is None else ('yes' if met else 'NO')} |")
    lines += [
        "",
        "## Smoothing: causal against symmetric",
        "",
        f"The take of section 1 ({T} frames, the same weights) with 1 mm noise per coordinate, 0.58 mm (1 mm as "
        "the 3-D RMS) and none: RMS / max error of the weights. causal: each frame pulled towards the previous "
        "one; symmetric: the take as one problem, neighbouring frames pulled towards each other (chunks of 256 "
        "frames, 64 frames of overlap on both sides).",
        "",
        "| smoothing | temporal | sparsity | 1 mm | 0.58 mm | clean |",
        "|---|---|---|---|---|---|",
    ]
    for smoothing, temporal, sparsity, cells in smoothing_rows:
        lines.append(f"| {smoothing} | {temporal:g} | {sparsity:g} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Chunks against one whole-take solve (symmetric, 0.3 / 0.001, 1 mm take): RMS difference "
        f"{chunk_gap[0]:.1e}, max {chunk_gap[1]:.1e} (the whole-take solve's own error: RMS {chunk_gap[2]:.4f}).",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.quick:
        with atomic_path(args.output) as tmp:
            tmp.write_text(text)
        print(f"written: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
