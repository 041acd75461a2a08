"""ExampleBasedCloning (Pyun et al. 2003) on ICT-FaceKit faces: key shapes reproduce exactly,
the neutral returns the source, key weights match numpy's least squares, a different source
topology works, and bad input raises ValueError naming the argument."""

import concurrent.futures

import numpy as np
import pytest

import blendcore as bc
from conftest import FACE_POLYGONS, FACE_VERTICES
from test_expression_cloning import lift, other_diagonal, subdivide

KEYS = ["jawOpen", "mouthSmile_L", "mouthSmile_R", "eyeBlink_L", "eyeBlink_R", "browInnerUp_L",
        "mouthPucker", "cheekPuff_L"]


def relative_error(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


@pytest.fixture(scope="module")
def rig(ict):
    """Reference: the ICT neutral face and 8 key expressions; source: an identity with its
    own keys — the linear model's exact versions, scaled by 1.2 so that they are not simply
    the reference's displacements."""
    n = ict.neutral[:FACE_VERTICES]
    reference_keys = np.stack([ict.expression(k)[:FACE_VERTICES] for k in KEYS])
    source = ict.identity({0: 1.5, 3: -1.0})[:FACE_VERTICES]
    source_keys = source + 1.2 * (reference_keys - n)
    return n, reference_keys, source, source_keys


def test_reproducing_a_reference_key_returns_the_source_key(rig, face):
    n, reference_keys, source, source_keys = rig
    cloning = bc.ExampleBasedCloning(source, face[1], source_keys, n, reference_keys)
    assert cloning.key_count == len(KEYS) and cloning.vertex_count == FACE_VERTICES
    for j in range(len(KEYS)):
        out = cloning.transfer(reference_keys[j])
        assert relative_error(out, source_keys[j]) < 1e-10, KEYS[j]
        np.testing.assert_allclose(cloning.weights(reference_keys[j]), np.eye(len(KEYS))[j],
                                   atol=1e-10)
    np.testing.assert_allclose(cloning.transfer_many(reference_keys), source_keys, rtol=0,
                               atol=1e-10 * np.abs(source).max())


def test_neutral_returns_the_source(rig, face):
    n, reference_keys, source, source_keys = rig
    cloning = bc.ExampleBasedCloning(source, face[1], source_keys, n, reference_keys)
    np.testing.assert_array_equal(cloning.transfer(n), source)


def test_weights_are_the_least_squares_coordinates(ict, rig, face):
    n, reference_keys, source, source_keys = rig
    cloning = bc.ExampleBasedCloning(source, face[1], source_keys, n, reference_keys)
    D = (reference_keys - n).reshape(len(KEYS), -1).T
    S = (source_keys - source).reshape(len(KEYS), -1).T
    for name in ["mouthFrown_L", "jawOpen", "eyeSquint_R"]:
        r = ict.expression(name)[:FACE_VERTICES]
        alpha = np.linalg.lstsq(D, (r - n).ravel(), rcond=None)[0]
        np.testing.assert_allclose(cloning.weights(r), alpha, atol=1e-9)
        out = cloning.transfer(r)
        assert out.shape == source.shape and np.isfinite(out).all()
        np.testing.assert_allclose(out, source + (S @ alpha).reshape(-1, 3), atol=1e-9)


def test_combination_of_keys_gives_the_same_combination_of_source_keys(rig, face):
    n, reference_keys, source, source_keys = rig
    cloning = bc.ExampleBasedCloning(source, face[1], source_keys, n, reference_keys)
    w = np.linspace(0.1, 0.8, len(KEYS))
    r = n + np.tensordot(w, reference_keys - n, axes=1)
    expected = source + np.tensordot(w, source_keys - source, axes=1)
    assert relative_error(cloning.transfer(r), expected) < 1e-10


def test_source_with_a_different_topology(ict, rig):
    n, reference_keys, source, source_keys = rig
    F4, edges = subdivide(other_diagonal(ict.polygons[:FACE_POLYGONS]), FACE_VERTICES)
    fine_source = lift(source, edges)
    fine_keys = np.stack([lift(k, edges) for k in source_keys])
    cloning = bc.ExampleBasedCloning(fine_source, F4, fine_keys, n, reference_keys)
    assert cloning.vertex_count == len(fine_source) != cloning.reference_vertex_count
    out = cloning.transfer_many(reference_keys[:3])
    assert out.shape == (3, len(fine_source), 3)
    for j in range(3):
        assert relative_error(out[j], fine_keys[j]) < 1e-10


def test_threads_share_one_object(ict, rig, face):
    n, reference_keys, source, source_keys = rig
    cloning = bc.ExampleBasedCloning(source, face[1], source_keys, n, reference_keys)
    refs = ict.expressions[:8, :FACE_VERTICES]
    many = cloning.transfer_many(refs)
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        results = list(pool.map(cloning.transfer, refs))
    for k in range(len(refs)):
        np.testing.assert_allclose(results[k], many[k], rtol=0, atol=1e-12)
    assert cloning.transfer_many(np.empty((0, FACE_VERTICES, 3))).shape == (0, FACE_VERTICES, 3)


def test_bad_input_raises_value_error_naming_the_argument(rig, face):
    n, reference_keys, source, source_keys = rig
    F = face[1]
    with pytest.raises(ValueError, match="source_keys and reference_keys must hold the same number"):
        bc.ExampleBasedCloning(source, F, source_keys[:3], n, reference_keys)
    with pytest.raises(ValueError, match="source_keys must stack"):
        bc.ExampleBasedCloning(source, F, source_keys[:, :100], n, reference_keys)
    with pytest.raises(ValueError, match="reference_keys must stack"):
        bc.ExampleBasedCloning(source, F, source_keys, n, reference_keys[:, :-1])
    with pytest.raises(ValueError, match=r"source_keys must have shape \(k, n, 3\)"):
        bc.ExampleBasedCloning(source, F, source_keys[0], n, reference_keys)
    dependent = reference_keys.copy()
    dependent[4] = dependent[1]
    with pytest.raises(ValueError, match="linearly dependent"):
        bc.ExampleBasedCloning(source, F, source_keys, n, dependent)
    nan = source_keys.copy()
    nan[2, 10, 0] = np.nan
    with pytest.raises(ValueError, match="source_keys has a non-finite coordinate"):
        bc.ExampleBasedCloning(source, F, nan, n, reference_keys)
    with pytest.raises(ValueError, match="at least one key shape"):
        bc.ExampleBasedCloning(source, F, source_keys[:0], n, reference_keys[:0])
    with pytest.raises(ValueError, match="source_F has vertex index"):
        bc.ExampleBasedCloning(source, F + 1, source_keys, n, reference_keys)
    cloning = bc.ExampleBasedCloning(source, F, source_keys, n, reference_keys)
    with pytest.raises(ValueError, match="reference_V must stack 1 shapes"):
        cloning.transfer(n[:50])
    bad = n.copy()
    bad[0, 0] = np.inf
    with pytest.raises(ValueError, match="reference_V has a non-finite coordinate"):
        cloning.transfer(bad)
