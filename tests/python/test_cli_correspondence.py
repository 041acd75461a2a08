"""`blendcore transfer` / `correspond` / `preview --correspondence` on a source of another
topology, end to end in a subprocess.

The source is the shipped head of its own topology, data/sample/new_head.obj (an ICT identity
isotropically remeshed: 7,911 vertices, none shared with the rig), with its vertices shuffled,
rotated 30° and moved to millimetres. Its identity is known (data/sample/make_new_head.py), so
every vertex has a true point on the reference (its closest point on the identity's face, whose
triangles are the reference's) and every blendshape an exact answer: the linear model's
identity + (r − n) sampled at those points, moved. The tests compare what the command writes
against that truth, against the Python API through the same correspondence, and against the
paper's method.
"""

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.spatial import cKDTree

import blendcore as bc
from conftest import SAMPLE

REFERENCE = SAMPLE / "reference"
SOURCE = SAMPLE / "source_face.obj"
CM_TO_MM = 10.0


def script() -> str:
    found = shutil.which("blendcore", path=str(Path(sys.executable).parent))
    assert found, "the blendcore console script is not installed beside this Python"
    return found


def run(*args):
    return subprocess.run([script(), *map(str, args)], capture_output=True, text=True, timeout=900,
                          stdin=subprocess.DEVNULL, check=False)


def assert_input_error(result, *words):
    assert result.returncode == 1, (result.stdout, result.stderr)
    lines = [line for line in result.stderr.strip().splitlines() if line.startswith("blendcore")]
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def midpoint_subdivision(n: int, F: np.ndarray):
    """(S, F4): S sparse (n + e, n) with new vertices = S @ old (edge midpoints appended after the
    old vertices), F4 the 4 m triangles (same orientation)."""
    edges = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    inverse = inverse.reshape(3, -1).T + n            # (m, 3): midpoint of edges 01, 12, 20
    rows = np.concatenate([np.arange(n), np.repeat(n + np.arange(len(unique)), 2)])
    cols = np.concatenate([np.arange(n), unique.ravel()])
    S = sp.csr_matrix((np.concatenate([np.ones(n), np.full(2 * len(unique), 0.5)]), (rows, cols)),
                      shape=(n + len(unique), n))
    a, b, c = F.T
    ab, bc_, ca = inverse.T
    F4 = np.concatenate([np.column_stack(t) for t in ((a, ab, ca), (ab, b, bc_), (ca, bc_, c), (ab, bc_, ca))])
    return S, F4


def rotation(axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    a = math.radians(degrees)
    return np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K


def sample(X, F, triangles, barycentric):
    return np.einsum("...nkj,nk->...nj", np.asarray(X)[..., F[triangles], :], barycentric)


@pytest.fixture(scope="module")
def remeshed(tmp_path_factory):
    """new_head.obj shuffled, rotated and in millimetres, written as OBJ, with its exact answers:
    {"path", "V", "F", "truth" (name -> (n, 3)), "on_reference" (n, 3): each vertex's true point
    on the reference neutral}."""
    sys.path.insert(0, str(SAMPLE))
    import make_new_head

    identity, identity_F = make_new_head.identity_face()
    head = bc.read_blendshapes(SAMPLE / "new_head.obj")
    reference = bc.read_blendshapes(REFERENCE)
    np.testing.assert_array_equal(identity_F, reference.triangles)  # the identity has the rig's triangles
    triangles, barycentric, _, distance = bc.closest_points(identity, identity_F, head.neutral)
    assert distance.max() < 1e-4  # the head lies on its identity's surface (6 decimals in the file)
    rng = np.random.default_rng(3)
    order = rng.permutation(head.vertex_count)            # new vertex k is head vertex order[k]
    new_index = np.empty_like(order)
    new_index[order] = np.arange(len(order))
    F = new_index[head.triangles][rng.permutation(len(head.triangles))]
    R, t = rotation([0.3, 1.0, 0.2], 30.0), np.array([20.0, -50.0, 30.0])

    def move(X):
        return CM_TO_MM * np.asarray(X)[..., order, :] @ R.T + t

    tri, bary = np.asarray(triangles)[order], np.asarray(barycentric)[order]
    truth = {name: move(sample(identity + reference[name] - reference.neutral, identity_F, triangles, barycentric))
             for name in reference.names}
    path = tmp_path_factory.mktemp("remeshed") / "new_head_moved.obj"
    bc.write_mesh(path, move(head.neutral), F)
    seen = bc.read_blendshapes(path)      # what the command sees (the rig reader, full text precision)
    V_read, F_read = seen.neutral, seen.triangles
    return {"path": path, "V": V_read, "F": F_read, "truth": truth,
            "on_reference": sample(reference.neutral, identity_F, tri, bary)}


@pytest.fixture(scope="module")
def fitted(remeshed, tmp_path_factory):
    """`blendcore transfer` of the sample rig onto the remeshed source with the default method,
    saving the correspondence it fits."""
    out = tmp_path_factory.mktemp("fitted")
    result = run("transfer", REFERENCE, remeshed["path"], "-o", out / "rig.glb", "--save-correspondence",
                 out / "corr.npz")
    return result, out


def test_transfer_fits_a_correspondence_and_reports_it(fitted, remeshed):
    result, out = fitted
    assert result.returncode == 0, result.stderr
    assert "fitting a correspondence" in result.stderr and "fit quality: residual median" in result.stderr
    assert "covered by the reference" in result.stderr
    assert "(contact-aware, correspondence fitted)" in result.stdout
    assert "contact shapes (found in the rig): eyeBlink_L, eyeBlink_R, mouthClose" in result.stdout
    rig = bc.read_blendshapes(out / "rig.glb")
    assert rig.vertex_count == len(remeshed["V"]) and len(rig) == 5
    assert (out / "corr.npz").is_file()


def test_transfer_is_close_to_the_exact_answer_and_closes_the_eyes(fitted, remeshed):
    result, out = fitted
    assert result.returncode == 0, result.stderr
    rig = bc.read_blendshapes(out / "rig.glb")
    reference = bc.read_blendshapes(REFERENCE)
    V, truth = remeshed["V"], remeshed["truth"]

    def relative(outputs):
        err = sum(((outputs[j] - truth[n]) ** 2).sum() for j, n in enumerate(reference.names))
        return math.sqrt(err / sum(((truth[n] - V) ** 2).sum() for n in reference.names))

    ours = relative(rig.targets)
    # the paper's method on this source, for scale: it hardly moves it
    paper = bc.StructureAwareTransfer(V, remeshed["F"]).transfer_many(reference.targets, reference.neutral)
    assert ours < 0.3 < relative(paper), (ours, relative(paper))
    # lid pairs that the reference closes (within 0.8 mm, 6 mm apart in its neutral), carried to
    # the source vertices whose true points are nearest to them
    blink = reference["eyeBlink_L"]
    pairs = cKDTree(blink).query_pairs(0.08, output_type="ndarray")
    pairs = pairs[np.linalg.norm(reference.neutral[pairs[:, 0]] - reference.neutral[pairs[:, 1]], axis=1) >= 0.6]
    _, nearest = cKDTree(remeshed["on_reference"]).query(reference.neutral[pairs.ravel()])
    on_source = nearest.reshape(-1, 2)

    def gap_mm(X):  # the source is in mm
        return np.linalg.norm(np.diff(X[on_source], axis=1), axis=2).mean()

    j = reference.names.index("eyeBlink_L")
    exact, ours_gap, paper_gap = gap_mm(truth["eyeBlink_L"]), gap_mm(rig["eyeBlink_L"]), gap_mm(paper[j])
    assert ours_gap < exact + 1.0 and paper_gap > exact + 2.0, (ours_gap, exact, paper_gap)


def test_a_saved_correspondence_gives_the_same_rig(fitted, remeshed, tmp_path):
    result, out = fitted
    assert result.returncode == 0, result.stderr
    again = run("transfer", REFERENCE, remeshed["path"], "-o", tmp_path / "again.glb", "--correspondence",
                out / "corr.npz")
    assert again.returncode == 0, again.stderr
    assert "fitting" not in again.stderr and f"correspondence {out / 'corr.npz'}" in again.stdout
    np.testing.assert_array_equal(bc.read_blendshapes(tmp_path / "again.glb").targets,
                                  bc.read_blendshapes(out / "rig.glb").targets)
    # and the same as the Python API through that correspondence
    corr = bc.load_correspondence(out / "corr.npz")
    reference = bc.read_blendshapes(REFERENCE)
    solver = bc.ContactAwareTransfer(remeshed["V"], remeshed["F"], reference.neutral, reference.triangles,
                                     contact_shapes=reference.select(["eyeBlink_L", "eyeBlink_R", "mouthClose"]).targets,
                                     correspondence=corr)
    np.testing.assert_allclose(bc.read_blendshapes(out / "rig.glb").targets, solver.transfer_many(reference.targets),
                               atol=1e-3)  # glTF stores float32 millimetres


def test_correspond_then_preview(remeshed, tmp_path):
    result = run("correspond", REFERENCE, remeshed["path"], "-o", tmp_path / "corr.npz")
    assert result.returncode == 0, result.stderr
    assert "fit quality" in result.stdout and (tmp_path / "corr.npz").is_file()
    corr = bc.load_correspondence(tmp_path / "corr.npz")
    assert np.asarray(corr.barycentric).shape == (len(remeshed["V"]), 3)
    # the similarity: millimetres over centimetres (times the head's size over the reference's)
    assert 0.8 * CM_TO_MM < float(corr.scale) < 1.2 * CM_TO_MM
    shown = run("preview", remeshed["path"], "--correspondence", tmp_path / "corr.npz", "-o", tmp_path / "fit.png")
    assert shown.returncode == 0, shown.stderr
    assert (tmp_path / "fit.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "distance to its surface median" in shown.stdout
    assert_input_error(run("correspond", REFERENCE, remeshed["path"], "-o", tmp_path / "corr.txt"), ".npz")


def test_a_correspondence_for_other_meshes_is_refused(fitted, tmp_path):
    result, out = fitted
    assert result.returncode == 0, result.stderr
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", "--correspondence",
                           out / "corr.npz"), "corr.npz", "source vertices")
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", "--correspondence",
                           tmp_path / "missing.npz"), "missing.npz")
    assert not (tmp_path / "x.glb").exists()


def sphere(subdivisions: int = 3, radius: float = 9.0):
    """An icosphere (V, F) of roughly the face's size."""
    p = (1 + 5 ** 0.5) / 2
    V = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
                  [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], float)
    F = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4], [11, 10, 2],
                  [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5],
                  [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]])
    for _ in range(subdivisions):
        S, F = midpoint_subdivision(len(V), F)
        V = S @ V
    return radius * V / np.linalg.norm(V, axis=1, keepdims=True), F


def test_a_source_that_is_not_a_face_exits_1_with_the_reason(tmp_path):
    V, F = sphere()
    bc.write_mesh(tmp_path / "ball.obj", V, F)
    result = run("transfer", REFERENCE, tmp_path / "ball.obj", "-o", tmp_path / "x.glb")
    assert_input_error(result, "ball.obj", "correspondence fit failed", "--force")
    assert not (tmp_path / "x.glb").exists()
    debug = run("--debug", "transfer", REFERENCE, tmp_path / "ball.obj", "-o", tmp_path / "x.glb")
    assert debug.returncode != 0 and "Traceback" in debug.stderr
    forced = run("transfer", REFERENCE, tmp_path / "ball.obj", "-o", tmp_path / "x.glb", "--force")
    assert forced.returncode == 0, forced.stderr
    assert bc.read_blendshapes(tmp_path / "x.glb").vertex_count == len(V)


def test_a_source_of_the_reference_topology_in_mm_and_rotated_gives_the_moved_rig(tmp_path):
    """Same vertices and triangles, another pose and unit: the CLI aligns the two neutrals and
    transfers in the reference's frame, so the rig is (nearly) the unmoved source's rig, moved;
    the paper's method gives something else."""
    source = bc.read_blendshapes(SOURCE)
    R, t = rotation([0.3, 1.0, 0.2], 30.0), np.array([20.0, -50.0, 30.0])
    moved = bc.BlendshapeSet.from_triangles(CM_TO_MM * source.neutral @ R.T + t, source.triangles)
    bc.write_blendshapes(tmp_path / "moved.obj", moved)
    plain = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "plain.glb")
    turned = run("transfer", REFERENCE, tmp_path / "moved.obj", "-o", tmp_path / "turned.glb")
    assert plain.returncode == 0 and turned.returncode == 0, turned.stderr
    # the similarity between the two neutrals (another identity: not exactly x10 and 30 deg)
    assert "another pose or unit (scale " in turned.stderr and "transferring in the reference's frame" in turned.stderr
    assert "in the reference's frame" in turned.stdout and "fitting" not in turned.stderr
    a = bc.read_blendshapes(tmp_path / "plain.glb")
    b = bc.read_blendshapes(tmp_path / "turned.glb")
    expected = CM_TO_MM * a.targets @ R.T + t
    motion = CM_TO_MM * np.linalg.norm(a.targets - a.neutral[None])
    # up to the small residual similarity between the two identities, which the plain source is
    # transferred without (and float32 files)
    assert np.linalg.norm(b.targets - expected) / motion < 0.05
    # the paper's method is not equivariant: the same check fails for it
    p1 = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "p1.glb", "--method", "structure-aware")
    p2 = run("transfer", REFERENCE, tmp_path / "moved.obj", "-o", tmp_path / "p2.glb", "--method", "structure-aware")
    assert p1.returncode == 0 and p2.returncode == 0
    c, d = bc.read_blendshapes(tmp_path / "p1.glb"), bc.read_blendshapes(tmp_path / "p2.glb")
    assert np.linalg.norm(d.targets - (CM_TO_MM * c.targets @ R.T + t)) / (
        CM_TO_MM * np.linalg.norm(c.targets - c.neutral[None])) > 0.1
