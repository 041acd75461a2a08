"""Every fast path of the transfer equals the reference path (issue 5).

The reference path (``method="reference"``) is the original code: a CdfTable per reference
and Eigen's SimplicialLDLT solve, one column at a time. The fast path (default) sorts each
reference axis with a radix sort, writes the look-ups into row-major panels in the factor's
order and solves each panel in one pass over the factor, on several threads. They must agree
to ~1e-12 relative on real ICT-FaceKit data and on small meshes, for one and many
right-hand sides, both weightings, relative mode and other reference vertex counts. Speed is
never asserted here (benchmarks/bench_transfer.py measures it).
"""

import threading

import numpy as np
import pytest

import blendcore as bc
from conftest import grid

TOL = 1e-12


def rel(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture(scope="module")
def head_solvers(ict):
    return {w: bc.StructureAwareTransfer(ict.neutral, ict.F, lam=1.0, weighting=w)
            for w in ("uniform", "area")}


@pytest.mark.parametrize("weighting", ["uniform", "area"])
def test_head_all_expressions_fast_equals_reference(ict, head_solvers, weighting):
    solver = head_solvers[weighting]
    refs = ict.expressions[:9]
    fast = solver.transfer_many(refs)
    reference = solver.transfer_many(refs, method="reference")
    assert fast.shape == reference.shape == (9, ict.neutral.shape[0], 3)
    assert rel(fast, reference) < TOL
    for threads in (1, 2, 3):
        assert rel(solver.transfer_many(refs, threads=threads), reference) < TOL


@pytest.mark.parametrize("weighting", ["uniform", "area"])
def test_head_one_transfer_and_relative_mode(ict, head_solvers, weighting):
    solver = head_solvers[weighting]
    r = ict.expressions[17]
    assert rel(solver.transfer(r), solver.transfer(r, method="reference")) < TOL
    assert rel(solver.transfer(r, ict.neutral),
               solver.transfer(r, ict.neutral, method="reference")) < TOL
    many = solver.transfer_many(ict.expressions[:5], ict.neutral)
    assert rel(many, solver.transfer_many(ict.expressions[:5], ict.neutral,
                                          method="reference")) < TOL


def test_face_source_with_head_references(ict, face):
    """Other reference vertex count: the face region as source, full-head references."""
    V, F = face
    solver = bc.StructureAwareTransfer(V, F, lam=2.0)
    refs = ict.expressions[:6]
    assert rel(solver.transfer_many(refs), solver.transfer_many(refs, method="reference")) < TOL
    assert rel(solver.transfer_many(refs, ict.neutral),
               solver.transfer_many(refs, ict.neutral, method="reference")) < TOL
    # and a smaller reference than the source
    small = refs[:, :5000]
    assert rel(solver.transfer(small[0]), solver.transfer(small[0], method="reference")) < TOL


def test_float32_input_and_odd_batch_sizes(ict, face):
    V, F = face
    solver = bc.StructureAwareTransfer(V, F, lam=0.5, weighting="area")
    refs32 = ict.expressions[:13, :9409].astype(np.float32)  # exactly float32 values
    for k in (1, 2, 3, 5, 7, 13):
        assert rel(solver.transfer_many(refs32[:k]),
                   solver.transfer_many(refs32[:k], method="reference")) < TOL


@pytest.mark.parametrize("n_r", [1, 2, 30, 56, 200])
def test_small_meshes_and_reference_counts(n_r):
    V, F = grid(6, 7, wave=0.3)
    rng = np.random.default_rng(n_r)
    solver = bc.StructureAwareTransfer(V, F, lam=3.0)
    refs = rng.normal(size=(4, n_r, 3))
    refs[:, ::3] = np.round(refs[:, ::3], 1)  # ties
    neutral = rng.normal(size=(n_r, 3))
    assert rel(solver.transfer_many(refs), solver.transfer_many(refs, method="reference")) < TOL
    assert rel(solver.transfer_many(refs, neutral),
               solver.transfer_many(refs, neutral, method="reference")) < TOL
    assert rel(solver.transfer(refs[0]), solver.transfer(refs[0], method="reference")) < TOL


def test_fast_path_agrees_with_scipy(ict, face):
    """The fast path against an independent solve: scipy's splu on I + lam K."""
    import scipy.sparse.linalg as spla

    V, F = face
    solver = bc.StructureAwareTransfer(V, F, lam=1.0)
    A = solver.system_matrix().tocsc()
    K = bc.gradient_energy(V, F)
    r = ict.expressions[3][:9409]
    f = bc.cdf_transfer(V, r)
    expected = spla.splu(A).solve(f + K @ V)
    assert rel(solver.transfer(r), expected) < 1e-9


def test_concurrent_calls_equal_serial(ict, head_solvers):
    solver = head_solvers["uniform"]
    refs = ict.expressions[:4]
    expected = solver.transfer_many(refs)
    results = [None] * 4

    def work(i):
        results[i] = solver.transfer_many(refs)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, expected)


def test_bad_method_is_a_value_error(head_solvers, ict):
    with pytest.raises(ValueError, match="method"):
        head_solvers["uniform"].transfer(ict.expressions[0], method="slow")
