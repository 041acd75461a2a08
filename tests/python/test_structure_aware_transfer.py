"""StructureAwareTransfer against scipy's sparse solver (Eq. 6), relative mode, batches and
threads, on real ICT data and small meshes."""

import concurrent.futures

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import blendcore as bc
from test_cdf_table import reference_cdf_transfer


def scipy_transfer(V, F, reference, lam, weighting, neutral=None):
    """Eq. 6 solved by scipy, with K from blendcore's operator (checked against libigl)."""
    G = bc.gradient_operator(V, F)
    W = np.ones(len(F)) if weighting == "uniform" else bc.face_areas(V, F)
    K = G.T @ sp.diags(np.tile(W, 3)) @ G
    f = reference_cdf_transfer(V, reference)
    if neutral is not None:
        f = V + f - reference_cdf_transfer(V, neutral)
    A = (sp.identity(len(V)) + lam * K).tocsc()
    return sla.spsolve(A, f + lam * (K @ V))


def relative_error(a, b) -> float:
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.mark.parametrize("weighting", ["uniform", "area"])
@pytest.mark.parametrize("lam", [0.1, 1.0, 25.0])
def test_face_matches_spsolve(ict, face, weighting, lam):
    V, F = ict.identity({0: 3.0, 1: -2.0})[:9409], face[1]
    reference = ict.expression("jawOpen")[:9409]
    solver = bc.StructureAwareTransfer(V, F, lam=lam, weighting=weighting)
    o = solver.transfer(reference)
    assert o.shape == V.shape and o.dtype == np.float64
    assert relative_error(o, scipy_transfer(V, F, reference, lam, weighting)) < 1e-9


@pytest.mark.parametrize("weighting", ["uniform", "area"])
def test_head_matches_spsolve_in_both_modes(ict, head, weighting):
    V, F = ict.identity({2: 2.0, 7: 1.5}), head[1]
    reference, neutral = ict.expression("mouthSmile_L"), ict.neutral
    solver = bc.StructureAwareTransfer(V, F, weighting=weighting)
    assert relative_error(solver.transfer(reference),
                          scipy_transfer(V, F, reference, 1.0, weighting)) < 1e-9
    assert relative_error(solver.transfer(reference, reference_neutral=neutral),
                          scipy_transfer(V, F, reference, 1.0, weighting, neutral)) < 1e-9


def test_reference_with_other_vertex_count(ict, face):
    # Source: the face region; reference: the whole head (no correspondence needed).
    V, F = face
    reference = ict.expression("jawOpen")
    o = bc.StructureAwareTransfer(V, F).transfer(reference)
    assert relative_error(o, scipy_transfer(V, F, reference, 1.0, "uniform")) < 1e-9


def test_relative_mode_returns_source_for_the_neutral(ict, face):
    V = ict.identity({0: 3.0, 1: -2.0, 2: 2.0})[:9409]
    neutral = ict.neutral[:9409]
    for weighting in ["uniform", "area"]:
        solver = bc.StructureAwareTransfer(V, face[1], weighting=weighting)
        np.testing.assert_allclose(solver.transfer(neutral, reference_neutral=neutral), V,
                                   rtol=0, atol=1e-10)


def test_self_transfer_in_absolute_mode_returns_source(face):
    V, F = face
    np.testing.assert_allclose(bc.StructureAwareTransfer(V, F).transfer(V), V, rtol=0, atol=1e-10)


def test_relative_mode_moves_the_right_region(ict, face):
    # jawOpen moves the chin down; eyeBlink_L the left lids. The transferred displacement
    # must be largest where the reference's is.
    V = ict.identity({0: 3.0, 1: -2.0})[:9409]
    solver = bc.StructureAwareTransfer(V, face[1])
    neutral = ict.neutral[:9409]
    for name in ["jawOpen", "eyeBlink_L"]:
        reference = ict.expression(name)[:9409]
        moved = np.linalg.norm(solver.transfer(reference, neutral) - V, axis=1)
        moved_in_reference = np.linalg.norm(reference - neutral, axis=1)
        top = np.argsort(moved_in_reference)[-200:]
        rest = np.argsort(moved_in_reference)[:5000]
        assert moved[top].mean() > 3 * moved[rest].mean()


def test_transfer_many_equals_repeated_transfer(ict, face):
    V, F = face
    references = ict.expressions[:6, :9409]
    neutral = ict.neutral[:9409]
    solver = bc.StructureAwareTransfer(V, F, lam=2.0, weighting="area")
    many = solver.transfer_many(references)
    many_relative = solver.transfer_many(list(references), reference_neutral=neutral)
    assert many.shape == (6, 9409, 3)
    for k in range(6):
        np.testing.assert_allclose(many[k], solver.transfer(references[k]), rtol=0, atol=1e-12)
        np.testing.assert_allclose(many_relative[k], solver.transfer(references[k], neutral),
                                   rtol=0, atol=1e-12)
    assert solver.transfer_many(np.empty((0, 10, 3))).shape == (0, 9409, 3)


def test_concurrent_transfers_share_one_solver(ict, head):
    V, F = head
    solver = bc.StructureAwareTransfer(V, F)
    references = ict.expressions[:8]
    serial = [solver.transfer(r, ict.neutral) for r in references]
    with concurrent.futures.ThreadPoolExecutor(max_workers=8) as pool:
        for _ in range(3):
            parallel = list(pool.map(lambda r: solver.transfer(r, ict.neutral), references))
            for a, b in zip(serial, parallel):
                np.testing.assert_array_equal(a, b)


def test_maintain_gradients_and_system_matrix(face):
    V, F = face
    lam = 3.0
    solver = bc.StructureAwareTransfer(V, F, lam=lam, weighting="area")
    K = bc.gradient_energy(V, F, "area")
    A = solver.system_matrix()
    assert sla.norm(A - (sp.identity(len(V)) + lam * K)) < 1e-12 * sla.norm(A)
    f = V + np.random.default_rng(1).normal(scale=0.1, size=V.shape)
    o = solver.maintain_gradients(f)
    np.testing.assert_allclose(A @ o, f + lam * (K @ V), rtol=0, atol=1e-9)


def test_properties_and_inputs_of_other_dtypes(face):
    V, F = face
    solver = bc.StructureAwareTransfer(V.astype(np.float32), F.astype(np.int32), lam=0.5,
                                       weighting="area")
    assert solver.vertex_count == 9409 and solver.face_count == len(F)
    assert solver.lam == 0.5 and solver.weighting == "area"
    assert solver.factor_nonzeros > len(V)
    np.testing.assert_array_equal(solver.source_vertices, V.astype(np.float32).astype(np.float64))
    assert "StructureAwareTransfer(vertex_count=9409" in repr(solver)
    # Fortran-ordered and strided inputs give the same answer as C-contiguous ones.
    reference = np.asfortranarray(V[::-1])
    np.testing.assert_allclose(solver.transfer(reference), solver.transfer(np.ascontiguousarray(reference)),
                               rtol=0, atol=0)
