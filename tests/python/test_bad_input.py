"""Every bad input the core issue lists raises ValueError with a message naming the
argument and the problem."""

import numpy as np
import pytest

import blendcore as bc
from conftest import grid

V, F = grid(3, 3)
NAN_V = V.copy()
NAN_V[4, 1] = np.nan
INF_V = V.copy()
INF_V[2, 2] = -np.inf
OUT_OF_RANGE_F = F.copy()
OUT_OF_RANGE_F[5, 2] = len(V)
NEGATIVE_F = F.copy()
NEGATIVE_F[1, 0] = -1
DEGENERATE_V = V.copy()
DEGENERATE_V[F[0, 2]] = 0.5 * (DEGENERATE_V[F[0, 0]] + DEGENERATE_V[F[0, 1]])  # collinear
REPEATED_F = F.copy()
REPEATED_F[3] = [2, 2, 5]

MESH_CASES = [
    (V[:, :2], F, r"V must have shape \(n, 3\).*got \(16, 2\)"),
    (V.ravel(), F, r"V must have shape \(n, 3\), got \(48,\)"),
    (np.empty((0, 3)), F, r"V must have shape \(n, 3\) with n >= 1, got \(0, 3\)"),
    (NAN_V, F, r"V has a non-finite coordinate \(nan\) at vertex 4"),
    (INF_V, F, r"V has a non-finite coordinate \(-inf\) at vertex 2"),
    (V, F[:, :2], r"F must have shape \(m, 3\).*got \(18, 2\)"),
    (V, np.empty((0, 3), dtype=int), r"F must have shape \(m, 3\) with m >= 1"),
    (V, OUT_OF_RANGE_F, r"F has vertex index 16 at face 5, which is out of range \[0, 16\)"),
    (V, NEGATIVE_F, r"F has vertex index -1 at face 1"),
    (V, F.astype(np.float64), r"F must hold integer vertex indices, got dtype float64"),
    (V, np.array([[0, 1, 2**40]]), r"F has vertex index 1099511627776"),
    (DEGENERATE_V, F, r"F has 1 degenerate \(zero-area\) triangle\(s\), the first at face 0"),
    (V, REPEATED_F, r"F has 1 degenerate .* at face 3 \[2, 2, 5\]"),
    (V.astype(complex), F, r"V must hold real numbers"),
    ("not an array", F, r"V must hold real numbers"),
]


@pytest.mark.parametrize("bad_V, bad_F, message", MESH_CASES)
@pytest.mark.parametrize("function", ["gradient_operator", "gradient_energy", "face_areas",
                                      "StructureAwareTransfer"])
def test_bad_meshes(function, bad_V, bad_F, message):
    with pytest.raises(ValueError, match=message):
        getattr(bc, function)(bad_V, bad_F)


@pytest.mark.parametrize("lam", [0.0, -1.0, np.nan, np.inf])
def test_bad_lambda(lam):
    with pytest.raises(ValueError, match=r"lam must be finite and > 0"):
        bc.StructureAwareTransfer(V, F, lam=lam)
    with pytest.raises(ValueError, match=r"lam must be finite and > 0"):
        bc.transfer_error(V, V, V, F, lam=lam)


@pytest.mark.parametrize("call", [
    lambda: bc.StructureAwareTransfer(V, F, weighting="cotan"),
    lambda: bc.gradient_energy(V, F, weighting="Area"),
    lambda: bc.transfer_error(V, V, V, F, weighting=""),
])
def test_unknown_weighting(call):
    with pytest.raises(ValueError, match=r"weighting must be \"uniform\" or \"area\""):
        call()


@pytest.fixture(scope="module")
def solver():
    return bc.StructureAwareTransfer(V, F)


@pytest.mark.parametrize("reference, neutral, message", [
    (V[:, :2], None, r"reference_V must have shape \(n, 3\)"),
    (NAN_V, None, r"reference_V has a non-finite coordinate"),
    (np.empty((0, 3)), None, r"reference_V must have shape \(n, 3\) with n >= 1"),
    (V, V[:10], r"reference_neutral must have the reference's vertex count 16, got 10"),
    (V, INF_V, r"reference_neutral has a non-finite coordinate"),
    (V, V[:, :1], r"reference_neutral must have shape \(n, 3\)"),
])
def test_bad_reference(solver, reference, neutral, message):
    with pytest.raises(ValueError, match=message):
        solver.transfer(reference, reference_neutral=neutral)


@pytest.mark.parametrize("references, neutral, message", [
    (V, None, r"references must have shape \(k, n, 3\), got \(16, 3\)"),
    (np.stack([V, NAN_V]), None, r"references\[1\] has a non-finite coordinate \(nan\) at vertex 4"),
    (np.stack([V, V])[:, :, :2], None, r"references must have shape \(k, n, 3\)"),
    (np.stack([V, V]), V[:3], r"reference_neutral must have the reference's vertex count"),
])
def test_bad_reference_batches(solver, references, neutral, message):
    with pytest.raises(ValueError, match=message):
        solver.transfer_many(references, reference_neutral=neutral)


def test_bad_intermediate_and_metric_inputs(solver):
    with pytest.raises(ValueError, match=r"f must have the source's shape \(16, 3\)"):
        solver.maintain_gradients(V[:5])
    with pytest.raises(ValueError, match=r"output_V must have the source's shape"):
        bc.transfer_error(V[:5], V, V, F)
    with pytest.raises(ValueError, match=r"output_V has a non-finite coordinate"):
        bc.transfer_error(NAN_V, V, V, F)
    with pytest.raises(ValueError, match=r"source_V has a non-finite coordinate"):
        bc.transfer_error(V, V, NAN_V, F)
    with pytest.raises(ValueError, match=r"source_V must have shape"):
        bc.cdf_transfer(V[:, :2], V)
    with pytest.raises(ValueError, match=r"reference_V has a non-finite"):
        bc.cdf_transfer(V, NAN_V)


def test_no_nan_ever_comes_back(solver):
    o = solver.transfer(V * 1e6)
    assert np.isfinite(o).all()


@pytest.mark.parametrize("method", ["fast", "reference"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_non_finite_reference_named_on_every_path(solver, method, bad, dtype):
    # The fast path finds inf and NaN while building its sort keys, not in a pass of its own:
    # the message must still name the blendshape, vertex and axis, for float32-exact
    # coordinates (sorted as 32-bit keys) and others alike.
    shape = (V + 0.1 * np.sin(7.0 * V)).astype(dtype).astype(np.float64)
    broken = shape.copy()
    broken[11, 2] = bad
    where = rf"has a non-finite coordinate \({'nan' if np.isnan(bad) else ('-inf' if bad < 0 else 'inf')}\) at vertex 11, axis 2"
    with pytest.raises(ValueError, match="reference_V " + where):
        solver.transfer(broken, method=method)
    with pytest.raises(ValueError, match=r"references\[2\] " + where):
        solver.transfer_many(np.stack([shape, shape, broken]), method=method)
    with pytest.raises(ValueError, match=r"references\[2\] " + where):
        solver.transfer_many(np.stack([shape, shape, broken]), reference_neutral=shape,
                             method=method)
