"""ContactAwareTransfer (Saito 2013) and its building blocks (boundary loops, openings,
virtual triangles, contact detection) on real ICT-FaceKit meshes."""

import concurrent.futures

import numpy as np
import pytest
from scipy.spatial import cKDTree

import blendcore as bc
from conftest import FACE_VERTICES

N = FACE_VERTICES
CONTACT_SHAPES = ["eyeBlink_L", "eyeBlink_R", "mouthClose"]


def relative_error(a, b):
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture(scope="module")
def contact_shapes(ict):
    return np.stack([ict.expression(k)[:N] for k in CONTACT_SHAPES])


# ---- openings and virtual triangles -----------------------------------------------------
def test_boundary_loops_and_openings_of_the_face(face):
    V, F = face
    loops = bc.boundary_loops(F, len(V))
    # rim, mouth, two eyes. (The data README says 203 for the rim; the mesh has 362 boundary
    # edges on 362 distinct vertices, 204 of them on the rim.)
    assert [len(loop) for loop in loops] == [204, 74, 42, 42]
    assert len({v for loop in loops for v in loop}) == 362
    # every loop is a closed chain of boundary edges (edges of exactly one triangle)
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = {tuple(e) for e in uniq[counts == 1]}
    chained = {tuple(sorted((loop[i], loop[(i + 1) % len(loop)]))) for loop in loops for i in range(len(loop))}
    assert chained == boundary
    openings = bc.find_openings(V, F)
    assert sorted(len(o) for o in openings) == [42, 42, 74]


def test_span_opening_zips_the_two_lids(face):
    V, F = face
    for loop in bc.find_openings(V, F):
        T = bc.span_opening(V, loop)
        assert T.shape == (len(loop) - 2, 3)
        assert set(T.ravel()) == set(loop)
        # the virtual triangles tile the hole: each loop edge is used once, each inner edge twice
        edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert (counts == 1).sum() == len(loop) and set(counts) <= {1, 2}


# ---- contacts ---------------------------------------------------------------------------
def test_find_contacts_finds_the_closed_lips(ict, face):
    V, F = face
    r = ict.expression("mouthClose")[:N]
    vertex, tri, bary, dist = bc.find_contacts(V, F, r)
    assert len(vertex) > 20
    assert np.allclose(bary.sum(axis=1), 1.0) and (bary >= -1e-12).all()
    ell = np.linalg.norm(V[F[:, [1, 2, 0]]] - V[F], axis=2).mean()
    point_r = np.einsum("kj,kjd->kd", bary, r[F[tri]])
    point_n = np.einsum("kj,kjd->kd", bary, V[F[tri]])
    np.testing.assert_allclose(np.linalg.norm(r[vertex] - point_r, axis=1), dist, atol=1e-12)
    assert (dist <= 0.1 * ell + 1e-12).all()                       # touching in the blendshape
    assert (np.linalg.norm(V[vertex] - point_n, axis=1) >= 0.5 * ell).all()  # apart in the neutral
    assert not (F[tri] == vertex[:, None]).any()
    np.testing.assert_allclose(bc.contact_gaps(r, F, vertex, tri, bary), dist, atol=1e-12)
    # the neutral itself has no contacts
    assert len(bc.find_contacts(V, F, V)[0]) == 0


# ---- the transfer -----------------------------------------------------------------------
def test_self_transfer_reproduces_the_reference(ict, face, contact_shapes):
    V, F = face
    solver = bc.ContactAwareTransfer(V, F, V, F, contact_shapes=contact_shapes)
    assert len(solver.openings) == 3 and len(solver.virtual_faces) > 100
    assert len(solver.contacts[0]) > 50
    names = ["jawOpen", "eyeBlink_L", "mouthClose", "mouthSmile_L"]
    R = np.stack([ict.expression(k)[:N] for k in names])
    out = solver.transfer_many(R)
    assert out.shape == R.shape and np.isfinite(out).all()
    for k in range(len(names)):
        assert relative_error(out[k], R[k]) < 1e-6
        assert relative_error(out[k] - V, R[k] - V) < 1e-6


def test_neutral_returns_the_source(ict, face, contact_shapes):
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n = ict.neutral[:N]
    solver = bc.ContactAwareTransfer(S, face[1], n, face[1], contact_shapes=contact_shapes)
    o = solver.transfer(n)
    assert o.shape == S.shape and o.dtype == np.float64
    assert relative_error(o, S) < 1e-9
    many = solver.transfer_many(np.stack([n, ict.expression("jawOpen")[:N]]))
    assert relative_error(many[0], S) < 1e-9 and np.isfinite(many).all()
    assert relative_error(many[1], solver.transfer(ict.expression("jawOpen")[:N])) < 1e-12


def vertex_pairs(neutral, target, close=0.08, apart=0.2):
    """The evaluation's independent contact measure: vertex pairs within 0.8 mm in the target
    that are at least 2 mm apart in the neutral."""
    p = np.array(sorted(cKDTree(target).query_pairs(close)), dtype=np.int64).reshape(-1, 2)
    return p[np.linalg.norm(neutral[p[:, 0]] - neutral[p[:, 1]], axis=1) >= apart]


def test_closes_an_opening_that_deformation_transfer_leaves_open(ict, face, contact_shapes):
    """On a real ICT identity (neutral + 3·identity000 − 2·identity001), mouthClose: plain
    deformation transfer leaves the lips apart, the contact-aware transfer closes them as the
    reference does. Measured two ways: at the contacts found in the reference, and by the
    benchmark's vertex-pair criterion."""
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n, F = ict.neutral[:N], face[1]
    r = ict.expression("mouthClose")[:N]
    dt = bc.DeformationTransfer(S, F, n, F).transfer(r)
    ca = bc.ContactAwareTransfer(S, F, n, F, contact_shapes=contact_shapes).transfer(r)

    vertex, tri, bary, dist = bc.find_contacts(n, F, r)
    gap_dt = bc.contact_gaps(dt, F, vertex, tri, bary)
    gap_ca = bc.contact_gaps(ca, F, vertex, tri, bary)
    # measured: DT 2.5 mm mean / 6.6 mm max, CA 0.28 mm / 1.2 mm, the reference <= 0.31 mm
    assert gap_dt.mean() > 0.15          # cm: DT leaves the lips more than 1.5 mm apart
    assert gap_ca.mean() < 0.05          # cm: contact-aware closes them to under 0.5 mm
    assert gap_ca.max() < 0.4 * gap_dt.max()

    pairs = vertex_pairs(n, r)
    gap = lambda V: np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1).mean()
    # measured: reference 0.60 mm, DT 2.39 mm, CA 0.54 mm
    assert len(pairs) > 20
    assert gap(dt) > 2.5 * gap(r)
    assert gap(ca) < 1.25 * gap(r)


def test_narrows_the_eyelid_gap_that_deformation_transfer_leaves(ict, face, contact_shapes):
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n, F = ict.neutral[:N], face[1]
    R = contact_shapes[:2]
    dt = bc.DeformationTransfer(S, F, n, F).transfer_many(R)
    ca = bc.ContactAwareTransfer(S, F, n, F, contact_shapes=contact_shapes).transfer_many(R)
    for k in range(2):
        vertex, tri, bary, _ = bc.find_contacts(n, F, R[k])
        g_dt = bc.contact_gaps(dt[k], F, vertex, tri, bary).mean()
        g_ca = bc.contact_gaps(ca[k], F, vertex, tri, bary).mean()
        assert g_ca < 0.5 * g_dt   # measured: 0.63 -> 0.21 mm and 0.68 -> 0.18 mm


def test_away_from_contacts_it_stays_close_to_deformation_transfer(ict, face, contact_shapes):
    S = ict.identity({0: 3.0, 1: -2.0})[:N]
    n, F = ict.neutral[:N], face[1]
    e = ict.expression("jawOpen")[:N]
    truth = S + (e - n)
    dt = bc.DeformationTransfer(S, F, n, F).transfer(e)
    ca = bc.ContactAwareTransfer(S, F, n, F, contact_shapes=contact_shapes).transfer(e)
    err_dt, err_ca = relative_error(dt - S, truth - S), relative_error(ca - S, truth - S)
    assert err_ca < 1.5 * err_dt and err_ca < 0.2


def test_explicit_openings_and_weights(ict, face):
    V, F = face
    auto = bc.ContactAwareTransfer(V, F, V, F)
    explicit = bc.ContactAwareTransfer(V, F, V, F, openings=bc.find_openings(V, F))
    np.testing.assert_array_equal(auto.virtual_faces, explicit.virtual_faces)
    assert (auto.virtual_weight, auto.contact_weight, auto.laplacian_weight) == (1.0, 10.0, 0.1)
    none = bc.ContactAwareTransfer(V, F, V, F, openings=[])
    assert len(none.openings) == 0 and len(none.virtual_faces) == 0
    # with no virtual triangles, contacts or Laplacian it is plain deformation transfer
    plain = bc.ContactAwareTransfer(V, F, V, F, openings=[], laplacian_weight=0.0)
    S = ict.identity({4: 3.0})[:N]
    r = ict.expression("mouthSmile_L")[:N]
    a = bc.ContactAwareTransfer(S, F, V, F, openings=[], laplacian_weight=0.0).transfer(r)
    b = bc.DeformationTransfer(S, F, V, F).transfer(r)
    assert relative_error(a, b) < 1e-9
    assert relative_error(plain.transfer(r), r) < 1e-6


def test_bad_input_raises_value_error(small_grid, face):
    V, F = small_grid
    with pytest.raises(ValueError, match="reference_neutral"):
        bc.ContactAwareTransfer(V, F, np.vstack([V, [[5.0, 5.0, 5.0]]]), F)
    with pytest.raises(ValueError, match="reference_F"):
        bc.ContactAwareTransfer(V, F, V, F[::-1])
    with pytest.raises(ValueError, match="laplacian_weight"):
        bc.ContactAwareTransfer(V, F, V, F, laplacian_weight=-1.0)
    with pytest.raises(ValueError, match="contact_weight"):
        bc.ContactAwareTransfer(V, F, V, F, contact_weight=np.nan)
    with pytest.raises(ValueError, match=r"openings\[0\]"):
        bc.ContactAwareTransfer(V, F, V, F, openings=[[0, 1, len(V)]])
    with pytest.raises(ValueError, match=r"openings\[0\]"):
        bc.ContactAwareTransfer(V, F, V, F, openings=[[0, 1]])
    with pytest.raises(ValueError, match="contact_shapes"):
        bc.ContactAwareTransfer(V, F, V, F, contact_shapes=V[None, :-1])
    with pytest.raises(ValueError, match="contact_distance"):
        bc.ContactAwareTransfer(V, F, V, F, contact_shapes=V[None], contact_distance=-1.0)
    solver = bc.ContactAwareTransfer(V, F, V, F)
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(V[:-1])
    bad = V.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="reference_V"):
        solver.transfer(bad)
    with pytest.raises(ValueError, match="blendshape"):
        bc.find_contacts(V, F, V[:-1])


def test_transfer_many_equals_transfer_across_threads(ict, face, contact_shapes):
    S = ict.identity({1: 2.0})[:N]
    n, F = ict.neutral[:N], face[1]
    solver = bc.ContactAwareTransfer(S, F, n, F, contact_shapes=contact_shapes)
    R = ict.expressions[8:14, :N]
    many = solver.transfer_many(R)
    assert many.shape == (6, N, 3)
    with concurrent.futures.ThreadPoolExecutor(3) as pool:
        singles = list(pool.map(solver.transfer, R))
    for k in range(len(R)):
        assert relative_error(many[k], singles[k]) < 1e-12
    assert solver.transfer_many(np.zeros((0, N, 3))).shape == (0, N, 3)
