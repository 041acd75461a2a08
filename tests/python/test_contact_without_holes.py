"""ContactAwareTransfer on sources without eye or mouth holes (issue 20, item 3): the
reference's openings that the source has closed over are bridged, so the blink closes the lids
and jawOpen + mouthClose the lips as on a source with holes.

Fixtures need no automatic fit: the sample rig's reference (data/sample/reference) and an ICT
identity of its topology (data/sample/source_face.obj), with their eye and mouth loops filled by
triangles (fanned from a corner, unlike the virtual triangles' zip), through the exact
vertex-to-vertex correspondence."""

from pathlib import Path

import numpy as np
import pytest

import blendcore as bc

SAMPLE = Path(__file__).resolve().parents[2] / "data" / "sample"
NAMES = ["eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthClose", "mouthSmile_L"]


@pytest.fixture(scope="module")
def rig():
    r = bc.read_blendshapes(str(SAMPLE / "reference"))
    F = np.asarray(r.triangles, np.int64)
    shapes = np.stack([r.neutral + r.deltas[r.names.index(k)] for k in NAMES])
    return r.neutral, F, shapes


def fan_filled(V, F):
    """F plus a fan over every opening, oriented like the mesh (against the loop)."""
    extra = [np.array([[loop[0], loop[k + 1], loop[k]] for k in range(1, len(loop) - 1)])
             for loop in bc.find_openings(V, F)]
    return np.vstack([F] + extra)


def vertex_correspondence(V, F, n_ref):
    """Each vertex onto itself on the reference (same vertices, reference triangles F)."""
    tri = np.zeros(len(V), np.int64)
    bary = np.zeros((len(V), 3))
    seen = np.zeros(len(V), bool)
    for t, f in enumerate(F):
        for k in range(3):
            if not seen[f[k]]:
                seen[f[k]], tri[f[k]], bary[f[k], k] = True, t, 1.0
    return bc.Correspondence(tri, bary, seen, 1.0, np.eye(3), np.zeros(3), n_ref, F)


def lid_and_lip_pairs(n, F, shapes):
    """The reference's (upper, lower) vertex pairs: per contact of eyeBlink_L, eyeBlink_R and
    jawOpen + mouthClose, the touching vertex and the nearest corner of the touched triangle;
    the three farthest apart on the neutral."""
    out = []
    for shape in (shapes[0], shapes[1], shapes[2] + shapes[3] - n):
        vertex, tri, bary, _ = bc.find_contacts(n, F, shape)
        pairs = np.stack([vertex, F[tri][np.arange(len(tri)), np.argmax(bary, axis=1)]], axis=1)
        d = np.linalg.norm(n[pairs[:, 0]] - n[pairs[:, 1]], axis=1)
        out.append(pairs[np.argsort(-d)[:3]])
    return out


def gap(V, pairs):
    return np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1).mean()


def flipped(S, X, F):
    nS = np.cross(S[F[:, 1]] - S[F[:, 0]], S[F[:, 2]] - S[F[:, 0]])
    nX = np.cross(X[F[:, 1]] - X[F[:, 0]], X[F[:, 2]] - X[F[:, 0]])
    return int((np.einsum("ij,ij->i", nS, nX) < 0).sum())


def roughness(D, F):
    """RMS of the uniform Laplacian of the displacement D over RMS of D."""
    edges = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    deg = np.bincount(edges.ravel(), minlength=len(D)).astype(float)
    S = np.zeros_like(D)
    np.add.at(S, edges[:, 0], D[edges[:, 1]])
    np.add.at(S, edges[:, 1], D[edges[:, 0]])
    L = D - S / np.maximum(deg, 1)[:, None]
    return np.sqrt((L ** 2).sum(1).mean() / (D ** 2).sum(1).mean())


def solver(S, F, rig, **kw):
    n, RF, shapes = rig
    return bc.ContactAwareTransfer(S, F, n, RF, contact_shapes=shapes[[0, 1, 3]],
                                   correspondence=vertex_correspondence(S, RF, n), **kw)


@pytest.fixture(scope="module", params=["reference", "source_face"])
def source(request, rig):
    n, RF, _ = rig
    S = n if request.param == "reference" else bc.read_mesh(str(SAMPLE / "source_face.obj"))[0]
    return S, fan_filled(S, RF)


def test_filled_sources_close_lids_and_lips_like_the_reference(rig, source):
    n, RF, shapes = rig
    S, filled = source
    s = solver(S, filled, rig)
    assert sorted(len(o) for o in s.closed_openings) == [42, 42, 74]   # the reference's, bridged
    # no holes of its own: its openings are the reference's loops carried onto its vertices
    assert sorted(len(o) for o in s.openings) == [42, 42, 74] and len(s.virtual_faces) > 100
    fill = set(range(len(RF), len(filled)))
    assert set(s.bridged_faces) <= fill and len(s.bridged_faces) > 0.5 * len(fill)
    # no contact lands on a bridging triangle: each lid's contact is on the other lid; as many
    # contacts are carried over as onto the source with holes
    holes = solver(S, RF, rig)
    assert not set(s.contacts[1]) & set(s.bridged_faces)
    assert len(s.contacts[0]) >= len(holes.contacts[0]) > 20
    out = s.transfer_many(shapes)
    eyes, lips = lid_and_lip_pairs(n, RF, shapes)[:2], lid_and_lip_pairs(n, RF, shapes)[2]
    # measured (reference / source_face): lids 0.05 / 0.20 of neutral, before 0.05 / 0.23
    for k in range(2):
        assert gap(out[k], eyes[k]) <= 0.21 * gap(S, eyes[k])
    # jawOpen + mouthClose: inner lips within 1 mm of the reference's (same-topology source
    # with holes is the yardstick for the other identity). Measured 1.14 / 2.19 mm, reference
    # 1.11; before (no bridging) 1.69 / 2.09
    with_holes = holes.transfer_many(shapes)
    closed = out[2] + out[3] - S
    ref_lips = gap(shapes[2] + shapes[3] - n, lips)
    holes_lips = gap(with_holes[2] + with_holes[3] - S, lips)
    assert gap(closed, lips) <= max(ref_lips, holes_lips) + 0.1
    # the nose tip on jawOpen moves no more than with holes + 1 mm (measured 0.63 / 6.61 mm)
    nose = int(np.argmax(n[:, 2]))
    assert np.linalg.norm(out[2][nose] - S[nose]) <= np.linalg.norm(with_holes[2][nose] - S[nose]) + 0.1
    # no crumpling: the mesh's own triangles flip about as few as the reference's, or as with
    # holes for another identity (measured on source_face, reference / holes / filled: blinks
    # 11 / 15 / 16, jawOpen 32 / 24 / 24, mouthClose 416 / 399 / 396), and the displacement is
    # no rougher than 1.5x the reference's
    for k in range(len(NAMES)):
        assert flipped(S, out[k], RF) <= max(flipped(n, shapes[k], RF), flipped(S, with_holes[k], RF)) + 2
        assert roughness(out[k] - S, RF) <= 1.5 * roughness(shapes[k] - n, RF)


def test_zipped_reference_reproduces_the_reference(rig):
    # filled with the reference's own zip, the source is the reference plus its virtual
    # triangles: the bridging ones take exactly the reference's opening motion; the slivers at
    # the corners (quality < min_virtual_quality, 26 of 152) are not bridged. Measured: relative
    # error 1.1e-3, at most 0.44 mm (without bridging: the lips stay 0.9 mm further apart)
    n, RF, shapes = rig
    zipped = np.vstack([RF] + [np.asarray(bc.span_opening(n, o))[:, ::-1] for o in bc.find_openings(n, RF)])
    s = solver(n, zipped, rig)
    assert len(s.bridged_faces) >= 120
    out = s.transfer_many(shapes)
    assert np.linalg.norm(out - shapes) / np.linalg.norm(shapes - n) < 3e-3
    assert np.linalg.norm(out - shapes, axis=2).max() < 0.08


def with_sockets(V, F):
    """MakeHuman-like: each eye loop runs on into a socket (rings 2.5 and 6 mm deep, a fan at
    8 mm), the mouth is zipped shut. The original vertices first."""
    openings = sorted(bc.find_openings(V, F), key=len)
    V2, F2, count = [V], [F], len(V)
    for loop in openings[:2]:
        loop, c, ring, k = list(loop), V[loop].mean(axis=0), list(loop), len(loop)
        for shrink, depth in ((0.75, 0.25), (0.45, 0.6)):
            new = list(range(count, count + k))
            V2.append(c + shrink * (V[loop] - c) - [0.0, 0.0, depth])
            count += k
            F2.append(np.array([t for i in range(k) for t in (
                (ring[(i + 1) % k], ring[i], new[i]), (ring[(i + 1) % k], new[i], new[(i + 1) % k]))]))
            ring = new
        V2.append((c - [0.0, 0.0, 0.8])[None])
        F2.append(np.array([(ring[(i + 1) % k], ring[i], count) for i in range(k)]))
        count += 1
    F2.append(np.asarray(bc.span_opening(V, openings[2]))[:, ::-1])
    return np.vstack(V2), np.vstack(F2)


def test_lids_that_run_into_a_socket_close_and_the_socket_follows(rig):
    n, RF, shapes = rig
    S = bc.read_mesh(str(SAMPLE / "source_face.obj"))[0]
    V2, F2 = with_sockets(S, RF)
    m = len(S)
    base = vertex_correspondence(S, RF, n)
    face, bary, _, _ = bc.closest_points(n, RF, V2[m:])  # the socket: uncovered
    corr = bc.Correspondence(np.concatenate([base.reference_triangles, face]),
                             np.vstack([base.barycentric, bary]),
                             np.arange(len(V2)) < m, 1.0, np.eye(3), np.zeros(3), n, RF)
    eyes = lid_and_lip_pairs(n, RF, shapes)[:2]
    socket = F2[len(RF):len(F2) - (len(bc.find_openings(S, RF)[0]) - 2)]
    results = {}
    for bridge in (False, True):
        s = bc.ContactAwareTransfer(V2, F2, n, RF, contact_shapes=shapes[[0, 1, 3]],
                                    correspondence=corr, bridge_openings=bridge)
        out = s.transfer_many(shapes[:2])
        results[bridge] = [gap(out[k], eyes[k]) / gap(S, eyes[k]) for k in range(2)], out
    holes = solver(S, RF, rig).transfer_many(shapes[:2])
    holes_ratio = [gap(holes[k], eyes[k]) / gap(S, eyes[k]) for k in range(2)]
    # measured: with holes 0.20, socket without bridging 0.26, with 0.19 (both eyes)
    for k in range(2):
        assert results[True][0][k] <= holes_ratio[k] + 0.01 < results[False][0][k]
        # the socket follows without crumpling: measured 4 of its 420 triangles flip (2 while
        # the socket's motion also faded with its depth, which made MakeHuman's mouth bag
        # shear and flip: test_a_mouth_bag_follows_the_jaw_without_flipping)
        out = results[True][1][k]
        assert flipped(V2, out, socket) <= 5
        assert flipped(S, out[:m], RF) <= flipped(S, holes[k], RF) + 2


def test_sources_with_holes_are_unchanged(rig):
    n, RF, shapes = rig
    S = bc.read_mesh(str(SAMPLE / "source_face.obj"))[0]
    on, off = solver(S, RF, rig), solver(S, RF, rig, bridge_openings=False)
    assert len(on.closed_openings) == 0 and len(on.bridged_faces) == 0
    np.testing.assert_array_equal(on.transfer_many(shapes), off.transfer_many(shapes))


def test_bridging_can_be_turned_off(rig, source):
    S, filled = source
    off = solver(S, filled, rig, bridge_openings=False)
    assert len(off.closed_openings) == 0 and len(off.bridged_faces) == 0


def test_a_mouth_bag_follows_the_jaw_without_flipping(rig):
    """MakeHuman's head (data/realheads) has no mouth hole: its lips run on into a mouth bag that
    the reference (a face region) has nothing of. The bag follows the lips it hangs from as the
    uncovered surface around the face does. While its motion also faded with its depth behind
    the closed-over mouth, the bag sheared against the opening jaw: 77 of its triangles flipped
    on jawOpen and 35 on mouthSmile_L, against the reference's own 32 and 10. Measured now: 21
    and 1, with the lids, the lips and the nose as before."""
    import sys

    sys.path.insert(0, str(SAMPLE.parents[0] / "realheads"))
    import realheads

    n, RF, shapes = rig
    head = realheads.build("mh-head")
    V, F = head.vertices, head.triangles
    corr = bc.fit_correspondence(V, F, n, RF)
    contact = np.stack([shapes[0], shapes[1], shapes[2] + shapes[3] - n])
    s = bc.ContactAwareTransfer(V, F, n, RF, contact_shapes=contact, correspondence=corr)
    assert len(s.closed_openings) == 3  # both eyes and the mouth are closed over
    out = s.transfer_many(shapes)
    reference_flips = [flipped(n, shapes[k], RF) for k in range(len(NAMES))]
    for k, name in enumerate(NAMES):
        if name in ("jawOpen", "mouthSmile_L"):
            assert flipped(V, out[k], F) <= reference_flips[k], (name, flipped(V, out[k], F), reference_flips[k])
    # and the jaw still opens: the inner lips on jawOpen measured 35 mm apart (the reference's 34.5)
    lips = head.lips
    gap_mm = np.linalg.norm(out[2][lips[:, 0]] - out[2][lips[:, 1]], axis=1).mean() * head.mm_per_unit
    assert 28.0 < gap_mm < 42.0, gap_mm
