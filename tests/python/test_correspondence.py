"""bc.Correspondence (the result type, its .npz files) and bc.fit_correspondence (the automatic
fit of a reference face onto a source of any topology, pose and units)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import blendcore as bc

from conftest import grid


def _hand_built(seed: int = 0):
    """A correspondence onto a wavy grid: 40 source points inside random grid triangles."""
    V, F = grid(5, 6)
    rng = np.random.default_rng(seed)
    n = 40
    t = rng.integers(0, len(F), n)
    w = rng.random((n, 3)) + 0.05
    w /= w.sum(axis=1, keepdims=True)
    covered = rng.random(n) < 0.8
    R = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    s, tr = 3.0, np.array([1.0, 2.0, -1.0])
    fitted = s * V @ R.T + tr
    return V, F, t, w, covered, s, R, tr, fitted


def test_correspondence_from_arrays_keeps_them_and_samples():
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    c = bc.Correspondence(t, w, covered, s, R, tr, fitted, F)
    assert c.source_vertex_count == 40 and c.reference_vertex_count == len(V)
    assert c.reference_triangles.dtype == np.int64 and np.array_equal(c.reference_triangles, t)
    assert c.covered.dtype == np.bool_ and np.array_equal(c.covered, covered)
    np.testing.assert_array_equal(c.barycentric, w)
    assert c.scale == s
    np.testing.assert_array_equal(c.rotation, R)
    np.testing.assert_array_equal(c.translation, tr)
    np.testing.assert_array_equal(c.fitted_reference, fitted)
    np.testing.assert_array_equal(c.reference_faces, F)
    assert c.report == {}
    # sample: the barycentric combination, computed independently with numpy
    expected = np.einsum("ik,ikj->ij", w, V[F[t]])
    np.testing.assert_allclose(c.sample(V), expected, rtol=0, atol=1e-14)
    stack = np.stack([V, 2 * V, V + 1.0])
    many = c.sample(stack)
    assert many.shape == (3, 40, 3)
    for k in range(3):
        np.testing.assert_allclose(many[k], np.einsum("ik,ikj->ij", w, stack[k][F[t]]), atol=1e-14)
    with pytest.raises(ValueError, match="reference_data must have shape"):
        c.sample(V[:-1])
    with pytest.raises(ValueError, match="X"):
        c.sample("not an array")


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: a.update(reference_triangles=np.full(40, 10_000)), "reference_triangles\\[0\\]"),
        (lambda a: a.update(reference_triangles=np.zeros((40, 2), int)), "reference_triangles must be a 1-D"),
        (lambda a: a.update(barycentric=a["barycentric"] * 2), "barycentric row 0"),
        (lambda a: a.update(barycentric=a["barycentric"][:, :2]), "barycentric must have shape"),
        (lambda a: a.update(covered=a["covered"][:-1]), "covered must have 40 entries"),
        (lambda a: a.update(covered=np.full(40, 3)), "covered\\[0\\] must be 0 or 1"),
        (lambda a: a.update(scale=0.0), "scale must be finite and > 0"),
        (lambda a: a.update(scale=float("nan")), "scale must be finite and > 0"),
        (lambda a: a.update(rotation=-np.eye(3)), "proper rotation"),
        (lambda a: a.update(rotation=np.eye(3) * 1.1), "orthonormal"),
        (lambda a: a.update(rotation=np.eye(2)), "rotation must have shape \\(3, 3\\)"),
        (lambda a: a.update(translation=np.zeros(2)), "translation must be a real array of shape"),
        (lambda a: a.update(fitted_reference=a["fitted_reference"][:, :2]), "fitted_reference must have shape"),
        (lambda a: a.update(reference_faces=a["reference_faces"] + 1000), "reference_F"),
    ],
)
def test_correspondence_rejects_bad_arrays(change, message):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    args = dict(reference_triangles=t, barycentric=w, covered=covered, scale=s, rotation=R,
                translation=tr, fitted_reference=fitted, reference_faces=F)
    change(args)
    with pytest.raises(ValueError, match=message):
        bc.Correspondence(**args)


def test_save_load_round_trip(tmp_path):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    c = bc.Correspondence(t, w, covered, s, R, tr, fitted, F, report={"residual_median": 0.25})
    path = tmp_path / "corr.npz"
    c.save(path)
    d = bc.load_correspondence(path)
    assert isinstance(d, bc.Correspondence)
    for name in ["reference_triangles", "barycentric", "covered", "rotation", "translation",
                 "fitted_reference", "reference_faces"]:
        np.testing.assert_array_equal(getattr(d, name), getattr(c, name), err_msg=name)
    assert d.scale == c.scale and d.report == {"residual_median": 0.25}
    np.testing.assert_array_equal(d.sample(V), c.sample(V))
    assert [p.name for p in tmp_path.iterdir()] == ["corr.npz"]  # no temporary left behind
    with pytest.raises(ValueError, match="saved as .npz"):
        c.save(tmp_path / "corr.txt")


def _rewrite(path: Path, out: Path, **changes):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(out, **arrays)


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(barycentric=None), "field 'barycentric' is missing"),
        (dict(covered=np.zeros(40, np.float64)), "field 'covered' has dtype float64"),
        (dict(reference_triangles=np.full(40, -1)), "reference_triangles\\[0\\] = -1 is out of range"),
        (dict(scale=np.float64(-2.0)), "scale must be finite and > 0"),
        (dict(format=np.array("something else")), "field 'format'"),
        (dict(report=np.array("{not json")), "field 'report' is not valid JSON"),
        (dict(rotation=np.eye(3)[::-1].copy()), "proper rotation"),
    ],
)
def test_load_rejects_bad_files(tmp_path, changes, message):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    good = tmp_path / "good.npz"
    bc.Correspondence(t, w, covered, s, R, tr, fitted, F).save(good)
    bad = tmp_path / "bad.npz"
    _rewrite(good, bad, **changes)
    with pytest.raises(ValueError, match=message) as info:
        bc.load_correspondence(bad)
    assert "bad.npz" in str(info.value)


def test_load_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        bc.load_correspondence(tmp_path / "nothing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match="junk.npz: not a correspondence"):
        bc.load_correspondence(junk)
