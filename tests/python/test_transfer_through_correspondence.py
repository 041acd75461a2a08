"""DeltaTransfer, DeformationTransfer and ContactAwareTransfer through a Correspondence (any
topology, pose and units), tested with correspondences that are known exactly, so that the
methods are checked independently of the automatic fit.

Sources: an ICT identity of the face region, midpoint-subdivided (every triangle into four, a
new vertex on every edge: another topology, 4x the triangles), optionally rotated by 30 degrees
and in millimetres. Each source vertex's true point on the reference is known: an original
vertex is its reference vertex, an edge midpoint is (0.5, 0.5) on a triangle holding that edge.
The linear ICT model gives the exact answer at those points: truth = source + sample(r - n).
"""

import numpy as np
import pytest

import blendcore as bc
from conftest import FACE_VERTICES


def rotation(degrees, axis=(0.3, 1.0, 0.2)):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.radians(degrees)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def subdivide(V, F):
    """Midpoint subdivision. Returns (V2, F2, tri, bary): every new vertex's triangle in F and
    barycentric coordinates there (exact: original vertices and edge midpoints)."""
    n = len(V)
    edges = {}
    tri = list(np.zeros(n, dtype=np.int64))
    bary = [None] * n
    # original vertices: any triangle holding them, weight 1 at their corner
    for t, f in enumerate(F):
        for k in range(3):
            if bary[f[k]] is None:
                tri[f[k]] = t
                w = np.zeros(3)
                w[k] = 1.0
                bary[f[k]] = w
    new_V = [V]
    F2 = []
    count = n
    extra_tri, extra_bary = [], []
    for t, (a, b, c) in enumerate(F):
        mids = []
        for k, (u, v) in enumerate(((a, b), (b, c), (c, a))):
            key = (min(u, v), max(u, v))
            if key not in edges:
                edges[key] = count
                count += 1
                new_V.append(((V[u] + V[v]) / 2)[None])
                w = np.zeros(3)
                w[k] = w[(k + 1) % 3] = 0.5
                extra_tri.append(t)
                extra_bary.append(w)
            mids.append(edges[key])
        ab, bc_, ca = mids
        F2 += [[a, ab, ca], [ab, b, bc_], [ca, bc_, c], [ab, bc_, ca]]
    V2 = np.vstack(new_V)
    return V2, np.array(F2, dtype=np.int64), np.array(tri + extra_tri), np.vstack(bary + extra_bary)


@pytest.fixture(scope="module")
def rig(ict):
    n = ict.neutral[:FACE_VERTICES]
    names = ["jawOpen", "eyeBlink_L", "eyeBlink_R", "mouthClose", "mouthSmile_L"]
    shapes = np.stack([ict.expression(name)[:FACE_VERTICES] for name in names])
    identity = ict.identity({0: 2.0, 1: -1.5, 3: 1.0})[:FACE_VERTICES]
    return n, ict.face_F, names, shapes, identity


def exact_source(rig, R=np.eye(3), scale=1.0, t=np.zeros(3)):
    """(source_V, source_F, correspondence, truth(shapes) -> (k, n, 3)) for the subdivided
    identity, placed by source = scale R x + t."""
    n, F, _, _, identity = rig
    V2, F2, tri, bary = subdivide(identity, F)
    source = scale * V2 @ R.T + t
    corr = bc.Correspondence(tri, bary, np.ones(len(V2), bool), scale, R, t,
                             scale * identity @ R.T + t, F)

    def truth(shapes):
        return source[None] + scale * corr.sample(shapes - n[None]) @ R.T

    return source, F2, corr, truth


METHODS = ["delta", "deformation", "contact"]


def build(method, source, F2, rig, corr, **kw):
    n, F, names, shapes, _ = rig
    if method == "delta":
        return bc.DeltaTransfer(source, F2, n, correspondence=corr, **kw)
    if method == "deformation":
        return bc.DeformationTransfer(source, F2, n, F, correspondence=corr, **kw)
    contact = shapes[[names.index("eyeBlink_L"), names.index("eyeBlink_R"), names.index("mouthClose")]]
    return bc.ContactAwareTransfer(source, F2, n, F, contact_shapes=contact, correspondence=corr, **kw)


def test_delta_through_the_exact_correspondence_is_the_exact_answer(rig):
    _, _, _, shapes, _ = rig
    source, F2, corr, truth = exact_source(rig, rotation(30), 10.0, np.array([5.0, -20.0, 3.0]))
    out = build("delta", source, F2, rig, corr).transfer_many(shapes)
    assert out.shape == (len(shapes), len(source), 3)
    np.testing.assert_allclose(out, truth(shapes), atol=1e-9 * np.abs(source).max())


@pytest.mark.parametrize("method", METHODS)
def test_the_neutral_transfers_to_the_source(rig, method):
    n = rig[0]
    source, F2, corr, _ = exact_source(rig)
    out = build(method, source, F2, rig, corr).transfer(n)
    np.testing.assert_allclose(out, source, atol=1e-9)


@pytest.mark.parametrize("method", METHODS)
def test_rotating_and_scaling_the_source_rotates_and_scales_the_result(rig, method):
    shapes = rig[3]
    source, F2, corr, _ = exact_source(rig)
    base = build(method, source, F2, rig, corr).transfer_many(shapes)
    R, s, t = rotation(30), 10.0, np.array([1.0, 2.0, -3.0])
    moved_source, _, moved_corr, _ = exact_source(rig, R, s, t)
    moved = build(method, moved_source, F2, rig, moved_corr).transfer_many(shapes)
    expected = s * base @ R.T + t
    size = np.ptp(moved_source, axis=0).max()
    assert np.abs(moved - expected).max() <= 1e-6 * size


def relative_errors(out, exact, source):
    """Per shape: Σ_i |o_i − t_i| / Σ_i |t_i − s_i| (0 exact, 1 = no motion)."""
    motion = np.linalg.norm(exact - source[None], axis=2)
    return np.linalg.norm(out - exact, axis=2).sum(axis=1) / motion.sum(axis=1)


@pytest.mark.parametrize("method", ["deformation", "contact"])
def test_through_the_exact_correspondence_as_good_as_on_the_same_topology(rig, method):
    # The target: through a correspondence, within +0.02 (relative error against the
    # exact answer) of the same method on the reference's own topology, here with the source
    # also rotated and in millimetres.
    n, F, names, shapes, identity = rig
    if method == "deformation":
        same = bc.DeformationTransfer(identity, F, n, F)
    else:
        same = bc.ContactAwareTransfer(identity, F, n, F, contact_shapes=shapes[1:4])
    same_error = relative_errors(same.transfer_many(shapes), identity[None] + shapes - n[None], identity)
    source, F2, corr, truth = exact_source(rig, rotation(30), 10.0)
    error = relative_errors(build(method, source, F2, rig, corr).transfer_many(shapes), truth(shapes), source)
    assert np.all(error <= same_error + 0.02), (error, same_error)
    assert np.all(error < 0.5)  # and they carry most of the motion (1 = none)


def test_contact_aware_closes_the_eyes_through_the_correspondence(rig):
    n, F, names, shapes, _ = rig
    source, F2, corr, truth = exact_source(rig)
    solver = build("contact", source, F2, rig, corr)
    vertex, face, barycentric, _ = solver.contacts
    assert len(vertex) > 20  # lids and lips carried over
    assert len(solver.openings) >= 3  # both eyes and the mouth of the subdivided source
    blink = solver.transfer(shapes[names.index("eyeBlink_L")])
    gaps = bc.contact_gaps(blink, F2, vertex, face, barycentric)
    exact_gaps = bc.contact_gaps(truth(shapes[[names.index("eyeBlink_L")]])[0], F2, vertex, face,
                                 barycentric)
    # the left lid's contacts (those the exact answer closes) close to within 0.5 mm of it
    closing = exact_gaps < 0.05
    assert closing.sum() > 5
    assert np.median(gaps[closing] - exact_gaps[closing]) < 0.05
    # deformation transfer alone, for contrast, leaves them further open
    dt = build("deformation", source, F2, rig, corr).transfer(shapes[names.index("eyeBlink_L")])
    dt_gaps = bc.contact_gaps(dt, F2, vertex, face, barycentric)
    assert np.median(gaps[closing]) < np.median(dt_gaps[closing])


@pytest.fixture(scope="module")
def cropped(rig):
    """The reference cut down to the narrow face (vertices 0-6705, polygons 0-6559: no outer
    rim), the source the whole subdivided face: the rim is not covered."""
    n, F, names, shapes, identity = rig
    narrow = 6706
    keep = np.all(F < narrow, axis=1)
    Fn = F[keep]
    source, F2, full, truth = exact_source(rig)
    tri_full = full.reference_triangles
    covered = keep[tri_full]
    # uncovered vertices get their closest point on the narrow reference
    remap = -np.ones(len(F), dtype=np.int64)
    remap[keep] = np.arange(keep.sum())
    face_c, bary_c, _, _ = bc.closest_points(identity[:narrow], Fn, source)
    tri = np.where(covered, remap[tri_full], face_c)
    bary = np.where(covered[:, None], full.barycentric, bary_c)
    corr = bc.Correspondence(tri, bary, covered, 1.0, np.eye(3), np.zeros(3), identity[:narrow], Fn)
    return n[:narrow], Fn, shapes[:, :narrow], source, F2, corr, truth, covered


@pytest.mark.parametrize("method", METHODS)
def test_uncovered_vertices_fade_to_zero_motion_without_a_step(cropped, method):
    n, Fn, shapes, source, F2, corr, truth, covered = cropped
    jaw = shapes[0]
    if method == "delta":
        solver = bc.DeltaTransfer(source, F2, n, correspondence=corr)
    elif method == "deformation":
        solver = bc.DeformationTransfer(source, F2, n, Fn, correspondence=corr)
    else:
        solver = bc.ContactAwareTransfer(source, F2, n, Fn, correspondence=corr)
    out = solver.transfer(jaw)
    motion = np.linalg.norm(out - source, axis=1)
    # far from the covered region nothing moves, exactly
    distance_far = bc.coverage_falloff(source, F2, covered, 1e-9)  # 1 on covered, else 0
    assert distance_far[~covered].max() == 0.0
    if method != "delta":
        anchors = solver.anchors
        assert len(anchors) > 0 and not covered[anchors].any()
        assert np.abs(out[anchors] - source[anchors]).max() == 0.0
    else:
        far = solver.falloff == 0.0
        assert far.any() and np.abs(out[far] - source[far]).max() == 0.0
    # the covered region moves (the jaw opens) ...
    assert motion[covered].max() > 0.5
    # ... and across the border the motion changes no faster than inside the covered region:
    # no step (compare per-edge motion differences relative to the edge length)
    edges = np.vstack([F2[:, [0, 1]], F2[:, [1, 2]], F2[:, [2, 0]]])
    length = np.linalg.norm(source[edges[:, 0]] - source[edges[:, 1]], axis=1)
    jump = np.linalg.norm((out - source)[edges[:, 0]] - (out - source)[edges[:, 1]], axis=1) / length
    border = covered[edges[:, 0]] != covered[edges[:, 1]]
    inside = covered[edges[:, 0]] & covered[edges[:, 1]]
    assert border.any()
    assert jump[border].max() <= 1.5 * np.percentile(jump[inside], 99.9)


def test_coverage_falloff_is_a_smooth_step_of_the_edge_distance(small_grid):
    V, F = small_grid
    covered = V[:, 0] < 0.3
    w = bc.coverage_falloff(V, F, covered, 0.4)
    d = bc.distance_to_covered(V, F, covered)
    assert np.all(w[covered] == 1.0) and np.all(d[covered] == 0.0)
    t = np.clip(1 - d / 0.4, 0, 1)
    np.testing.assert_allclose(w, t * t * (3 - 2 * t), atol=1e-15)
    # the edge distance equals the graph shortest path (scipy as the reference)
    import scipy.sparse
    import scipy.sparse.csgraph

    edges = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    lengths = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    G = scipy.sparse.coo_matrix((lengths, (edges[:, 0], edges[:, 1])), shape=(len(V), len(V)))
    ref = scipy.sparse.csgraph.dijkstra(G, directed=False, indices=np.flatnonzero(covered)).min(axis=0)
    np.testing.assert_allclose(d, ref, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="band"):
        bc.coverage_falloff(V, F, covered, 0.0)
    with pytest.raises(ValueError, match="covered"):
        bc.coverage_falloff(V, F, covered[:-1], 0.4)
    with pytest.raises(ValueError, match=r"covered\[0\] must be 0 or 1"):
        bc.coverage_falloff(V, F, np.full(len(V), 2), 0.4)


def test_bad_correspondences_are_refused(rig, cropped):
    n, F, names, shapes, _ = rig
    source, F2, corr, _ = exact_source(rig)
    with pytest.raises(ValueError, match="correspondence"):
        bc.DeformationTransfer(source[:-3], F2[:10], n, F, correspondence=corr)
    with pytest.raises(ValueError, match="correspondence must be a blendcore.Correspondence"):
        bc.DeltaTransfer(source, F2, n, correspondence="corr.npz")
    with pytest.raises(ValueError, match="not both"):
        bc.DeformationTransfer(source, F2, n, F, np.zeros(len(F2), int), correspondence=corr)
    cropped_n, cropped_F = cropped[0], cropped[1]
    with pytest.raises(ValueError, match="reference"):  # fitted to another reference
        bc.ContactAwareTransfer(source, F2, cropped_n, cropped_F, correspondence=corr)
    with pytest.raises(ValueError, match="falloff_band"):
        bc.DeformationTransfer(source, F2, n, F, correspondence=corr, falloff_band=-1.0)
    with pytest.raises(ValueError, match="reference_V"):  # a blendshape of the wrong reference
        bc.DeltaTransfer(source, F2, n, correspondence=corr).transfer(source)


@pytest.fixture(scope="module")
def remeshed(rig, ict):
    """data/sample/new_head.obj (an ICT identity isotropically remeshed: centroids fall anywhere
    in the reference's triangles, also next to their edges) with its exact correspondence: every
    vertex's closest point on the identity it was remeshed from (within 1e-5 cm)."""
    from conftest import SAMPLE
    import importlib.util

    n, F, names, shapes, _ = rig
    spec = importlib.util.spec_from_file_location("make_new_head", SAMPLE / "make_new_head.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    identity = ict.identity(module.IDENTITY_WEIGHTS)[:FACE_VERTICES]
    V, F2 = bc.read_mesh(SAMPLE / "new_head.obj")
    tri, bary, _, distance = bc.closest_points(identity, F, V)
    assert distance.max() < 1e-4
    bary = np.clip(bary, 0, None)
    bary /= bary.sum(axis=1, keepdims=True)

    def corr_for(R=np.eye(3), scale=1.0, t=np.zeros(3)):
        return bc.Correspondence(tri, bary, np.ones(len(V), bool), scale, R, t, scale * identity @ R.T + t, F)

    return V, F2, corr_for


@pytest.mark.parametrize("method", METHODS)
def test_results_are_continuous_in_the_source_on_a_remeshed_head(rig, remeshed, method):
    # A perturbation at the level of float32 coordinates (1e-6 cm) must move the result by no more
    # than a small multiple of it: no discrete choice (the reference triangle under a centroid, a
    # contact's vertex) may flip and jump. Measured before the fix: 0.36 mm for contact-aware.
    shapes = rig[3]
    V, F2, corr_for = remeshed
    corr = corr_for()
    base = build(method, V, F2, rig, corr).transfer_many(shapes)
    noise = np.random.default_rng(7).uniform(-1e-6, 1e-6, V.shape)
    moved = build(method, V + noise, F2, rig, corr).transfer_many(shapes)
    assert np.abs(moved - base).max() < 1e-4


@pytest.mark.parametrize("method", METHODS)
def test_equivariance_on_a_remeshed_head(rig, remeshed, method):
    shapes = rig[3]
    V, F2, corr_for = remeshed
    base = build(method, V, F2, rig, corr_for()).transfer_many(shapes)
    R, s, t = rotation(30), 10.0, np.array([1.0, 2.0, -3.0])
    moved = build(method, s * V @ R.T + t, F2, rig, corr_for(R, s, t)).transfer_many(shapes)
    expected = s * base @ R.T + t
    # relative to the moved motion, as benchmarks/paper_tables.py's equivariance_error
    motion = s * (base - V[None]) @ R.T
    assert np.sqrt(((moved - expected) ** 2).sum() / (motion ** 2).sum()) < 1e-6
