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
  libigl               igl.grad + scipy (K = G^T G, factorized once with splu);
and blendcore's baselines of the paper's comparison (default on face and head only):
  delta                 DeltaTransfer, o = s + (r - n);
  deformation-transfer  DeformationTransfer (Sumner & Popovic 2004), factorized once;
  contact-aware         ContactAwareTransfer (Saito 2013): openings = the face region's eyes
                        and mouth, contacts found in eyeBlink_L/R and mouthClose;
  expression-cloning    ExpressionCloning (Noh & Neumann 2001), the 68 ICT landmarks;
  example-based         ExampleBasedCloning (Pyun et al. 2003), 8 key shapes.
The baselines run with the mesh's own neutral as source and reference neutral (the ICT rig on
the same mesh; the source keys of example-based are the rig's own targets), so each of them
reproduces its targets (example-based: its keys; checked on one, "self_error" in --json):
a timing comparison, not a quality one (benchmarks/paper_tables.py compares quality).
Set-up = the constructor (landmarks, keys, contact shapes and opening loops are prepared
before it); one = transfer; all 53 = transfer_many. Deformation transfer and contact-aware
are skipped above 1,000,000 vertices (sub3: their set-up, a sparse factorization of n + m
unknowns, would take minutes); above 50,000 vertices a baseline's set-up is measured once and
its calls are extrapolated like the other non-blendcore contenders' (see the notes).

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
sys.path.insert(0, str(REPO / "data" / "ict"))
import ict_facekit  # noqa: E402  (the repository's ICT-FaceKit subset, data/ict)

FACE_VERTICES = 9409
FACE_POLYGONS = 9230
LAM = 1.0
CONTENDERS = ["blendcore", "blendcore-reference", "scipy-splu", "scipy-spsolve", "libigl"]
BASELINES = ["delta", "deformation-transfer", "contact-aware", "expression-cloning", "example-based"]
BASELINE_MESHES = ("face", "head")  # where the baselines are part of the default contenders
SKIP_ABOVE = {"deformation-transfer": 1_000_000, "contact-aware": 1_000_000}  # vertices
# The inputs the baselines need, shared with benchmarks/paper_tables.py: the 68 Multi-PIE
# landmarks of the ICT face (face-region vertices, so valid on the head and its subdivisions,
# which keep the original vertices first), Pyun's 8 key shapes and Saito's closing shapes.
sys.path.insert(0, str(Path(__file__).resolve().parent))
from paper_tables import CONTACT_SHAPES, EXAMPLE_KEYS, LANDMARKS  # noqa: E402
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


def refine_loop(loop, S, n):
    """A vertex loop of a mesh with n vertices, after midpoint subdivision with averaging
    matrix S: every edge's midpoint inserted between its two ends."""
    S = S.tocsr()
    start = S.indptr[n:-1]  # rows n.. are the midpoints, two entries each
    a, b = S.indices[start], S.indices[start + 1]
    keys = np.minimum(a, b).astype(np.int64) * n + np.maximum(a, b)
    order = np.argsort(keys)
    loop = np.asarray(loop, dtype=np.int64)
    following = np.roll(loop, -1)
    wanted = np.minimum(loop, following) * n + np.maximum(loop, following)
    at = np.minimum(np.searchsorted(keys[order], wanted), len(keys) - 1)
    if not np.array_equal(keys[order][at], wanted):
        raise ValueError("the loop's edges are not edges of the mesh")
    out = np.empty(2 * len(loop), dtype=np.int32)
    out[0::2] = loop
    out[1::2] = n + order[at]
    return out


class Mesh:
    """A source mesh (V, F) and a way to produce its 53 expression targets."""

    def __init__(self, name, cache: Path):
        import scipy.sparse as sp

        data = ict_facekit.load()
        neutral = data["neutral"].astype(np.float64)
        expressions = data["expressions"]  # float32, (53, 26719, 3)
        polygons = data["polygons"].astype(np.int64)
        self.name = name
        self.names = [str(x) for x in data["expression_names"]]
        self._face = (neutral[:FACE_VERTICES], triangulate(polygons[:FACE_POLYGONS]))
        self._levels = []  # (S, vertex count before) per subdivision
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
            self._levels.append((S, n))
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

    def shapes(self, names):
        """The named expressions on this mesh, (len(names), n, 3) float64."""
        return np.stack([self.targets(self.names.index(k), 1)[0] for k in names])

    def openings(self):
        """The eye and mouth loops of the face region, on this mesh; None on the face region
        itself, where they are ContactAwareTransfer's default (its boundary loops but the
        rim). On the head they are no boundary loops (the sockets continue there)."""
        if self.name == "face":
            return None
        import blendcore as bc

        loops = bc.find_openings(*self._face)
        for S, n in self._levels:
            loops = [refine_loop(loop, S, n) for loop in loops]
        return loops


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


def baseline_inputs(contender, mesh):
    """What a baseline needs besides (V, F), prepared before its set-up is timed."""
    if contender == "contact-aware":
        return {"openings": mesh.openings(), "contact_shapes": mesh.shapes(CONTACT_SHAPES)}
    if contender == "expression-cloning":
        return {"landmarks": LANDMARKS}
    if contender == "example-based":
        return {"keys": mesh.shapes(EXAMPLE_KEYS)}
    return {}


def make(contender, V, F, inputs=None):
    """(set-up object, one transfer, all-transfer) of a contender; the baselines get the
    source's own neutral as reference neutral and the extra inputs of baseline_inputs."""
    inputs = inputs or {}
    if contender in BASELINES:
        import blendcore as bc

        if contender == "delta":
            obj = bc.DeltaTransfer(V, F, V)
        elif contender == "deformation-transfer":
            obj = bc.DeformationTransfer(V, F, V, F)
        elif contender == "contact-aware":
            obj = bc.ContactAwareTransfer(V, F, V, F, openings=inputs.get("openings"),
                                          contact_shapes=inputs.get("contact_shapes"))
        elif contender == "expression-cloning":
            L = inputs["landmarks"]
            obj = bc.ExpressionCloning(V, F, V, F, L, L)
        else:  # example-based: source = reference, so the source keys are the reference keys
            keys = inputs["keys"]
            obj = bc.ExampleBasedCloning(V, F, keys, V, keys)
        return obj, obj.transfer, obj.transfer_many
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
    baseline = contender in BASELINES
    if baseline and n > SKIP_ABOVE.get(contender, n):
        print(json.dumps({"mesh": mesh_name, "contender": contender, "n": n,
                          "faces": int(F.shape[0]),
                          "skipped": f"skipped above {SKIP_ABOVE[contender]:,} vertices "
                                     "(its set-up would take minutes)", "notes": []}))
        return
    big = n > BIG
    # Contenders that would take minutes are measured on a few calls and extrapolated (each
    # such figure is marked in the notes under its table).
    slow = contender == "scipy-spsolve" or (contender != "blendcore" and n > 50_000)
    fast = contender == "blendcore"
    batch = 4 if big else 53
    first = mesh.targets(0, 1)[0]
    held = None if big else mesh.targets(0, 53)
    inputs = baseline_inputs(contender, mesh) if baseline else None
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
    once = baseline and n > 50_000  # seconds each at these sizes: once is enough
    if once:
        setup_reps = 1
        result["notes"].append("set-up measured once")
    times = []
    obj = None
    for _ in range(setup_reps + (0 if big or once else 1)):
        obj = None
        t = time.perf_counter()
        obj, one, many = make(contender, V, F, inputs)
        times.append(time.perf_counter() - t)
    result["setup"] = statistics.median(times[-setup_reps:])
    if baseline:
        # Source = reference: the output should be the target itself (motion error, untimed;
        # example-based reproduces its keys, and projects other targets onto their span).
        r = inputs["keys"][0] if contender == "example-based" else first
        result["self_error"] = float(np.linalg.norm(one(r) - r) /
                                     max(np.linalg.norm(r - V), 1e-300))
        if not result["self_error"] < 1e-6:
            result["notes"].append(f"does not reproduce its target (motion error "
                                   f"{result['self_error']:.2g})")
        if contender == "contact-aware" and inputs["openings"] is not None:
            result["notes"].append("openings: the face region's eye and mouth loops")
        if hasattr(obj, "factor_nonzeros"):
            result["notes"].append(f"nnz(L) = {int(obj.factor_nonzeros):,} for "
                                   f"{int(obj.system_size):,} unknowns")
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
    elif fast:  # tens of milliseconds: enough runs for a stable median on a shared machine
        result["all53"] = median_time(lambda: many(held), 1 if quick else 15)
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
                if r is base:
                    return "1"
                if base is None:  # blendcore was not measured: nothing to compare with
                    return "—"
                x = r[key] / base[key]
                return f"{x:.1f}×" if x >= 0.1 else f"{x:.2g}×"
            if "skipped" in r:
                out.append(f"| {r['contender']} | {r['skipped']} |" + " — |" * 10)
                continue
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


def contender_plan(meshes, contenders=None):
    """{mesh: contenders}: the given comma list on every mesh, or by default CONTENDERS and,
    on BASELINE_MESHES, the baselines too."""
    if contenders is None:
        return {m: CONTENDERS + (BASELINES if m in BASELINE_MESHES else []) for m in meshes}
    chosen = contenders.split(",")
    known = CONTENDERS + BASELINES
    unknown = [c for c in chosen if c not in known]
    if unknown:
        raise ValueError(f"unknown contender(s) {', '.join(unknown)} (known: {', '.join(known)})")
    return {m: list(chosen) for m in meshes}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="face region only, few repetitions")
    parser.add_argument("--meshes", default=None, help=f"comma list of {MESHES}")
    parser.add_argument("--contenders", default=None,
                        help=f"comma list (default: {','.join(CONTENDERS)}, and on "
                             f"{' and '.join(BASELINE_MESHES)} also {','.join(BASELINES)})")
    parser.add_argument("--cache", type=Path, default=Path("/tmp/blendcore-bench-cache"))
    parser.add_argument("--json", type=Path, default=None, help="also write the raw results")
    parser.add_argument("--worker", nargs=2, metavar=("MESH", "CONTENDER"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        worker(args.worker[0], args.worker[1], args.quick, args.cache)
        return
    meshes = (args.meshes or ("face" if args.quick else "face,head,sub1,sub2")).split(",")
    try:
        plan = contender_plan(meshes, args.contenders)
    except ValueError as e:
        parser.error(str(e))
    try:
        import igl  # noqa: F401
    except ImportError:
        if any("libigl" in chosen for chosen in plan.values()):
            plan = {m: [c for c in chosen if c != "libigl"] for m, chosen in plan.items()}
            print("libigl not installed: skipping that contender", file=sys.stderr)
    print("# bench_transfer — " + time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))
    for line in machine():
        print(f"- {line}")
    bandwidth = measure_bandwidth()
    print(f"- memory bandwidth (numpy copy of 256 MiB, read + write): {bandwidth:.1f} GB/s")
    results = []
    for mesh in meshes:
        for contender in plan[mesh]:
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
