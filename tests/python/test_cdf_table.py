"""CDF lookup tables and the distribution transfer of Eq. 4, against an independent numpy
implementation of the documented conventions and hand-derivable cases."""

import numpy as np
import pytest
from scipy.stats import rankdata

import blendcore as bc


def reference_cdf_transfer(source, reference):
    """Mid-rank levels (r + 0.5)/n, linear quantiles at position u·n_r − 0.5 (numpy/scipy)."""
    out = np.empty_like(source)
    n, n_r = len(source), len(reference)
    for axis in range(3):
        levels = (rankdata(source[:, axis], method="average") - 0.5) / n
        sorted_reference = np.sort(reference[:, axis])
        position = np.clip(levels * n_r - 0.5, 0, n_r - 1)
        out[:, axis] = np.interp(position, np.arange(n_r), sorted_reference)
    return out


def test_equal_counts_give_exact_rank_mapping():
    rng = np.random.default_rng(0)
    source = rng.normal(size=(500, 3))
    reference = rng.uniform(-3, 7, size=(500, 3))
    f = bc.cdf_transfer(source, reference)
    for axis in range(3):
        order = np.argsort(source[:, axis])
        np.testing.assert_array_equal(f[order, axis], np.sort(reference[:, axis]))


def test_hand_computed_example():
    source = np.array([[3.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    reference = np.array([[10.0, 0, 0], [30.0, 0, 0]])
    # levels 5/6, 1/6, 3/6 -> positions 1.1667, -0.1667, 0.5 -> 30, 10, 20
    f = bc.cdf_transfer(source, reference)
    np.testing.assert_allclose(f[:, 0], [30.0, 10.0, 20.0])
    np.testing.assert_array_equal(f[:, 1:], 0.0)


def test_ties_map_to_equal_values():
    source = np.array([[0.0, 1, 1], [1.0, 1, 2], [1.0, 1, 3], [2.0, 1, 4]])
    reference = np.array([[0.0, 0, 0], [1.0, 1, 1], [2.0, 2, 2], [3.0, 3, 3]])
    f = bc.cdf_transfer(source, reference)
    # x: ranks 0, (1,2), 3 -> positions 0, 1.5, 1.5, 3
    np.testing.assert_allclose(f[:, 0], [0.0, 1.5, 1.5, 3.0])
    # y all tied: mean rank 1.5 -> the reference's median
    np.testing.assert_allclose(f[:, 1], 1.5)


def test_matches_independent_implementation_on_real_data(ict):
    source = ict.identity({0: 2.0, 5: -1.0})[:9409]
    for reference in [ict.expression("jawOpen"), ict.expression("eyeBlink_L")[:9409],
                      ict.neutral[:3000]]:
        np.testing.assert_allclose(bc.cdf_transfer(source, reference),
                                   reference_cdf_transfer(source, reference), rtol=0, atol=1e-12)


def test_different_counts_are_monotone_and_within_range(ict):
    source = ict.neutral[:9409]
    reference = ict.expression("mouthSmile_L")  # 26,719 points onto 9,409
    f = bc.cdf_transfer(source, reference)
    for axis in range(3):
        order = np.argsort(source[:, axis], kind="stable")
        assert np.all(np.diff(f[order, axis]) >= 0)
        assert f[:, axis].min() >= reference[:, axis].min()
        assert f[:, axis].max() <= reference[:, axis].max()


def test_self_transfer_is_identity(face, head):
    for V, _ in (face, head):
        np.testing.assert_array_equal(bc.cdf_transfer(V, V), V)


def test_table_accessors():
    rng = np.random.default_rng(3)
    V = rng.normal(size=(101, 3))
    table = bc.CdfTable(V)
    assert len(table) == table.size == 101
    np.testing.assert_array_equal(table.sorted, np.sort(V, axis=0))
    np.testing.assert_allclose(table.levels, (rankdata(V, axis=0) - 0.5) / 101)
    for axis in range(3):
        assert table.quantile(axis, 0.0) == V[:, axis].min()
        assert table.quantile(axis, 1.0) == V[:, axis].max()
        assert table.quantile(axis, 0.5) == np.median(V[:, axis])
        for i in range(0, 101, 10):
            assert table.cdf(axis, V[i, axis]) == pytest.approx(table.levels[i, axis])
        assert table.cdf(axis, V[:, axis].min() - 1) == 0.0
        assert table.cdf(axis, V[:, axis].max() + 1) == 1.0
