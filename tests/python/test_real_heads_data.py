"""The development set of real heads (data/realheads/realheads.py) and the benchmark's measures
(benchmarks/real_head_measures.py): each head builds, is what it claims to be, carries its
measurement points to the right features; variants are exact transforms; the measures give the
hand-derivable answers. The dense scan (2 s to build) is built once and only by the tests that
need it; the low-poly head needs pymeshlab (skipped without it)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "data" / "realheads"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import real_head_measures as measure  # noqa: E402
import realheads  # noqa: E402

#: (least, most) vertices each head may have
VERTEX_RANGES = {
    "mh-body": (13380, 13380), "mh-body-parts": (14000, 14300), "mh-head": (4000, 4700),
    "mh-head-parts": (4700, 5500), "mh-face-mask": (1500, 3000), "mh-low-poly": (2000, 3000),
    "mh-dense-scan": (200_000, 400_000), "mediapipe-face": (468, 468),
}
CHEAP = [n for n in realheads.QUICK_NAMES if n != "mh-low-poly"]


def has_pymeshlab() -> bool:
    try:
        import pymeshlab  # noqa: F401
    except ImportError:
        return False
    return True


def build(name):
    if name == "mh-low-poly" and not has_pymeshlab():
        pytest.skip("mh-low-poly needs pymeshlab")
    return realheads.build(name)


def mm(head, x):
    return x * head.mm_per_unit


# --- every head ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(realheads.QUICK_NAMES))
def test_head_builds_finite_with_its_claimed_size(name):
    head = build(name)
    V, F = head.vertices, head.triangles
    assert V.dtype == np.float64 and V.ndim == 2 and V.shape[1] == 3 and np.isfinite(V).all()
    assert F.dtype == np.int32 and F.shape[1] == 3 and F.min() >= 0 and F.max() < len(V)
    assert len(np.unique(F)) == len(V), "every vertex is used by a triangle"
    base = head.base or name
    low, high = VERTEX_RANGES.get(base, VERTEX_RANGES["mh-head"])
    assert low <= len(V) <= high
    assert head.skin.shape == (len(V),) and head.skin.any()
    for pairs in (*head.lids.values(), head.lips):
        assert pairs.shape == (3, 2) and (pairs >= 0).all() and (pairs < len(V)).all()


def test_whole_body_is_a_body_and_parts_are_separate():
    body, parts = realheads.build("mh-body"), realheads.build("mh-body-parts")
    assert 1600 < mm(body, np.ptp(body.vertices[:, 1])) < 1750      # a person, not a head
    assert parts.skin.sum() == body.vertex_count
    # the parts are other components: no triangle joins a skin vertex to a part vertex
    mixed = parts.skin[parts.triangles].any(axis=1) & ~parts.skin[parts.triangles].all(axis=1)
    assert not mixed.any()
    assert parts.vertex_count - body.vertex_count == 72 + 72 + 68 + 68 + 226 + 65 + 60 + 65 + 60


def test_head_is_cut_below_the_neck_and_the_mask_is_narrower_than_the_reference_face():
    head, mask = realheads.build("mh-head"), realheads.build("mh-face-mask")
    assert 230 < mm(head, np.ptp(head.vertices[:, 1])) < 300           # crown to neck
    assert 150 < mm(head, np.ptp(head.vertices[:, 0])) < 200           # ear to ear
    import blendcore as bc
    ref_V, _ = bc.read_mesh(str(realheads.REFERENCE_NEUTRAL))
    ref_extent = np.ptp(ref_V, axis=0) * realheads.REFERENCE_MM_PER_UNIT
    mask_extent = mm(mask, np.ptp(mask.vertices, axis=0))
    assert (mask_extent[:2] < 0.75 * ref_extent[:2]).all()


@pytest.mark.parametrize("name", CHEAP)
def test_lid_pairs_are_upper_over_lower_at_the_stated_neutral_opening(name):
    head = realheads.build(name)
    V = head.vertices
    expected = 6.35 if name.startswith("mediapipe") else 8.95    # mm, README
    for eye in ("left", "right"):
        p = head.lids[eye]
        assert ((V[p[:, 0]] - V[p[:, 1]]) @ head.up > 0).all(), f"{eye}: upper lid not above lower"
        opening = mm(head, measure.mean_pair_distance(V, p))
        tolerance = 0.25 if realheads.build(head.base or name).kind == "makehuman macro character" else 0.05
        assert opening == pytest.approx(expected, rel=tolerance)
    lips = mm(head, measure.mean_pair_distance(V, head.lips))
    assert lips == pytest.approx(5.69 if name.startswith("mediapipe") else 1.78, rel=0.35)


@pytest.mark.parametrize("name", CHEAP)
def test_left_eye_is_on_the_characters_left_and_the_nose_tip_is_most_forward(name):
    head = realheads.build(name)
    V = head.vertices
    side = np.cross(head.up, head.forward)                 # the character's left (+x for y up, +z forward)
    left = V[head.lids["left"].ravel()].mean(axis=0)
    right = V[head.lids["right"].ravel()].mean(axis=0)
    assert (left - right) @ side > 0
    size = measure.face_size(V, head.lids)
    lips = V[head.lips.ravel()].mean(axis=0)
    near_midline = (np.linalg.norm(V - lips, axis=1) < 1.5 * size) & (np.abs((V - lips) @ side) < 0.1 * size)
    forward = V @ head.forward
    assert mm(head, forward[near_midline].max() - forward[head.nose_tip]) < 1.5
    assert abs(mm(head, (V[head.nose_tip] - 0.5 * (left + right)) @ side)) < 2.0   # on the midline


def test_macro_characters_are_base_plus_target_on_the_head_topology():
    head = realheads.build("mh-head")
    index, offsets = realheads.read_target("african-male-child")
    base_V, _ = realheads.makehuman_base()
    moved = base_V.copy()
    moved[index] += offsets
    child = realheads.build("mh-african-male-child")
    np.testing.assert_array_equal(child.triangles, head.triangles)
    used = np.flatnonzero(realheads.compact(base_V, realheads.head_triangles())[2] >= 0)
    np.testing.assert_array_equal(child.vertices, moved[used])
    assert not np.allclose(child.vertices, head.vertices)


# --- variants ----------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", realheads.VARIANTS)
def test_variants_are_exact_transforms_keeping_indices(kind):
    base = realheads.build("mh-head")
    head = realheads.build(f"mh-head-{kind}")
    T = head.transform
    np.testing.assert_array_equal(head.vertices, base.vertices @ T.T)
    np.testing.assert_array_equal(head.triangles, base.triangles)
    assert head.lips.tolist() == base.lips.tolist() and head.nose_tip == base.nose_tip
    scale = abs(np.linalg.det(T)) ** (1 / 3)
    R = T / scale
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    # the same head in millimetres, whatever the unit
    assert head.mm_per_unit * scale == pytest.approx(base.mm_per_unit, rel=1e-12)
    expected = {"micrometres": np.eye(3), "metres": np.eye(3), "z-up": [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
                "facing-minus-z": np.diag([-1.0, 1, -1]), "mirrored": np.diag([-1.0, 1, 1])}[kind]
    np.testing.assert_allclose(R, expected, atol=1e-15)
    if kind == "mirrored":
        assert np.linalg.det(R) < 0
        assert head.lids["left"].tolist() == base.lids["right"].tolist()
    else:
        assert np.linalg.det(R) > 0
        assert head.lids["left"].tolist() == base.lids["left"].tolist()
    np.testing.assert_allclose(head.up, R @ base.up)
    if kind == "z-up":
        np.testing.assert_allclose(head.up, [0, 0, 1], atol=1e-15)
    if kind == "facing-minus-z":
        np.testing.assert_allclose(head.forward, [0, 0, -1], atol=1e-15)


def test_bad_arguments_are_value_errors_naming_them():
    with pytest.raises(ValueError, match="name"):
        realheads.build("ict-head")
    with pytest.raises(ValueError, match="kind"):
        realheads.variant(realheads.build("mh-head"), "sideways")
    with pytest.raises(ValueError, match="head"):
        realheads.variant("mh-head", "metres")
    with pytest.raises(ValueError, match="weight"):
        realheads.makehuman_character("asian-male-young", weight=2.0)
    with pytest.raises(ValueError, match="name"):
        realheads.read_target("martian")


def test_builds_are_deterministic_and_read_only():
    a = realheads.build("mh-face-mask")
    b = realheads.makehuman_face_mask()
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.triangles, b.triangles)
    with pytest.raises(ValueError):
        a.vertices[0, 0] = 1.0


# --- the reference's points --------------------------------------------------------------------
def test_reference_points_are_on_the_reference_lids_lips_and_nose():
    import blendcore as bc
    V, _ = bc.read_mesh(str(realheads.REFERENCE_NEUTRAL))
    blink_L, _ = bc.read_mesh(str(realheads.REFERENCE_NEUTRAL.parent / "eyeBlink_L.obj"))
    lids, lips, nose = realheads.reference_points()
    for eye in ("left", "right"):
        p = lids[eye]
        assert (V[p[:, 0], 1] > V[p[:, 1], 1]).all()
    assert (V[lids["left"].ravel(), 0] > 0).all() and (V[lids["right"].ravel(), 0] < 0).all()
    assert measure.opening_ratio(V, blink_L, lids["left"]) == pytest.approx(0.14, abs=0.02)
    assert measure.opening_ratio(V, blink_L, lids["right"]) == pytest.approx(1.0, abs=1e-4)   # the other eye stays open
    landmarks = np.array((ROOT / "data" / "ict" / "landmarks.txt").read_text().split(), dtype=int)
    assert lips.tolist() == [[landmarks[61], landmarks[67]], [landmarks[62], landmarks[66]],
                             [landmarks[63], landmarks[65]]]
    midline = np.abs(V[:, 0]) < 0.3
    assert nose == np.flatnonzero(midline)[np.argmax(V[midline, 2])]


# --- the dense scan ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dense():
    return realheads.build("mh-dense-scan")


def edge_use_counts(F):
    """How many triangles use each edge (edges as one integer key each, for speed)."""
    E = np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]).astype(np.int64), axis=1)
    return np.unique(E[:, 0] * (int(F.max()) + 1) + E[:, 1], return_counts=True)[1]


def test_dense_scan_is_dense_noisy_holed_and_not_quite_manifold(dense):
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    head = realheads.build("mh-head")
    assert 200_000 <= dense.vertex_count <= 400_000
    # Loop keeps the old vertices first, so the measurement points are among them
    points = np.concatenate([dense.lids["left"], dense.lids["right"], dense.lips]).ravel()
    assert points.max() < head.vertex_count
    counts = edge_use_counts(dense.triangles)
    assert (counts > 2).sum() >= 1, "a non-manifold edge"
    head_boundary = (edge_use_counts(head.triangles) == 1).sum()
    # the neck's boundary, subdivided 3 times, is 8 times as long; holes and the shard add to it
    assert (counts == 1).sum() > 8 * head_boundary + 5 * 6
    F = dense.triangles
    graph = coo_matrix((np.ones(2 * len(F)), (np.r_[F[:, 0], F[:, 1]], np.r_[F[:, 1], F[:, 2]])),
                       shape=(dense.vertex_count,) * 2)
    assert connected_components(graph, directed=False)[0] >= 2, "a separate shard"
    # noise of 0.1 mm per axis: the subdivided surface is rough at that scale, the lids still 9 mm open
    assert mm(dense, measure.mean_pair_distance(dense.vertices, dense.lids["left"])) == pytest.approx(8.95, rel=0.1)


# --- the measures on hand-made cases -----------------------------------------------------------
def grid(n=8):
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    F = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            F += [(a, a + 1, a + n + 1), (a, a + n + 1, a + n)]
    return V, np.array(F)


def rotation(axis, degrees):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    t = np.radians(degrees)
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * K @ K


def test_two_points_closing_give_ratio_zero_and_half_way_one_half():
    neutral = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    assert measure.opening_ratio(neutral, np.zeros((2, 3)), [[0, 1]]) == 0.0
    assert measure.opening_ratio(neutral, 0.5 * neutral, [[0, 1]]) == pytest.approx(0.5)
    assert measure.mean_pair_distance(neutral, [[0, 1], [1, 0]]) == pytest.approx(2.0)
    with pytest.raises(ValueError, match="pairs"):
        measure.opening_ratio(neutral, neutral, [0, 1])


def test_a_rigid_motion_has_no_roughness_no_flips_no_stretch():
    V, F = grid()
    V[:, 2] = 0.3 * np.sin(3 * V[:, 0]) * np.cos(2 * V[:, 1])          # curved, so a bad measure shows it
    moved = V @ rotation([1, 2, 3], 70).T + [5.0, -2.0, 1.0]
    assert measure.roughness(V, moved, F, size=1.0) == pytest.approx(0.0, abs=1e-9)
    assert measure.flipped_triangles(V, moved, F) == 0
    assert measure.max_edge_stretch(V, moved, F) == pytest.approx(1.0, abs=1e-12)
    assert measure.roughness(V, V, F, size=1.0) == 0.0


def test_flipped_and_stretched_triangles_are_counted():
    V, F = grid()
    mirrored = V * [1.0, 1.0, -1.0]              # flat in z: the mirror turns no normal
    assert measure.flipped_triangles(V, mirrored, F) == 0
    folded = V.copy()
    folded[:, 0] *= -1.0                         # x -> -x turns every normal over
    assert measure.flipped_triangles(V, folded, F) == len(F)
    stretched = V * [3.0, 1.0, 1.0]
    assert measure.max_edge_stretch(V, stretched, F) == pytest.approx(3.0)


def test_roughness_is_low_for_a_smooth_bend_high_for_noise_and_resolution_independent():
    coarse, Fc = grid(12)
    fine, Ff = grid(36)

    def bend(V):
        out = V.copy()
        out[:, 2] += 0.2 * np.sin(np.pi * V[:, 0])
        return out
    smooth_coarse = measure.roughness(coarse, bend(coarse), Fc, size=1.0)
    smooth_fine = measure.roughness(fine, bend(fine), Ff, size=1.0)
    assert smooth_fine == pytest.approx(smooth_coarse, rel=0.2)
    noisy = bend(fine)
    noisy[:, 2] += np.random.default_rng(0).normal(scale=0.01, size=len(fine))
    assert measure.roughness(fine, noisy, Ff, size=1.0) > 3 * smooth_fine


def test_face_size_is_the_distance_between_the_eyes():
    V = np.array([[-3.0, 0, 0], [-3.0, 1, 0], [3.0, 0, 0], [3.0, 1, 0]])
    lids = {"right": np.array([[1, 0]]), "left": np.array([[3, 2]])}
    assert measure.face_size(V, lids) == pytest.approx(6.0)


def test_low_poly_keeps_the_measurement_vertices_where_they_were_and_is_deterministic():
    if not has_pymeshlab():
        pytest.skip("mh-low-poly needs pymeshlab")
    head, low = realheads.build("mh-head"), realheads.build("mh-low-poly")
    for a, b in ((head.lids["left"], low.lids["left"]), (head.lids["right"], low.lids["right"]),
                 (head.lips, low.lips), (head.nose_tip, low.nose_tip)):
        np.testing.assert_array_equal(low.vertices[b], head.vertices[a])
    again = realheads.makehuman_low_poly()
    np.testing.assert_array_equal(again.vertices, low.vertices)
    np.testing.assert_array_equal(again.triangles, low.triangles)


# --- the benchmark's judgement -----------------------------------------------------------------
def test_the_reference_meets_its_own_targets_and_a_rig_that_does_not_move_fails_them():
    import blendcore as bc
    import real_heads

    ref = real_heads.reference_figures(bc)
    assert ref.blink["left"] == pytest.approx(0.14, abs=0.01) and ref.blink["right"] == pytest.approx(0.14, abs=0.01)
    assert ref.nose_mm == pytest.approx(0.5, abs=0.1)
    assert all(real_heads.judge(ref, ref).values())
    rig = bc.read_blendshapes(real_heads.REFERENCE)
    lids, lips, nose = realheads.reference_points()
    still = real_heads.measure_rig(rig.neutral, np.asarray(rig.triangles), {n: rig.neutral for n in real_heads.SHAPES},
                                   lids, lips, nose, realheads.REFERENCE_MM_PER_UNIT)
    verdict = real_heads.judge(still, ref)
    assert not verdict["blink"] and not verdict["jaw"]
    assert verdict["nose"] and verdict["flips"] and verdict["rough"]     # nothing moved: nothing wrong there
