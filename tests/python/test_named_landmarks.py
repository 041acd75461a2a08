"""Named landmarks (blendcore.named_landmarks): the shipped ICT vertices are on the features they
name (checked on the mesh's geometry, not against the file they came from), the names map onto
fit_correspondence's landmark pairs, bad names and indices are refused naming them, and a fit of
the sample head of another topology with named landmarks puts each named reference point on its
source vertex."""

import numpy as np
import pytest

import blendcore as bc
from blendcore import named_landmarks as nl
from conftest import ICT, SAMPLE


@pytest.fixture(scope="module")
def reference():
    return bc.read_blendshapes(SAMPLE / "reference")


@pytest.fixture(scope="module")
def head():
    return bc.read_blendshapes(SAMPLE / "new_head.obj")


@pytest.fixture(scope="module")
def head_landmarks():
    """The sample head's named landmarks, from its 68 Multi-PIE ones."""
    return nl.from_multi_pie(np.array((SAMPLE / "new_head_landmarks.txt").read_text().split(), dtype=np.int64))


def vertex_normals(V, F):
    N = np.zeros_like(V)
    face = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    for k in range(3):
        np.add.at(N, F[:, k], face)
    return N / np.linalg.norm(N, axis=1, keepdims=True)


# --- the shipped ICT landmarks -----------------------------------------------------------
def test_the_set_is_eight_names_in_order_with_their_multi_pie_indices():
    assert nl.LANDMARK_NAMES == ("eye_outer_right", "eye_inner_right", "eye_inner_left", "eye_outer_left",
                                 "nose_tip", "mouth_corner_right", "mouth_corner_left", "chin")
    assert set(nl.MULTI_PIE_INDEX) == set(nl.LANDMARK_NAMES)
    shipped = nl.ict_reference_landmarks()
    assert tuple(shipped) == nl.LANDMARK_NAMES
    # the same vertices as the 68 Multi-PIE landmarks of data/ict at those indices
    assert shipped == nl.from_multi_pie(np.array((ICT / "landmarks.txt").read_text().split(), dtype=np.int64))


def test_the_shipped_positions_are_the_reference_neutrals(reference):
    for name, index in nl.ict_reference_landmarks().items():
        np.testing.assert_allclose(nl.ict_reference_positions()[name], reference.neutral[index], atol=1e-6)


def test_the_shipped_ict_landmarks_are_on_their_features(reference):
    """ICT looks down +z with y up, so the character's right is -x."""
    V, F = reference.neutral, reference.triangles
    at = {name: V[index] for name, index in nl.ict_reference_landmarks().items()}
    N = vertex_normals(V, F)
    normal = {name: N[index] for name, index in nl.ict_reference_landmarks().items()}
    eye_distance = np.linalg.norm(at["eye_outer_right"] - at["eye_outer_left"])
    # right and left: the character's own, the right ones at -x, mirror images of the left ones
    for part in ("eye_outer", "eye_inner", "mouth_corner"):
        right, left = at[f"{part}_right"], at[f"{part}_left"]
        assert right[0] < -1.0 and left[0] > 1.0, part
        np.testing.assert_allclose(right * [-1, 1, 1], left, atol=0.05 * eye_distance, err_msg=part)
    # the eyes: outer corners further out and further back than the inner ones, above the nose tip
    assert at["eye_outer_left"][0] > at["eye_inner_left"][0] + 1.5
    assert at["eye_outer_left"][2] < at["eye_inner_left"][2]
    assert min(at[n][1] for n in ("eye_outer_right", "eye_inner_left")) > at["nose_tip"][1] + 2.0
    # the nose tip: on the midline, within 0.5 mm of the face's frontmost z and 5 mm of that point
    front = V[np.argmax(V[:, 2])]
    assert abs(at["nose_tip"][0]) < 0.05 and front[2] - at["nose_tip"][2] < 0.05
    assert np.linalg.norm(at["nose_tip"] - front) < 0.5
    # the mouth corners: below the nose, 4-6 cm apart (an adult mouth)
    assert at["mouth_corner_left"][1] < at["nose_tip"][1] - 2.5
    assert 4.0 < np.linalg.norm(at["mouth_corner_left"] - at["mouth_corner_right"]) < 6.0
    # the chin: on the midline below the mouth, on the front of the chin, not under it on the neck:
    # within 2 cm of the chin's most prominent point (the frontmost midline point below the lower
    # lip), facing forwards, and well in front of the neck's surface below it
    chin = at["chin"]
    assert abs(chin[0]) < 0.05 and chin[1] < at["mouth_corner_left"][1] - 3.0
    midline = np.nonzero((np.abs(V[:, 0]) < 1e-3) & (V[:, 1] < at["mouth_corner_left"][1] - 1.5))[0]
    pogonion = V[midline[np.argmax(V[midline, 2])]]
    assert np.linalg.norm(chin - pogonion) < 2.0
    assert normal["chin"][2] > 0.5 and chin[2] > pogonion[2] - 1.0
    neck = midline[V[midline, 1] < chin[1] - 2.0]
    assert len(neck) and chin[2] > V[neck, 2].max() + 3.0  # the neck's front is 5 cm behind the chin


def test_the_reference_is_recognised_as_ict_in_any_unit_and_pose(reference, head, ict):
    V = reference.neutral
    assert nl.is_ict_reference(V)
    c, s = np.cos(0.7), np.sin(0.7)
    R = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    assert nl.is_ict_reference(1000.0 * V @ R.T + 5.0)   # metres to … any unit, turned, moved
    for mode in range(3):  # ICT identities of the face region's mesh (two standard deviations out)
        assert nl.is_ict_reference(ict.identity({mode: 2.0})[:nl.ICT_FACE_VERTEX_COUNT]), mode
    assert not nl.is_ict_reference(reference.targets[reference.names.index("jawOpen")])  # the chin moved
    assert not nl.is_ict_reference(V[::-1])              # its vertices in another order
    assert not nl.is_ict_reference(head.neutral)         # another mesh
    rng = np.random.default_rng(0)
    assert not nl.is_ict_reference(V + rng.normal(scale=2.0, size=V.shape))


# --- the API -----------------------------------------------------------------------------
def test_landmark_pairs_take_ict_defaults_and_any_three_or_more_names(reference, head_landmarks):
    ict = nl.ict_reference_landmarks()
    some = {n: head_landmarks[n] for n in ("chin", "nose_tip", "eye_outer_left")}
    src, ref = nl.landmark_pairs(some, 7911, reference.neutral)
    # in the set's order, whatever the dict's
    assert src.tolist() == [head_landmarks[n] for n in ("eye_outer_left", "nose_tip", "chin")]
    assert ref.tolist() == [ict[n] for n in ("eye_outer_left", "nose_tip", "chin")]
    assert src.dtype == ref.dtype == np.int64
    src, ref = nl.landmark_pairs(some, 7911, reference.neutral, {"chin": 1, "nose_tip": 2, "eye_outer_left": 3,
                                                                 "mouth_corner_left": 4})
    assert ref.tolist() == [3, 2, 1]


@pytest.mark.parametrize("landmarks, reference_landmarks, message", [
    ({"nose": 1, "chin": 2, "eye_outer_left": 3}, None,
     r"landmarks: unknown landmark name 'nose'; the names are eye_outer_right, .*, chin"),
    ({"nose_tip": 1, "chin": 2}, None, r"landmarks: 2 landmarks given, at least 3"),
    ({"nose_tip": 1, "chin": 7911, "eye_outer_left": 3}, None,
     r"landmarks\['chin'\]: vertex 7911 is out of range for a mesh of 7911 vertices"),
    ({"nose_tip": -1, "chin": 2, "eye_outer_left": 3}, None, r"landmarks\['nose_tip'\]: vertex -1 is out of range"),
    ({"nose_tip": 1.5, "chin": 2, "eye_outer_left": 3}, None, r"landmarks\['nose_tip'\] must be a vertex index"),
    ({"nose_tip": True, "chin": 2, "eye_outer_left": 3}, None, r"landmarks\['nose_tip'\] must be a vertex index"),
    ({"nose_tip": 2, "chin": 2, "eye_outer_left": 3}, None, r"landmarks: 'nose_tip' and 'chin' are both vertex 2"),
    ([1, 2, 3], None, r"landmarks must be a dict"),
    ({"nose_tip": 1, "chin": 2, "eye_outer_left": 3}, {"nose_tip": 1, "chin": 2},
     r"reference_landmarks: 2 landmarks given"),
    ({"nose_tip": 1, "chin": 2, "eye_outer_left": 3}, {"nose_tip": 1, "chin": 2, "eye_outer_right": 3},
     r"reference_landmarks has no eye_outer_left"),
    ({"nose_tip": 1, "chin": 2, "eye_outer_left": 3}, {"nose_tip": 1, "chin": 9409, "eye_outer_left": 3},
     r"reference_landmarks\['chin'\]: vertex 9409 is out of range"),
])
def test_bad_landmarks_raise_value_errors_naming_them(reference, landmarks, reference_landmarks, message):
    with pytest.raises(ValueError, match=message):
        nl.landmark_pairs(landmarks, 7911, reference.neutral, reference_landmarks)


def test_a_reference_other_than_ict_needs_its_landmarks_named(head):
    with pytest.raises(ValueError, match=r"reference_landmarks: the reference \(7911 vertices\) is not "
                                         r"ICT-FaceKit's face region"):
        nl.landmark_pairs({"nose_tip": 1, "chin": 2, "eye_outer_left": 3}, 9409, head.neutral)


def test_parse_landmarks_reads_inline_items_and_name_index_lines():
    assert nl.parse_landmarks("nose_tip=4857, chin=966,eye_outer_left=3721") == {
        "nose_tip": 4857, "chin": 966, "eye_outer_left": 3721}
    assert nl.parse_landmarks("# a comment\nnose_tip 4857\nchin\t966  # the chin\n\n") == {"nose_tip": 4857,
                                                                                         "chin": 966}
    with pytest.raises(ValueError, match=r"FILE: unknown landmark name 'nosetip'; the names are"):
        nl.parse_landmarks("nosetip=4", where="FILE")
    with pytest.raises(ValueError, match=r"landmark 'chin' is given twice"):
        nl.parse_landmarks("chin=4,chin=5")
    with pytest.raises(ValueError, match=r"'chin=x' is not 'name=index'"):
        nl.parse_landmarks("chin=x")
    assert nl.looks_named("nose_tip 3\n") and not nl.looks_named("# indices\n1 2 3, 4\n")


def test_from_multi_pie_needs_68_points():
    with pytest.raises(ValueError, match="68 Multi-PIE landmarks, got 8"):
        nl.from_multi_pie(range(8))


# --- the fit -----------------------------------------------------------------------------
def test_fit_correspondence_by_name_lands_each_named_point_on_its_source_vertex(reference, head, head_landmarks):
    """new_head.obj (7,911 vertices, another topology) in micrometres: the fitted reference's
    landmark vertices sit within 1 mm of the source's (the automatic fit alone leaves the inner eye
    corners 1.4 mm off), and the result is the index-list API's."""
    um = 1e4  # source units per cm
    V = head.neutral * um
    corr = bc.fit_correspondence(V, head.triangles, reference.neutral, reference.triangles, landmarks=head_landmarks)
    ict = nl.ict_reference_landmarks()
    for name in nl.LANDMARK_NAMES:
        miss_mm = np.linalg.norm(corr.fitted_reference[ict[name]] - V[head_landmarks[name]]) / um * 10
        assert miss_mm < 1.0, (name, miss_mm)
    names = list(nl.LANDMARK_NAMES)
    by_index = bc.fit_correspondence(V, head.triangles, reference.neutral, reference.triangles,
                                     [head_landmarks[n] for n in names], [ict[n] for n in names])
    np.testing.assert_array_equal(corr.reference_triangles, by_index.reference_triangles)
    np.testing.assert_array_equal(corr.barycentric, by_index.barycentric)
    assert 9000 < corr.scale < 11000


def test_fit_correspondence_refuses_mixed_or_bad_landmarks(reference, head, head_landmarks):
    args = (head.neutral, head.triangles, reference.neutral, reference.triangles)
    with pytest.raises(ValueError, match=r"landmarks\['chin'\]: vertex 99999 is out of range"):
        bc.fit_correspondence(*args, landmarks={**head_landmarks, "chin": 99999})
    with pytest.raises(ValueError, match=r"unknown landmark name 'tip'"):
        bc.fit_correspondence(*args, landmarks={"tip": 1, "chin": 2, "nose_tip": 3})
    with pytest.raises(ValueError, match=r"landmarks \(by name\) and source_landmarks \(indices\) both given"):
        bc.fit_correspondence(*args, [1, 2, 3], landmarks=head_landmarks)
    with pytest.raises(ValueError, match=r"reference_landmarks must be a dict"):
        bc.fit_correspondence(*args, reference_landmarks=[1, 2, 3], landmarks=head_landmarks)
    with pytest.raises(ValueError, match=r"landmarks by name go in landmarks="):
        bc.fit_correspondence(*args, head_landmarks, nl.ict_reference_landmarks())
    # a reference other than ICT's: the reference's vertices named too (here: the head onto itself)
    corr = bc.fit_correspondence(head.neutral, head.triangles, head.neutral, head.triangles,
                                 landmarks=head_landmarks, reference_landmarks=head_landmarks)
    assert corr.report["residual_p95"] < 0.01
    with pytest.raises(ValueError, match=r"reference_landmarks: the reference \(7911 vertices\) is not"):
        bc.fit_correspondence(head.neutral, head.triangles, head.neutral, head.triangles, landmarks=head_landmarks)


def stylized(V, named):
    """A cartoon of the head: 40 % wider, 15 % shorter, the nose pushed 1.5 cm out."""
    V = V.copy()
    d = np.linalg.norm(V - V[named["nose_tip"]], axis=1)
    V[:, 2] += 1.5 * np.exp(-(d / 1.5) ** 2)
    V[:, 0] *= 1.4
    V[:, 1] *= 0.85
    return V


def test_named_landmarks_fit_a_stylized_face_when_forced(reference, head, head_landmarks):
    """Measured: the cartoon is fitted well (the named points within 1 mm, p95 residual under 1 mm)
    once the quality gates are passed by force."""
    V = stylized(head.neutral, head_landmarks)
    corr = bc.fit_correspondence(V, head.triangles, reference.neutral, reference.triangles,
                                 landmarks=head_landmarks, force=True)
    ict = nl.ict_reference_landmarks()
    miss = [np.linalg.norm(corr.fitted_reference[ict[n]] - V[head_landmarks[n]]) for n in nl.LANDMARK_NAMES]
    assert max(miss) < 0.1 and corr.report["residual_p95"] < 0.1, (miss, corr.report["residual_p95"])


def test_named_landmarks_fit_a_stylized_face_without_force(reference, head, head_landmarks):
    """The landmarks vouch for a face that bends the reference further than a real one does (the
    deformation gate is wider with landmarks: FitOptions::landmark_deformation_factor)."""
    V = stylized(head.neutral, head_landmarks)
    corr = bc.fit_correspondence(V, head.triangles, reference.neutral, reference.triangles, landmarks=head_landmarks)
    assert corr.report["accepted"]
    ict = nl.ict_reference_landmarks()
    miss = [np.linalg.norm(corr.fitted_reference[ict[n]] - V[head_landmarks[n]]) for n in nl.LANDMARK_NAMES]
    assert max(miss) < 0.1, miss


def test_a_mirrored_face_is_fitted_by_its_anatomy(reference, head, head_landmarks):
    """A head mirrored front to back (facing -z, as scans come): its right eye is now the vertex that
    was the left one; the fit finds that alone, and named landmarks that say so agree."""
    V = head.neutral * [1, 1, -1]
    F = head.triangles[:, ::-1]
    swapped = {n: head_landmarks[n.replace("right", "@").replace("left", "right").replace("@", "left")]
               for n in nl.LANDMARK_NAMES}
    ict = nl.ict_reference_landmarks()
    for given in ({}, {"landmarks": swapped}):
        corr = bc.fit_correspondence(V, F, reference.neutral, reference.triangles, **given)
        miss = [np.linalg.norm(corr.fitted_reference[ict[n]] - V[swapped[n]]) for n in nl.LANDMARK_NAMES]
        assert max(miss) < 0.2, (given.keys(), miss)
