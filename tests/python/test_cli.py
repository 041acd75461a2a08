"""The `blendcore` console script, run in a subprocess on the shipped sample: the files it
writes, its summary, and its exit codes (0 success, 1 bad input with one line naming the
file, 2 bad usage)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc
from conftest import SAMPLE

REFERENCE = SAMPLE / "reference"
SOURCE = SAMPLE / "source_face.obj"
SHAPES = ["eyeBlink_L", "eyeBlink_R", "jawOpen", "mouthClose", "mouthSmile_L"]


def script() -> str:
    found = shutil.which("blendcore", path=str(Path(sys.executable).parent))
    assert found, "the blendcore console script is not installed beside this Python"
    return found


def run(*args, cwd=None):
    return subprocess.run([script(), *map(str, args)], capture_output=True, text=True, timeout=600, cwd=cwd,
                          stdin=subprocess.DEVNULL, check=False)


def assert_input_error(result, *words):
    assert result.returncode == 1, (result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr  # one line, no traceback
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture(scope="module")
def expected():
    source = bc.read_blendshapes(SOURCE)
    reference = bc.read_blendshapes(REFERENCE)
    solver = bc.StructureAwareTransfer(source.neutral, source.triangles)
    return source, reference, solver


@pytest.mark.parametrize("command", [[], ["transfer"], ["info"], ["preview"], ["evaluate"]])
def test_help_everywhere(command):
    result = run(*command, "--help")
    assert result.returncode == 0 and "usage: blendcore" in result.stdout


def test_transfer_to_obj_folder(tmp_path, expected):
    source, reference, solver = expected
    out = tmp_path / "rig"
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--method", "structure-aware")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""  # no progress bar when stderr is not a terminal
    assert f"wrote 5 shapes to {out}" in result.stdout
    assert "set-up" in result.stdout and "ms per shape" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == sorted(["neutral.obj"] + [f"{n}.obj" for n in SHAPES])
    written = bc.read_blendshapes(out)
    assert written.names == SHAPES and written.same_topology(source)
    np.testing.assert_array_equal(written.neutral, source.neutral)
    want = solver.transfer_many(reference.targets, reference_neutral=reference.neutral)
    np.testing.assert_allclose(written.targets, want, atol=1e-12)
    # the source's own non-vertex lines are kept in every file
    keep = [l for l in SOURCE.read_text().splitlines() if not l.startswith("v ")]
    assert [l for l in (out / "jawOpen.obj").read_text().splitlines() if not l.startswith("v ")] == keep


@pytest.mark.parametrize("ordering", ["amd", "metis"])
def test_transfer_with_an_explicit_ordering(tmp_path, expected, ordering):
    if ordering == "metis" and not bc.metis_available():
        result = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "rig", "--ordering", ordering,
                     "--method", "structure-aware")
        assert_input_error(result, "METIS")
        return
    source, reference, solver = expected
    out = tmp_path / "rig"
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--ordering", ordering, "--method", "structure-aware")
    assert result.returncode == 0, result.stderr
    want = solver.transfer_many(reference.targets, reference_neutral=reference.neutral)
    # another ordering only changes the rounding
    np.testing.assert_allclose(bc.read_blendshapes(out).targets, want, atol=1e-9)


def test_transfer_rejects_an_unknown_ordering(tmp_path):
    result = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "rig", "--ordering", "nested")
    assert result.returncode == 2 and "--ordering" in result.stderr


def test_transfer_into_a_folder_with_other_files_says_so(tmp_path):
    out = tmp_path / "rig"
    out.mkdir()
    (out / "old_shape.obj").write_text("v 0 0 0\n")
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--shapes", "jawOpen")
    assert result.returncode == 0, result.stderr
    assert "also holds old_shape.obj" in result.stderr
    assert (out / "old_shape.obj").read_text() == "v 0 0 0\n" and (out / "jawOpen.obj").is_file()


def test_transfer_to_glb_with_shapes_and_absolute(tmp_path, expected):
    source, reference, solver = expected
    out = tmp_path / "rig.glb"
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--shapes", "jawOpen,eyeBlink_L", "--absolute",
                 "--lam", "2", "--weighting", "area", "--method", "structure-aware")
    assert result.returncode == 0, result.stderr
    assert "absolute, lam=2, area weighting" in result.stdout
    rig = bc.read_blendshapes(out)
    assert rig.names == ["jawOpen", "eyeBlink_L"]
    area = bc.StructureAwareTransfer(source.neutral, source.triangles, lam=2.0, weighting="area")
    want = area.transfer_many(reference.select(["jawOpen", "eyeBlink_L"]).targets)
    np.testing.assert_allclose(rig.targets, want, atol=1e-5)  # glTF stores float32


def test_transfer_to_usd_and_from_gltf(tmp_path, expected):
    source, reference, solver = expected
    bc.write_blendshapes(tmp_path / "reference.gltf", reference)
    result = run("transfer", tmp_path / "reference.gltf", SOURCE, "-o", tmp_path / "out.usda", "--batch", "2",
                 "--method", "structure-aware")
    assert result.returncode == 0, result.stderr
    rig = bc.read_blendshapes(tmp_path / "out.usda")
    assert rig.names == SHAPES
    want = solver.transfer_many(reference.targets, reference_neutral=reference.neutral)
    np.testing.assert_allclose(rig.targets, want, atol=1e-4)


def test_bad_usage_exits_2(tmp_path):
    assert run().returncode == 2
    assert run("transfer", REFERENCE, SOURCE).returncode == 2  # no -o
    assert run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x", "--lam", "-1").returncode == 2
    assert run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x", "--method", "magic").returncode == 2
    assert run("frobnicate").returncode == 2
    assert not (tmp_path / "x").exists()


def test_missing_file(tmp_path):
    assert_input_error(run("transfer", tmp_path / "nope", SOURCE, "-o", tmp_path / "out.glb"), "nope")
    assert_input_error(run("transfer", REFERENCE, tmp_path / "missing.obj", "-o", tmp_path / "out.glb"),
                       "missing.obj", "no such file")
    assert_input_error(run("info", tmp_path / "missing.glb"), "missing.glb")
    assert not (tmp_path / "out.glb").exists()


def test_mismatched_vertex_counts(tmp_path):
    folder = tmp_path / "reference"
    shutil.copytree(REFERENCE, folder)
    (folder / "jawOpen.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    result = run("transfer", folder, SOURCE, "-o", tmp_path / "out")
    assert_input_error(result, "jawOpen.obj", "has 3 vertices", "9409")
    assert not (tmp_path / "out").exists()


def test_unknown_shape_name(tmp_path):
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "out.glb", "--shapes", "jawOpen,frown"),
                       "reference", "frown")


def test_unknown_extension(tmp_path):
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "out.fbx"), "out.fbx", "unknown extension")
    odd = tmp_path / "face.xyz"
    odd.write_text("1 2 3\n")
    assert_input_error(run("transfer", REFERENCE, odd, "-o", tmp_path / "out.glb"), "face.xyz", "unknown extension")
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "out.obj"), "out.obj", "single mesh")


@pytest.mark.parametrize("name, data", [
    ("corrupt.glb", b"glTF\x02\x00\x00\x00\xff\xff\x00\x00garbage"),
    ("corrupt.gltf", b"{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [ broken"),
    ("corrupt.usda", b"#usda 1.0\n(\n  this is not usd\n"),
    ("corrupt.obj", b"v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n"),
])
def test_corrupt_file(tmp_path, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    assert_input_error(run("info", path), name)
    assert_input_error(run("transfer", REFERENCE, path, "-o", tmp_path / "out.glb"), name)
    assert not (tmp_path / "out.glb").exists()


def test_debug_shows_the_traceback(tmp_path):
    result = run("--debug", "info", tmp_path / "missing.obj")
    assert result.returncode == 1 and "Traceback" in result.stderr


def test_info_json_on_the_sample():
    result = run("info", REFERENCE, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["format"] == "obj-folder" and info["vertices"] == 9409 and info["polygons"] == 9230
    assert info["components"] == 1 and info["boundary_loops"] == 4  # eyes, mouth, outer rim
    assert info["shapes"] == SHAPES
    text = run("info", SOURCE)
    assert text.returncode == 0 and "boundary loops  4" in text.stdout and "shapes          0" in text.stdout


def test_preview_writes_pngs(tmp_path):
    result = run("preview", REFERENCE, "-o", tmp_path / "rig.png", "--max-shapes", "2")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "rig.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bc.write_blendshapes(tmp_path / "copy.glb", bc.read_blendshapes(REFERENCE, shapes=["jawOpen"]))
    result = run("preview", REFERENCE, "--compare", tmp_path / "copy.glb", "-o", tmp_path / "cmp.png")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "cmp.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert_input_error(run("preview", REFERENCE, "--compare", SAMPLE.parent.parent / "tests" / "python" /
                           "conftest.py", "-o", tmp_path / "bad.png"), "conftest.py")


def test_evaluate(tmp_path):
    assert_input_error(run("evaluate", "--script", tmp_path / "none.py"), "none.py", "not there")
    fake = tmp_path / "tables.py"
    fake.write_text("import sys\nprint('args', sys.argv[1:])\nsys.exit(3)\n")
    result = run("evaluate", "--script", fake, "--quick")
    assert result.returncode == 3 and "args ['--quick']" in result.stdout


def test_progress_bar_on_a_terminal(tmp_path):
    import os
    import pty

    import fcntl
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 24 lines, 100 columns
    proc = subprocess.Popen([script(), "transfer", str(REFERENCE), str(SOURCE), "-o", str(tmp_path / "rig.glb")],
                            stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO once the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    stdout = proc.communicate(timeout=600)[0].decode()
    assert proc.returncode == 0
    bar = b"".join(chunks).decode(errors="replace")
    assert "transfer" in bar and "5/5" in bar  # tqdm's bar went to the terminal
    assert "wrote 5 shapes" in stdout


def test_registry_lists_methods_whose_classes_exist(monkeypatch):
    from blendcore import methods

    names = methods.available_methods()
    assert "structure-aware" in names
    for method in methods.METHODS:
        assert (method.name in names) == hasattr(bc, method.class_name)

    class Fake:
        def __init__(self, V, F, neutral):
            self.V = V

        def transfer_many(self, refs):
            return np.repeat(self.V[None], len(refs), axis=0)

    monkeypatch.setattr(bc, "DeltaTransfer", Fake, raising=False)
    assert "delta" in methods.available_methods()
    source = bc.read_blendshapes(SOURCE)
    reference = bc.read_blendshapes(REFERENCE)
    transfer = methods.build_transfer("delta", source, reference)
    assert transfer(reference.targets).shape == (5, source.vertex_count, 3)
    with pytest.raises(KeyError, match="unknown method"):
        methods.build_transfer("magic", source, reference)


@pytest.mark.skipif(not hasattr(bc, "ExpressionCloning"), reason="ExpressionCloning not in this build")
def test_expression_cloning_with_landmarks(tmp_path):
    from conftest import ICT

    # the shipped file of the 68 ICT landmarks, as a user passes it
    result = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "rig.glb", "--method", "expression-cloning",
                 "--landmarks", ICT / "landmarks.txt")
    assert result.returncode == 0, result.stderr
    assert bc.read_blendshapes(tmp_path / "rig.glb").names == SHAPES
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", "--method",
                           "expression-cloning"), "needs landmarks")


@pytest.mark.skipif(not hasattr(bc, "ExampleBasedCloning"), reason="ExampleBasedCloning not in this build")
def test_example_based_with_source_keys(tmp_path):
    keys = tmp_path / "keys"
    keys.mkdir()
    for name in ["neutral", "jawOpen", "mouthSmile_L"]:
        shutil.copy(REFERENCE / f"{name}.obj", keys)
    # source = the reference neutral with the reference's own keys: key shapes come back exactly
    result = run("transfer", REFERENCE, REFERENCE / "neutral.obj", "-o", tmp_path / "rig", "--method",
                 "example-based", "--source-keys", keys, "--shapes", "jawOpen,mouthSmile_L")
    assert result.returncode == 0, result.stderr
    rig = bc.read_blendshapes(tmp_path / "rig")
    reference = bc.read_blendshapes(REFERENCE)
    np.testing.assert_allclose(rig["jawOpen"], reference["jawOpen"], atol=1e-6)


def test_preview_displacement(tmp_path):
    result = run("preview", SOURCE, "--compare", REFERENCE / "neutral.obj", "--displacement", "-o",
                 tmp_path / "d.png", "--view", "side")
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "d.png").stat().st_size > 1000
    assert_input_error(run("preview", REFERENCE, "-o", tmp_path / "p.bmp"), "p.bmp", "image extension")


def test_preview_without_matplotlib_names_the_extra(tmp_path, monkeypatch):
    import sys as _sys

    from blendcore import preview

    monkeypatch.setitem(_sys.modules, "matplotlib", None)
    with pytest.raises(ImportError, match=r"blendcore\[preview\]"):
        preview.render_preview(tmp_path / "p.png", bc.read_blendshapes(SOURCE))


@pytest.mark.parametrize("method, class_name", [("delta", "DeltaTransfer"), ("deformation", "DeformationTransfer"),
                                                ("contact-aware", "ContactAwareTransfer")])
def test_same_topology_methods(tmp_path, method, class_name):
    if not hasattr(bc, class_name):
        pytest.skip(f"{class_name} not in this build")
    out = tmp_path / "rig"
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--method", method, "--shapes", "jawOpen,mouthClose")
    assert result.returncode == 0, result.stderr
    assert f"({method})" in result.stdout
    rig = bc.read_blendshapes(out)
    source = bc.read_blendshapes(SOURCE)
    reference = bc.read_blendshapes(REFERENCE)
    assert rig.names == ["jawOpen", "mouthClose"] and rig.same_topology(source)
    assert np.isfinite(rig.targets).all()
    if method == "delta":
        np.testing.assert_allclose(rig["jawOpen"], source.neutral + reference["jawOpen"] - reference.neutral,
                                   atol=1e-9)
    # a triangulated copy of the source is the same topology: no correspondence is fitted
    other = tmp_path / "tri.obj"
    bc.write_blendshapes(other, bc.BlendshapeSet.from_triangles(source.neutral, source.triangles))
    result = run("transfer", REFERENCE, other, "-o", tmp_path / "tri_rig", "--method", method, "--shapes",
                 "jawOpen,mouthClose")
    assert result.returncode == 0, result.stderr
    assert "correspondence" not in result.stdout + result.stderr
    np.testing.assert_allclose(bc.read_blendshapes(tmp_path / "tri_rig").targets, rig.targets, atol=1e-5)


def test_default_method_is_contact_aware_with_the_rigs_contact_shapes(tmp_path):
    """No --method: Saito's contact-aware transfer, with the contact shapes found in the rig --
    the same as building bc.ContactAwareTransfer with eyeBlink_L/R and mouthClose by hand."""
    out = tmp_path / "rig"
    result = run("transfer", REFERENCE, SOURCE, "-o", out)
    assert result.returncode == 0, result.stderr
    assert "(contact-aware)" in result.stdout
    assert "contact shapes (found in the rig): eyeBlink_L, eyeBlink_R, mouthClose" in result.stdout
    source = bc.read_blendshapes(SOURCE)
    reference = bc.read_blendshapes(REFERENCE)
    solver = bc.ContactAwareTransfer(source.neutral, source.triangles, reference.neutral, reference.triangles,
                                     contact_shapes=reference.select(["eyeBlink_L", "eyeBlink_R", "mouthClose"]).targets)
    np.testing.assert_allclose(bc.read_blendshapes(out).targets, solver.transfer_many(reference.targets), atol=1e-5)
    # the paper's method does not close the eyelids; the default does (within 1 mm of the source's
    # own lid pairs, which the reference brings within 0.8 mm)
    from scipy.spatial import cKDTree

    blink = reference["eyeBlink_L"]
    pairs = cKDTree(blink).query_pairs(0.08, output_type="ndarray")
    pairs = pairs[np.linalg.norm(reference.neutral[pairs[:, 0]] - reference.neutral[pairs[:, 1]], axis=1) >= 0.6]
    assert len(pairs) >= 5
    default_gap = np.linalg.norm(np.diff(bc.read_blendshapes(out)["eyeBlink_L"][pairs], axis=1), axis=2).mean()
    paper = bc.StructureAwareTransfer(source.neutral, source.triangles).transfer(blink, reference.neutral)
    paper_gap = np.linalg.norm(np.diff(paper[pairs], axis=1), axis=2).mean()
    assert default_gap < 0.1 < paper_gap, (default_gap, paper_gap)


def test_contact_shapes_option(tmp_path):
    out = tmp_path / "rig.glb"
    result = run("transfer", REFERENCE, SOURCE, "-o", out, "--contact-shapes", "mouthClose", "--shapes", "jawOpen")
    assert result.returncode == 0, result.stderr
    assert "contact shapes (given): mouthClose" in result.stdout
    source = bc.read_blendshapes(SOURCE)
    reference = bc.read_blendshapes(REFERENCE)
    solver = bc.ContactAwareTransfer(source.neutral, source.triangles, reference.neutral, reference.triangles,
                                     contact_shapes=reference.select(["mouthClose"]).targets)
    np.testing.assert_allclose(bc.read_blendshapes(out)["jawOpen"], solver.transfer(reference["jawOpen"]), atol=1e-5)
    result = run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "none.glb", "--contact-shapes", "none")
    assert result.returncode == 0 and "contact shapes (given): none" in result.stdout
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", "--contact-shapes", "frown"),
                       "--contact-shapes", "frown")
    assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", "--method", "structure-aware",
                           "--contact-shapes", "mouthClose"), "--contact-shapes")


def test_paper_options_belong_to_the_papers_method(tmp_path):
    for flag in (["--absolute"], ["--lam", "2"], ["--weighting", "area"], ["--ordering", "amd"]):
        assert_input_error(run("transfer", REFERENCE, SOURCE, "-o", tmp_path / "x.glb", *flag), flag[0],
                           "structure-aware")
    assert not (tmp_path / "x.glb").exists()
