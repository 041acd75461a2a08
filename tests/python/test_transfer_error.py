"""The metric of Eq. 8 against an independent numpy implementation of its documented
normalization."""

import igl
import numpy as np
import pytest

import blendcore as bc
from test_cdf_table import reference_cdf_transfer


def numpy_transfer_error(o, r, s, F, lam, weighting):
    n = len(o)
    sorted_o = np.sort(o, axis=0)
    # reference quantiles at the output's levels (k + 0.5)/n
    levels = (np.arange(n) + 0.5) / n
    quantiles = np.column_stack([
        np.interp(np.clip(levels * len(r) - 0.5, 0, len(r) - 1), np.arange(len(r)), np.sort(r[:, a]))
        for a in range(3)])
    e_distribution = np.sum((sorted_o - quantiles) ** 2) / n
    G = igl.grad(s, F)
    W = np.ones(len(F)) if weighting == "uniform" else 0.5 * igl.doublearea(s, F).ravel()
    D = G @ (o - s)  # (3m, 3)
    e_gradient = np.sum(np.tile(W, 3)[:, None] * D**2) / n
    return e_distribution + lam * e_gradient, e_distribution, e_gradient


@pytest.mark.parametrize("weighting", ["uniform", "area"])
@pytest.mark.parametrize("lam", [0.5, 1.0])
def test_matches_numpy(ict, face, weighting, lam):
    s, F = ict.identity({0: 3.0})[:9409], face[1]
    r = ict.expression("jawOpen")[:9409]
    o = bc.StructureAwareTransfer(s, F).transfer(r, ict.neutral[:9409])
    e = bc.transfer_error(o, r, s, F, lam=lam, weighting=weighting)
    expected = numpy_transfer_error(o, r, s, F, lam, weighting)
    np.testing.assert_allclose(tuple(e), expected, rtol=1e-10)
    total, distribution, gradient = e
    assert (e.total, e.distribution, e.gradient) == (total, distribution, gradient)
    assert e[0] == total and len(e) == 3


def test_reference_with_other_vertex_count(ict, face):
    s, F = face
    r = ict.expression("mouthSmile_L")  # the whole head: 26,719 reference points
    o = bc.StructureAwareTransfer(s, F).transfer(r)
    np.testing.assert_allclose(tuple(bc.transfer_error(o, r, s, F)),
                               numpy_transfer_error(o, r, s, F, 1.0, "uniform"), rtol=1e-10)
    assert bc.distribution_error(o, r) == pytest.approx(numpy_transfer_error(o, r, s, F, 1.0, "uniform")[1])


def test_zero_for_perfect_transfer_and_positive_otherwise(face):
    s, F = face
    e = bc.transfer_error(s, s, s, F)
    assert tuple(e) == (0.0, 0.0, 0.0)
    shifted = s + np.array([1.0, 0.0, 0.0])  # a translation keeps every gradient
    e = bc.transfer_error(shifted, s, s, F)
    assert e.gradient < 1e-20 and e.distribution == pytest.approx(1.0)


def test_the_solver_minimizes_its_own_objective(ict, face):
    # o solves min ||o − f||² + λ||D(o − s)||²; perturbing o must not lower that objective.
    s, F = ict.identity({1: 2.0})[:9409], face[1]
    r = ict.expression("eyeBlink_L")[:9409]
    o = bc.StructureAwareTransfer(s, F).transfer(r)
    f = reference_cdf_transfer(s, r)
    G = bc.gradient_operator(s, F)

    def objective(x):
        return np.sum((x - f) ** 2) + np.sum((G @ (x - s)) ** 2)

    rng = np.random.default_rng(2)
    best = objective(o)
    for _ in range(5):
        assert objective(o + 1e-3 * rng.normal(size=o.shape)) > best
