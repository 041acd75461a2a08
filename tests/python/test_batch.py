"""bc.batch and `blendcore batch` on the local process pool: outputs byte for byte those of single
`blendcore transfer` runs, the report (rows, checksums, fit figures, CSV = JSON), the reference
prepared once per worker, resume, a saved correspondence reused from a manifest, bad heads as
rows with their reasons, and the exit codes 0 / 3 / 1."""

import csv
import json
import shutil

import numpy as np
import pytest

import blendcore as bc
from batch_heads import NEW_HEAD, REFERENCE, SHAPES, identity_head, run_cli, sphere
from blendcore.batch.checksums import sha256
from blendcore.rig_transfer import PreparedReference


@pytest.fixture(scope="module")
def heads(tmp_path_factory):
    folder = tmp_path_factory.mktemp("heads")
    identity_head(folder / "id1.obj", 1)
    identity_head(folder / "id2.obj", 2)
    shutil.copy(NEW_HEAD, folder / "remeshed.obj")
    return folder


@pytest.fixture(scope="module")
def done(heads, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    report = bc.batch(REFERENCE, heads, out, shapes=SHAPES, workers=2)
    return out, report


def test_every_head_done_and_reported(done):
    out, report = done
    assert report.exit_code == 0 and [r["id"] for r in report.rows] == ["id1", "id2", "remeshed"]
    for row in report.rows:
        assert row["status"] == "done" and row["error"] == ""
        assert row["output"] == str(out / f"{row['id']}.glb") and sha256(row["output"]) == row["output_sha256"]
        assert row["shape_count"] == 2 and row["seconds_total"] > 0
    fitted = report.rows[2]
    assert fitted["correspondence_origin"] == "fitted" and fitted["fit_accepted"] is True
    assert 0 < fitted["fit_residual_median"] < fitted["fit_residual_p95"] and "limit" in fitted["fit_quality"]
    assert fitted["correspondence"] == str(out / "remeshed.correspondence.npz")
    assert sha256(fitted["correspondence"]) == fitted["correspondence_sha256"]
    assert bc.load_correspondence(fitted["correspondence"]).source_vertex_count == fitted["source_vertices"]
    assert report.rows[0]["correspondence"] is None  # the reference's topology: nothing fitted, nothing saved
    # the CSV and the JSON hold the same rows
    with open(report.paths["csv"], newline="") as f:
        table = list(csv.DictReader(f))
    data = json.loads(report.paths["json"].read_text())
    assert [r["id"] for r in table] == [r["id"] for r in data["rows"]] == ["id1", "id2", "remeshed"]
    assert [r["output_sha256"] for r in table] == [r["output_sha256"] for r in report.rows]
    assert data["summary"]["done"] == 3 and data["summary"]["failed"] == 0
    assert set(data["summary"]["mean_seconds"]) == {"read", "fit", "transfer", "write", "total"}
    assert not list(out.glob(".*"))  # no temporary files left


def test_the_reference_is_prepared_once_per_worker(done):
    _, report = done
    # every row says how many preparations its worker process had made: one, on its first head
    assert {r["worker_preparations"] for r in report.rows} == {1}
    workers = {r["worker"] for r in report.rows}
    assert sum(1 for r in report.rows if r["seconds_prepare"] > 0) == len(workers)


def test_outputs_are_the_bytes_of_single_transfers(done, heads, tmp_path):
    out, _ = done
    for name in ["id1", "remeshed"]:
        single = tmp_path / f"{name}.glb"
        result = run_cli("transfer", REFERENCE, heads / f"{name}.obj", "-o", single, "--shapes", ",".join(SHAPES))
        assert result.returncode == 0, result.stderr
        assert single.read_bytes() == (out / f"{name}.glb").read_bytes(), name


def test_a_prepared_reference_gives_the_same_rig_and_searches_contact_shapes_once(heads):
    prepared = PreparedReference(REFERENCE)
    for name in ["id1", "id2"]:
        rig, report = bc.transfer_rig(prepared, heads / f"{name}.obj", shapes=SHAPES)
        plain, plain_report = bc.transfer_rig(REFERENCE, heads / f"{name}.obj", shapes=SHAPES)
        np.testing.assert_array_equal(rig.skin.mesh.targets, plain.skin.mesh.targets)
        assert report.contact_shapes == plain_report.contact_shapes
    assert prepared.contact_searches == 1


def test_a_prepared_reference_prepares_the_fit_once_and_fits_as_the_reference_does(heads, tmp_path):
    # two heads of another topology (the second turned and in other units): both fitted through
    # the one FitReference, each rig the array-for-array rig of the plain reference
    V, F = bc.read_mesh(heads / "remeshed.obj")
    turned = tmp_path / "turned.obj"
    c, s = np.cos(0.4), np.sin(0.4)
    bc.write_mesh(turned, 10.0 * V @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]).T, F)
    prepared = PreparedReference(REFERENCE)
    for path in [heads / "remeshed.obj", turned]:
        rig, report = bc.transfer_rig(prepared, path, shapes=SHAPES)
        plain, plain_report = bc.transfer_rig(REFERENCE, path, shapes=SHAPES)
        assert report.correspondence_origin == plain_report.correspondence_origin == "fitted"
        np.testing.assert_array_equal(rig.skin.mesh.targets, plain.skin.mesh.targets)
    assert prepared.fit_preparations == 1


def test_a_saved_correspondence_is_reused_from_a_manifest(done, heads, tmp_path):
    out, _ = done
    manifest = tmp_path / "heads.csv"
    manifest.write_text(f"head,id,correspondence\n{heads / 'remeshed.obj'},again,{out / 'remeshed.correspondence.npz'}\n")
    report = bc.batch(REFERENCE, manifest, tmp_path / "out", shapes=SHAPES, workers=1)
    row = report.rows[0]
    assert row["status"] == "done" and row["correspondence_origin"] == "loaded" and row["seconds_fit"] == 0
    fitted = bc.read_blendshapes(out / "remeshed.glb")
    loaded = bc.read_blendshapes(tmp_path / "out" / "again.glb")
    np.testing.assert_allclose(loaded.targets, fitted.targets, atol=1e-6)


def test_resume_skips_complete_heads_and_redoes_changed_ones(heads, tmp_path):
    out = tmp_path / "out"
    sources = [str(heads / "id1.obj"), str(heads / "id2.obj")]
    first = bc.batch(REFERENCE, sources, out, shapes=SHAPES, workers=1, preview=True)
    assert [r["status"] for r in first.rows] == ["done", "done"]
    assert all(r["preview"] and sha256(r["preview"]) == r["preview_sha256"] for r in first.rows)
    again = bc.batch(REFERENCE, sources, out, shapes=SHAPES, workers=1, preview=True)
    assert [r["status"] for r in again.rows] == ["skipped", "skipped"] and again.exit_code == 0
    assert [r["output_sha256"] for r in again.rows] == [r["output_sha256"] for r in first.rows]
    with open(out / "id2.glb", "ab") as f:  # a damaged output is done again, the other is not
        f.write(b"\0")
    third = bc.batch(REFERENCE, sources, out, shapes=SHAPES, workers=1, preview=True)
    assert [r["status"] for r in third.rows] == ["skipped", "done"]
    assert sha256(out / "id2.glb") == first.rows[1]["output_sha256"]
    other = bc.batch(REFERENCE, sources, out, shapes=["jawOpen"], workers=1, preview=True)  # other settings
    assert [r["status"] for r in other.rows] == ["done", "done"]
    # the journal holds one row per head after each run
    lines = (out / "batch_report.jsonl").read_text().splitlines()
    assert sorted(json.loads(l)["id"] for l in lines) == ["id1", "id2"]


def test_a_dry_run_checks_without_transferring(heads, tmp_path):
    manifest = tmp_path / "heads.jsonl"
    manifest.write_text(json.dumps({"head": str(heads / "id1.obj"), "units": "cm"}) + "\n"
                        + json.dumps({"head": str(heads / "id2.obj"), "units": "parsecs"}) + "\n")
    report = bc.batch(REFERENCE, manifest, tmp_path / "out", dry_run=True, workers=0)
    assert [r["status"] for r in report.rows] == ["checked", "failed"] and report.exit_code == 3
    assert "line 2" in report.rows[1]["error"] and "units" in report.rows[1]["error"]
    assert not list((tmp_path / "out").glob("*.glb"))


def test_bad_heads_become_rows_and_the_others_are_done(heads, tmp_path):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "unreadable.obj").write_text("this is not a mesh\n")
    sphere(bad / "sphere.obj", subdivisions=2)
    manifest = tmp_path / "heads.csv"
    manifest.write_text("head,id,units,landmarks\n"
                        f"{heads / 'id1.obj'},good,,\n"
                        f"{tmp_path / 'missing.obj'},missing,,\n"
                        f"{bad / 'unreadable.obj'},unreadable,,\n"
                        f"{bad / 'sphere.obj'},sphere,,\n"
                        f"{heads / 'id2.obj'},bad_units,lightyears,\n"
                        f"{heads / 'id2.obj'},bad_landmarks,,nose=1;chin=2\n"
                        f"{heads / 'id2.obj'},good,,\n")
    out = tmp_path / "out"
    result = run_cli("batch", REFERENCE, manifest, "-o", out, "--shapes", ",".join(SHAPES), "--workers", "2")
    assert result.returncode == 3, result.stderr
    rows = {r["id"] if r["index"] != 6 else "duplicate": r
            for r in json.loads((out / "batch_report.json").read_text())["rows"]}
    assert rows["good"]["status"] == "done" and (out / "good.glb").is_file()
    reasons = {"missing": "no such file", "unreadable": "unreadable.obj", "sphere": "could not be fitted",
               "bad_units": "units", "bad_landmarks": "landmark", "duplicate": "used twice"}
    for name, words in reasons.items():
        assert rows[name]["status"] == "failed" and words in rows[name]["error"], (name, rows[name]["error"])
    assert "line 6" in rows["bad_units"]["error"] and "line 8" in rows["duplicate"]["error"]
    assert "1 done" in result.stdout and "6 failed" in result.stdout and "failed: sphere:" in result.stdout


def test_exit_codes(heads, tmp_path):
    ok = run_cli("batch", REFERENCE, heads / "id1.obj", "-o", tmp_path / "a", "--shapes", "jawOpen", "--workers", "1")
    assert ok.returncode == 0, ok.stderr
    assert "1 done" in ok.stdout and "batch_report.csv" in ok.stdout
    nothing = run_cli("batch", REFERENCE, tmp_path / "gone.obj", "-o", tmp_path / "b", "--workers", "1")
    assert nothing.returncode == 1 and "0 done" in nothing.stdout and "no such file" in nothing.stdout
    header = tmp_path / "bad.csv"
    header.write_text("head,colour\nx.obj,red\n")
    bad = run_cli("batch", REFERENCE, header, "-o", tmp_path / "c")
    assert bad.returncode == 1 and len(bad.stderr.strip().splitlines()) == 1
    assert "bad.csv line 1: unknown column 'colour'" in bad.stderr
    missing_reference = run_cli("batch", tmp_path / "no_rig", heads, "-o", tmp_path / "d")
    assert missing_reference.returncode == 1 and "no_rig" in missing_reference.stderr
    usage = run_cli("batch", REFERENCE, heads, "-o", tmp_path / "e", "--format", "fbx")
    assert usage.returncode == 2
