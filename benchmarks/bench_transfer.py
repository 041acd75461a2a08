#!/usr/bin/env python3
"""Side-by-side benchmark of the structure-aware transfer (issue 5).

Meshes: the ICT-FaceKit face region (9,409 vertices), the full head (26,719 vertices, 56
components) and the head after 1, 2, 3 rounds of midpoint subdivision (~107k, ~427k, ~1.7M
vertices; generated here, targets subdivided the same way, cached in --cache).

Workloads (after a warm-up, medians of repeated runs):
  setup   operators + factorization (+ the source's CDF ranks and lam*K*s);
  one     one transfer of one blendshape, called from Python;
  all53   all 53 ICT expressions (one batched call where the contender has one);
  53x10   53 x 10 single transfers in a row (the interactive case).

Contenders, each measured in its own subprocess. Peak RSS is that process's high-water mark
(VmHWM) counted from after the mesh and its targets are loaded (the mark is reset through
/proc/self/clear_refs); "extra" subtracts the RSS it had at that point (Python, numpy, data):
  blendcore            StructureAwareTransfer, default fast path;
  blendcore-reference  the same object with method="reference": a CdfTable per reference and
                       Eigen's SimplicialLDLT solve column by column (the naive C++ baseline);
  scipy-splu           the same algorithm in numpy/scipy, splu factored once;
  scipy-spsolve        the same, spsolve (factorize) in every call;
  libigl               igl.grad + scipy (K = G^T G, factorized once with splu).

Also printed: nnz(L), the bytes one back-substitution reads (forward + backward over L's
values and row indices), the bandwidth that implies for blendcore's 3-column solve, and the
machine's memory bandwidth measured with a numpy copy.

    python benchmarks/bench_transfer.py --quick       # face region only, well under a minute
    python benchmarks/bench_transfer.py               # face, head, 107k, 427k
    python benchmarks/bench_transfer.py --meshes face,head,sub1,sub2,sub3
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
ICT = REPO.parent / "shared" / "data" / "ict-facekit" / "ict_facekit.npz"
FACE_VERTICES = 9409
FACE_POLYGONS = 9230
LAM = 1.0
CONTENDERS = ["blendcore", "blendcore-reference", "scipy-splu", "scipy-spsolve", "libigl"]
MESHES = ["face", "head", "sub1", "sub2", "sub3"]
BIG = 300_000  # meshes above this many vertices get fewer repetitions and batched targets


# ---- meshes ------------------------------------------------------------------------------

def triangulate(polygons):
    quads = polygons[:, 3] >= 0
    out = np.empty((len(polygons) + quads.sum(), 3), dtype=np.int32)
    rows = np.arange(len(polygons)) + np.concatenate([[0], np.cumsum(quads)[:-1]])
    out[rows] = polygons[:, [0, 1, 2]]
    out[rows[quads] + 1] = polygons[quads][:, [0, 2, 3]]
    return out


def subdivide(F, n):
    """Midpoint subdivision: returns the new faces and the (n + edges) x n averaging matrix."""
    import scipy.sparse as sp

    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    edges.sort(axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(3, -1).T + n  # midpoint vertex of edges (01, 12, 20) per face
    a, b, c = F[:, 0], F[:, 1], F[:, 2]
    ab, bc, ca = inverse[:, 0], inverse[:, 1], inverse[:, 2]
    F2 = np.concatenate([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1),
                         np.stack([ca, bc, c], 1), np.stack([ab, bc, ca], 1)]).astype(np.int32)
    m = len(unique)
    rows = np.concatenate([np.arange(n), np.repeat(np.arange(n, n + m), 2)])
    cols = np.concatenate([np.arange(n), unique.ravel()])
    vals = np.concatenate([np.ones(n), np.full(2 * m, 0.5)])
    S = sp.csr_matrix((vals, (rows, cols)), shape=(n + m, n))
    return F2, S


class Mesh:
    """A source mesh (V, F) and a way to produce its 53 expression targets."""

    def __init__(self, name, cache: Path):
        import scipy.sparse as sp

        data = np.load(ICT)
        neutral = data["neutral"].astype(np.float64)
        expressions = data["expressions"]  # float32, (53, 26719, 3)
        polygons = data["polygons"].astype(np.int64)
        if name == "face":
            self.V = neutral[:FACE_VERTICES].copy()
            self.F = triangulate(polygons[:FACE_POLYGONS])
            self._base = expressions[:, :FACE_VERTICES]
            self._S = None
            return
        F = triangulate(polygons)
        self._base = expressions
        levels = {"head": 0, "sub1": 1, "sub2": 2, "sub3": 3}[name]
        S_total = None
        n = neutral.shape[0]
        for level in range(1, levels + 1):
            path = cache / f"head_sub{level}.npz"
            if path.exists():
                z = np.load(path)
                F2 = z["F"]
                S = sp.csr_matrix((z["data"], z["indices"], z["indptr"]), shape=tuple(z["shape"]))
            else:
                F2, S = subdivide(F, n)
                cache.mkdir(parents=True, exist_ok=True)
                np.savez(path, F=F2, data=S.data, indices=S.indices, indptr=S.indptr,
                         shape=np.array(S.shape))
            S_total = S if S_total is None else (S @ S_total).tocsr()
            F, n = F2, S.shape[0]
        self.F = F
        self._S = S_total
        self.V = neutral if S_total is None else S_total @ neutral

    @property
    def n(self):
        return self.V.shape[0]

    def targets(self, first, count):
        """Expressions first .. first+count-1 on this mesh, (count, n, 3) float64."""
        base = self._base[first:first + count].astype(np.float64)
        if self._S is None:
            return np.ascontiguousarray(base)
        return np.stack([self._S @ b for b in base])


# ---- contenders ---------------------------------------------------------------------------

def numpy_gradient_energy(V, F):
    """K = G^T G with G the per-face gradient of the hat functions, in numpy/scipy."""
    import scipy.sparse as sp

    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    normal = np.cross(b - a, c - a)
    double_area = np.linalg.norm(normal, axis=1)
    unit = normal / double_area[:, None]
    grads = [np.cross(unit, e) / double_area[:, None] for e in (c - b, a - c, b - a)]
    rows, cols, vals = [], [], []
    for j in range(3):
        for k in range(3):
            rows.append(F[:, j])
            cols.append(F[:, k])
            vals.append(np.einsum("ij,ij->i", grads[j], grads[k]))
    n = V.shape[0]
    return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n, n))


def mid_ranks(V):
    """Per axis 0-based mid-ranks (ties share the mean rank), as blendcore's CdfTable."""
    n = V.shape[0]
    out = np.empty_like(V)
    for k in range(3):
        order = np.argsort(V[:, k], kind="stable")
        s = V[order, k]
        starts = np.flatnonzero(np.concatenate([[True], s[1:] != s[:-1]]))
        ends = np.concatenate([starts[1:], [n]]) - 1
        run = np.repeat(np.arange(len(starts)), np.diff(np.concatenate([starts, [n]])))
        out[order, k] = 0.5 * (starts + ends)[run]
    return out


def cdf_lookup(ranks, reference):
    """f(i, k) = G_k^-1 at source mid-rank r: position ((r + 0.5) n_r) / n - 0.5, linear."""
    n = ranks.shape[0]
    n_r = reference.shape[0]
    f = np.empty((n, 3))
    for k in range(3):
        s = np.sort(reference[:, k])
        position = ((ranks[:, k] + 0.5) * n_r) / n - 0.5
        f[:, k] = np.interp(position, np.arange(n_r), s)
    return f


class ScipyTransfer:
    """The same algorithm in numpy/scipy: cached ranks, lam*K*s and (optionally) splu."""

    def __init__(self, V, F, gradient="numpy", factor=True):
        import scipy.sparse as sp
        import scipy.sparse.linalg as spla

        if gradient == "igl":
            import igl

            G = igl.grad(V, F.astype(np.int64))
            K = (G.T @ G).tocsc()
        else:
            K = numpy_gradient_energy(V, F)
        n = V.shape[0]
        self.A = (sp.identity(n, format="csc") + LAM * K).tocsc()
        self.lamKs = LAM * (K @ V)
        self.ranks = mid_ranks(V)
        self.lu = spla.splu(self.A) if factor else None
        self._spsolve = spla.spsolve

    def _solve(self, rhs):
        if self.lu is not None:
            return self.lu.solve(rhs)
        return self._spsolve(self.A, rhs)

    def transfer(self, r):
        return self._solve(cdf_lookup(self.ranks, r) + self.lamKs)

    def transfer_many(self, refs):
        n = self.ranks.shape[0]
        rhs = np.empty((n, 3 * len(refs)))
        for k, r in enumerate(refs):
            rhs[:, 3 * k:3 * k + 3] = cdf_lookup(self.ranks, r) + self.lamKs
        if self.lu is None:  # spsolve per call, as most public implementations do
            return np.stack([self._solve(rhs[:, 3 * k:3 * k + 3]) for k in range(len(refs))])
        x = self._solve(rhs)
        return np.stack([x[:, 3 * k:3 * k + 3] for k in range(len(refs))])


def make(contender, V, F):
    if contender in ("blendcore", "blendcore-reference"):
        import blendcore as bc

        solver = bc.StructureAwareTransfer(V, F, lam=LAM)
        method = "fast" if contender == "blendcore" else "reference"
        return (solver, lambda r: solver.transfer(r, method=method),
                lambda refs: solver.transfer_many(refs, method=method))
    if contender == "scipy-splu":
        s = ScipyTransfer(V, F)
    elif contender == "scipy-spsolve":
        s = ScipyTransfer(V, F, factor=False)
    elif contender == "libigl":
        s = ScipyTransfer(V, F, gradient="igl")
    else:
        raise ValueError(contender)
    return s, s.transfer, s.transfer_many


# ---- one measurement, in a subprocess ------------------------------------------------------

def rss_mb():
    """Current resident set size in MB (Linux /proc)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except OSError:
        return float("nan")


def reset_peak_rss():
    """Resets the kernel's peak-RSS mark (Linux >= 4.0), so loading the data does not count."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def peak_rss_mb():
    """Peak RSS since the last reset (VmHWM), else the process's ru_maxrss."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def median_time(fn, reps, warmup=1):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def worker(mesh_name, contender, quick, cache):
    mesh = Mesh(mesh_name, cache)
    V, F, n = mesh.V, mesh.F, mesh.n
    big = n > BIG
    # Contenders that would take minutes are measured on a few calls and extrapolated (each
    # such figure is marked in the notes under its table).
    slow = contender == "scipy-spsolve" or (contender != "blendcore" and n > 50_000)
    fast = contender == "blendcore"
    batch = 4 if big else 53
    first = mesh.targets(0, 1)[0]
    held = None if big else mesh.targets(0, 53)
    import gc

    gc.collect()
    base_rss = rss_mb()
    if not reset_peak_rss():
        result_note = "peak RSS includes loading the data (no /proc/self/clear_refs)"
    else:
        result_note = None
    result = {"mesh": mesh_name, "contender": contender, "n": n, "faces": int(F.shape[0]),
              "notes": [result_note] if result_note else []}

    # set-up
    setup_reps = 1 if (big or quick) else 5
    times = []
    obj = None
    for _ in range(setup_reps + (0 if big else 1)):
        obj = None
        t = time.perf_counter()
        obj, one, many = make(contender, V, F)
        times.append(time.perf_counter() - t)
    result["setup"] = statistics.median(times[-setup_reps:])
    if contender.startswith("blendcore"):
        result["factor_nonzeros"] = int(obj.factor_nonzeros)
        f = first  # a solve alone: maintain_gradients (3 columns)
        result["solve3"] = median_time(lambda: obj.maintain_gradients(f), 3 if big else 21)

    # one transfer
    result["one"] = median_time(lambda: one(first), 1 if slow else (3 if big else 21))

    # all 53
    if big:
        total = 0.0
        for k0 in range(0, 53, batch):
            refs = mesh.targets(k0, min(batch, 53 - k0))
            t = time.perf_counter()
            many(refs)
            total += time.perf_counter() - t
            del refs
            if slow:  # extrapolate from the first batch
                total *= 53 / min(batch, 53)
                result["notes"].append("all53 extrapolated from one batch")
                break
        result["all53"] = total
        result["notes"].append(f"all53 in batches of {batch} (memory)")
    elif slow or (quick and not contender.startswith("blendcore")):
        k = 5 if quick else 10
        t = time.perf_counter()
        many(held[:k])
        result["all53"] = (time.perf_counter() - t) * 53 / k
        result["notes"].append(f"all53 extrapolated from {k} blendshapes")
    elif fast:
        result["all53"] = median_time(lambda: many(held), 1 if quick else 5)
    else:  # seconds per run: one run after the others' warm-up, three on the face region
        result["all53"] = median_time(lambda: many(held), 3 if n < 20_000 and not quick else 1,
                                      warmup=0 if n >= 20_000 else 1)

    # 53 x 10 single transfers
    if slow or quick:
        calls = 10 if not big else 2
        refs = held if held is not None else mesh.targets(0, calls)
        t = time.perf_counter()
        for i in range(calls):
            one(refs[i % len(refs)])
        result["53x10"] = (time.perf_counter() - t) * 530 / calls
        result["notes"].append(f"53x10 extrapolated from {calls} calls")
    else:
        refs = held if held is not None else mesh.targets(0, 8)
        t = time.perf_counter()
        for _ in range(10):
            for k in range(53):
                one(refs[k % len(refs)])
        result["53x10"] = time.perf_counter() - t
    result["peak_rss_mb"] = peak_rss_mb()
    result["base_rss_mb"] = base_rss
    print(json.dumps(result))


# ---- the table ------------------------------------------------------------------------------

def measure_bandwidth():
    a = np.ones(256 * 2**20 // 8)
    b = np.empty_like(a)
    t = median_time(lambda: np.copyto(b, a), 5)
    return 2 * a.nbytes / t / 1e9  # read + write, GB/s


def machine():
    lines = [f"python {platform.python_version()}, numpy {np.__version__}"]
    try:
        import scipy

        lines[0] += f", scipy {scipy.__version__}"
    except ImportError:
        pass
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True).stdout
        keep = ("Model name", "CPU(s):", "Thread(s) per core", "L2 cache", "L3 cache")
        lines += [" ".join(l.split()) for l in out.splitlines() if l.startswith(keep)]
    except OSError:
        pass
    try:
        with open("/proc/meminfo") as f:
            lines.append(f.readline().strip())
    except OSError:
        pass
    return lines


def fmt_time(s):
    if s is None:
        return "—"
    if s < 1e-3:
        return f"{s * 1e6:.0f} µs"
    if s < 1:
        return f"{s * 1e3:.1f} ms"
    return f"{s:.2f} s"


def table(results, bandwidth):
    out = []
    meshes = list(dict.fromkeys(r["mesh"] for r in results))
    for mesh in meshes:
        rows = [r for r in results if r["mesh"] == mesh]
        base = next((r for r in rows if r["contender"] == "blendcore"), None)
        n = rows[0]["n"]
        out.append(f"\n### {mesh}: {n:,} vertices, {rows[0]['faces']:,} triangles\n")
        if base and "factor_nonzeros" in base:
            nnz = base["factor_nonzeros"]
            bytes_solve = 2 * nnz * 12  # forward + backward, 8-byte value + 4-byte row index
            achieved = bytes_solve / base["solve3"] / 1e9
            out.append(f"nnz(L) = {nnz:,}; one back-substitution reads {bytes_solve / 2**20:.1f} MiB "
                       f"of factor; blendcore's 3-column solve takes {fmt_time(base['solve3'])} "
                       f"= {achieved:.1f} GB/s of factor traffic (numpy copy: {bandwidth:.1f} GB/s)\n")
        out.append("| contender | set-up | one transfer | all 53 | per shape (53) | 53×10 | "
                   "per shape (530) | peak RSS (extra) | × set-up | × one | × 53 | × 53×10 |")
        out.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            def ratio(key):
                if base is None or r is base:
                    return "1"
                return f"{r[key] / base[key]:.1f}×"
            out.append(
                f"| {r['contender']} | {fmt_time(r['setup'])} | {fmt_time(r['one'])} | "
                f"{fmt_time(r['all53'])} | {fmt_time(r['all53'] / 53)} | {fmt_time(r['53x10'])} | "
                f"{fmt_time(r['53x10'] / 530)} | {r['peak_rss_mb']:.0f} MB "
                f"(+{r['peak_rss_mb'] - r['base_rss_mb']:.0f}) | {ratio('setup')} | {ratio('one')} | "
                f"{ratio('all53')} | {ratio('53x10')} |")
        notes = sorted({f"{r['contender']}: {note}" for r in rows for note in r["notes"]})
        if notes:
            out.append("\n" + "; ".join(notes))
    return "\n".join(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="face region only, few repetitions")
    parser.add_argument("--meshes", default=None, help=f"comma list of {MESHES}")
    parser.add_argument("--contenders", default=",".join(CONTENDERS))
    parser.add_argument("--cache", type=Path, default=Path("/tmp/blendcore-bench-cache"))
    parser.add_argument("--json", type=Path, default=None, help="also write the raw results")
    parser.add_argument("--worker", nargs=2, metavar=("MESH", "CONTENDER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker[0], args.worker[1], args.quick, args.cache)
        return
    meshes = (args.meshes or ("face" if args.quick else "face,head,sub1,sub2")).split(",")
    contenders = args.contenders.split(",")
    try:
        import igl  # noqa: F401
    except ImportError:
        if "libigl" in contenders:
            contenders.remove("libigl")
            print("libigl not installed: skipping that contender", file=sys.stderr)
    print("# bench_transfer — " + time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
    for line in machine():
        print(f"- {line}")
    bandwidth = measure_bandwidth()
    print(f"- memory bandwidth (numpy copy of 256 MiB, read + write): {bandwidth:.1f} GB/s")
    results = []
    for mesh in meshes:
        for contender in contenders:
            cmd = [sys.executable, __file__, "--worker", mesh, contender, "--cache", str(args.cache)]
            if args.quick:
                cmd.append("--quick")
            t = time.perf_counter()
            proc = subprocess.run(cmd, capture_output=True, text=True)
            if proc.returncode != 0:
                sys.stderr.write(proc.stderr)
                raise SystemExit(f"{mesh}/{contender} failed")
            results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
            print(f"  measured {mesh}/{contender} in {time.perf_counter() - t:.1f} s",
                  file=sys.stderr)
    print(table(results, bandwidth))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
