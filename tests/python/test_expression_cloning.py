"""ExpressionCloning (Noh & Neumann 2001) and its parts — RbfWarp, closest_points — on real
ICT-FaceKit faces and small meshes: exact self-transfer, the neutral, rigid/scale
equivariance, a different topology against the linear model's exact answer, the AABB
projection against brute force, exact landmark interpolation, and ValueError on bad input."""

import concurrent.futures

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import blendcore as bc
from conftest import FACE_POLYGONS, FACE_VERTICES, grid

# The 68 Multi-PIE landmarks of the ICT face (data/ict/landmarks.txt, ICT-FaceKit's README).
LANDMARKS = np.array(
    "1225 1888 1052 367 1719 1722 2199 1447 966 3661 4390 3927 3924 2608 3272 4088 3443 268 493 "
    "1914 2044 1401 3615 4240 4114 2734 2509 978 4527 4942 4857 1140 2075 1147 4269 3360 1507 1542 "
    "1537 1528 1518 1511 3742 3751 3756 3721 3725 3732 5708 5695 2081 0 4275 6200 6213 6346 6461 "
    "5518 5957 5841 5702 5711 5533 6216 6207 6470 5517 5966".split(), dtype=np.int64)


def relative_error(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def motion_error(o, truth, source) -> float:
    """Error of the transferred motion relative to the true motion's size."""
    return float(np.linalg.norm(o - truth) / np.linalg.norm(truth - source))


def other_diagonal(polygons):
    """The face region's quads split along the other diagonal (0-1-3, 1-2-3)."""
    quads = polygons[:, 3] >= 0
    return np.concatenate([polygons[quads][:, [0, 1, 3]], polygons[quads][:, [1, 2, 3]],
                           polygons[~quads][:, :3]])


def subdivide(F, n_vertices):
    """1-to-4 midpoint subdivision: (new faces, edges); a vertex field X maps to
    np.concatenate([X, (X[edges[:, 0]] + X[edges[:, 1]]) / 2]). Original vertices keep
    their indices."""
    m = len(F)
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid = n_vertices + inverse.ravel()
    e01, e12, e20 = mid[:m], mid[m:2 * m], mid[2 * m:]
    F4 = np.concatenate([np.c_[F[:, 0], e01, e20], np.c_[F[:, 1], e12, e01],
                         np.c_[F[:, 2], e20, e12], np.c_[e01, e12, e20]])
    return F4, unique


def lift(X, edges):
    return np.concatenate([X, 0.5 * (X[edges[:, 0]] + X[edges[:, 1]])])


@pytest.fixture(scope="module")
def face_expressions(ict):
    return ict.expressions[:, :FACE_VERTICES]


# ---- closest_points ---------------------------------------------------------------------

def brute_force_distances(V, F, P):
    """Distance from each point to each triangle, by projection onto the plane when it
    lands inside and the nearest of the three edges otherwise (not the Voronoi-region
    method the C++ uses)."""
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    out = np.empty(len(P))
    for q, p in enumerate(P):
        height = np.einsum("fx,fx->f", p - a, normal)
        foot = p - height[:, None] * normal
        inside = np.ones(len(F), bool)
        for u, v in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("fx,fx->f", np.cross(v - u, foot - u), normal) >= 0
        best = np.where(inside, np.abs(height), np.inf)
        for u, v in ((a, b), (b, c), (c, a)):
            t = np.clip(np.einsum("fx,fx->f", p - u, v - u) / np.einsum("fx,fx->f", v - u, v - u), 0, 1)
            best = np.minimum(best, np.linalg.norm(u + t[:, None] * (v - u) - p, axis=1))
        out[q] = best.min()
    return out


def test_closest_points_match_brute_force_on_the_face(face):
    V, F = face
    rng = np.random.default_rng(0)
    lo, hi = V.min(axis=0), V.max(axis=0)
    near = V[rng.integers(0, len(V), 150)] + rng.normal(0, 0.5, (150, 3))
    anywhere = lo + (hi - lo) * rng.uniform(-0.2, 1.2, (150, 3))
    P = np.concatenate([near, anywhere])
    faces, bary, points, distances = bc.closest_points(V, F, P)
    assert faces.shape == (300,) and bary.shape == (300, 3) and points.shape == (300, 3)
    np.testing.assert_allclose(distances, brute_force_distances(V, F, P), rtol=1e-9, atol=1e-9)
    assert bary.min() >= -1e-12
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("qc,qcx->qx", bary, V[F[faces]]), points, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(points - P, axis=1), distances, atol=1e-9)


def test_closest_points_of_the_vertices_are_the_vertices(small_grid):
    V, F = small_grid
    faces, bary, points, distances = bc.closest_points(V, F, V)
    assert distances.max() < 1e-12
    np.testing.assert_allclose(points, V, atol=1e-12)


# ---- RbfWarp ----------------------------------------------------------------------------

@pytest.mark.parametrize("kernel", ["multiquadric", "biharmonic"])
def test_rbf_warp_interpolates_the_landmarks_exactly(ict, kernel):
    centers = ict.neutral[LANDMARKS]
    targets = ict.identity({0: 2.0, 3: -1.0})[LANDMARKS] * 1.3
    warp = bc.RbfWarp(centers, targets, kernel=kernel)
    assert warp.kernel == kernel and warp.center_count == 68
    np.testing.assert_allclose(warp.apply(centers), targets, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kernel", ["multiquadric", "biharmonic"])
def test_rbf_warp_reproduces_an_affine_map(ict, kernel):
    centers = ict.neutral[LANDMARKS]
    A = np.array([[1.1, 0.2, 0.0], [-0.1, 0.9, 0.3], [0.05, 0.0, 1.2]])
    b = np.array([1.0, -2.0, 3.0])
    warp = bc.RbfWarp(centers, centers @ A.T + b, kernel=kernel)
    X = ict.neutral[:FACE_VERTICES:7]
    np.testing.assert_allclose(warp.apply(X), X @ A.T + b, atol=1e-9)
    np.testing.assert_allclose(warp.affine_matrix, A, atol=1e-10)
    np.testing.assert_allclose(warp.affine_offset, b, atol=1e-9)


def test_rbf_warp_rejects_bad_landmarks():
    P = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1.0]])
    with pytest.raises(ValueError, match="at least 4 landmarks"):
        bc.RbfWarp(P[:3], P[:3])
    with pytest.raises(ValueError, match="coplanar"):
        bc.RbfWarp(P[:3].tolist() + [[1, 1, 0]], P[:4])
    with pytest.raises(ValueError, match="targets must have one row per centre"):
        bc.RbfWarp(P, P[:4])
    with pytest.raises(ValueError, match="kernel must be"):
        bc.RbfWarp(P, P, kernel="gaussian")


# ---- ExpressionCloning ------------------------------------------------------------------

@pytest.mark.parametrize("kernel", ["multiquadric", "biharmonic"])
def test_self_transfer_reproduces_every_reference_blendshape(ict, face, face_expressions, kernel):
    """Source = reference neutral, same landmarks: the warp is the identity, every vertex
    projects onto itself and the motion is copied unchanged."""
    n, F = face
    cloning = bc.ExpressionCloning(n, F, n, F, LANDMARKS, LANDMARKS, kernel=kernel)
    np.testing.assert_allclose(cloning.warped_reference, n, rtol=0, atol=1e-9)
    assert cloning.projection_distances.max() < 1e-9
    out = cloning.transfer_many(face_expressions)
    assert out.shape == face_expressions.shape
    for k in range(len(face_expressions)):
        assert relative_error(out[k], face_expressions[k]) < 1e-9, ict.expression_names[k]


def test_neutral_returns_the_source_and_outputs_are_finite(ict, face, face_expressions):
    n, F = face
    source = ict.identity({0: 1.5, 4: -1.0})[:FACE_VERTICES]
    cloning = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS)
    np.testing.assert_array_equal(cloning.transfer(n), source)
    out = cloning.transfer_many(face_expressions)
    assert out.shape == (53, FACE_VERTICES, 3) and out.dtype == np.float64
    assert np.isfinite(out).all()
    assert cloning.vertex_count == FACE_VERTICES and cloning.landmark_count == 68
    # The landmarks themselves are warped onto the source's landmarks.
    np.testing.assert_allclose(cloning.warped_reference[LANDMARKS], source[LANDMARKS], atol=1e-9)


def test_identity_source_is_close_to_the_linear_model(ict, face, face_expressions):
    """On an ICT identity the exact answer is s + (r - n). Noh-Neumann's rotation and
    scaling of the motion vectors move it away from that answer (the linear model does not
    rotate displacements); measured 5.8% mean, 7.7% max (defaults)."""
    n, F = face
    source = ict.identity({0: 1.0})[:FACE_VERTICES]
    cloning = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS)
    out = cloning.transfer_many(face_expressions)
    errors = [motion_error(out[k], source + face_expressions[k] - n, source) for k in range(53)]
    assert np.mean(errors) < 0.08
    assert np.max(errors) < 0.12


def test_normal_compatible_projection_keeps_the_result_smooth(ict, face, face_expressions):
    """Without the normal filter, vertices of the lips and lids project onto the facing
    surface and the result gets rough: the gradient term of Eq. 8 grows (measured 0.21
    with the filter, 0.53 without, 0.18 for the exact answer) and so does the error."""
    n, F = face
    source = ict.identity({0: 1.0})[:FACE_VERTICES]
    refs = face_expressions
    filtered = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS)
    unfiltered = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS,
                                      projection_min_cosine=-1.0)
    assert filtered.projection_min_cosine == 0.0
    a, b = filtered.transfer_many(refs), unfiltered.transfer_many(refs)
    gradient = lambda o: np.mean([bc.transfer_error(o[k], refs[k], source, F)[2]  # noqa: E731
                                  for k in range(len(refs))])
    assert gradient(a) < 0.6 * gradient(b)
    truth = source + refs - n
    assert np.linalg.norm(a - truth) < np.linalg.norm(b - truth)


def test_rotated_and_rescaled_source_rotates_and_scales_the_result(ict, face, face_expressions):
    n, F = face
    source = ict.identity({0: 1.0, 2: 0.5})[:FACE_VERTICES]
    Q = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    c, t = 1.7, np.array([5.0, -2.0, 1.0])
    plain = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS)
    moved = bc.ExpressionCloning(c * source @ Q.T + t, F, n, F, LANDMARKS, LANDMARKS)
    refs = face_expressions[:8]
    np.testing.assert_allclose(moved.transfer_many(refs), c * plain.transfer_many(refs) @ Q.T + t,
                               rtol=0, atol=1e-9 * c * np.abs(source).max())
    np.testing.assert_allclose(moved.local_scales, c * plain.local_scales, rtol=1e-9)


def test_different_triangulation_of_the_same_vertices(ict, face, face_expressions):
    n, F = face
    F2 = other_diagonal(ict.polygons[:FACE_POLYGONS])
    cloning = bc.ExpressionCloning(n, F2, n, F, LANDMARKS, LANDMARKS)
    out = cloning.transfer_many(face_expressions)
    errors = [motion_error(out[k], face_expressions[k], n) for k in range(53)]
    assert np.max(errors) < 0.05, max(errors)


def test_subdivided_source_with_other_topology_follows_the_linear_model(ict, face, face_expressions):
    """Source: the face re-split along the other diagonal and subdivided 1-to-4 (37,280
    vertices against the reference's 9,409). The model is linear, so the exact motion at an
    edge midpoint is the mean of its end points'. Measured: 1.2% mean, 2.1% max."""
    n, F = face
    F4, edges = subdivide(other_diagonal(ict.polygons[:FACE_POLYGONS]), FACE_VERTICES)
    source = lift(n, edges)
    cloning = bc.ExpressionCloning(source, F4, n, F, LANDMARKS, LANDMARKS)
    assert cloning.vertex_count == len(source) != cloning.reference_vertex_count
    out = cloning.transfer_many(face_expressions)
    assert out.shape == (53, len(source), 3) and np.isfinite(out).all()
    np.testing.assert_array_equal(cloning.transfer(n), source)
    errors = [motion_error(out[k], lift(face_expressions[k], edges), source) for k in range(53)]
    assert np.mean(errors) < 0.025 and np.max(errors) < 0.05, (np.mean(errors), np.max(errors))


def test_subdivided_identity_agrees_with_the_same_topology_result(ict, face, face_expressions):
    n, F = face
    identity = ict.identity({0: 1.0})[:FACE_VERTICES]
    F4, edges = subdivide(other_diagonal(ict.polygons[:FACE_POLYGONS]), FACE_VERTICES)
    fine = bc.ExpressionCloning(lift(identity, edges), F4, n, F, LANDMARKS, LANDMARKS)
    same = bc.ExpressionCloning(identity, F, n, F, LANDMARKS, LANDMARKS)
    refs = face_expressions[:10]
    a = fine.transfer_many(refs)[:, :FACE_VERTICES]
    b = same.transfer_many(refs)
    for k in range(len(refs)):
        assert motion_error(a[k], b[k], identity) < 0.15


def test_transfer_many_equals_transfer_and_threads_share_one_object(ict, face, face_expressions):
    n, F = face
    source = ict.identity({1: 1.0})[:FACE_VERTICES]
    cloning = bc.ExpressionCloning(source, F, n, F, LANDMARKS, LANDMARKS, kernel="biharmonic")
    many = cloning.transfer_many(face_expressions[:6])
    for k in range(6):
        np.testing.assert_array_equal(many[k], cloning.transfer(face_expressions[k]))
    with concurrent.futures.ThreadPoolExecutor(4) as pool:
        results = list(pool.map(cloning.transfer, face_expressions[:6]))
    for k in range(6):
        np.testing.assert_array_equal(results[k], many[k])
    assert cloning.transfer_many(np.empty((0, FACE_VERTICES, 3))).shape == (0, FACE_VERTICES, 3)


def test_works_on_a_small_grid_with_float32_and_lists(small_grid):
    V, F = small_grid
    landmarks = [0, 7, 3, 24, 52, 55, 48, 27]
    cloning = bc.ExpressionCloning(V.astype(np.float32), F.tolist(), V, F, landmarks, landmarks)
    r = V + 0.01 * np.sin(V)
    np.testing.assert_allclose(cloning.transfer(r), r, atol=1e-6)  # float32 source
    assert "ExpressionCloning(vertex_count=56" in repr(cloning)


def test_bad_input_raises_value_error_naming_the_argument(ict, face):
    n, F = face
    L = LANDMARKS
    make = lambda **kw: bc.ExpressionCloning(**{  # noqa: E731
        "source_V": n, "source_F": F, "reference_neutral": n, "reference_F": F,
        "source_landmarks": L, "reference_landmarks": L, **kw})
    with pytest.raises(ValueError, match="source_landmarks and reference_landmarks must have the same length"):
        make(reference_landmarks=L[:-1])
    with pytest.raises(ValueError, match="at least 4 landmarks"):
        make(source_landmarks=L[:3], reference_landmarks=L[:3])
    bad = L.copy(); bad[5] = FACE_VERTICES
    with pytest.raises(ValueError, match=r"source_landmarks\[5\] = 9409 is out of range"):
        make(source_landmarks=bad)
    bad = L.copy(); bad[7] = bad[2]
    with pytest.raises(ValueError, match="reference_landmarks has vertex"):
        make(reference_landmarks=bad)
    with pytest.raises(ValueError, match="source_landmarks must be a 1-D array of integer indices, got dtype"):
        make(source_landmarks=L.astype(float))
    with pytest.raises(ValueError, match="reference_landmarks must be a 1-D array"):
        make(reference_landmarks=L.reshape(-1, 2))
    nan = n.copy(); nan[3, 1] = np.nan
    with pytest.raises(ValueError, match="source_V has a non-finite coordinate"):
        make(source_V=nan)
    with pytest.raises(ValueError, match="reference_neutral must have shape"):
        make(reference_neutral=n[:, :2])
    with pytest.raises(ValueError, match="reference_F has vertex index"):
        make(reference_F=F + 5)
    with pytest.raises(ValueError, match="kernel must be"):
        make(kernel="gauss")
    with pytest.raises(ValueError, match="adjustment_rings must be in"):
        make(adjustment_rings=-1)
    with pytest.raises(ValueError, match=r"projection_min_cosine must be in \[-1, 1\]"):
        make(projection_min_cosine=1.5)
    cloning = make()
    with pytest.raises(ValueError, match="reference_V must stack"):
        cloning.transfer(n[:100])
    with pytest.raises(ValueError, match="reference_V has a non-finite coordinate"):
        cloning.transfer(nan)
    with pytest.raises(ValueError, match=r"references must have shape \(k, n, 3\)"):
        cloning.transfer_many(n)
