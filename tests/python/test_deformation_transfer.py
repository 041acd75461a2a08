"""DeformationTransfer (Sumner & Popović 2004) against an independent numpy implementation,
and its invariants on real ICT-FaceKit meshes."""

import concurrent.futures

import numpy as np
import pytest

import blendcore as bc
from conftest import FACE_VERTICES, grid

N = FACE_VERTICES


# ---- an independent implementation: dense least squares over vertices + fourth vertices ----
def frames(V, F):
    """(m, 3, 3) Sumner–Popović frames, columns v2 − v1, v3 − v1, normal offset."""
    e1 = V[F[:, 1]] - V[F[:, 0]]
    e2 = V[F[:, 2]] - V[F[:, 0]]
    c = np.cross(e1, e2)
    e3 = c / np.sqrt(np.linalg.norm(c, axis=1))[:, None]
    return np.stack([e1, e2, e3], axis=2)


def numpy_deformation_transfer(S, F, n, r, Fr, correspondence=None):
    """min Σ_j ||T_j − Q_c(j)||_F² by numpy's SVD least squares (minimum-norm solution), then
    the documented translation fix: the mean centroid displacement of the source triangles
    equals that of their reference triangles."""
    corr = np.arange(len(F)) if correspondence is None else np.asarray(correspondence)
    Q = frames(r, Fr) @ np.linalg.inv(frames(n, Fr))  # (m_r, 3, 3)
    W = np.linalg.inv(frames(S, F))
    nv, m = len(S), len(F)
    A = np.zeros((3 * m, nv + m))
    c = np.zeros((3 * m, 3))
    for j in range(m):
        a, b, d = F[j]
        for col in range(3):
            row = 3 * j + col
            # T[:, col] = (x_b − x_a) W[0, col] + (x_d − x_a) W[1, col] + (x4 − x_a) W[2, col]
            A[row, a] -= W[j, 0, col] + W[j, 1, col] + W[j, 2, col]
            A[row, b] += W[j, 0, col]
            A[row, d] += W[j, 1, col]
            A[row, nv + j] += W[j, 2, col]
            c[row] = Q[corr[j]][:, col]
    X = np.linalg.lstsq(A, c, rcond=None)[0][:nv]
    want = (r[Fr[corr]].mean(axis=1) - n[Fr[corr]].mean(axis=1)).mean(axis=0)
    have = (X[F].mean(axis=1) - S[F].mean(axis=1)).mean(axis=0)
    return X + (want - have)


def relative_error(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture
def small_case():
    """A wavy grid as reference, a different (stretched, bumpier) grid as source, and a
    blendshape of the reference with a twist and a bulge."""
    n, F = grid(5, 6, wave=0.3)
    S = n * np.array([1.3, 0.8, 1.0]) + np.array([0.2, -0.1, 0.05])
    S[:, 2] += 0.1 * np.sin(4 * S[:, 0])
    r = n.copy()
    r[:, 2] += 0.25 * np.exp(-8 * ((n[:, 0] - 0.5) ** 2 + (n[:, 1] - 0.5) ** 2))
    angle = 0.4 * n[:, 1]
    r[:, 0], r[:, 2] = np.cos(angle) * r[:, 0] - np.sin(angle) * r[:, 2], np.sin(angle) * r[:, 0] + np.cos(angle) * r[:, 2]
    return S, F, n, r


def test_matches_independent_numpy_implementation(small_case):
    S, F, n, r = small_case
    o = bc.DeformationTransfer(S, F, n, F).transfer(r)
    expected = numpy_deformation_transfer(S, F, n, r, F)
    assert relative_error(o, expected) < 1e-9
    # and it is not trivially the source or the delta transfer
    assert relative_error(o, S) > 1e-2 and relative_error(o, S + r - n) > 1e-3


def test_matches_numpy_with_a_triangle_correspondence(small_case):
    S, F, n, r = small_case
    rng = np.random.default_rng(4)
    # A source with its own triangulation: every triangle's corners rotated and the triangle
    # list shuffled; correspondence says which reference triangle each source triangle is.
    order = rng.permutation(len(F))
    Fs = np.roll(F[order], 1, axis=1)
    o = bc.DeformationTransfer(S, Fs, n, F, triangle_correspondence=order).transfer(r)
    assert relative_error(o, numpy_deformation_transfer(S, Fs, n, r, F, order)) < 1e-9
    # the same deformation gradients reach the same triangles: same result as the identity map
    assert relative_error(o, bc.DeformationTransfer(S, F, n, F).transfer(r)) < 1e-9


def test_self_transfer_reproduces_the_reference_on_ict(ict, face):
    V, F = face
    solver = bc.DeformationTransfer(V, F, V, F)
    names = ["jawOpen", "eyeBlink_L", "mouthClose", "mouthSmile_R", "browInnerUp_L"]
    R = np.stack([ict.expression(k)[:N] for k in names])
    out = solver.transfer_many(R)
    assert out.shape == R.shape and np.isfinite(out).all()
    for k in range(len(names)):
        assert relative_error(out[k], R[k]) < 1e-6
        # the displacement itself, not only the positions, is reproduced
        assert relative_error(out[k] - V, R[k] - V) < 1e-6


def test_neutral_returns_the_source_on_an_identity(ict, face):
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n = ict.neutral[:N]
    solver = bc.DeformationTransfer(S, face[1], n, face[1])
    o = solver.transfer(n)
    assert o.shape == S.shape and o.dtype == np.float64
    assert relative_error(o, S) < 1e-9
    # a real expression moves the face, close to the linear model's exact answer
    e = ict.expression("jawOpen")[:N]
    o = solver.transfer(e)
    truth = S + (e - n)
    assert np.isfinite(o).all()
    assert relative_error(o - S, truth - S) < 0.2


def test_full_head_with_many_components(head, ict):
    """56 connected components: each one's translation is fixed on its own."""
    V, F = head
    solver = bc.DeformationTransfer(V, F, V, F)
    assert solver.component_count == 56
    r = ict.expression("jawOpen")
    assert relative_error(solver.transfer(r), r) < 1e-6
    assert relative_error(solver.transfer(V), V) < 1e-9


def test_transfer_many_equals_transfer_and_threads(ict, face):
    S = ict.identity({2: 2.0})[:N]
    n = ict.neutral[:N]
    solver = bc.DeformationTransfer(S, face[1], n, face[1])
    R = ict.expressions[20:26, :N]
    many = solver.transfer_many(R)
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        singles = list(pool.map(solver.transfer, R))
    for k in range(len(R)):
        assert relative_error(many[k], singles[k]) < 1e-12
    assert solver.transfer_many(np.zeros((0, N, 3))).shape == (0, N, 3)


def test_bad_input_raises_value_error(small_grid):
    V, F = small_grid
    with pytest.raises(ValueError, match="reference_F"):
        bc.DeformationTransfer(V, F, V, F[:-1])
    with pytest.raises(ValueError, match="triangle_correspondence"):
        bc.DeformationTransfer(V, F, V, F, triangle_correspondence=np.arange(len(F) - 1))
    with pytest.raises(ValueError, match="triangle_correspondence"):
        bc.DeformationTransfer(V, F, V, F, triangle_correspondence=np.full(len(F), len(F)))
    with pytest.raises(ValueError, match="triangle_correspondence"):
        bc.DeformationTransfer(V, F, V, F, triangle_correspondence=np.zeros(len(F)))
    with pytest.raises(ValueError, match="source_F"):
        bc.DeformationTransfer(V, np.array([[0, 0, 1]]), V, F)
    bad = V.copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="reference_neutral"):
        bc.DeformationTransfer(V, F, bad, F)
    solver = bc.DeformationTransfer(V, F, V, F)
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(bad)
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(V[:-2])
    with pytest.raises(ValueError, match="references"):
        solver.transfer_many(V)
