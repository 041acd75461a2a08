"""blendcore.contact_shapes (over the core's contact_pair_counts): the targets that close lids or
lips, found from the rig in any unit, checked against brute-force pair counts, scipy's k-d tree
and connected components, and on the ICT rig."""

import numpy as np
import pytest

import blendcore as bc
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from blendcore.contact_shapes import contact_pair_count, find_contact_shapes, guess_unit_mm
from conftest import FACE_VERTICES, SAMPLE, grid

ICT_CONTACT_SHAPES = ["eyeBlink_L", "eyeBlink_R", "mouthClose", "mouthRollLower", "mouthRollUpper",
                      "mouthShrugLower"]


def brute_force_count(neutral, target, close, apart, component=None):
    d_target = np.linalg.norm(target[:, None] - target[None], axis=2)
    d_neutral = np.linalg.norm(neutral[:, None] - neutral[None], axis=2)
    hit = np.triu((d_target <= close) & (d_neutral >= apart), k=1)
    if component is not None:
        hit &= component[:, None] == component[None]
    return int(hit.sum())


def scipy_count(neutral, target, F, close, apart):
    """The independent reference: scipy's k-d tree pairs, scipy's connected components."""
    edges = np.concatenate([F[:, [0, 1]], F[:, [1, 2]]])
    graph = sp.coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(len(neutral),) * 2)
    component = connected_components(graph, directed=False)[1]
    pairs = cKDTree(target).query_pairs(close, output_type="ndarray")
    if len(pairs) == 0:
        return 0
    keep = np.linalg.norm(neutral[pairs[:, 0]] - neutral[pairs[:, 1]], axis=1) >= apart
    keep &= component[pairs[:, 0]] == component[pairs[:, 1]]
    return int(keep.sum())


def eye_region(rig):
    """The vertices within 3 cm of the lid the blink closes most, and their triangles."""
    blink = rig["eyeBlink_L"]
    centre = rig.neutral[np.argmax(np.linalg.norm(blink - rig.neutral, axis=1))]
    near = np.flatnonzero(np.linalg.norm(rig.neutral - centre, axis=1) < 3.0)
    inside = np.isin(rig.triangles, near).all(axis=1)
    renumber = np.full(rig.vertex_count, -1)
    renumber[near] = np.arange(len(near))
    return near, renumber[rig.triangles[inside]]


def test_pair_count_matches_brute_force_on_the_eye_region():
    rig = bc.read_blendshapes(SAMPLE / "reference")
    near, F = eye_region(rig)
    assert 300 < len(near) < 3000
    blink = rig["eyeBlink_L"]
    _, component = connected_components(
        sp.coo_matrix((np.ones(2 * len(F)), (np.r_[F[:, 0], F[:, 1]], np.r_[F[:, 1], F[:, 2]])),
                      shape=(len(near),) * 2), directed=False)
    for close, apart in ((0.08, 0.6), (0.1, 0.2), (0.05, 0.3)):
        want = brute_force_count(rig.neutral[near], blink[near], close, apart, component)
        assert contact_pair_count(rig.neutral[near], blink[near], F, close, apart) == want
    assert brute_force_count(rig.neutral[near], blink[near], 0.08, 0.6, component) >= 5


def test_pair_counts_match_scipy_on_every_ict_target(ict):
    """All 53 targets of the whole head (56 components), at the default and at looser thresholds."""
    for close, apart in ((0.08, 0.6), (0.2, 0.5)):
        counts = bc.contact_pair_counts(ict.neutral, ict.F, ict.expressions, close, apart)
        assert counts.dtype == np.int64 and counts.shape == (len(ict.expressions),)
        want = [scipy_count(ict.neutral.astype(float), t.astype(float), ict.F, close, apart) for t in ict.expressions]
        assert counts.tolist() == want
        assert sum(c > 0 for c in want) >= 6  # the comparison is not between zeros


def test_pair_counts_do_not_depend_on_threads(ict):
    args = (ict.neutral, ict.F, ict.expressions, 0.2, 0.5)
    one = bc.contact_pair_counts(*args, threads=1)
    assert np.array_equal(one, bc.contact_pair_counts(*args, threads=2))
    assert np.array_equal(one, bc.contact_pair_counts(*args, threads=7))


def test_the_sample_rig():
    rig = bc.read_blendshapes(SAMPLE / "reference")
    found = find_contact_shapes(rig.neutral, rig.triangles, rig.targets, rig.names)
    assert found.names == ["eyeBlink_L", "eyeBlink_R", "mouthClose"]
    assert found.unit_mm == 10.0 and found.unit_guessed
    assert found.close == pytest.approx(0.08) and found.apart == pytest.approx(0.6)
    assert "jawOpen" not in found.pair_counts or found.pair_counts["jawOpen"] < 5


@pytest.mark.parametrize("scale, unit_mm", [(10.0, 1.0), (0.01, 1000.0), (1.0, 10.0)])
def test_units_are_guessed_from_the_size(ict, scale, unit_mm):
    V = ict.neutral[:FACE_VERTICES] * scale
    targets = ict.expressions[:, :FACE_VERTICES] * scale
    assert guess_unit_mm(V) == unit_mm
    found = find_contact_shapes(V, ict.face_F, targets, ict.expression_names)
    assert found.names == ICT_CONTACT_SHAPES
    # the thresholds are physical: 0.8 mm and 6 mm in the rig's unit
    assert found.close == pytest.approx(0.8 / unit_mm) and found.apart == pytest.approx(6.0 / unit_mm)


def test_a_wrong_unit_finds_other_shapes(ict):
    V, targets = ict.neutral[:FACE_VERTICES], ict.expressions[:, :FACE_VERTICES]
    # told millimetres, a centimetre rig's thresholds are 10x too small: no blink closes to 0.08 mm
    assert find_contact_shapes(V, ict.face_F, targets, ict.expression_names, unit_mm=1.0).names == []


def test_the_whole_head_finds_the_same_shapes(ict):
    """Eyelashes and eyeballs are other components: pairs between them are not lid contact."""
    found = find_contact_shapes(ict.neutral, ict.F, ict.expressions, ict.expression_names)
    assert found.names == ICT_CONTACT_SHAPES


def test_pairs_of_two_components_are_no_contact():
    V, F = grid(4, 4, wave=0.0)
    V = V * 100.0                                        # a 100 mm plate
    top = V + [0.0, 0.0, 20.0]                           # a second plate 20 units above
    neutral = np.concatenate([V, top])
    both_F = np.concatenate([F, F + len(V)])
    target = np.concatenate([V, V + [0.0, 0.0, 0.01]])   # the target presses them together
    joined = np.concatenate([F, F + len(V), [[0, len(V), 1]]])  # a triangle joins the two plates
    assert contact_pair_count(neutral, target, joined, 0.1, 5.0) == len(V)
    assert contact_pair_count(neutral, target, both_F, 0.1, 5.0) == 0
    found = find_contact_shapes(neutral, both_F, target[None], ["press"], unit_mm=1.0, min_pairs=1)
    assert found.names == [] and found.pair_counts == {}
    # one folded surface: the same press is a contact
    found = find_contact_shapes(neutral, joined, target[None], ["press"], unit_mm=1.0, min_pairs=1)
    assert found.names == ["press"] and found.pair_counts["press"] >= len(V) - 2


def test_bad_input():
    rig = bc.read_blendshapes(SAMPLE / "reference")
    args = (rig.neutral, rig.triangles, rig.targets, rig.names)
    with pytest.raises(ValueError, match="targets"):
        find_contact_shapes(rig.neutral, rig.triangles, rig.targets[:, :10], rig.names)
    with pytest.raises(ValueError, match="names"):
        find_contact_shapes(rig.neutral, rig.triangles, rig.targets, rig.names[:2])
    with pytest.raises(ValueError, match="unit_mm"):
        find_contact_shapes(*args, unit_mm=-1.0)
    with pytest.raises(ValueError, match="close_mm"):
        find_contact_shapes(*args, close_mm=5.0, apart_mm=1.0)
    with pytest.raises(ValueError, match="min_pairs"):
        find_contact_shapes(*args, min_pairs=0)
    with pytest.raises(ValueError, match="coincide"):
        guess_unit_mm(np.ones((4, 3)))
    bad = rig.targets.copy()
    bad[1, 5, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite"):
        find_contact_shapes(rig.neutral, rig.triangles, bad, rig.names)
    V, F = rig.neutral, rig.triangles
    with pytest.raises(ValueError, match=r"targets\[1\] has non-finite"):
        bc.contact_pair_counts(V, F, bad, 0.1, 0.5)
    with pytest.raises(ValueError, match="targets"):
        bc.contact_pair_counts(V, F, rig.targets[:, :10], 0.1, 0.5)
    with pytest.raises(ValueError, match="close and apart"):
        bc.contact_pair_counts(V, F, rig.targets, 0.5, 0.1)
    with pytest.raises(ValueError, match="close and apart"):
        bc.contact_pair_counts(V, F, rig.targets, 0.0, 0.1)
    with pytest.raises(ValueError, match="too small"):
        bc.contact_pair_counts(V, F, rig.targets, 1e-300, 0.1)
    with pytest.raises(ValueError, match="F"):
        bc.contact_pair_counts(V, F + len(V), rig.targets, 0.1, 0.5)
