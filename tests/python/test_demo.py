"""The README's demo, scripts/demo.sh (`blendcore transfer` of the sample rig onto a head of its
own topology, a glb and two preview PNGs, then `blendcore animate` of the new rig by a Live Link
Face take), and the Python example examples/transfer_sample.py
(the paper's method on the sample face of the rig's topology, one OBJ per blendshape)."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import blendcore as bc
from conftest import REPO, SAMPLE


def test_demo_script_transfers_onto_a_head_of_another_topology_and_closes_its_eyes(tmp_path):
    out = tmp_path / "demo"
    blendcore = shutil.which("blendcore", path=str(Path(sys.executable).parent))
    assert blendcore, "the blendcore console script is not installed beside this Python"
    env = dict(os.environ, BLENDCORE_DEMO_NO_SETUP="1", BLENDCORE_DEMO_OUT=str(out),
               PATH=f"{Path(blendcore).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    result = subprocess.run(["bash", str(REPO / "scripts" / "demo.sh")], capture_output=True, text=True,
                            timeout=900, env=env, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    head = bc.read_blendshapes(SAMPLE / "new_head.obj")
    reference = bc.read_blendshapes(SAMPLE / "reference")
    assert head.vertex_count != reference.vertex_count  # its own topology
    rig = bc.read_blendshapes(out / "new_head_rig.glb")
    assert rig.names == reference.names and rig.vertex_count == head.vertex_count
    np.testing.assert_allclose(rig.neutral, head.neutral, atol=1e-5)
    assert "fit quality" in result.stderr and "(contact-aware, correspondence fitted)" in result.stdout
    assert bc.load_correspondence(out / "new_head_corr.npz").source_vertex_count == head.vertex_count
    # the real head of other origin: MakeHuman's, fitted with no input, its unit found (dm)
    makehuman = bc.read_blendshapes(out / "makehuman_head.obj")
    mh_rig = bc.read_blendshapes(out / "makehuman_head_rig.glb")
    assert mh_rig.names == reference.names and mh_rig.vertex_count == makehuman.vertex_count
    np.testing.assert_allclose(mh_rig.neutral * mh_rig.meters_per_unit, makehuman.neutral * 0.1, atol=1e-6)
    assert bc.load_correspondence(out / "makehuman_head_corr.npz").report["accepted"]
    # the whole character, rigged in one step with the shipped reference: every part keyed, the
    # lower teeth following the jaw, the upper teeth still
    character = bc.read_character(out / "makehuman_character_rig.glb")
    assert len(character) == 10 and len(character.names) == 53
    assert "helper-lower-teeth" in result.stdout and "jaw" in result.stdout
    lower, upper = character.part("helper-lower-teeth").mesh, character.part("helper-upper-teeth").mesh
    assert np.abs(lower["jawOpen"] - lower.neutral).max() > 0.01  # > 1 cm in metres
    assert np.abs(upper["jawOpen"] - upper.neutral).max() < 1e-6
    for png in ("makehuman_head_preview.png", "makehuman_head_fit.png", "new_head_preview.png", "new_head_fit.png",
                "new_head_animation.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the new rig, animated by the sample take's ARKit curves, matched to its shapes by alias
    animation = bc.read_animation(out / "new_head_animated.glb")
    assert list(animation.names) == list(reference.names) and animation.frame_count == 240 and animation.fps == 60
    curves = bc.read_weight_curves(SAMPLE / "motion" / "live_link_face.csv")
    blink = animation.weights[:, list(animation.names).index("eyeBlink_L")]
    np.testing.assert_allclose(blink, curves.weights[:, curves.names.index("EyeBlinkLeft")], atol=1e-6)
    assert "matched 5 rig shapes" in result.stdout
    # the eyes close: at the lid pairs the reference's eyeBlink_L closes (carried to the head
    # vertices whose true points, on the head's known identity, are nearest to them) the gap is
    # within 1 mm of the exact answer's, where it was over 4 mm open
    from scipy.spatial import cKDTree

    sys.path.insert(0, str(SAMPLE))
    import make_new_head

    identity, identity_F = make_new_head.identity_face()
    triangles, barycentric, _, _ = bc.closest_points(identity, identity_F, head.neutral)

    def at_points(X):
        return np.einsum("nkj,nk->nj", X[identity_F[triangles]], barycentric)

    blink = reference["eyeBlink_L"]
    pairs = cKDTree(blink).query_pairs(0.08, output_type="ndarray")
    pairs = pairs[np.linalg.norm(reference.neutral[pairs[:, 0]] - reference.neutral[pairs[:, 1]], axis=1) >= 0.6]
    _, nearest = cKDTree(at_points(reference.neutral)).query(reference.neutral[pairs.ravel()])
    nearest = nearest.reshape(-1, 2)

    def gap(X):
        return np.linalg.norm(np.diff(X[nearest], axis=1), axis=2).mean()

    exact = at_points(identity + blink - reference.neutral)
    assert gap(rig["eyeBlink_L"]) < gap(exact) + 0.1 < 0.4 < gap(head.neutral), (
        gap(rig["eyeBlink_L"]), gap(exact), gap(head.neutral))   # cm


def test_example_writes_every_blendshape(tmp_path):
    out = tmp_path / "demo"
    result = subprocess.run(
        [sys.executable, str(REPO / "examples" / "transfer_sample.py"), str(SAMPLE / "reference"),
         str(SAMPLE / "source_face.obj"), "-o", str(out)],
        capture_output=True, text=True, timeout=300, check=False)
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in (SAMPLE / "reference").glob("*.obj") if p.name != "neutral.obj")
    assert sorted(p.name for p in out.iterdir()) == names
    V, F = bc.read_mesh(SAMPLE / "source_face.obj")
    neutral, _ = bc.read_mesh(SAMPLE / "reference" / "neutral.obj")
    solver = bc.StructureAwareTransfer(V, F)
    for name in names:
        written, written_F = bc.read_mesh(out / name)
        np.testing.assert_array_equal(written_F, F)
        reference, _ = bc.read_mesh(SAMPLE / "reference" / name)
        np.testing.assert_allclose(written, solver.transfer(reference, neutral), atol=1e-6)
        assert f"wrote {out / name}" in result.stdout
    assert "5 transfers (relative" in result.stdout
