#!/usr/bin/env python3
"""How accurately can any solver recover blendshape weights from markers? The information
bound of a marker layout for takes like benchmarks/bench_animation.py's (issue 14's accuracy
targets), against what bc.MarkerRetargeter measures.

The markers see a frame as ``b = A w + noise`` (A: the 53 ICT targets' displacements at the m
marker vertices; noise Gaussian, σ per coordinate). Two bounds on the weights' RMS error:

- **one frame, no prior** (Cramér–Rao): ``σ √diag((AᵀA)⁻¹)`` per shape, the best an unbiased
  per-frame estimator can do; with the head's pose unknown per frame as well (6 more unknowns,
  what a per-frame rigid fit faces) ``σ √diag((Aᵀ(I − P_H)A)⁻¹)``, P_H the projection onto the
  head motion's Jacobian at rest.
- **the whole take, an oracle linear smoother** (Wiener): an estimator told the take's exact
  second-order statistics — the power spectrum p(ω) of the benchmark's weight curves (smooth
  pulses 10–40 frames wide), measured on a 32,768-frame take of the same generator, and their
  mean — has the error ``(1/k) Σ_i ∫ p(ω) σ² / (σ² + p(ω) λ_i) dω`` (λ_i the eigenvalues of AᵀA;
  the prior is the same for every shape, so the problem separates in A's eigenbasis and in
  frequency), the head's pose known. No linear estimator does better on these takes; the box
  [0, 1] and the weights' zero baseline are nonlinear knowledge that can beat it somewhat (the
  solver's sparsity term and bounds).

Layouts: ``bc.propose_marker_layout(…, 60)`` (what the benchmark uses: 10 stable anchors, then a
Bayesian A-optimal design 8 mm apart) and, for reference, the unconstrained greedy design (every
marker the vertex off the boundary that most lowers ``trace((AᵀA/σ² + I/v)⁻¹)``, v the takes'
weight variance; no anchors, no spacing; ~2 minutes in numpy on 2 cores; ``--no-optimal`` skips
it). Noise 1 mm per coordinate is the issue's; the others show how the bound scales.

    python benchmarks/marker_accuracy_bound.py              # prints the table
    python benchmarks/marker_accuracy_bound.py --no-optimal
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_animation as bench  # noqa: E402  (its take generator and the ICT subset)

import blendcore as bc  # noqa: E402
from blendcore._atomic import atomic_path  # noqa: E402

NOISES_MM = (1.0, 0.58, 0.3, 0.1)


def head_jacobian(rest: np.ndarray) -> np.ndarray:
    """(3m, 6): marker motion per small rotation (about the markers' centroid) and shift."""
    centred = rest - rest.mean(axis=0)
    J = np.zeros((rest.shape[0], 3, 6))
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 1.0
        J[:, :, axis] = np.cross(e, centred)
        J[:, axis, 3 + axis] = 1.0
    return J.reshape(-1, 6)


def greedy_bayes_a_optimal(deltas: np.ndarray, candidates: np.ndarray, count: int, sigma: float,
                           variance: float) -> np.ndarray:
    """``count`` vertices, each the candidate that most lowers trace((AᵀA/σ² + I/v)⁻¹) (Woodbury)."""
    k = deltas.shape[0]
    G = deltas[:, candidates].transpose(1, 2, 0) / sigma  # (N, 3, k)
    precision = np.eye(k) / variance
    chosen: list = []
    taken = np.zeros(len(candidates), dtype=bool)
    for _ in range(count):
        C = np.linalg.inv(precision)
        GC = G @ C
        S = np.eye(3)[None] + np.einsum("nak,nbk->nab", GC, G)
        gain = np.einsum("nak,nab,nbk->n", GC, np.linalg.inv(S), GC)
        gain[taken] = -np.inf
        j = int(np.argmax(gain))
        taken[j] = True
        chosen.append(int(candidates[j]))
        precision += G[j].T @ G[j]
    return np.array(chosen)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--no-optimal", action="store_true", help="skip the A-optimal layout (~2 min)")
    parser.add_argument("--output", type=Path, help="also write the table there (markdown)")
    args = parser.parse_args()

    data = bench.ict_facekit.load()
    n = bench.FACE_VERTICES
    neutral = data["neutral"][:n].astype(np.float64)
    targets = data["expressions"][:, :n].astype(np.float64)
    faces = bench.ict_facekit.triangulate(data["polygons"][:bench.FACE_POLYGONS].astype(np.int64))
    k = len(targets)
    deltas = targets - neutral

    T = 2 ** 15
    W = bench.smooth_weights(T, k, seed=1)
    centred = W - W.mean(axis=0)
    power = (np.abs(np.fft.rfft(centred, axis=0)) ** 2).mean(axis=1) / T  # per frequency bin, mean over shapes
    bins = np.full(len(power), 2.0)
    bins[0] = bins[-1] = 1.0  # the one-sided spectrum counts the inner bins twice
    variance = float((bins * power).sum() / T)

    layouts = {"proposed (bc.propose_marker_layout)": bc.propose_marker_layout(neutral, faces, targets, 60)}
    if not args.no_optimal:
        edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        unique, counts = np.unique(edges, axis=0, return_counts=True)
        boundary = np.unique(unique[counts == 1])
        candidates = np.setdiff1d(np.arange(n), boundary)
        layouts["greedy Bayesian A-optimal, no anchors or spacing"] = greedy_bayes_a_optimal(deltas, candidates, 60, bench.NOISE, variance)

    lines = ["# The information bound of marker solving (issue 14)", "",
             "`python benchmarks/marker_accuracy_bound.py` (the method is in its docstring).", ""]
    lines.append(f"takes: bench_animation's generator, {k} shapes, weight variance {variance:.4f} (std {np.sqrt(variance):.3f}), "
          f"mean {W.mean():.3f}; 60 markers")
    lines.append("")
    lines.append("| layout | noise per coordinate | one frame, head known: CR median / worst | one frame, head per frame: "
          "CR median / worst | whole take, oracle linear smoother: RMS |")
    lines.append("|---|---|---|---|---|")
    for name, layout in layouts.items():
        A = deltas[:, layout].reshape(k, -1).T
        gram = A.T @ A
        lam = np.linalg.eigvalsh(gram)
        H = head_jacobian(neutral[layout])
        Q, _ = np.linalg.qr(H)
        A_free = A - Q @ (Q.T @ A)
        gram_head = A_free.T @ A_free
        for mm in NOISES_MM:
            sigma = mm / 10.0  # the rig is in cm
            cr = sigma * np.sqrt(np.diag(np.linalg.inv(gram)))
            cr_head = sigma * np.sqrt(np.diag(np.linalg.inv(gram_head)))
            s2 = sigma ** 2
            wiener = np.mean([(bins * power * s2 / (s2 + power * l)).sum() / T for l in lam])
            lines.append(f"| {name} | {mm:g} mm | {np.median(cr):.3f} / {cr.max():.2f} | {np.median(cr_head):.3f} / "
                  f"{cr_head.max():.2f} | {np.sqrt(wiener):.4f} |")
    lines += ["", "issue 14's target at 1 mm: RMS <= 0.02; what bc.MarkerRetargeter measures is in "
              "benchmarks/results/animation.md"]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        with atomic_path(args.output) as tmp:
            tmp.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
