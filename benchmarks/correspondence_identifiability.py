#!/usr/bin/env python3
"""Is the automatic correspondence's error on faces far from the reference a fault of the fit,
or is the true correspondence one that the surface does not determine? (Issue 11's
correspondence-error targets, mean ≤ 0.8 mm and p95 ≤ 2.0 mm.)

The benchmark's true point of a source vertex is where the linear identity model puts it: the
source is ``neutral + Σ wᵢ modeᵢ`` remeshed, so reference vertex i belongs at identity vertex i.
A registration sees only the two surfaces. Once the fitted reference lies on the source, the
data term holds it only across the surface; where it sits *along* the surface is decided by the
registration's prior (its regularizer). So the question is where well-posed priors put the
reference when the surface is all they are told, and how far that is from the truth.

The test, per source: the reference is relaxed onto the source under a prior, with a
point-to-plane data term that lets it slide freely along the surface:

    E(P) = E_prior(P) + μ Σᵢ dᵢ (nᵢ · (Pᵢ − qᵢ))²,

qᵢ the closest point of Pᵢ on the source and nᵢ the source's normal there (matches on the
source's boundary dropped, as the fit drops them), dᵢ the prior's own diagonal (so the data term
is as stiff as the prior everywhere; μ = 10 keeps the reference within ~0.1 mm of the surface),
alternated with the closest points until it settles (``--iterations``). Priors, quadratic in the
displacement P − N from the reference neutral N (L the cotangent Laplacian, M the Voronoi mass):

- ``membrane``: the Dirichlet energy Σ_c (P − N)_cᵀ L (P − N)_c (how far the displacement
  stretches: the usual vertex-level stiffness of non-rigid ICP);
- ``thin plate``: the squared Laplacian Σ_c (P − N)_cᵀ L M⁻¹ L (P − N)_c (how far it bends).

Both are convex for fixed closest points and see the truth's pose (the source is given in the
reference's frame, its true similarity undone: an advantage the automatic fit does not have).
(As-rigid-as-possible is left out: it is blind to rigid motion, and a rigid slide keeps much of
a head on its own surface, so point-to-plane data do not hold it.)

Each relaxation is run twice: **started from the truth itself** (the identity's own vertices)
and started from the automatic fit. If both ends meet, that is the prior's minimum on this
surface, whatever the optimizer; its distance from the truth is error that no registration
with that prior can remove, because the surface does not say where the truth is.

Measures, in mm on the reference (cm × 10): ``corr``, Table 8's correspondence error (each
source vertex projected onto the relaxed reference, its point on the reference neutral against
the true point; over the vertices the automatic fit covers); ``fitted``, |Pᵢ − identityᵢ| over
the reference vertices whose truth lies on the source, and its mean parts along the surface and
across it (along the identity's vertex normal); ``residual``, the mean distance of Pᵢ to
the source; and the two priors' energies of the truth and of each result (lower is what the
prior prefers).

Sources (``correspondence_diagnosis.build``: remeshed 2×, shuffled; ``--crop``: 1×, the central
55 %): seed 1 is ``identity_A`` (close to the reference, targets met), seed 6 ``identity_B``;
seed 2 was used while developing the fit, 12 held out of it.

    python benchmarks/correspondence_identifiability.py                  # seeds 1 6 2 12, and 6 cropped
    python benchmarks/correspondence_identifiability.py --seeds 6 --output out.md
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blendcore as bc  # noqa: E402
import correspondence_diagnosis as diagnosis  # noqa: E402
import paper_tables as pt  # noqa: E402
import user_sources as us  # noqa: E402

CM_TO_MM = 10.0
DATA_WEIGHT = 10.0     # μ: the data term's stiffness against the prior's own diagonal


class Prior:
    """A quadratic smoothness energy of the displacement from the reference neutral N,
    E(P) = Σ_c (P − N)_cᵀ Q (P − N)_c over the three coordinates: the membrane (Q = L, the
    cotangent Laplacian: the Dirichlet energy of the displacement) or the thin plate
    (Q = L M⁻¹ L, M the Voronoi mass: the squared Laplacian of the displacement)."""

    def __init__(self, N: np.ndarray, F: np.ndarray, kind: str):
        import igl

        self.N = N
        L = -igl.cotmatrix(N, F)
        if kind == "membrane":
            Q = L
        elif kind == "thin plate":
            mass = igl.massmatrix(N, F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
            Q = L @ sp.diags(1.0 / mass) @ L
        else:
            raise ValueError(f"kind must be 'membrane' or 'thin plate', got {kind!r}")
        self.Q = sp.csr_matrix(Q)
        self.Q3 = sp.kron(self.Q, sp.eye(3)).tocsr()

    def energy(self, P: np.ndarray) -> float:
        D = P - self.N
        return float((D * (self.Q @ D)).sum())


def source_boundary(F: np.ndarray, n: int) -> np.ndarray:
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    flag = np.zeros(n, bool)
    flag[unique[counts == 1].ravel()] = True
    return flag


def relax(prior: Prior, P: np.ndarray, Vs: np.ndarray, Fs: np.ndarray, boundary: np.ndarray,
          iterations: int) -> np.ndarray:
    """The reference relaxed onto the source surface (Vs, Fs) from P under ``prior``."""
    n = len(P)
    d = prior.Q.diagonal()
    rows = (3 * np.arange(n))[:, None, None] + np.arange(3)[None, :, None] + np.zeros((1, 1, 3), int)
    cols = (3 * np.arange(n))[:, None, None] + np.zeros((1, 3, 1), int) + np.arange(3)[None, None, :]
    P = P.copy()
    for _ in range(iterations):
        face, _, q, _ = bc.closest_points(Vs, Fs, P)
        tri = Fs[np.asarray(face).ravel()]
        q = np.asarray(q)
        normal = np.cross(Vs[tri[:, 1]] - Vs[tri[:, 0]], Vs[tri[:, 2]] - Vs[tri[:, 0]])
        normal /= np.linalg.norm(normal, axis=1)[:, None]
        # A closest point on the source's boundary says nothing about where P belongs.
        weight = DATA_WEIGHT * d * (boundary[tri].sum(axis=1) < 2)
        block = weight[:, None, None] * normal[:, :, None] * normal[:, None, :]
        A = prior.Q3 + sp.csr_matrix((block.ravel(), (rows.ravel(), cols.ravel())), shape=(3 * n, 3 * n))
        b = prior.Q @ prior.N + (weight * (normal * q).sum(axis=1))[:, None] * normal
        P = spl.spsolve(A.tocsc(), b.ravel()).reshape(n, 3)
    return P


def correspondence_through(P: np.ndarray, rig, Vs: np.ndarray):
    """Each source vertex's point on the reference: its closest point on the relaxed reference P
    (same triangles and barycentric coordinates on the neutral)."""
    face, bary, _, _ = bc.closest_points(P, rig.F, Vs)
    return np.asarray(face).ravel(), np.asarray(bary)


def measure_source(rig, seed: int, crop: bool, cache: Path, iterations: int):
    src = diagnosis.build(rig, seed, 1.0 if crop else 2.0, crop, cache)
    truth = src.extra["identity_V"]
    N = rig.neutral
    start = time.perf_counter()
    corr = bc.fit_correspondence(src.V, src.F, N, rig.F, force=True)
    seconds = time.perf_counter() - start
    covered = np.asarray(corr.covered, bool)
    # Everything in the reference's frame: the source with its known similarity undone.
    Vs = (src.V - src.translation) @ src.rotation / src.scale
    Fs = np.asarray(src.F, np.int64)
    fit = (np.asarray(corr.fitted_reference) - src.translation) @ src.rotation / src.scale
    boundary = source_boundary(Fs, len(Vs))
    _, _, _, truth_distance = bc.closest_points(Vs, Fs, truth)
    on_source = np.asarray(truth_distance).ravel() * CM_TO_MM < 0.5

    priors = {kind: Prior(N, rig.F, kind) for kind in ("membrane", "thin plate")}
    results = {"truth (identity vertices)": truth, "automatic fit": fit}
    for name, prior in priors.items():
        results[f"{name}, relaxed from the truth"] = relax(prior, truth, Vs, Fs, boundary, iterations)
        results[f"{name}, relaxed from the fit"] = relax(prior, fit, Vs, Fs, boundary, iterations)

    import igl

    truth_normals = igl.per_vertex_normals(truth, np.asarray(rig.F, np.int64))
    rows = []
    for name, P in results.items():
        if name == "automatic fit":
            tri, bary = corr.reference_triangles, corr.barycentric
        else:
            tri, bary = correspondence_through(P, rig, Vs)
        e = us.correspondence_error_mm(tri, bary, src, rig, covered)
        offset = (P - truth)[on_source] * CM_TO_MM
        fitted = np.linalg.norm(offset, axis=1)
        across = np.abs((offset * truth_normals[on_source]).sum(axis=1))
        along = np.sqrt(np.maximum(fitted ** 2 - across ** 2, 0.0))
        _, _, _, dist = bc.closest_points(Vs, Fs, P)
        rows.append((name, e["mean"], e["p95"], fitted.mean(), np.percentile(fitted, 95), along.mean(), across.mean(),
                     float(np.asarray(dist).ravel()[on_source].mean() * CM_TO_MM),
                     priors["membrane"].energy(P), priors["thin plate"].energy(P)))
    ends = {}
    for name in priors:
        a, b = results[f"{name}, relaxed from the truth"], results[f"{name}, relaxed from the fit"]
        ends[name] = float(np.linalg.norm(a - b, axis=1)[on_source].mean() * CM_TO_MM)
    label = f"seed {seed}{' (identity_A)' if seed == 1 else ' (identity_B)' if seed == 6 else ''}, " \
            f"{'cropped 1x' if crop else '2x'} ({len(src.V)} v)"
    return label, seconds, rows, ends


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 6, 2, 12])
    parser.add_argument("--crop-seeds", type=int, nargs="*", default=[6], help="also these, cropped")
    parser.add_argument("--iterations", type=int, default=20, help="closest-point/solve rounds per relaxation")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/blendcore_diagnosis"))
    parser.add_argument("--output", type=Path, help="also write the tables there (markdown)")
    args = parser.parse_args()
    if args.iterations < 1:
        parser.error("--iterations must be at least 1")
    rig = pt.load_rig()

    lines = ["# Where the surface leaves the correspondence open (issue 11)", "",
             "`python benchmarks/correspondence_identifiability.py` (the method is in its docstring). "
             f"μ = {DATA_WEIGHT:g}, {args.iterations} rounds per relaxation. mm on the reference; "
             "corr: Table 8's measure over the automatic fit's covered source vertices; fitted: "
             "|P − identity| over the reference vertices whose truth is on the source; energies of P "
             "against the reference neutral (lower: what the prior prefers).", ""]
    for seed, crop in [(s, False) for s in args.seeds] + [(s, True) for s in args.crop_seeds]:
        label, seconds, rows, ends = measure_source(rig, seed, crop, args.cache, args.iterations)
        lines += [f"## {label}", "",
                  "| reference placed by | corr mean | corr p95 | fitted mean | fitted p95 | along / across the surface | "
                  "residual | membrane energy | thin-plate energy |", "|---|---|---|---|---|---|---|---|---|"]
        for name, cm, cp, fm, fp, ft, fn, res, ea, em in rows:
            lines.append(f"| {name} | {cm:.2f} | {cp:.2f} | {fm:.2f} | {fp:.2f} | {ft:.2f} / {fn:.2f} | {res:.3f} | "
                         f"{ea:.2f} | {em:.2f} |")
        lines += ["", f"The two ends of each relaxation, mean apart (mm): "
                  + ", ".join(f"{k} {v:.3f}" for k, v in ends.items()) + f"; the fit took {seconds:.2f} s.", ""]
        print("\n".join(lines[-len(rows) - 7:]), flush=True)
    if args.output:
        args.output.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
