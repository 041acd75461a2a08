"""DeltaTransfer: o = s + (r − n), checked on real ICT data and for bad input."""

import numpy as np
import pytest

import blendcore as bc
from conftest import FACE_VERTICES

N = FACE_VERTICES


def test_self_transfer_reproduces_the_reference(ict, face):
    V, F = face
    solver = bc.DeltaTransfer(V, F, V)
    for name in ["jawOpen", "eyeBlink_L", "mouthClose"]:
        r = ict.expression(name)[:N]
        o = solver.transfer(r)
        assert o.shape == V.shape and o.dtype == np.float64 and np.isfinite(o).all()
        assert np.linalg.norm(o - r) / np.linalg.norm(r) < 1e-6


def test_neutral_returns_the_source_and_matches_the_linear_model(ict, face):
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n = ict.neutral[:N]
    solver = bc.DeltaTransfer(S, face[1], n)
    np.testing.assert_allclose(solver.transfer(n), S, rtol=0, atol=1e-12)
    # ICT is linear: the exact answer is s + (e − n), which delta transfer is by definition.
    e = ict.expression("mouthSmile_L")[:N]
    np.testing.assert_allclose(solver.transfer(e), S + (e - n), rtol=0, atol=1e-12)


def test_transfer_many_equals_transfer(ict, face):
    S = ict.identity({3: 2.0})[:N]
    solver = bc.DeltaTransfer(S, face[1], ict.neutral[:N])
    R = ict.expressions[:4, :N]
    out = solver.transfer_many(R)
    assert out.shape == (4, N, 3)
    for k in range(4):
        np.testing.assert_array_equal(out[k], solver.transfer(R[k]))
    assert solver.transfer_many(np.zeros((0, N, 3))).shape == (0, N, 3)


def test_bad_input_raises_value_error(small_grid):
    V, F = small_grid
    with pytest.raises(ValueError, match="reference_neutral"):
        bc.DeltaTransfer(V, F, V[:-1])
    with pytest.raises(ValueError, match="source_V"):
        bc.DeltaTransfer(V[:, :2], F, V)
    with pytest.raises(ValueError, match="source_F"):
        bc.DeltaTransfer(V, F + len(V), V)
    bad = V.copy()
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match="reference_neutral"):
        bc.DeltaTransfer(V, F, bad)
    solver = bc.DeltaTransfer(V, F, V)
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(V[:-1])
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(bad)
    with pytest.raises(ValueError, match="references"):
        solver.transfer_many(V)
