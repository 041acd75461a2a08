"""The repository's ICT-FaceKit subset (data/ict) gives back the full model's data bit for bit:
every array's SHA-256 matches the one data/ict/make_subset.py computed on the full model, the
OBJ files are the distributed bytes, the subset format keeps every bit (also -0.0 against 0.0)
on a model built here, and data/sample is exactly what data/sample/make_sample.py writes."""

import importlib.util
import sys

import numpy as np
import pytest

import ict_facekit  # on sys.path through conftest (data/ict)
from conftest import ICT, REPO, SAMPLE


def _module(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


make_subset = _module(ICT / "make_subset.py", "make_subset")


@pytest.fixture(scope="module")
def model():
    return ict_facekit.load()


def test_arrays_have_the_documented_shapes_and_types(model):
    assert model["neutral"].shape == (26719, 3) and model["neutral"].dtype == np.float32
    assert model["polygons"].shape == (26384, 4) and model["polygons"].dtype == np.int32
    assert model["expressions"].shape == (53, 26719, 3) and model["expressions"].dtype == np.float32
    assert model["identities"].shape == (20, 26719, 3) and model["identities"].dtype == np.float32
    assert list(model["identity_names"]) == [f"identity{i:03d}" for i in range(20)]
    assert len(set(model["expression_names"].tolist())) == 53 and "jawOpen" in model["expression_names"]
    assert model["polygons"].max() == 26718 and (model["polygons"][:, :3] >= 0).all()
    assert (model["polygons"][:, 3] == -1).sum() == 548  # 25,836 quads and 548 triangles


def test_every_array_is_the_full_models_bit_for_bit(model):
    digests = ict_facekit.manifest()["arrays"]
    assert sorted(digests) == sorted(ict_facekit.ARRAYS)
    for name in ict_facekit.ARRAYS:
        assert ict_facekit.array_digest(model[name]) == digests[name], name


def test_digest_sees_one_flipped_bit(model):
    changed = model["expressions"].copy()
    changed.view(np.uint32)[17, 4000, 1] ^= 1  # the last mantissa bit of one coordinate
    assert ict_facekit.array_digest(changed) != ict_facekit.manifest()["arrays"]["expressions"]


def test_obj_files_are_the_distributed_bytes():
    folder = ict_facekit.obj_folder()
    assert folder == ICT / "obj"
    wanted = ict_facekit.manifest()["obj"]
    assert len(wanted) == 6
    for name, digest in wanted.items():
        assert ict_facekit.file_digest(folder / name) == digest, name


def test_a_damaged_obj_file_is_written_again():
    path = ict_facekit.obj_folder() / "jawOpen.obj"
    original = path.read_bytes()
    path.write_bytes(original[:1000])  # as an interrupted copy would leave it
    assert ict_facekit.obj_folder() == ICT / "obj"
    assert path.read_bytes() == original


def test_the_obj_neutral_is_the_npz_neutral(model):
    lines = [l.split() for l in (ICT / "obj" / "generic_neutral_mesh.obj").read_text().splitlines()
             if l.startswith("v ")]
    np.testing.assert_allclose(np.array([l[1:4] for l in lines], dtype=np.float64), model["neutral"],
                               rtol=0, atol=1e-5)


def test_subset_format_keeps_every_bit(tmp_path, model):
    """make_subset's storage on a small model built here: expressions that leave vertices
    untouched, move one coordinate by one ulp, or turn 0.0 into -0.0 all come back exactly."""
    n = 300
    neutral = model["neutral"][:n].copy()
    neutral[5] = 0.0
    expressions = np.repeat(neutral[None], 4, axis=0)
    expressions[1, 10:20] = model["expressions"][0, 10:20] + 1.0
    expressions[2, 7, 2] = np.nextafter(neutral[7, 2], np.float32(np.inf))
    expressions[3, 5, 0] = -0.0
    full = {"neutral": neutral, "polygons": model["polygons"][:50], "expression_names": np.array(list("abcd")),
            "expressions": expressions, "identity_names": model["identity_names"],
            "identities": model["identities"][:, :n]}
    stored = make_subset.subset_arrays(full)
    assert len(stored["expression_rows"]) == 0 + 10 + 1 + 1
    make_subset.write_npz_lzma(tmp_path / "model.npz", stored)
    back = ict_facekit.load_subset(tmp_path / "model.npz")
    for name in ict_facekit.ARRAYS:
        assert ict_facekit.array_digest(back[name]) == ict_facekit.array_digest(full[name]), name
    assert np.signbit(back["expressions"][3, 5, 0]) and not np.signbit(back["expressions"][0, 5, 0])
    again = tmp_path / "again.npz"
    make_subset.write_npz_lzma(again, stored)
    assert again.read_bytes() == (tmp_path / "model.npz").read_bytes()  # reproducible bytes


def test_missing_or_inconsistent_data_is_named(tmp_path, model):
    with pytest.raises(FileNotFoundError, match="folder: no ICT-FaceKit model at .*ict_facekit.npz"):
        ict_facekit.load(tmp_path)
    with pytest.raises(FileNotFoundError, match="path: no ICT-FaceKit subset"):
        ict_facekit.load_subset(tmp_path / "none.npz")
    stored = make_subset.subset_arrays({**model, "identities": model["identities"][:1]})
    stored["expression_rows"] = stored["expression_rows"][:-1]
    make_subset.write_npz_lzma(tmp_path / "bad.npz", stored)
    with pytest.raises(ValueError, match="is inconsistent: .* moved vertices"):
        ict_facekit.load_subset(tmp_path / "bad.npz")


def test_landmarks_are_the_benchmarks_68_face_vertices():
    landmarks = ict_facekit.landmarks()
    assert landmarks.shape == (68,) and len(set(landmarks.tolist())) == 68
    assert landmarks.min() >= 0 and landmarks.max() < ict_facekit.NARROW_VERTICES
    sys.path.insert(0, str(REPO / "benchmarks"))
    import paper_tables

    np.testing.assert_array_equal(landmarks, paper_tables.LANDMARKS)


def test_sample_rig_is_what_make_sample_writes(tmp_path):
    make_sample = _module(SAMPLE / "make_sample.py", "make_sample")
    make_sample.main(here=tmp_path)
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*.obj"))
    assert len(written) == 7
    for relative in written:
        assert (tmp_path / relative).read_bytes() == (SAMPLE / relative).read_bytes(), relative
