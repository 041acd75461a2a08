"""data/sample/new_head.obj, the sample face of its own topology: a different mesh of one open
surface with the rig's four openings, lying on the ICT identity that data/sample/make_new_head.py
documents (not on the plain neutral), in the rig's units and orientation, with UVs that follow
ICT-FaceKit's, and landmarks on the right vertices. Checked with libigl and scipy against the
model, without re-running the remesher (pymeshlab)."""

import importlib.util
import sys

import igl
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

import blendcore as bc
import ict_facekit  # on sys.path through conftest (data/ict)
from conftest import FACE_VERTICES, SAMPLE

HEAD = SAMPLE / "new_head.obj"


def _make_new_head():
    spec = importlib.util.spec_from_file_location("make_new_head", SAMPLE / "make_new_head.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["make_new_head"] = module
    spec.loader.exec_module(module)  # imports pymeshlab only when remeshing
    return module


mk = _make_new_head()


@pytest.fixture(scope="module")
def head():
    V, F = bc.read_mesh(HEAD)
    return V, F


@pytest.fixture(scope="module")
def identity():
    return mk.identity_face()


def boundary_loops(F, n):
    """Sizes of the boundary loops of a triangle mesh with n vertices, ascending."""
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    unique, count = np.unique(key, axis=0, return_counts=True)
    boundary = unique[count == 1]
    A = sp.coo_matrix((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(n, n))
    _, label = connected_components(A, directed=False)
    _, sizes = np.unique(label[np.unique(boundary)], return_counts=True)
    return sorted(sizes.tolist())


def test_it_is_another_mesh_of_one_open_surface_with_the_rigs_openings(head, face):
    V, F = head
    assert 5000 < len(V) < 12000 and len(V) != FACE_VERTICES
    assert igl.is_edge_manifold(F)[0]
    assert connected_components(igl.adjacency_matrix(F), directed=False)[0] == 1
    assert len(boundary_loops(F, len(V))) == len(boundary_loops(face[1], len(face[0]))) == 4
    rig = bc.read_blendshapes(HEAD)
    np.testing.assert_array_equal(rig.triangles, F)  # the numpy reader agrees with OpenMesh's
    # isotropic: edges near the target length, no needles
    lengths = igl.edge_lengths(V, F)
    assert abs(np.median(lengths) - mk.TARGET_EDGE_CM) < 0.1 * mk.TARGET_EDGE_CM
    assert np.degrees(igl.internal_angles(V, F)).min() > 1.0


def test_it_lies_on_the_documented_identity_and_covers_it(head, identity, face):
    V, F = head
    V0, F0 = identity
    on, _, _ = igl.point_mesh_squared_distance(V, V0, F0)
    assert np.sqrt(on.max()) < 1e-5  # on the identity's surface, to the 6 decimals written
    back, _, _ = igl.point_mesh_squared_distance(V0, V, F)
    assert np.sqrt(back.max()) < 0.5 * mk.TARGET_EDGE_CM  # nothing of the face region is lost
    neutral, _, _ = igl.point_mesh_squared_distance(V, face[0], face[1])
    assert np.sqrt(neutral.max()) > 0.3  # a new identity, not the neutral: > 3 mm apart somewhere


def test_units_and_orientation_are_the_rigs(head, identity):
    V, F = head
    reference, _ = bc.read_mesh(SAMPLE / "reference" / "neutral.obj")
    ratio = np.linalg.norm(np.ptp(V, axis=0)) / np.linalg.norm(np.ptp(reference, axis=0))
    assert 0.8 < ratio < 1.25  # centimetres, like the rig
    V0, F0 = identity
    up = np.array([0.0, 0.0, 1.0])
    normals = igl.per_face_normals(V, F, up)
    _, nearest, _ = igl.point_mesh_squared_distance(V[F].mean(axis=1), V0, F0)
    agree = (normals * igl.per_face_normals(V0, F0, up)[nearest]).sum(axis=1)
    assert (agree > 0.5).mean() > 0.999  # the same side out (a few triangles in the eye corners' folds)


def test_uvs_follow_ict_facekit(head):
    lines = HEAD.read_text().splitlines()
    uv = np.array([l.split()[1:3] for l in lines if l.startswith("vt ")], dtype=np.float64)
    V, F = head
    assert uv.shape == (len(V), 2) and (uv >= 0).all() and (uv <= 1).all()
    first = next(l for l in lines if l.startswith("f "))
    assert all(c.split("/")[0] == c.split("/")[1] for c in first.split()[1:])  # one UV per vertex
    # the UV of the ICT vertex nearest to each new vertex, from ICT's own OBJ file
    ict = bc.read_blendshapes(ict_facekit.obj_folder() / "generic_neutral_mesh.obj")
    ict_uv = mk.face_uvs()
    V0, _ = mk.identity_face()
    _, nearest = cKDTree(V0).query(V)
    assert ict.vertex_count == 26719
    difference = np.abs(uv - ict_uv[nearest]).max(axis=1)
    assert np.median(difference) < 0.005 and np.percentile(difference, 99) < 0.02
    # a valid layout: no triangle flipped in UV space (ICT's own face region has none either)
    corners = uv[F]
    area = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert (area > 0).all()


def test_landmarks_sit_at_the_rigs_landmarks(head, identity):
    V, _ = head
    V0, _ = identity
    landmarks = np.loadtxt(SAMPLE / "new_head_landmarks.txt", dtype=np.int64).ravel()
    assert landmarks.shape == (68,) and len(set(landmarks.tolist())) == 68
    distance = np.linalg.norm(V[landmarks] - V0[ict_facekit.landmarks()], axis=1)
    assert distance.max() < mk.TARGET_EDGE_CM


def test_expression_cloning_transfers_the_sample_rig_onto_it(head):
    reference = bc.read_blendshapes(SAMPLE / "reference")
    V, F = head
    landmarks = np.loadtxt(SAMPLE / "new_head_landmarks.txt", dtype=np.int64).ravel()
    cloning = bc.ExpressionCloning(V, F, reference.neutral, reference.triangles, landmarks,
                                   ict_facekit.landmarks())
    jaw = cloning.transfer(reference["jawOpen"])
    assert jaw.shape == V.shape and np.isfinite(jaw).all()
    # the chin (landmark 8) goes down by about what the rig's does (cm), the forehead stays
    chin, brow = landmarks[8], V[:, 1].argmax()
    ref_chin = ict_facekit.landmarks()[8]
    drop = reference.neutral[ref_chin, 1] - reference["jawOpen"][ref_chin, 1]
    assert 0.5 * drop < V[chin, 1] - jaw[chin, 1] < 1.5 * drop
    assert np.linalg.norm(jaw[brow] - V[brow]) < 0.1 * drop


def test_make_new_head_remakes_such_a_head(tmp_path, identity, face):
    """The script (pymeshlab, pinned in requirements-test.txt) remakes the committed files: byte
    for byte where the remesh repeats exactly. pymeshlab's isotropic remeshing does not always
    repeat (seen: 7,913 vertices on a loaded machine, 8,121 in a fresh environment, instead of
    7,911, with the rim cut differently), so otherwise what it makes must be a head of the same
    kind, checked as the committed one is above: one open surface with the rig's four openings,
    on the identity's surface and covering it (up to the rim, cut where the remesher cuts it),
    about as many vertices, and its 68 landmarks at the identity's."""
    mk.main(tmp_path / "new_head.obj", tmp_path / "landmarks.txt")
    made = tmp_path / "new_head.obj"
    if made.read_bytes() == HEAD.read_bytes():
        assert (tmp_path / "landmarks.txt").read_bytes() == (SAMPLE / "new_head_landmarks.txt").read_bytes()
        return
    V, F = bc.read_mesh(made)
    Vc, _ = bc.read_mesh(HEAD)
    assert abs(len(V) - len(Vc)) <= 0.05 * len(Vc)
    assert connected_components(igl.adjacency_matrix(F), directed=False)[0] == 1
    assert len(boundary_loops(F, len(V))) == len(boundary_loops(face[1], len(face[0]))) == 4
    V0, F0 = identity
    on, _, _ = igl.point_mesh_squared_distance(V, V0, F0)
    assert np.sqrt(on.max()) < 1e-5
    back, _, _ = igl.point_mesh_squared_distance(V0, V, F)
    # covering the identity up to where the remesher cuts the rim (2.6 mm in a fresh environment;
    # the committed head, tested above, to half an edge)
    assert np.sqrt(back.max()) < 3 * mk.TARGET_EDGE_CM
    landmarks = np.loadtxt(tmp_path / "landmarks.txt", dtype=np.int64).ravel()
    assert landmarks.shape == (68,) and len(set(landmarks.tolist())) == 68
    assert np.linalg.norm(V[landmarks] - V0[ict_facekit.landmarks()], axis=1).max() < mk.TARGET_EDGE_CM
