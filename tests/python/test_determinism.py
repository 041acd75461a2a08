"""Determinism (issue 6): the same input gives bit-identical output across runs, across
solver instances, across processes, across Python threads sharing one solver, and across the
core's own thread counts. Bit-identical, not "close": every check compares bytes."""

import inspect
import subprocess
import sys
import textwrap
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import blendcore as bc

NAMES = ["jawOpen", "eyeBlink_L", "mouthSmile_L", "mouthClose"]


@pytest.fixture(scope="module")
def rig(face, ict):
    V, F = face
    n = len(V)
    shapes = np.stack([ict.expression(name)[:n] for name in NAMES])
    return V, F, shapes, ict.neutral[:n]


def same_bytes(a, b):
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def test_repeated_calls_and_fresh_solvers_are_bit_identical(rig):
    V, F, shapes, neutral = rig
    first = bc.StructureAwareTransfer(V, F, lam=1.0)
    second = bc.StructureAwareTransfer(V.copy(), F.copy(), lam=1.0)
    for shape in shapes:
        a = first.transfer(shape, reference_neutral=neutral)
        assert same_bytes(a, first.transfer(shape, reference_neutral=neutral))
        assert same_bytes(a, second.transfer(shape, reference_neutral=neutral))
    many = first.transfer_many(shapes, reference_neutral=neutral)
    assert same_bytes(many, second.transfer_many(shapes, reference_neutral=neutral))


def test_operators_and_metric_are_bit_identical(rig):
    V, F, shapes, _ = rig
    for function in (bc.gradient_operator, bc.gradient_energy):
        a, b = function(V, F), function(V.copy(), F.copy())
        assert same_bytes(a.data, b.data) and same_bytes(a.indices, b.indices)
    assert same_bytes(bc.cdf_transfer(V, shapes[0]), bc.cdf_transfer(V.copy(), shapes[0].copy()))
    o = bc.StructureAwareTransfer(V, F).transfer(shapes[0])
    assert tuple(bc.transfer_error(o, shapes[0], V, F)) == tuple(bc.transfer_error(o, shapes[0], V, F))


def test_python_threads_sharing_one_solver_match_the_serial_run(rig):
    V, F, shapes, neutral = rig
    solver = bc.StructureAwareTransfer(V, F, lam=0.5)
    serial = [solver.transfer(s, reference_neutral=neutral) for s in shapes]
    jobs = [k % len(shapes) for k in range(48)]
    with ThreadPoolExecutor(max_workers=8) as pool:
        results = list(pool.map(lambda k: solver.transfer(shapes[k], reference_neutral=neutral), jobs))
    assert all(same_bytes(r, serial[k]) for r, k in zip(results, jobs))


def _thread_counts_supported(solver):
    try:
        return "threads" in inspect.signature(solver.transfer_many).parameters or \
            "threads" in (solver.transfer_many.__doc__ or "")
    except (TypeError, ValueError):
        return "threads" in (solver.transfer_many.__doc__ or "")


def test_core_thread_counts_give_identical_results(rig):
    V, F, shapes, neutral = rig
    solver = bc.StructureAwareTransfer(V, F, lam=0.5)
    if not _thread_counts_supported(solver):
        pytest.skip("this build's transfer_many has no threads= option")
    many = np.concatenate([shapes] * 5)  # 20 shapes: several panels per thread
    outputs = [solver.transfer_many(many, reference_neutral=neutral, threads=t) for t in (1, 2, 3, 8)]
    assert all(same_bytes(outputs[0], o) for o in outputs[1:])
    singles = [solver.transfer(shapes[0], reference_neutral=neutral, threads=t) for t in (1, 4)]
    assert same_bytes(singles[0], singles[1])


def test_separate_processes_give_the_same_bytes(rig, tmp_path):
    V, F, shapes, neutral = rig
    np.savez(tmp_path / "input.npz", V=V, F=F, r=shapes[0], n=neutral)
    script = textwrap.dedent("""
        import sys, numpy as np, blendcore as bc
        d = np.load(sys.argv[1])
        o = bc.StructureAwareTransfer(d["V"], d["F"], lam=1.0).transfer(d["r"], reference_neutral=d["n"])
        sys.stdout.write(o.tobytes().hex())
    """)
    runs = [subprocess.run([sys.executable, "-c", script, str(tmp_path / "input.npz")],
                           capture_output=True, text=True, check=True).stdout for _ in range(2)]
    here = bc.StructureAwareTransfer(V, F, lam=1.0).transfer(shapes[0], reference_neutral=neutral)
    assert runs[0] == runs[1] == here.tobytes().hex()


def test_read_write_round_trip_is_deterministic(tmp_path):
    from conftest import SAMPLE
    V, F = bc.read_mesh(SAMPLE / "reference" / "neutral.obj")
    for extension in (".obj", ".off", ".ply"):
        bc.write_mesh(tmp_path / f"a{extension}", V, F)
        bc.write_mesh(tmp_path / f"b{extension}", V, F)
        assert (tmp_path / f"a{extension}").read_bytes() == (tmp_path / f"b{extension}").read_bytes()
        Va, Fa = bc.read_mesh(tmp_path / f"a{extension}")
        Vb, Fb = bc.read_mesh(tmp_path / f"a{extension}")
        assert same_bytes(Va, Vb) and same_bytes(Fa, Fb)
