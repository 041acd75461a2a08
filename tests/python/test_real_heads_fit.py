"""The automatic fit on real heads of other origin (issue 20): MakeHuman's whole body, its head
with skull, ears and neck, its face mask, MediaPipe's canonical face (no eye or mouth holes),
and a head in other units, axes and handedness. Each is fitted with no input and must come out
upright, facing the right way, at the right scale, with the nose on the nose — the placement
the symmetry plane and midline profile find (correspondence/profile_start.hpp); the principal
axes alone put MakeHuman's head upside down and MediaPipe's face at 0.67 of its size.

And what is no face is still refused: a torus and a hand (a palm with five fingers) beside the
sphere, plane and soup of test_correspondence.py.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "data" / "realheads"))
import realheads  # noqa: E402

HEADS = ["mh-body", "mh-body-parts", "mh-head", "mh-head-parts", "mediapipe-face", "mh-low-poly",
         "mh-head-micrometres", "mh-head-metres", "mh-head-z-up", "mh-head-facing-minus-z", "mh-head-mirrored"]


@pytest.fixture(scope="module")
def reference():
    return bc.read_mesh(REPO / "data" / "sample" / "reference" / "neutral.obj")


@pytest.fixture(scope="module")
def reference_nose():
    return realheads.reference_points()[2]


def angle_degrees(a, b):
    return np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0)))


@pytest.mark.parametrize("name", HEADS)
def test_a_real_head_is_fitted_upright_at_its_own_scale(name, reference, reference_nose):
    RV, RF = reference
    head = realheads.build(name)
    corr = bc.fit_correspondence(head.vertices, head.triangles, RV, RF)  # no landmarks, no options
    assert corr.report["accepted"]
    R = np.asarray(corr.rotation)
    # the reference (cm, y up, facing +z) turned into the head's own frame
    assert angle_degrees(R @ [0.0, 1.0, 0.0], head.up) < 15.0
    assert angle_degrees(R @ [0.0, 0.0, 1.0], head.forward) < 15.0
    # its scale: the head's units per reference centimetre, within a quarter (faces differ)
    units_per_cm = 10.0 / head.mm_per_unit
    assert 0.75 < corr.scale / units_per_cm < 1.25, corr.scale / units_per_cm
    # the fitted reference's nose tip on the head's nose tip
    fitted = np.asarray(corr.fitted_reference)
    miss_mm = np.linalg.norm(fitted[reference_nose] - head.vertices[head.nose_tip]) * head.mm_per_unit
    assert miss_mm < 4.0, miss_mm  # where each mesh puts its nose tip differs by a few mm


def test_the_variants_get_the_same_fit(reference):
    """A head in micrometres, z up or facing −z is the same head: the same reference points
    (the fit runs in the source's canonical pose, so rounding alone differs)."""
    RV, RF = reference
    base = bc.fit_correspondence(*_mesh(realheads.build("mh-head")), RV, RF)
    for name in ["mh-head-micrometres", "mh-head-z-up", "mh-head-facing-minus-z"]:
        other = bc.fit_correspondence(*_mesh(realheads.build(name)), RV, RF)
        np.testing.assert_array_equal(other.reference_triangles, base.reference_triangles)
        np.testing.assert_allclose(other.barycentric, base.barycentric, atol=1e-6)


def _mesh(head):
    return head.vertices, head.triangles


def _torus():
    import trimesh

    m = trimesh.creation.torus(major_radius=8.0, minor_radius=3.0, major_sections=64, minor_sections=32)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _hand():
    """A palm (a box) with four fingers and a thumb (capsules), one mesh of six parts."""
    import trimesh

    parts = [trimesh.creation.box(extents=[8.0, 9.0, 2.5])]
    for k, x in enumerate([-3.0, -1.0, 1.0, 3.0]):
        finger = trimesh.creation.capsule(height=6.0 + (k % 2), radius=0.8, count=[16, 16])
        finger.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
        finger.apply_translation([x, 8.5, 0.0])
        parts.append(finger)
    thumb = trimesh.creation.capsule(height=5.0, radius=0.9, count=[16, 16])
    thumb.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2.5, [0, 0, 1]))
    thumb.apply_translation([-5.5, 1.0, 0.0])
    parts.append(thumb)
    m = trimesh.util.concatenate(parts)
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.mark.parametrize("kind", ["torus", "hand"])
def test_what_is_no_face_is_refused(kind, reference):
    RV, RF = reference
    V, F = _torus() if kind == "torus" else _hand()
    with pytest.raises(ValueError, match="could not be fitted onto this source") as info:
        bc.fit_correspondence(V, F, RV, RF)
    assert "residual p95" in str(info.value)


def test_a_fit_that_covers_none_of_the_head_is_refused_naming_it(reference):
    """A head fits from both of its starts, and only the better is projected onto (coverage)
    unless it covers none of the source: then the other is projected too and the choice made
    again (fit_best). With coverage made impossible neither covers anything: refused, with the
    reason, and the fitted reference the default fit's (the choice made on the other gates)."""
    RV, RF = reference
    V, F = _mesh(realheads.build("mh-head"))
    default = bc.fit_correspondence(V, F, RV, RF)
    assert default.report["covered_fraction"] > 0.5
    nothing = dict(coverage_factor=1e-12, min_coverage_distance=0.0)
    corr = bc.fit_correspondence(V, F, RV, RF, force=True, **nothing)
    report = corr.report
    assert not report["accepted"] and report["covered_fraction"] == 0.0
    assert "source covered 0 %" in report["quality"]
    assert not np.asarray(corr.covered).any()
    np.testing.assert_array_equal(corr.fitted_reference, default.fitted_reference)
    with pytest.raises(ValueError, match="source covered 0 %"):
        bc.fit_correspondence(V, F, RV, RF, **nothing)
