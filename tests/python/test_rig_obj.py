"""OBJ files and OBJ-folder rigs: the numpy reader keeps the `v` order and the polygons of real
ICT-FaceKit files (UV seams: more `vt` than `v`), the template writer changes only `v` lines,
folder reads check every file's topology, and writes are atomic."""

import os
import re
import shutil

import numpy as np
import pytest

import blendcore as bc
from blendcore import _atomic
from blendcore.formats import obj_folder
from blendcore.rig import BlendshapeSet, RigFileError, RigFormatWarning, fan_triangles, polygons_from_fan
from conftest import FACE_POLYGONS, FACE_VERTICES, ICT, SAMPLE

ICT_OBJ = ICT / "obj"
ICT_NEUTRAL = ICT_OBJ / "generic_neutral_mesh.obj"


def write(path, text):
    path.write_text(text)
    return path


def ict_polygons(ict):
    valid = ict.polygons >= 0
    return valid.sum(axis=1), ict.polygons[valid]


# --- single files, real data ---------------------------------------------------------------
def test_reads_real_ict_obj_in_file_order(ict):
    text = ICT_NEUTRAL.read_text()
    assert text.count("\nvt ") > text.count("\nv ")  # UV seams: the reader must not split vertices
    mesh = obj_folder.read_obj(ICT_NEUTRAL)
    assert mesh.vertices.shape == (26719, 3) and mesh.vertices.dtype == np.float64
    np.testing.assert_allclose(mesh.vertices, ict.neutral, atol=1e-5)
    counts, indices = ict_polygons(ict)
    np.testing.assert_array_equal(mesh.face_counts, counts)
    np.testing.assert_array_equal(mesh.face_indices, indices)


def test_triangles_match_the_core_reader():
    rig = bc.read_blendshapes(SAMPLE / "source_face.obj")
    V, F = bc.read_mesh(SAMPLE / "source_face.obj")
    np.testing.assert_array_equal(rig.triangles, F)
    np.testing.assert_allclose(rig.neutral, V, atol=1e-5)  # OpenMesh reads OBJ in single precision


def test_first_vertex_is_parsed_exactly():
    mesh = obj_folder.read_obj(ICT_NEUTRAL)
    first = next(line for line in ICT_NEUTRAL.read_text().splitlines() if line.startswith("v "))
    np.testing.assert_array_equal(mesh.vertices[0], [float(x) for x in first.split()[1:4]])


def test_template_write_changes_only_v_lines(tmp_path):
    mesh = obj_folder.read_obj(ICT_NEUTRAL)
    moved = mesh.vertices + np.array([0.5, -0.25, 1e-7])
    out = tmp_path / "moved.obj"
    with pytest.warns(RigFormatWarning, match="mtllib ICTFaceModelMaterial.mtl does not exist"):
        obj_folder.write_obj(out, moved, mesh.face_counts, mesh.face_indices, template=ICT_NEUTRAL)
    original = [line for line in ICT_NEUTRAL.read_text().splitlines() if not line.startswith("mtllib ")]
    written = out.read_text().splitlines()
    assert len(original) == len(written)
    for a, b in zip(original, written):
        if a.startswith("v "):
            assert b.startswith("v ")
        else:
            assert a == b  # vt, f with /uv indices, usemtl, comments: byte for byte (the missing .mtl's line goes)
    np.testing.assert_array_equal(obj_folder.read_obj(out).vertices, moved)  # repr() round trip is exact


def test_template_with_other_topology_is_refused(tmp_path):
    mesh = obj_folder.read_obj(SAMPLE / "source_face.obj")
    with pytest.raises(RigFileError, match="generic_neutral_mesh.obj: template has 26719 vertices"):
        obj_folder.write_obj(tmp_path / "x.obj", mesh.vertices, mesh.face_counts, mesh.face_indices,
                             template=ICT_NEUTRAL)
    assert not (tmp_path / "x.obj").exists()


# --- hand-made files ------------------------------------------------------------------------
HAND = """# a hand-made file
mtllib m.mtl
o thing
v 0 0 0
v 1 0 0 1.0
v 1 1 0 0.5 0.5 0.5
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vt 0.5 0.5
vn 0 0 1
g front
usemtl red
s 1
v 0 1 0
v 0.5 2 0
f 1/1/1 2/2/1 3/3/1 4/4/1
f -2//1 -1//1 -3//1
f 1 2 3 5 4  # a comment
"""


def test_hand_made_obj_with_uvs_normals_relative_indices_and_comments(tmp_path):
    path = write(tmp_path / "hand.obj", HAND.replace("\n", "\r\n"))
    with pytest.warns(RigFormatWarning, match="face corners have no v[tn] index") as caught:
        mesh = obj_folder.read_obj(path)
    assert sorted(str(w.message).split()[-5] for w in caught) == ["vn", "vt"]  # the last face has neither
    assert mesh.uvs is None and mesh.normals is None
    assert [m.name for m in mesh.materials] == ["red"] and mesh.face_materials.tolist() == [0, 0, 0]
    np.testing.assert_array_equal(mesh.vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 2, 0]])
    np.testing.assert_array_equal(mesh.face_counts, [4, 3, 5])
    np.testing.assert_array_equal(mesh.face_indices, [0, 1, 2, 3, 3, 4, 2, 0, 1, 2, 4, 3])


def test_uvs_normals_and_relative_corner_indices(tmp_path):
    path = write(tmp_path / "uv.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
                                     "vn 0 0 1\nvn 0 0 -1\nf 1/1/1 2/2/1 3/3/1\nf -4/-1/-1 -2/-3/-2 -1/-2/-1\n")
    mesh = obj_folder.read_obj(path)
    assert mesh.face_indices.tolist() == [0, 1, 2, 0, 2, 3]
    assert mesh.uv_indices.tolist() == [0, 1, 2, 4, 2, 3]
    assert mesh.normal_indices.tolist() == [0, 0, 0, 1, 0, 1]
    np.testing.assert_array_equal(mesh.uvs[4], [0.5, 0.5])
    assert mesh.materials is None and mesh.face_materials is None


def test_real_ict_obj_carries_uvs_with_seams_and_materials(ict):
    rig = bc.read_blendshapes(ICT_NEUTRAL)
    text = ICT_NEUTRAL.read_text()
    assert rig.uvs.shape == (text.count("\nvt "), 2) and rig.uv_indices.size == rig.face_indices.size
    # a vertex on a seam has several UVs: more distinct (vertex, uv) pairs than vertices
    pairs = np.unique(np.stack([rig.face_indices, rig.uv_indices], 1), axis=0)
    assert len(pairs) > rig.vertex_count
    # the first face line: f 874/1 12/2 871/3 873/4
    assert rig.face_indices[:4].tolist() == [873, 11, 870, 872] and rig.uv_indices[:4].tolist() == [0, 1, 2, 3]
    assert [m.name for m in rig.materials][:2] == ["M_Face", "M_BackHead"]
    assert text.count("usemtl ") == len(rig.materials) == 12
    assert np.all(rig.face_materials[:FACE_POLYGONS] == 0)  # the face region is the first material
    assert rig.meters_per_unit is None  # OBJ does not say; writers assume centimetres


def test_relative_indices_count_vertices_defined_so_far(tmp_path):
    path = write(tmp_path / "rel.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\nv 1 1 0\nf -3 -2 -1\n")
    np.testing.assert_array_equal(obj_folder.read_obj(path).face_indices, [0, 1, 2, 1, 2, 3])


@pytest.mark.parametrize("text, problem", [
    ("", "no vertices"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("v 0 0 zero\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "not a number"),
    ("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "fewer than 3 coordinates"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "uses vertex 4"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", "index 0"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "2 corners"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "not an integer"),
    ("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "finite"),
])
def test_bad_obj_names_file_and_problem(tmp_path, text, problem):
    path = write(tmp_path / "bad.obj", text)
    with pytest.raises(RigFileError, match=problem) as info:
        obj_folder.read_obj(path)
    assert str(path) in str(info.value)


def test_binary_and_missing_files(tmp_path):
    path = tmp_path / "binary.obj"
    path.write_bytes(b"\x00\x01\x02garbage")
    with pytest.raises(RigFileError, match="binary"):
        obj_folder.read_obj(path)
    with pytest.raises(FileNotFoundError, match="missing.obj"):
        obj_folder.read_obj(tmp_path / "missing.obj")


def test_plain_write_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(1)
    V = rng.normal(size=(5, 3))
    counts, indices = np.array([4, 3, 5]), np.array([0, 1, 2, 3, 3, 4, 2, 0, 1, 2, 4, 3])
    obj_folder.write_obj(tmp_path / "p.obj", V, counts, indices)
    mesh = obj_folder.read_obj(tmp_path / "p.obj")
    np.testing.assert_array_equal(mesh.vertices, V)
    np.testing.assert_array_equal(mesh.face_counts, counts)
    np.testing.assert_array_equal(mesh.face_indices, indices)


# --- folders ----------------------------------------------------------------------------
def test_reads_the_shipped_sample_folder():
    rig = bc.read_blendshapes(SAMPLE / "reference")
    assert rig.names == sorted(["jawOpen", "mouthSmile_L", "eyeBlink_L", "eyeBlink_R", "mouthClose"])
    assert rig.vertex_count == FACE_VERTICES and rig.polygon_count == FACE_POLYGONS
    assert rig.targets.shape == (5, FACE_VERTICES, 3)
    assert rig.template == SAMPLE / "reference" / "neutral.obj"
    V, _ = bc.read_mesh(SAMPLE / "reference" / "jawOpen.obj")
    np.testing.assert_allclose(rig["jawOpen"], V, atol=1e-5)


def test_reads_real_ict_folder_with_named_neutral(ict):
    rig = bc.read_blendshapes(ICT_OBJ, neutral="generic_neutral_mesh")
    assert rig.names == ["eyeBlink_L", "identity000", "identity001", "jawOpen", "mouthSmile_L"]
    np.testing.assert_allclose(rig["jawOpen"], ict.expression("jawOpen"), atol=1e-5)
    only = bc.read_blendshapes(ICT_OBJ, neutral="generic_neutral_mesh.obj", shapes=["jawOpen"])
    assert only.names == ["jawOpen"]


def test_folder_write_keeps_the_real_template(tmp_path):
    rig = bc.read_blendshapes(ICT_OBJ, neutral="generic_neutral_mesh", shapes=["jawOpen", "eyeBlink_L"])
    # ICT-FaceKit ships no ICTFaceModelMaterial.mtl: the line goes, with a warning, so that
    # Blender and Maya do not report a missing file
    with pytest.warns(RigFormatWarning, match="mtllib ICTFaceModelMaterial.mtl does not exist; the line is left out"):
        bc.write_blendshapes(tmp_path / "out", rig)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["eyeBlink_L.obj", "jawOpen.obj", "neutral.obj"]
    original = [l for l in (ICT_OBJ / "jawOpen.obj").read_text().splitlines()
                if not l.startswith(("v ", "mtllib "))]
    written = [l for l in (tmp_path / "out" / "jawOpen.obj").read_text().splitlines() if not l.startswith("v ")]
    assert original == written
    back = bc.read_blendshapes(tmp_path / "out", shapes=rig.names)
    np.testing.assert_array_equal(back.targets, rig.targets)
    np.testing.assert_array_equal(back.neutral, rig.neutral)
    assert back.same_topology(rig)


def test_folder_checks_vertex_counts_and_faces(tmp_path):
    folder = tmp_path / "rig"
    folder.mkdir()
    write(folder / "neutral.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 4 3\n")
    write(folder / "smile.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 1\nf 1 2 4 3\n")
    assert bc.read_blendshapes(folder).names == ["smile"]
    write(folder / "short.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(RigFileError, match=r"short.obj: has 3 vertices, the neutral neutral.obj has 4"):
        bc.read_blendshapes(folder)
    write(folder / "short.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    with pytest.raises(RigFileError, match=r"short.obj: its faces differ"):
        bc.read_blendshapes(folder)


def test_folder_without_neutral(tmp_path):
    folder = tmp_path / "rig"
    folder.mkdir()
    write(folder / "a.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(RigFileError, match="no neutral neutral.obj"):
        bc.read_blendshapes(folder)
    assert bc.read_blendshapes(folder, neutral="a").names == []


# --- atomic writes ----------------------------------------------------------------------
def test_failed_folder_write_leaves_nothing(tmp_path, monkeypatch):
    rig = bc.read_blendshapes(SAMPLE / "reference")
    calls = []

    def failing(vertices, *args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError("disk full (simulated)")
        return real(vertices, *args, **kwargs)

    real = obj_folder._fill_template
    monkeypatch.setattr(obj_folder, "_fill_template", failing)
    with pytest.raises(OSError, match="simulated"):
        bc.write_blendshapes(tmp_path / "out", rig)
    assert os.listdir(tmp_path) == []


def test_failed_file_write_keeps_the_old_file(tmp_path, monkeypatch):
    target = write(tmp_path / "mesh.obj", "old")

    def failing_fsync(fd):
        raise OSError("I/O error (simulated)")

    monkeypatch.setattr(_atomic.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="simulated"):
        obj_folder.write_obj(target, np.eye(3), [3], [0, 1, 2])
    assert target.read_text() == "old"
    assert os.listdir(tmp_path) == ["mesh.obj"]


def test_write_into_missing_folder_fails_cleanly(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        obj_folder.write_obj(tmp_path / "nope" / "m.obj", np.eye(3), [3], [0, 1, 2])


def test_folder_write_into_existing_folder_replaces_files(tmp_path):
    shutil.copytree(SAMPLE / "reference", tmp_path / "out")
    rig = bc.read_blendshapes(SAMPLE / "reference", shapes=["jawOpen"])
    moved = rig.with_targets(["jawOpen"], rig.targets + 1.0)
    bc.write_blendshapes(tmp_path / "out", moved)
    np.testing.assert_array_equal(bc.read_blendshapes(tmp_path / "out")["jawOpen"], rig.targets[0] + 1.0)
    assert not [p for p in (tmp_path).iterdir() if p.name.startswith(".")]


# --- BlendshapeSet ----------------------------------------------------------------------
def test_polygon_helpers_invert_each_other(ict):
    counts, indices = ict_polygons(ict)
    tri = fan_triangles(counts, indices)
    np.testing.assert_array_equal(tri, ict.F)
    np.testing.assert_array_equal(polygons_from_fan(tri, counts), indices)


def test_blendshape_set_validates():
    V = np.eye(3)
    with pytest.raises(ValueError, match=r"neutral must have shape \(n, 3\)"):
        BlendshapeSet(np.zeros((3, 2)), [3], [0, 1, 2])
    with pytest.raises(ValueError, match="face_indices must lie in"):
        BlendshapeSet(V, [3], [0, 1, 3])
    with pytest.raises(ValueError, match=r"targets must have shape \(k, 3, 3\)"):
        BlendshapeSet(V, [3], [0, 1, 2], ["a"], np.zeros((1, 4, 3)))
    with pytest.raises(ValueError, match="unique"):
        BlendshapeSet(V, [3], [0, 1, 2], ["a", "a"], np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="2 names for 1 targets"):
        BlendshapeSet(V, [3], [0, 1, 2], ["a", "b"], np.zeros((1, 3, 3)))
    rig = BlendshapeSet.from_polygons(V, [[0, 1, 2]], ["a"], V[None] + 1)
    assert rig["a"][0, 0] == 2.0 and len(rig) == 1 and rig.deltas.max() == 1.0
    with pytest.raises(KeyError):
        rig.select(["b"])
    with pytest.raises(ValueError, match="single mesh file cannot hold 1 blendshapes"):
        bc.write_blendshapes("x.obj", rig)


def tiny_obj_with_material(folder, mtl=True, texture=True):
    (folder / "tex").mkdir(parents=True, exist_ok=True)
    if texture:
        (folder / "tex" / "skin.png").write_bytes(b"\x89PNG\r\n\x1a\nfake")
    if mtl:
        write(folder / "tex" / "look.mtl", "newmtl skin\nKd 0.8 0.5 0.4\nmap_Kd skin.png\nmap_Bump missing_bump.png\n")
    return write(folder / "neutral.obj", "mtllib tex/look.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
                                         "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl skin\nf 1/1 2/2 3/3 4/4\n")


def test_mtllib_and_textures_are_copied_beside_the_output(tmp_path):
    neutral = tiny_obj_with_material(tmp_path / "src")
    rig = bc.read_blendshapes(neutral)
    assert rig.materials[0].base_color == (0.8, 0.5, 0.4, 1.0)
    assert rig.materials[0].texture_path == tmp_path / "src" / "tex" / "skin.png"
    rig = rig.with_targets(["up"], rig.neutral[None] + [0, 0, 1])
    with pytest.warns(RigFormatWarning, match="texture missing_bump.png does not exist; its line map_Bump is left out"):
        bc.write_blendshapes(tmp_path / "out", rig)
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["look.mtl", "neutral.obj", "skin.png", "up.obj"]
    assert "mtllib look.mtl" in (out / "up.obj").read_text().splitlines()
    assert (out / "look.mtl").read_text().splitlines() == ["newmtl skin", "Kd 0.8 0.5 0.4", "map_Kd skin.png"]
    back = bc.read_blendshapes(out)  # the copied material resolves from the new folder
    assert back.materials[0].texture_path == out / "skin.png" and back.materials[0].texture_path.is_file()


def test_rig_without_template_writes_its_uvs_and_materials(tmp_path):
    rig = bc.read_blendshapes(tiny_obj_with_material(tmp_path / "src"))
    bare = BlendshapeSet(rig.neutral, rig.face_counts, rig.face_indices, ["up"], rig.neutral[None] + [0, 0, 1],
                         uvs=rig.uvs, uv_indices=rig.uv_indices, materials=rig.materials, face_materials=rig.face_materials)
    bc.write_blendshapes(tmp_path / "out", bare)
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["materials.mtl", "neutral.obj", "skin.png", "up.obj"]
    back = bc.read_blendshapes(out)
    np.testing.assert_array_equal(back.corner_uvs(), rig.corner_uvs())
    assert back.materials[0].name == "skin" and back.materials[0].texture_path == out / "skin.png"
    np.testing.assert_array_equal(back["up"], bare["up"])


def test_missing_texture_file_is_left_out_with_a_warning(tmp_path):
    rig = bc.read_blendshapes(tiny_obj_with_material(tmp_path / "src", texture=False))
    with pytest.warns(RigFormatWarning) as caught:
        bc.write_blendshapes(tmp_path / "out", rig.with_targets([], np.zeros((0, 4, 3))))
    assert len(caught) == 2 and all("does not exist" in str(w.message) for w in caught)
    assert (tmp_path / "out" / "look.mtl").read_text().splitlines() == ["newmtl skin", "Kd 0.8 0.5 0.4"]


def test_single_obj_keeps_its_mtllib_working(tmp_path):
    neutral = tiny_obj_with_material(tmp_path / "src")
    rig = bc.read_blendshapes(neutral)
    (tmp_path / "elsewhere").mkdir()
    bc.write_blendshapes(tmp_path / "elsewhere" / "copy.obj", rig)
    assert "mtllib ../src/tex/look.mtl" in (tmp_path / "elsewhere" / "copy.obj").read_text().splitlines()
    # the link leads out of the new file's folder: blendcore reads it when allowed (Blender always does)
    back = bc.read_blendshapes(tmp_path / "elsewhere" / "copy.obj", allow_outside_files=True)
    assert back.materials[0].texture_path.resolve() == (tmp_path / "src" / "tex" / "skin.png").resolve()
    (tmp_path / "src" / "tex" / "look.mtl").unlink()
    with pytest.warns(RigFormatWarning, match="mtllib tex/look.mtl does not exist; the line is left out"):
        bc.write_blendshapes(tmp_path / "elsewhere" / "copy.obj", rig)
    assert "mtllib" not in (tmp_path / "elsewhere" / "copy.obj").read_text()


@pytest.mark.parametrize("where", ["../secret.mtl", "ABSOLUTE"])
def test_mtl_and_textures_outside_the_folder_are_not_read(tmp_path, where):
    (tmp_path / "secret.mtl").write_text("newmtl skin\nKd 1 0 0\nmap_Kd ../../etc/passwd\n")
    name = str(tmp_path / "secret.mtl") if where == "ABSOLUTE" else where
    src = tmp_path / "src"
    src.mkdir()
    obj = write(src / "neutral.obj", f"mtllib {name}\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl skin\nf 1 2 3\n")
    with pytest.warns(RigFormatWarning, match=f"mtllib {re.escape(name)} leads out of the OBJ's folder"):
        rig = bc.read_blendshapes(obj)
    assert rig.materials[0].name == "skin" and rig.materials[0].base_color is None  # the name only
    with pytest.warns(RigFormatWarning, match="leads out of the OBJ's folder") as caught:
        bc.write_blendshapes(tmp_path / "out", rig)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["neutral.obj"]  # nothing copied
    assert "mtllib" not in (tmp_path / "out" / "neutral.obj").read_text() and len(caught) == 1
    # allowed when asked for: the .mtl is read, texture path and all
    rig = bc.read_blendshapes(obj, allow_outside_files=True)
    assert rig.materials[0].base_color == (1.0, 0.0, 0.0, 1.0)
    assert rig.materials[0].texture_path.resolve() == (tmp_path / "../../etc/passwd").resolve()
