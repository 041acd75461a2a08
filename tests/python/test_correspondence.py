"""bc.Correspondence (the result type, its .npz files) and bc.fit_correspondence (the automatic
fit of a reference face onto a source of any topology, pose and units)."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import blendcore as bc

from conftest import grid


def _hand_built(seed: int = 0):
    """A correspondence onto a wavy grid: 40 source points inside random grid triangles."""
    V, F = grid(5, 6)
    rng = np.random.default_rng(seed)
    n = 40
    t = rng.integers(0, len(F), n)
    w = rng.random((n, 3)) + 0.05
    w /= w.sum(axis=1, keepdims=True)
    covered = rng.random(n) < 0.8
    R = Rotation.from_rotvec([0.3, -0.2, 0.9]).as_matrix()
    s, tr = 3.0, np.array([1.0, 2.0, -1.0])
    fitted = s * V @ R.T + tr
    return V, F, t, w, covered, s, R, tr, fitted


def test_correspondence_from_arrays_keeps_them_and_samples():
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    c = bc.Correspondence(t, w, covered, s, R, tr, fitted, F)
    assert c.source_vertex_count == 40 and c.reference_vertex_count == len(V)
    assert c.reference_triangles.dtype == np.int64 and np.array_equal(c.reference_triangles, t)
    assert c.covered.dtype == np.bool_ and np.array_equal(c.covered, covered)
    np.testing.assert_array_equal(c.barycentric, w)
    assert c.scale == s
    np.testing.assert_array_equal(c.rotation, R)
    np.testing.assert_array_equal(c.translation, tr)
    np.testing.assert_array_equal(c.fitted_reference, fitted)
    np.testing.assert_array_equal(c.reference_faces, F)
    assert c.report == {}
    # sample: the barycentric combination, computed independently with numpy
    expected = np.einsum("ik,ikj->ij", w, V[F[t]])
    np.testing.assert_allclose(c.sample(V), expected, rtol=0, atol=1e-14)
    stack = np.stack([V, 2 * V, V + 1.0])
    many = c.sample(stack)
    assert many.shape == (3, 40, 3)
    for k in range(3):
        np.testing.assert_allclose(many[k], np.einsum("ik,ikj->ij", w, stack[k][F[t]]), atol=1e-14)
    with pytest.raises(ValueError, match="reference_data must have shape"):
        c.sample(V[:-1])
    with pytest.raises(ValueError, match="X"):
        c.sample("not an array")


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: a.update(reference_triangles=np.full(40, 10_000)), "reference_triangles\\[0\\]"),
        (lambda a: a.update(reference_triangles=np.zeros((40, 2), int)), "reference_triangles must be a 1-D"),
        (lambda a: a.update(barycentric=a["barycentric"] * 2), "barycentric row 0"),
        (lambda a: a.update(barycentric=a["barycentric"][:, :2]), "barycentric must have shape"),
        (lambda a: a.update(covered=a["covered"][:-1]), "covered must have 40 entries"),
        (lambda a: a.update(covered=np.full(40, 3)), "covered\\[0\\] must be 0 or 1"),
        (lambda a: a.update(scale=0.0), "scale must be finite and > 0"),
        (lambda a: a.update(scale=float("nan")), "scale must be finite and > 0"),
        (lambda a: a.update(rotation=-np.eye(3)), "proper rotation"),
        (lambda a: a.update(rotation=np.eye(3) * 1.1), "orthonormal"),
        (lambda a: a.update(rotation=np.eye(2)), "rotation must have shape \\(3, 3\\)"),
        (lambda a: a.update(translation=np.zeros(2)), "translation must be a real array of shape"),
        (lambda a: a.update(fitted_reference=a["fitted_reference"][:, :2]), "fitted_reference must have shape"),
        (lambda a: a.update(reference_faces=a["reference_faces"] + 1000), "reference_F"),
    ],
)
def test_correspondence_rejects_bad_arrays(change, message):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    args = dict(reference_triangles=t, barycentric=w, covered=covered, scale=s, rotation=R,
                translation=tr, fitted_reference=fitted, reference_faces=F)
    change(args)
    with pytest.raises(ValueError, match=message):
        bc.Correspondence(**args)


def test_save_load_round_trip(tmp_path):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    c = bc.Correspondence(t, w, covered, s, R, tr, fitted, F, report={"residual_median": 0.25})
    path = tmp_path / "corr.npz"
    c.save(path)
    d = bc.load_correspondence(path)
    assert isinstance(d, bc.Correspondence)
    for name in ["reference_triangles", "barycentric", "covered", "rotation", "translation",
                 "fitted_reference", "reference_faces"]:
        np.testing.assert_array_equal(getattr(d, name), getattr(c, name), err_msg=name)
    assert d.scale == c.scale and d.report == {"residual_median": 0.25}
    np.testing.assert_array_equal(d.sample(V), c.sample(V))
    assert [p.name for p in tmp_path.iterdir()] == ["corr.npz"]  # no temporary left behind
    with pytest.raises(ValueError, match="saved as .npz"):
        c.save(tmp_path / "corr.txt")


def _rewrite(path: Path, out: Path, **changes):
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(out, **arrays)


@pytest.mark.parametrize(
    "changes, message",
    [
        (dict(barycentric=None), "field 'barycentric' is missing"),
        (dict(covered=np.zeros(40, np.float64)), "field 'covered' has dtype float64"),
        (dict(reference_triangles=np.full(40, -1)), "reference_triangles\\[0\\] = -1 is out of range"),
        (dict(scale=np.float64(-2.0)), "scale must be finite and > 0"),
        (dict(format=np.array("something else")), "field 'format'"),
        (dict(report=np.array("{not json")), "field 'report' is not valid JSON"),
        (dict(rotation=np.eye(3)[::-1].copy()), "proper rotation"),
    ],
)
def test_load_rejects_bad_files(tmp_path, changes, message):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    good = tmp_path / "good.npz"
    bc.Correspondence(t, w, covered, s, R, tr, fitted, F).save(good)
    bad = tmp_path / "bad.npz"
    _rewrite(good, bad, **changes)
    with pytest.raises(ValueError, match=message) as info:
        bc.load_correspondence(bad)
    assert "bad.npz" in str(info.value)


def test_load_rejects_missing_and_foreign_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        bc.load_correspondence(tmp_path / "nothing.npz")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match="junk.npz: not a correspondence"):
        bc.load_correspondence(junk)


# ---------------------------------------------------------------------------------------------
# The fit, on ICT-FaceKit identities remeshed to other topologies (known true correspondence,
# see benchmarks/correspondence_sources.py). ICT is in cm; errors in mm on the reference neutral.

import sys  # noqa: E402

from conftest import FACE_VERTICES, REPO  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
import correspondence_sources as cs  # noqa: E402

#: Measured error (mm, covered vertices) of the default fit on these sources, mean and p95,
#: with about 25 % margin (benchmarks/bench_correspondence.py prints the numbers).
ERROR_BOUNDS = {
    "remeshed 0.8x": (0.6, 1.7),
    "rotated 30°, mm": (0.6, 1.7),
    "cropped (no chin, neck)": (0.45, 1.0),
    "shuffled vertices": (0.6, 1.7),
    "full head (56 parts)": (1.25, 3.6),
}


@pytest.fixture(scope="module")
def reference(face):
    V, F = face
    return np.ascontiguousarray(V), np.ascontiguousarray(F)


@pytest.fixture(scope="module")
def sources(ict, reference):
    RV, RF = reference
    head = ict.identity(cs.IDENTITY_MID)
    built = cs.standard_sources(RV, RF, head[:FACE_VERTICES], head, ict.F, len(RF))
    return {s.name: s for s in built}


@pytest.fixture(scope="module")
def fits(sources, reference):
    RV, RF = reference
    return {name: bc.fit_correspondence(s.V, s.F, RV, RF) for name, s in sources.items()}


@pytest.mark.parametrize("name", list(ERROR_BOUNDS))
def test_fit_recovers_the_ict_correspondence(name, sources, fits, reference):
    RV, RF = reference
    s, corr = sources[name], fits[name]
    assert corr.source_vertex_count == len(s.V) and corr.reference_vertex_count == len(RV)
    e = cs.correspondence_error(corr, s, RV, RF)
    mean_bound, p95_bound = ERROR_BOUNDS[name]
    assert e["mean_mm"] <= mean_bound and e["p95_mm"] <= p95_bound, e
    # nearly everything of the face the reference is, covered
    assert e["covered_fraction"] >= 0.97
    report = corr.report
    for key in ["residual_median", "residual_p95", "covered_fraction", "flipped_triangles", "seconds",
                "iterations", "components", "fitted_components", "left_components", "quality"]:
        assert key in report
    assert report["accepted"] and report["residual_p95"] > report["residual_median"] > 0
    assert report["flipped_triangles"] <= 0.002 * len(RF)
    # the fitted reference lies on the source surface: its covered vertices within 1 mm
    _, _, _, d = bc.closest_points(s.V, s.F, corr.fitted_reference)
    units_to_mm = 10.0 / s.scale
    assert np.median(d) * units_to_mm < 0.1 and np.percentile(d, 90) * units_to_mm < 1.0


# ---------------------------------------------------------------------------------------------
# A face further from the reference: identity_B of docs/evaluation.md (N(0, 1) weights, seed 6,
# on identity modes 0-19; its RMS distance from the reference neutral is 6.3 mm against 3.5 mm
# for identity_A). Before the graph stage's robust scale had a floor, its nose tip was weighed
# out as an outlier once the rest had settled: 2.54 / 6.4 mm overall, 2.60 / 4.8 mm (mean / p95)
# on the central face; then 2.21 / 7.1 and 1.69 / 3.65. The graph stage's steps stopped short
# of where they were going: the jaw line and cheeks, smooth surfaces that slide into place a
# shrinking fraction of the way each step, stayed where the alignment left them. With the steps
# extrapolated (graph_extrapolation): 1.98 / 7.0 and 1.30 / 2.84, and the cropped face below
# 2.36 / 4.63 -> 1.63 / 3.50 mm. (The p95 overall is the neck, a smooth cylinder where the fit
# slides along the surface; see docs/evaluation.md.)


def _identity_b(ict) -> np.ndarray:
    weights = np.random.default_rng(6).standard_normal(20)
    return ict.identity(dict(enumerate(weights)))[:FACE_VERTICES]


def _central(points: np.ndarray, RV: np.ndarray, fraction: float = 0.55, of_points: bool = False) -> np.ndarray:
    """Points (on the reference) within the `fraction` quantile of the distances to the
    reference landmarks' centre, of the reference's vertices (or of the points themselves,
    as benchmarks/user_sources.py crops): the central face, no ears, neck or scalp."""
    from paper_tables import LANDMARKS

    centre = RV[LANDMARKS].mean(axis=0)
    distance = np.linalg.norm(points - centre, axis=1)
    radius = np.quantile(distance if of_points else np.linalg.norm(RV - centre, axis=1), fraction)
    return distance <= radius


@pytest.fixture(scope="module")
def identity_b_2x(ict, reference):
    """(identity_B's face vertices, the face remeshed at 2x the reference's density)."""
    RV, RF = reference
    identity = _identity_b(ict)
    return identity, cs.identity_source(identity, RF, 1 / np.sqrt(2), name="identity_B 2x")


def test_fit_holds_on_a_face_further_from_the_reference(identity_b_2x, reference):
    RV, RF = reference
    identity, s = identity_b_2x
    corr = bc.fit_correspondence(s.V, s.F, RV, RF)
    assert corr.report["accepted"]
    e = cs.correspondence_error(corr, s, RV, RF)
    assert e["mean_mm"] <= 2.2 and e["covered_fraction"] >= 0.99, e
    # the central face (eyes, nose, mouth, cheeks): where the transfer matters
    central = _central(s.truth_on(RV, RF), RV) & corr.covered
    error = e["error_mm"][central]
    assert error.mean() <= 1.5 and np.percentile(error, 95) <= 3.3, (error.mean(), np.percentile(error, 95))
    # the nose tip region, the part the old fit left 3-6 mm off: the fitted reference's
    # vertices within 1.5 cm of the reference's nose tip against the identity's own vertices
    # (same topology as the reference: vertex i of the fit should land on identity vertex i)
    tip = np.argmax(RV[:, 2])
    near_tip = np.linalg.norm(RV - RV[tip], axis=1) < 1.5
    fitted_error = np.linalg.norm(corr.fitted_reference[near_tip] - identity[near_tip], axis=1) * 10
    assert fitted_error.mean() <= 1.5, fitted_error.mean()


def test_a_cropped_central_face_is_accepted_and_fitted(ict, reference):
    """identity_B cropped to the central 55 % (no ears, neck or scalp), rotated, in mm, shuffled:
    accepted without force (it was refused for a deformation measured over the whole
    reference), within the stated error (2.36 / 4.63 mm before the graph stage's steps were
    extrapolated, 1.63 / 3.50 after)."""
    RV, RF = reference
    base = cs.identity_source(_identity_b(ict), RF, 1.0, name="identity_B 1x")
    inside = _central(base.truth_on(RV, RF), RV, of_points=True)
    crop = cs.cropped(base, lambda V: inside, name="cropped central")
    assert 0.45 * len(base.V) < len(crop.V) < 0.6 * len(base.V)
    moved = cs.shuffled(cs.transformed(crop, cs.rotation_about([0.3, 1.0, 0.2], 30.0), 10.0,
                                       np.array([-5.0, 12.0, 3.0])), seed=11)
    corr = bc.fit_correspondence(moved.V, moved.F, RV, RF)
    assert corr.report["accepted"] and corr.report["deformation"] < 0.1
    e = cs.correspondence_error(corr, moved, RV, RF)
    assert e["mean_mm"] <= 2.0 and e["p95_mm"] <= 4.2 and e["covered_fraction"] >= 0.97, e


def test_fit_finds_the_similarity_and_is_equivariant(sources, fits, reference):
    """The fit runs in the source's own canonical pose: a rotated copy in mm, or the source in
    metres, gets the same reference points to the bit and a similarity and fitted reference
    moved with it (before, each copy was fitted in its own frame and ended 1e-3 of the motion
    away: the robust steps' thresholds rounded differently)."""
    RV, RF = reference
    base, moved = fits["remeshed 0.8x"], fits["rotated 30°, mm"]
    truth = sources["rotated 30°, mm"]
    # source ≈ s R reference + t: the moved fit's similarity is the base one's moved
    assert moved.scale == pytest.approx(10.0 * base.scale, rel=1e-12)
    assert np.linalg.norm(moved.rotation - truth.rotation @ base.rotation) < 1e-12
    expected_fitted = 10.0 * base.fitted_reference @ truth.rotation.T + truth.translation
    assert np.abs(moved.fitted_reference - expected_fitted).max() < 1e-9  # mm
    # the same points on the reference
    np.testing.assert_array_equal(moved.reference_triangles, base.reference_triangles)
    np.testing.assert_array_equal(moved.barycentric, base.barycentric)
    np.testing.assert_array_equal(moved.covered, base.covered)
    # and in metres
    metres = bc.fit_correspondence(sources["remeshed 0.8x"].V * 0.01, sources["remeshed 0.8x"].F, RV, RF)
    assert metres.scale == pytest.approx(0.01 * base.scale, rel=1e-12)
    np.testing.assert_array_equal(metres.reference_triangles, base.reference_triangles)
    np.testing.assert_array_equal(metres.barycentric, base.barycentric)
    assert metres.report["residual_median"] == pytest.approx(0.01 * base.report["residual_median"], rel=1e-9)


def test_full_head_fits_the_face_and_leaves_the_other_parts(sources, fits):
    s, corr = sources["full head (56 parts)"], fits["full head (56 parts)"]
    report = corr.report
    assert 0 in report["fitted_components"]            # the skin, the largest part
    assert len(report["fitted_components"]) <= 4       # (and small parts on the face surface)
    assert len(report["left_components"]) >= 30        # eyeballs, teeth, gums, lashes…
    assert len(report["components"]) == len(report["fitted_components"]) + len(report["left_components"])
    # the back of the head and the neck (no truth on the face) are mostly not covered
    assert corr.covered[~s.known].mean() < 0.2
    assert corr.covered[s.known].mean() > 0.97


def test_fit_is_bit_identical_across_runs_and_threads(sources, fits, reference):
    RV, RF = reference
    s = sources["cropped (no chin, neck)"]
    a = bc.fit_correspondence(s.V, s.F, RV, RF, threads=1)
    b = bc.fit_correspondence(s.V, s.F, RV, RF, threads=2)
    c = bc.fit_correspondence(s.V, s.F, RV, RF)
    for name in ["reference_triangles", "barycentric", "covered", "rotation", "translation", "fitted_reference"]:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        np.testing.assert_array_equal(getattr(b, name), getattr(c, name), err_msg=name)
    assert a.scale == b.scale == c.scale
    # a whole head: both starts are fitted, side by side from 2 threads, one after the other on 1
    head = sources["full head (56 parts)"]
    one = bc.fit_correspondence(head.V, head.F, RV, RF, threads=1)
    for name in ["reference_triangles", "barycentric", "covered", "fitted_reference"]:
        np.testing.assert_array_equal(getattr(one, name), getattr(fits["full head (56 parts)"], name), err_msg=name)


def test_a_prepared_reference_gives_the_fit_of_its_arrays_to_the_bit(sources, fits, reference):
    RV, RF = reference
    prepared = bc.prepare_fit_reference(RV, RF)
    assert prepared.vertex_count == len(RV) and prepared.face_count == len(RF) and prepared.node_count == 200
    assert "9409 vertices" in repr(prepared)
    # a head and a remeshed face: both starts run (the mirror plane held), and one start
    for name in ["full head (56 parts)", "remeshed 0.8x"]:
        s = sources[name]
        through = bc.fit_correspondence(s.V, s.F, RV, RF, prepared=prepared)
        for field in ["reference_triangles", "barycentric", "covered", "rotation", "translation", "fitted_reference"]:
            np.testing.assert_array_equal(getattr(through, field), getattr(fits[name], field), err_msg=field)
        assert through.scale == fits[name].scale
        assert through.report["iterations"] == fits[name].report["iterations"]
    s = sources["remeshed 0.8x"]
    with pytest.raises(ValueError, match="prepared: this FitReference was made from another reference mesh"):
        bc.fit_correspondence(s.V, s.F, RV * 2.0, RF, prepared=prepared)
    with pytest.raises(ValueError, match="prepared: this FitReference was made from another reference mesh"):
        bc.fit_correspondence(s.V, s.F, RV[:-1], RF[:-10], prepared=prepared)
    with pytest.raises(ValueError, match="prepared must be a FitReference"):
        bc.fit_correspondence(s.V, s.F, RV, RF, prepared="ict")
    bad = RV.copy()
    bad[3, 0] = np.nan
    with pytest.raises(ValueError, match="reference_V"):
        bc.prepare_fit_reference(bad, RF)
    with pytest.raises(ValueError, match="node_count must be >= 4"):
        bc.prepare_fit_reference(RV, RF, node_count=2)


def test_fitted_correspondence_round_trips(tmp_path, fits, reference):
    RV, _ = reference
    corr = fits["remeshed 0.8x"]
    corr.save(tmp_path / "fit.npz")
    back = bc.load_correspondence(tmp_path / "fit.npz")
    assert back.report == corr.report
    np.testing.assert_array_equal(back.sample(RV), corr.sample(RV))
    np.testing.assert_array_equal(back.fitted_reference, corr.fitted_reference)


def test_landmarks_are_soft_constraints(sources, reference, ict):
    from scipy.spatial import cKDTree

    RV, RF = reference
    s = sources["remeshed 0.8x"]
    sys.path.insert(0, str(REPO / "benchmarks"))
    from paper_tables import LANDMARKS

    identity = ict.identity(cs.IDENTITY_MID)[:FACE_VERTICES]
    _, nearest = cKDTree(s.V).query(identity[LANDMARKS])
    corr = bc.fit_correspondence(s.V, s.F, RV, RF, source_landmarks=nearest, reference_landmarks=LANDMARKS)
    e = cs.correspondence_error(corr, s, RV, RF)
    mean_bound, p95_bound = ERROR_BOUNDS["remeshed 0.8x"]
    assert e["mean_mm"] <= mean_bound and e["p95_mm"] <= p95_bound, e
    # the landmarks land where they were asked to (within 1.5 mm on the fitted reference)
    miss = np.linalg.norm(corr.fitted_reference[LANDMARKS] - s.V[nearest], axis=1) * 10
    assert np.median(miss) < 1.0 and miss.max() < 3.0


@pytest.mark.parametrize(
    "source_landmarks, reference_landmarks, message",
    [
        ([0, 1, 2], [0, 1], "must have the same length, got 3 and 2"),
        ([0, 1, 10**7], [0, 1, 2], "source_landmarks\\[2\\] = 10000000 is out of range"),
        ([0, 1, 2], [0, 5, 5], "reference_landmarks repeats vertex 5"),
        ([0, 1, -3], [0, 1, 2], "source_landmarks\\[2\\] = -3 is out of range"),
        ([0, 1, 2], None, "must be given together"),
        ([[0, 1]], [[0, 1]], "source_landmarks must be a 1-D array of integer indices"),
        ([0.5, 1.0, 2.0], [0, 1, 2], "source_landmarks must be a 1-D array of integer indices, got dtype float64"),
    ],
)
def test_bad_landmarks_are_named(source_landmarks, reference_landmarks, message, sources, reference):
    RV, RF = reference
    s = sources["remeshed 0.8x"]
    with pytest.raises(ValueError, match=message):
        bc.fit_correspondence(s.V, s.F, RV, RF, source_landmarks=source_landmarks,
                              reference_landmarks=reference_landmarks)


def _sphere():
    import trimesh

    m = trimesh.creation.icosphere(4, radius=9.0)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _plane():
    y, x = np.mgrid[0:50, 0:50]
    V = np.column_stack([x.ravel() * 0.5, y.ravel() * 0.5, np.zeros(2500)])
    F = [[i * 50 + j, i * 50 + j + 1, i * 50 + j + 51] for i in range(49) for j in range(49)]
    F += [[i * 50 + j, i * 50 + j + 51, i * 50 + j + 50] for i in range(49) for j in range(49)]
    return V, np.array(F)


def _soup():
    rng = np.random.default_rng(3)
    return rng.normal(size=(3000, 3)) * 5.0, rng.integers(0, 3000, (1000, 3))


@pytest.mark.parametrize("kind", ["sphere", "plane", "triangle soup", "90 % missing", "half face"])
def test_a_source_that_is_not_a_face_is_refused(kind, sources, reference):
    RV, RF = reference
    base = sources["remeshed 0.8x"]
    if kind == "sphere":
        V, F = _sphere()
    elif kind == "plane":
        V, F = _plane()
    elif kind == "triangle soup":
        V, F = _soup()
    elif kind == "90 % missing":
        tip = base.V[np.argmax(base.V[:, 2])]
        part = cs.cropped(base, lambda P: np.linalg.norm(P - tip, axis=1) < 3.0)
        V, F = part.V, part.F
        assert len(V) < 0.1 * len(base.V)
    else:
        part = cs.cropped(base, lambda P: P[:, 0] > 0.0)
        V, F = part.V, part.F
    with pytest.raises(ValueError, match="could not be fitted onto this source") as info:
        bc.fit_correspondence(V, F, RV, RF)
    assert "residual p95" in str(info.value) and "force=True" in str(info.value)
    forced = bc.fit_correspondence(V, F, RV, RF, force=True)
    assert forced.report["accepted"] is False and forced.source_vertex_count == len(V)


def test_bad_meshes_and_options_are_named(reference):
    RV, RF = reference
    V, F = grid(8, 8)
    with pytest.raises(ValueError, match="source_V"):
        bc.fit_correspondence(V[:, :2], F, RV, RF)
    bad = V.copy()
    bad[3, 1] = np.inf
    with pytest.raises(ValueError, match="source_V"):
        bc.fit_correspondence(bad, F, RV, RF)
    with pytest.raises(ValueError, match="source_F"):
        bc.fit_correspondence(V, F + 1000, RV, RF)
    with pytest.raises(ValueError, match="reference_F"):
        bc.fit_correspondence(V, F, RV, RF[:, :2])
    with pytest.raises(ValueError, match="node_count"):
        bc.fit_correspondence(V, F, RV, RF, node_count=1)
    with pytest.raises(ValueError, match="point_to_point"):
        bc.fit_correspondence(V, F, RV, RF, point_to_point=2.0)
    with pytest.raises(ValueError, match="threads"):
        bc.fit_correspondence(V, F, RV, RF, threads=-1)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="graph_min_sigma"):
            bc.fit_correspondence(V, F, RV, RF, graph_min_sigma=bad)
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="graph_extrapolation"):
            bc.fit_correspondence(V, F, RV, RF, graph_extrapolation=bad)
    with pytest.raises(TypeError):
        bc.fit_correspondence(V, F, RV, RF, no_such_option=1)


def test_the_benchmark_runs_and_prints_its_table(tmp_path):
    import subprocess

    script = REPO / "benchmarks" / "bench_correspondence.py"
    out = tmp_path / "rows.json"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--no-trimesh", "--cache", str(tmp_path / "cache"),
                           "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "| remeshed 0.8x |" in proc.stdout and "blendcore" in proc.stdout
    import json

    rows = json.loads(out.read_text())
    assert len(rows) == 1 and rows[0]["contender"] == "blendcore"
    assert rows[0]["mean_mm"] < 1.0 and rows[0]["covered_fraction"] > 0.97 and rows[0]["seconds"] > 0


def test_awkward_sources_are_fitted_or_named(sources, reference):
    RV, RF = reference
    s = sources["remeshed 0.8x"]
    V, F = s.V, s.F
    bounds = ERROR_BOUNDS["remeshed 0.8x"]

    def error_of(corr):
        n = len(s.V)
        head = bc.Correspondence(corr.reference_triangles[:n], corr.barycentric[:n], corr.covered[:n], corr.scale,
                                 corr.rotation, corr.translation, corr.fitted_reference, corr.reference_faces)
        return cs.correspondence_error(head, s, RV, RF)

    # degenerate triangles (repeated corners) and a non-manifold fin: fitted
    corr = bc.fit_correspondence(V, np.vstack([F, [[0, 0, 1], [5, 6, 5]]]), RV, RF)
    e = error_of(corr)
    assert e["mean_mm"] <= bounds[0] and e["p95_mm"] <= bounds[1]
    a, b = F[100, :2]
    fin_V = np.vstack([V, V[[a, b]].mean(axis=0) + [0.0, 0.0, 1.0]])
    corr = bc.fit_correspondence(fin_V, np.vstack([F, [[a, b, len(V)]]]), RV, RF)
    e = error_of(corr)
    assert e["mean_mm"] <= bounds[0] and e["p95_mm"] <= bounds[1]
    # vertices in no triangle: fitted, and far ones not covered
    corr = bc.fit_correspondence(np.vstack([V, [[100.0, 100.0, 100.0]]]), F, RV, RF)
    assert not corr.covered[-1]
    # every triangle wound inward: fitted turned outward, the same correspondence
    inward = bc.fit_correspondence(V, F[:, [0, 2, 1]], RV, RF)
    assert inward.report["source_reoriented"] is True
    e = error_of(inward)
    assert e["mean_mm"] <= bounds[0] and e["p95_mm"] <= bounds[1]
    # half of them wound inward: refused, saying so
    mixed = F.copy()
    flip = V[F].mean(axis=1)[:, 0] > 0
    mixed[flip] = mixed[flip][:, [0, 2, 1]]
    with pytest.raises(ValueError, match="not consistently oriented"):
        bc.fit_correspondence(V, mixed, RV, RF)
    # no area at all
    with pytest.raises(ValueError, match="zero area"):
        bc.fit_correspondence(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]), np.array([[0, 1, 2]]), RV, RF)


def test_save_writes_numpy_values_of_a_report_as_json(tmp_path):
    V, F, t, w, covered, s, R, tr, fitted = _hand_built()
    c = bc.Correspondence(t, w, covered, s, R, tr, fitted, F,
                          report={"seconds": np.float64(1.5), "counts": np.arange(3)})
    c.save(tmp_path / "c.npz")
    assert bc.load_correspondence(tmp_path / "c.npz").report == {"seconds": 1.5, "counts": [0, 1, 2]}
    bad = bc.Correspondence(t, w, covered, s, R, tr, fitted, F, report={"thing": object()})
    with pytest.raises(ValueError, match="only JSON values"):
        bad.save(tmp_path / "bad.npz")
    assert not (tmp_path / "bad.npz").exists()
