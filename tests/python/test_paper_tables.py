"""The measures of benchmarks/paper_tables.py on hand-made cases where the answer is known,
the sources it builds from the linear ICT model, and its method registry's reporting."""

import importlib.util
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc

REPO = Path(__file__).resolve().parents[2]


def _load():
    path = REPO / "benchmarks" / "paper_tables.py"
    spec = importlib.util.spec_from_file_location("paper_tables", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["paper_tables"] = module
    spec.loader.exec_module(module)
    return module


pt = _load()


@pytest.fixture(scope="module")
def quick():
    """The --quick rig (ICT narrow face area, 5 blendshapes, from the repository's subset) and its sources."""
    rig = pt.load_rig(quick=True)
    return rig, {s.name: s for s in pt.make_sources(rig, quick=True)}


# --- the contact gap ---------------------------------------------------------------------------


def test_contact_pairs_find_the_pair_a_target_closes():
    # two "lids" of 5 vertices each, 3 mm apart in the neutral; the target brings the upper one
    # to 0.1 mm above the lower one. Two more vertices are close in both (not a contact).
    x = np.arange(5.0)
    lower = np.column_stack([x, np.zeros(5), np.zeros(5)])
    upper = np.column_stack([x, np.full(5, 0.3), np.zeros(5)])
    extra = np.array([[10.0, 0.0, 0.0], [10.0, 0.05, 0.0]])
    neutral = np.vstack([lower, upper, extra])
    target = neutral.copy()
    target[5:10, 1] = 0.01
    pairs = pt.contact_pairs(neutral, target, close=0.08, apart=0.2)
    assert sorted(map(tuple, pairs)) == [(i, i + 5) for i in range(5)]
    assert pt.contact_gap(target, pairs) == pytest.approx((0.01, 0.01))
    assert pt.contact_gap(neutral, pairs) == pytest.approx((0.3, 0.3))
    half_closed = neutral.copy()
    half_closed[5:10, 1] = [0.0, 0.1, 0.1, 0.1, 0.2]
    assert pt.contact_gap(half_closed, pairs) == pytest.approx((0.1, 0.2))
    nothing = pt.contact_pairs(neutral, neutral, close=0.08, apart=0.2)
    assert nothing.shape == (0, 2)
    assert all(math.isnan(v) for v in pt.contact_gap(neutral, nothing))


def test_contact_pairs_on_the_ict_blinks_are_lid_pairs(quick):
    rig, _ = quick
    for name in ("eyeBlink_L", "eyeBlink_R", "mouthClose"):
        target = rig.expressions[rig.index(name)]
        pairs = pt.contact_pairs(rig.neutral, target)
        assert len(pairs) >= 10, name
        apart = np.linalg.norm(rig.neutral[pairs[:, 0]] - rig.neutral[pairs[:, 1]], axis=1)
        close = np.linalg.norm(target[pairs[:, 0]] - target[pairs[:, 1]], axis=1)
        assert apart.min() >= pt.CONTACT_APART_CM and close.max() < pt.CONTACT_CLOSE_CM
    # the left blink closes left-eye pairs only: none of them moves in eyeBlink_R
    left = pt.contact_pairs(rig.neutral, rig.expressions[rig.index("eyeBlink_L")])
    right = rig.expressions[rig.index("eyeBlink_R")]
    assert np.allclose(right[left.ravel()], rig.neutral[left.ravel()], atol=1e-3)


# --- error against the linear model ------------------------------------------------------------


def test_truth_errors_zero_for_the_answer_one_for_not_moving():
    rng = np.random.default_rng(0)
    source = rng.normal(size=(50, 3))
    truth = source + rng.normal(scale=0.1, size=(4, 50, 3))
    rms, disp, rel = pt.truth_errors(truth, truth, source)
    assert rel == 0 and np.all(rms == 0)
    assert np.allclose(disp, np.sqrt(((truth - source) ** 2).sum(axis=2).mean(axis=1)))
    _, _, rel = pt.truth_errors(np.broadcast_to(source, truth.shape), truth, source)
    assert rel == pytest.approx(1.0)
    shifted = truth + np.array([0.0, 0.0, 0.1])
    rms, _, _ = pt.truth_errors(shifted, truth, source)
    assert np.allclose(rms, 0.1)


def test_delta_like_exact_input_has_zero_truth_error(quick):
    rig, sources = quick
    delta = rig.shapes - rig.neutral
    for name in ("neutral", "identity_A"):
        src = sources[name]
        _, _, rel = pt.truth_errors(src.V + delta, src.truth, src.V)
        assert rel < 1e-12, name
    # the rotated, rescaled copy: the exact answer moves the displacements with it
    moved = sources["rotated_scaled"]
    R, s = moved.rotation, moved.scale
    _, _, rel = pt.truth_errors(moved.V + s * delta @ R.T, moved.truth, moved.V)
    assert rel < 1e-12
    # ... and copying the unrotated displacements is not the answer
    _, _, rel = pt.truth_errors(moved.V + delta, moved.truth, moved.V)
    assert rel > 0.5


def test_remeshed_source_interpolates_the_base_exactly(quick):
    rig, sources = quick
    base, remeshed = sources["identity_A"], sources["remeshed"]
    n = len(base.V)
    quads = rig.polygons[rig.polygons[:, 3] >= 0]
    assert len(remeshed.V) == n + len(quads)
    assert len(remeshed.F) == 4 * len(quads) + int((rig.polygons[:, 3] < 0).sum())
    assert np.array_equal(remeshed.V[:n], base.V)
    assert np.allclose(remeshed.V[n:], base.V[quads].mean(axis=1))
    assert np.allclose(remeshed.truth[:, n:], base.truth[:, quads].mean(axis=2))
    assert np.array_equal(remeshed.truth[:, :n], base.truth)
    # every new triangle keeps two corners of the fan triangle it is mapped to
    fan = rig.F[remeshed.triangle_map]
    shared = [len(set(a) & set(b)) for a, b in zip(remeshed.F.tolist(), fan.tolist())]
    assert min(shared) >= 2
    # the new mesh is a valid blendcore mesh (no degenerate triangles)
    assert bc.face_areas(remeshed.V, remeshed.F).min() > 0


def test_split_quads_on_a_square():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [2, 1, 0]])
    polygons = np.array([[0, 1, 2, 3], [1, 4, 5, 2], [4, 5, 2, -1]])
    S, F, T = pt.split_quads(V, polygons)
    assert S.shape == (8, 6) and np.allclose(S.sum(axis=1), 1)
    assert np.allclose(S @ V, np.vstack([V, [[0.5, 0.5, 0], [1.5, 0.5, 0]]]))
    assert len(F) == 9 and len(T) == 9
    fan = pt.triangulate(polygons)
    assert fan.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2], [4, 5, 2]]
    assert F[:4].tolist() == [[0, 1, 6], [1, 2, 6], [2, 3, 6], [3, 0, 6]]
    assert T.tolist() == [0, 0, 1, 1, 2, 2, 3, 3, 4]


# --- equivariance ------------------------------------------------------------------------------


def test_equivariance_zero_for_an_equivariant_map_and_known_for_a_fixed_offset():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(30, 3))
    R = pt.rotation_matrix([0, 0, 1], 90.0)
    s, t = 2.0, np.array([1.0, -2.0, 3.0])
    moved = s * x @ R.T + t
    inflate = lambda V: V + 0.2 * (V - V.mean(axis=0))  # noqa: E731  commutes with similarities
    err = pt.equivariance_error(inflate(moved)[None], inflate(x)[None], x, R, s, t)
    assert err < 1e-12
    # a constant offset d that ignores the frame: |d - 2Rd|^2 / |2Rd|^2 = 5/4 since Rd ⊥ d
    d = np.array([0.0, 0.1, 0.0])
    err = pt.equivariance_error((moved + d)[None], (x + d)[None], x, R, s, t)
    assert err == pytest.approx(math.sqrt(5 / 4))


# --- the registry and the pipeline -------------------------------------------------------------


def _exact_delta(bcm, src, rig):
    """A DeltaTransfer-like 'method' in numpy: s + (r - n), the linear model's answer."""
    return pt.Bound(lambda r: src.V + r - rig.neutral, lambda R: src.V + R - rig.neutral)


def test_pipeline_scores_an_exact_method_as_exact(quick):
    rig, sources = quick
    method = pt.Method("exact", "StructureAwareTransfer", "test", _exact_delta)
    contacts = {c: pt.contact_pairs(rig.neutral, rig.expressions[rig.index(c)]) for c in pt.CONTACT_SHAPES}
    res, out = pt.run_one(bc, method, sources["identity_A"], rig, contacts, keep=True)
    assert res.status == "ok", res.reason
    assert res.truth_rel < 1e-12 and max(res.truth_rms_mm) < 1e-10
    assert len(res.e) == len(rig.selected) and np.all(np.isfinite(res.e))
    assert res.batch_mismatch == 0
    # its contact gaps are the linear model's own
    src = sources["identity_A"]
    j = rig.shape_names.index("eyeBlink_L")
    expected = pt.contact_gap(src.truth[j], contacts["eyeBlink_L"])[0] * 10
    assert res.gaps["eyeBlink_L"][0] == pytest.approx(expected)
    # self-transfer: Eq. 8's distribution term vanishes for the reference itself
    res, _ = pt.run_one(bc, method, sources["neutral"], rig, contacts, keep=False)
    assert max(res.e_dist) < 1e-20 and res.truth_rel < 1e-12


def test_evaluate_wires_equivariance_through_the_moved_source(quick):
    rig, sources = quick
    def inflate(bcm, src, rig):
        # x + c (x - mean x) with c from the blendshape: commutes with rotation, scale, translation
        one = lambda r: src.V + 0.01 * np.abs(r).mean() * (src.V - src.V.mean(axis=0))  # noqa: E731
        return pt.Bound(one, lambda R: np.stack([one(r) for r in R]))

    methods = [pt.Method("inflate", "StructureAwareTransfer", "test", inflate),
               pt.Method("exact delta", "StructureAwareTransfer", "test", _exact_delta)]
    chosen = [sources["identity_A"], sources["rotated_scaled"]]
    results, _, _ = pt.evaluate(bc, rig, chosen, methods, log=lambda *a: None)
    by = {(r.source, r.method): r for r in results}
    assert by[("rotated_scaled", "inflate")].equivariance < 1e-10
    assert by[("rotated_scaled", "exact delta")].equivariance > 0.5   # copies unrotated displacements
    assert math.isnan(by[("identity_A", "inflate")].equivariance)


def test_missing_classes_are_reported_not_skipped(quick):
    rig, sources = quick
    stub = types.SimpleNamespace(StructureAwareTransfer=bc.StructureAwareTransfer, transfer_error=bc.transfer_error)
    contacts = {}
    for method in pt.METHODS:
        res, _ = pt.run_one(stub, method, sources["identity_A"], rig, contacts, keep=False)
        if method.class_name == "StructureAwareTransfer":
            assert res.status == "ok", res.reason
        else:
            assert res.status == "not available"
            assert f"bc.{method.class_name}" in res.reason
    md, _ = pt.build_tables([pt.run_one(stub, m, s, rig, contacts, False)[0] for s in sources.values()
                             for m in pt.METHODS], list(sources.values()), rig, contacts, "identity_A", "remeshed")
    assert "not available" in md and "deformation transfer" in md


class _FakeWithCorrespondence:
    def __init__(self, source_V, source_F, reference_neutral, reference_F, triangle_correspondence=None):
        self.V, self.map = np.asarray(source_V), triangle_correspondence

    def transfer(self, reference_V):
        return self.V.copy()


class _FakeSameTopologyOnly:
    def __init__(self, source_V, source_F, reference_neutral, reference_F):
        self.V = np.asarray(source_V)

    def transfer(self, reference_V):
        return self.V.copy()


def test_same_topology_methods_on_the_remeshed_source(quick):
    rig, sources = quick
    remeshed = sources["remeshed"]
    method = next(m for m in pt.METHODS if m.class_name == "DeformationTransfer")
    with_map = types.SimpleNamespace(DeformationTransfer=_FakeWithCorrespondence, transfer_error=bc.transfer_error)
    res, _ = pt.run_one(with_map, method, remeshed, rig, {}, keep=False)
    assert res.status == "ok", res.reason
    assert pt._correspondence_keyword(_FakeWithCorrespondence) == "triangle_correspondence"
    without = types.SimpleNamespace(DeformationTransfer=_FakeSameTopologyOnly, transfer_error=bc.transfer_error)
    res, _ = pt.run_one(without, method, remeshed, rig, {}, keep=False)
    assert res.status == "not applicable" and "correspondence" in res.reason
    delta = next(m for m in pt.METHODS if m.class_name == "DeltaTransfer")
    res, _ = pt.run_one(types.SimpleNamespace(DeltaTransfer=object), delta, remeshed, rig, {}, keep=False)
    assert res.status == "not applicable"


def test_a_method_that_raises_is_reported_as_failed(quick):
    rig, sources = quick

    def broken(bcm, src, rig):
        raise RuntimeError("solver exploded")

    res, _ = pt.run_one(bc, pt.Method("broken", "StructureAwareTransfer", "test", broken),
                        sources["identity_A"], rig, {}, keep=False)
    assert res.status == "failed" and "solver exploded" in res.reason


def test_pybind_parameter_names_from_a_docstring():
    fake = types.SimpleNamespace(__init__=types.SimpleNamespace(__doc__=(
        "__init__(self: blendcore._core.X, source_V: object, source_F: object, reference_neutral: object, "
        "reference_F: object, correspondence: object = None) -> None\n\nDocs.")))
    assert pt.parameters(fake)[-1] == "correspondence"


def test_mean_sigma_and_fmt():
    assert pt.mean_sigma([1.0, 3.0]) == (2.0, 1.0)
    assert all(math.isnan(v) for v in pt.mean_sigma([]))
    assert pt.fmt(float("nan")) == "–" and pt.fmt(0.0971) == "0.0971" and pt.fmt(2.06e4) == "2.06e+04"


def test_update_docs_replaces_only_the_generated_block(tmp_path):
    doc = tmp_path / "evaluation.md"
    doc.write_text(f"intro\n{pt.DOCS_BEGIN}\nold tables\n{pt.DOCS_END}\noutro\n")
    pt.update_docs(doc, "| new | table |\n")
    assert doc.read_text() == f"intro\n{pt.DOCS_BEGIN}\n| new | table |\n{pt.DOCS_END}\noutro\n"
    (tmp_path / "bare.md").write_text("no markers\n")
    with pytest.raises(ValueError, match="markers"):
        pt.update_docs(tmp_path / "bare.md", "x")


def test_renderer_culls_back_faces_and_draws_headless(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sys.path.insert(0, str(REPO / "benchmarks"))
    from _render import draw_mesh, lambert

    # one triangle facing the viewer (+z), one facing away
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, -1], [0, 1, -1], [1, 0, -1]])
    F = np.array([[0, 1, 2], [3, 4, 5]])
    shade, nz = lambert(V, F)
    assert nz[0] > 0 > nz[1] and 0.25 <= shade.min() and shade.max() <= 1
    fig, ax = plt.subplots()
    draw_mesh(ax, V, F, rotation=np.eye(3))
    assert len(ax.collections) == 1 and len(ax.collections[0].get_paths()) == 1
    fig.savefig(tmp_path / "t.png")
    plt.close(fig)
    assert (tmp_path / "t.png").read_bytes()[:4] == b"\x89PNG"


def test_lambda_sweep_rows(quick):
    rig, sources = quick
    rows = pt.lambda_sweep(bc, rig, sources["identity_A"], lams=(0.1, 1.0))
    assert [(w, lam) for w, lam, _, _ in rows] == [("–", 0.0), ("uniform", 0.1), ("uniform", 1.0),
                                                   ("area", 0.1), ("area", 1.0)]
    assert all(np.isfinite(e) and e >= 0 and 0 < t < 2 for _, _, e, t in rows)
    # the λ = 1, uniform row is what the registry's relative/uniform entry gives
    method = next(m for m in pt.METHODS if m.name == "structure-aware, relative, uniform")
    res, _ = pt.run_one(bc, method, sources["identity_A"], rig, {}, keep=False, time_single=False)
    assert rows[2][3] == pytest.approx(res.truth_rel, rel=1e-12)
    assert rows[2][2] == pytest.approx(np.mean(res.e), rel=1e-12)


# --- sources as users meet them (benchmarks/user_sources.py, user_evaluation.py) ----------------

sys.path.insert(0, str(REPO / "benchmarks"))
import user_evaluation as ue  # noqa: E402
import user_sources as us  # noqa: E402


@pytest.fixture(scope="module")
def user(quick):
    rig, sources = quick
    a = sources["identity_A"]
    b = pt.model_source(rig, "identity_B", "", pt.identity_weights(6))
    return rig, a, b, {s.name: s for s in us.make_user_sources(rig, a, b, quick=True)}


def test_sample_on_a_triangle():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 4, 0], [9, 9, 9]])
    F = np.array([[0, 1, 2], [1, 3, 2]])
    got = us.sample(V, F, np.array([0, 0, 1]), np.array([[1.0, 0, 0], [0.25, 0.25, 0.5], [0, 0.5, 0.5]]))
    np.testing.assert_allclose(got, [[0, 0, 0], [0.5, 2, 0], [4.5, 6.5, 4.5]])
    stacked = us.sample(np.stack([V, 2 * V]), F, np.array([0]), np.array([[0.0, 1, 0]]))
    np.testing.assert_allclose(stacked, [[[2, 0, 0]], [[4, 0, 0]]])


def test_remeshed_vertices_lie_on_their_true_points(user):
    rig, a, b, sources = user
    one = sources["remesh_1x"]
    # a new mesh: neither the reference's vertex count nor its triangles
    assert abs(len(one.V) / len(rig.neutral) - 1.0) < 0.25 and len(one.V) != len(rig.neutral)
    # each vertex is the identity's surface point named by its true triangle and barycentric
    corners = a.V[rig.F[one.true_triangles]]
    np.testing.assert_allclose(one.V, np.einsum("nk,nkj->nj", one.true_barycentric, corners), atol=1e-12)
    assert (one.true_barycentric >= -1e-12).all()
    np.testing.assert_allclose(one.true_barycentric.sum(axis=1), 1.0, atol=1e-12)
    # the exact answer is the model's answer at those points: displacement r - n sampled there
    j = rig.shape_names.index("jawOpen")
    disp = rig.shapes[j] - rig.neutral
    np.testing.assert_allclose(one.truth[j] - one.V, np.einsum("nk,nkj->nj", one.true_barycentric,
                                                               disp[rig.F[one.true_triangles]]), atol=1e-12)
    assert bc.face_areas(one.V, one.F).min() > 0


def b_remesh_points(rig, identity):
    W, G, tri, bary = us.isotropic_remesh(identity.V, identity.F, 1.0)
    return tri, bary


def test_moved_cropped_shuffled_sources(user):
    rig, a, b, sources = user
    one, moved, crop = sources["remesh_1x"], sources["remesh_1x_rot30_mm"], sources["cropped_shuffled_mm"]
    # the moved copy: same vertices, x -> s R x + t, and its truth moves with it
    np.testing.assert_allclose(moved.V, 10.0 * one.V @ moved.rotation.T + moved.translation, atol=1e-9)
    np.testing.assert_allclose(moved.truth, 10.0 * one.truth @ moved.rotation.T + moved.translation, atol=1e-9)
    assert moved.mm_per_unit == 1.0 and np.array_equal(moved.F, one.F) and moved.base == "remesh_1x"
    # the cropped one: the 55 % of the vertices nearest to the landmarks' centre, in one piece
    on_reference = us.sample(rig.neutral, rig.F, crop.true_triangles, crop.true_barycentric)
    centre = rig.neutral[rig.landmarks].mean(axis=0)
    all_points = us.sample(rig.neutral, rig.F, *b_remesh_points(rig, b))
    radius = np.quantile(np.linalg.norm(all_points - centre, axis=1), 0.55)
    assert np.linalg.norm(on_reference - centre, axis=1).max() <= radius + 1e-12
    assert 0.4 * len(all_points) < len(crop.V) <= 0.55 * len(all_points) + 1
    back = (crop.V - crop.translation) @ crop.rotation / crop.scale
    np.testing.assert_allclose(back, us.sample(b.V, rig.F, crop.true_triangles, crop.true_barycentric), atol=1e-9)
    # shuffled: the face list is not in the remesher's order (its first triangle's corners are far apart)
    assert np.abs(np.diff(crop.F[:50, 0])).mean() > 100


def test_correspondence_error_zero_at_the_truth_and_measured_off_it(user):
    rig, a, b, sources = user
    one = sources["remesh_1x"]
    exact = us.correspondence_error_mm(one.true_triangles, one.true_barycentric, one, rig)
    assert exact["mean"] == 0 and exact["max"] == 0 and exact["covered"] == 1.0
    # every point moved to the first corner of its triangle: the error is the distance to it, in mm
    first = np.zeros_like(one.true_barycentric)
    first[:, 0] = 1
    got = us.correspondence_error_mm(one.true_triangles, first, one, rig)
    true = np.einsum("nk,nkj->nj", one.true_barycentric, rig.neutral[rig.F[one.true_triangles]])
    want = np.linalg.norm(rig.neutral[rig.F[one.true_triangles, 0]] - true, axis=1) * 10
    assert got["mean"] == pytest.approx(want.mean()) and got["p95"] == pytest.approx(np.percentile(want, 95))
    half = np.arange(len(one.V)) % 2 == 0
    assert us.correspondence_error_mm(one.true_triangles, first, one, rig, half)["mean"] == \
        pytest.approx(want[half].mean())


def test_reference_vertices_and_gaps(user):
    rig, a, b, sources = user
    one = sources["remesh_2x"] if "remesh_2x" in sources else sources["remesh_1x"]
    index, distance_mm = us.reference_vertex_on_source(one, rig)
    assert index.shape == (len(rig.neutral),) and np.median(distance_mm) < 2.0
    V = np.array([[0.0, 0, 0], [0, 3, 0], [5, 0, 0], [5, 1, 0]])
    truth = np.array([[0.0, 0, 0], [0, 0.5, 0], [5, 0, 0], [5, 0.5, 0]])
    assert us.gaps_over_truth_mm(V, truth, np.array([[0, 1], [2, 3]]), 10.0) == pytest.approx((20.0, 5.0))


def test_user_tables_with_the_exact_correspondence_as_the_fit(user, monkeypatch):
    """The harness, with bc.fit_correspondence replaced by the exact answer: the automatic rows
    then equal the exact ones, and Table 8 reports zero error."""
    if not hasattr(bc, "Correspondence"):
        pytest.fail("bc.Correspondence is not in this build")
    rig, a, b, sources = user
    srcs = [sources["remesh_1x"], sources["remesh_1x_rot30_mm"]]
    identities = {s.name: a for s in srcs}

    def exact_fit(V, F, RV, RF, **_):
        s = next(x for x in srcs if x.V is V or np.array_equal(x.V, V))
        return us.exact_correspondence(bc, s, rig, a)

    monkeypatch.setattr(bc, "fit_correspondence", exact_fit, raising=False)
    pairs = {c: pt.contact_pairs(rig.neutral, rig.expressions[rig.index(c)]) for c in pt.CONTACT_SHAPES}
    fits, results = ue.evaluate_user_sources(bc, rig, srcs, identities, ["eyeBlink_L"], pairs, peer=False,
                                             log=lambda *_: None)
    auto = {f.source: f for f in fits if f.correspondence == "automatic"}
    assert all(f.status == "ok" and f.error["mean"] == 0 for f in auto.values())
    assert all(f.status == "not run" for f in fits if f.correspondence == "nricp (peer)")
    R = {(r.source, r.method, r.correspondence): r for r in results}
    sa = R[("remesh_1x", "structure-aware, relative, uniform", "(none)")]
    assert sa.status == "ok" and 0.3 < sa.median_relative < 1.2
    for (s, m, kind), r in R.items():
        if kind == "automatic" and r.status == "ok":
            assert r.median_relative == pytest.approx(R[(s, m, "exact")].median_relative)
    md, csvs = ue.user_tables(fits, results, srcs, ["eyeBlink_L"], {c: len(p) for c, p in pairs.items()})
    for title in ("Table 8", "Table 9", "Table 10", "Table 11", "Targets, as measured"):
        assert title in md
    assert "table8_correspondence.csv" in csvs and "table9_user_truth.csv" in csvs
