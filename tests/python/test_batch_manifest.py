"""blendcore.batch.manifest: folders, globs, CSV / JSON / JSON Lines manifests read as a stream of
HeadJob records, their errors naming file and line, and the per-head options parsed for
transfer_rig."""

import json

import numpy as np
import pytest

from blendcore.batch.manifest import HeadJob, _json_array_items, count_heads, iter_heads, parse_options


def touch(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("v 0 0 0\n")
    return path


def test_a_folder_gives_its_mesh_files_sorted(tmp_path):
    for name in ["b.obj", "a.ply", "c.txt", ".hidden.obj", "d.glb"]:
        touch(tmp_path / "heads" / name)
    jobs = list(iter_heads(tmp_path / "heads"))
    assert [j.id for j in jobs] == ["a", "b", "d"]
    assert [j.index for j in jobs] == [0, 1, 2]
    assert all(j.error is None and j.where.startswith("folder") for j in jobs)


def test_a_glob_and_single_files_and_a_missing_one(tmp_path):
    for name in ["x1.obj", "x2.obj", "y.obj"]:
        touch(tmp_path / name)
    jobs = list(iter_heads([str(tmp_path / "x*.obj"), tmp_path / "y.obj", tmp_path / "gone.obj"]))
    assert [j.id for j in jobs] == ["x1", "x2", "y", "gone"]
    assert all(j.error is None for j in jobs)  # a missing head fails in its worker, as a row


def test_csv_manifest_with_options(tmp_path):
    touch(tmp_path / "m" / "h1.obj")
    (tmp_path / "m" / "heads.csv").write_text(
        "head,id,units,landmarks,force\n"
        "h1.obj,first,mm,nose_tip=1;chin=2,\n"  # ';' is not a separator: kept as written
        "# a comment\n"
        "\n"
        "h1.obj,second,,,yes\n"
        "sub/h2.obj,,cm,,\n")
    jobs = list(iter_heads(tmp_path / "m" / "heads.csv"))
    assert [j.id for j in jobs] == ["first", "second", "h2"]
    assert jobs[0].head == str(tmp_path / "m" / "h1.obj")
    assert jobs[0].options == {"units": "mm", "landmarks": "nose_tip=1;chin=2"}
    assert jobs[1].options == {"force": "yes"} and jobs[1].where.endswith("heads.csv line 5")
    assert jobs[2].head == str(tmp_path / "m" / "sub" / "h2.obj")
    assert count_heads(tmp_path / "m" / "heads.csv") == 3


def test_csv_header_errors_name_file_and_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("# heads\nhead,colour\nh.obj,red\n")
    with pytest.raises(ValueError, match=r"bad.csv line 2: unknown column 'colour'"):
        list(iter_heads(bad))
    bad.write_text("id\nx\n")
    with pytest.raises(ValueError, match=r"line 1: no 'head' column"):
        list(iter_heads(bad))
    bad.write_text("")
    with pytest.raises(ValueError, match="empty manifest"):
        list(iter_heads(bad))


def test_bad_csv_rows_are_jobs_with_errors(tmp_path):
    m = tmp_path / "heads.csv"
    m.write_text("head,id\na.obj,one\nb.obj,one\n,empty\nc.obj,x,extra\nd.obj,../up\n")
    jobs = list(iter_heads(m))
    assert jobs[0].error is None
    assert "line 3: the id 'one' is used twice" in jobs[1].error
    assert "line 4: no head" in jobs[2].error
    assert "line 5: 3 fields, the header has 2" in jobs[3].error
    assert "cannot name a file" in jobs[4].error


@pytest.mark.parametrize("wrapped", [False, True])
def test_json_manifest_streamed_object_by_object(tmp_path, wrapped):
    items = [{"head": "a.obj", "units": 0.001}, "b.obj", {"head": "c.obj", "landmarks": {"nose_tip": 3}},
             {"head": "d.obj", "colour": "red"}, 7]
    text = json.dumps({"heads": items} if wrapped else items, indent=2)
    m = tmp_path / "heads.json"
    m.write_text(text)
    jobs = list(iter_heads(m))
    assert [j.id for j in jobs] == ["a", "b", "c", "d", "row" + str(jobs[4].where.split()[-1])]
    assert jobs[0].options == {"units": 0.001} and jobs[2].options == {"landmarks": {"nose_tip": 3}}
    assert "unknown key 'colour'" in jobs[3].error and jobs[3].where.startswith(str(m))
    assert "expected an object" in jobs[4].error
    # the same items however the file is cut into chunks, with the line each starts on
    with open(m) as f:
        whole = list(_json_array_items(m, f))
    for chunk in (1, 3, 7, 64):
        with open(m) as f:
            assert list(_json_array_items(m, f, chunk=chunk)) == whole
    assert [line for line, _ in whole][:2] == ([3, 7] if wrapped else [2, 6])


def test_broken_json_names_the_line(tmp_path):
    m = tmp_path / "heads.json"
    m.write_text('[\n{"head": "a.obj"},\n{"head": \n')
    with pytest.raises(ValueError, match=r"heads.json line 4: not JSON"):
        list(iter_heads(m))
    m.write_text('{"faces": []}')
    with pytest.raises(ValueError, match=r"a list of heads"):
        list(iter_heads(m))


def test_json_lines(tmp_path):
    m = tmp_path / "heads.jsonl"
    m.write_text('{"head": "a.obj", "id": "A"}\n\n{"head": "b.obj"\n')
    jobs = list(iter_heads(m))
    assert jobs[0].id == "A" and jobs[0].error is None
    assert "line 3: not JSON" in jobs[1].error


def job(tmp_path, **options):
    return HeadJob(0, "h", str(tmp_path / "h.obj"), "heads.csv line 2", options, str(tmp_path))


def test_options_parsed_for_transfer_rig(tmp_path):
    (tmp_path / "marks.txt").write_text("nose_tip 10\nchin 20\neye_outer_left 30\n")
    (tmp_path / "ids.txt").write_text("1 2 3\n")
    (tmp_path / "c.npz").write_bytes(b"")
    got = parse_options(job(tmp_path, units="mm", landmarks="marks.txt", correspondence="c.npz",
                            parts="eyes=eye_left", force="true"))
    assert got["units"] == 0.001 and got["landmarks"] == {"eye_outer_left": 30, "nose_tip": 10, "chin": 20}
    assert got["correspondence"] == str(tmp_path / "c.npz") and got["parts"] == {"eyes": "eye_left"}
    assert got["force"] is True and "reference_landmarks" not in got
    got = parse_options(job(tmp_path, landmarks="ids.txt", units=0.01))
    np.testing.assert_array_equal(got["landmarks"], [1, 2, 3])
    np.testing.assert_array_equal(got["reference_landmarks"], [1, 2, 3])
    assert got["units"] == 0.01
    got = parse_options(job(tmp_path, landmarks="nose_tip=1,chin=2,eye_inner_left=3"))
    assert got["landmarks"] == {"nose_tip": 1, "chin": 2, "eye_inner_left": 3}


@pytest.mark.parametrize("options, words", [
    ({"units": "furlongs"}, "units"),
    ({"landmarks": "nose=3,chin=4,eye=5"}, "unknown landmark name"),
    ({"landmarks": "missing.txt"}, "no such landmark file"),
    ({"correspondence": "nowhere.npz"}, "no such file"),
    ({"correspondence": "c.txt"}, "saved as .npz"),
    ({"parts": "eyes=glass"}, "unknown part kind"),
    ({"force": "maybe"}, "force"),
])
def test_bad_options_name_the_row(tmp_path, options, words):
    with pytest.raises((ValueError, FileNotFoundError)) as err:
        parse_options(job(tmp_path, **options))
    assert str(err.value).startswith("heads.csv line 2: ") and words in str(err.value)
