"""read_mesh / write_mesh through OpenMesh: real ICT OBJ files, round trips, errors."""

import numpy as np
import pytest

import blendcore as bc
from conftest import ICT, SAMPLE, grid, triangulate


def test_reads_real_ict_obj_in_file_order(ict):
    V, F = bc.read_mesh(ICT / "obj" / "generic_neutral_mesh.obj")
    assert V.shape == (26719, 3) and V.dtype == np.float64
    assert F.shape == (52220, 3)  # 25,836 quads -> 2 triangles, 548 triangles
    # Vertex order and values as in the npz (float32 data).
    np.testing.assert_allclose(V, ict.neutral, rtol=0, atol=1e-5)
    np.testing.assert_array_equal(F, ict.F)


def test_reads_every_shipped_sample_with_one_topology():
    V0, F0 = bc.read_mesh(SAMPLE / "reference" / "neutral.obj")
    assert V0.shape == (9409, 3)
    for path in sorted((SAMPLE / "reference").glob("*.obj")) + [SAMPLE / "source_face.obj"]:
        V, F = bc.read_mesh(str(path))
        assert V.shape == V0.shape
        np.testing.assert_array_equal(F, F0)


@pytest.mark.parametrize("extension", [".obj", ".ply", ".off"])
def test_round_trip_keeps_vertices_and_faces(tmp_path, extension):
    V, F = grid(4, 3)
    V = V + np.array([0.1234567890123, -2.5, 1e-3])
    path = tmp_path / f"mesh{extension}"
    bc.write_mesh(path, V, F)
    V2, F2 = bc.read_mesh(path)
    np.testing.assert_array_equal(F2, F)
    np.testing.assert_allclose(V2, V, rtol=1e-6, atol=1e-6)  # OpenMesh parses in float
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"mesh{extension}"]  # no temp left


def test_stl_round_trip_keeps_geometry(tmp_path):
    V, F = grid(3, 3)
    bc.write_mesh(tmp_path / "mesh.stl", V, F)
    V2, F2 = bc.read_mesh(tmp_path / "mesh.stl")
    assert V2.shape == V.shape and F2.shape == F.shape
    np.testing.assert_allclose(np.sort(V2[F2].reshape(-1, 9), axis=0),
                               np.sort(V[F].reshape(-1, 9), axis=0), atol=1e-6)


def test_polygons_are_fan_triangulated_in_order(tmp_path):
    path = tmp_path / "poly.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\n"
                    "f 2 5 6 3\nf 1 2 3 4\n")
    V, F = bc.read_mesh(path)
    assert V.shape == (6, 3)
    np.testing.assert_array_equal(F, [[1, 4, 5], [1, 5, 2], [0, 1, 2], [0, 2, 3]])
    np.testing.assert_array_equal(F, triangulate(np.array([[1, 4, 5, 2], [0, 1, 2, 3]])))


def test_overwrite_is_atomic_and_complete(tmp_path):
    V, F = grid(2, 2)
    path = tmp_path / "mesh.obj"
    path.write_text("old contents\n")
    bc.write_mesh(path, V, F)
    V2, _ = bc.read_mesh(path)
    np.testing.assert_allclose(V2, V, atol=1e-6)
    assert len(list(tmp_path.iterdir())) == 1


def test_missing_file_names_the_path(tmp_path):
    missing = tmp_path / "nothing_here.obj"
    with pytest.raises(FileNotFoundError, match="nothing_here.obj"):
        bc.read_mesh(missing)


def test_unreadable_and_empty_files_raise_value_error(tmp_path):
    garbage = tmp_path / "garbage.ply"
    garbage.write_bytes(b"\x00\x01not a mesh at all\xff" * 10)
    with pytest.raises(ValueError, match="garbage.ply"):
        bc.read_mesh(garbage)
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing\n")
    with pytest.raises(ValueError, match="empty.obj"):
        bc.read_mesh(empty)
    points_only = tmp_path / "points.obj"
    points_only.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    with pytest.raises(ValueError, match="no faces"):
        bc.read_mesh(points_only)


def test_faces_that_openmesh_would_drop_are_an_error(tmp_path):
    bad = tmp_path / "bad_index.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n")
    with pytest.raises(ValueError, match="bad_index.obj"):
        bc.read_mesh(bad)


def test_unknown_extension(tmp_path):
    V, F = grid(1, 1)
    with pytest.raises(ValueError, match="unsupported extension"):
        bc.write_mesh(tmp_path / "mesh.xyz", V, F)
    (tmp_path / "mesh.xyz").write_text("v 0 0 0\n")
    with pytest.raises(ValueError, match="unsupported extension"):
        bc.read_mesh(tmp_path / "mesh.xyz")
    assert [p.name for p in tmp_path.iterdir()] == ["mesh.xyz"]


def test_write_into_missing_directory_fails_cleanly(tmp_path):
    V, F = grid(1, 1)
    with pytest.raises(ValueError, match="could not be written"):
        bc.write_mesh(tmp_path / "no" / "such" / "dir" / "mesh.obj", V, F)


@pytest.mark.parametrize("extension", [".obj", ".ply", ".off"])
def test_float32_values_round_trip_exactly_and_doubles_to_float32(tmp_path, extension):
    # OpenMesh 9 holds coordinates in float32: float32 values come back bit for bit (9
    # significant digits are written), float64 values to float32 rounding.
    rng = np.random.default_rng(7)
    V, F = grid(5, 5)
    V = (V * 37.0 + rng.normal(scale=1e-3, size=V.shape)).astype(np.float32).astype(np.float64)
    bc.write_mesh(tmp_path / f"a{extension}", V, F)
    np.testing.assert_array_equal(bc.read_mesh(tmp_path / f"a{extension}")[0], V)
    doubles = V + rng.normal(scale=1e-4, size=V.shape)
    bc.write_mesh(tmp_path / f"b{extension}", doubles, F)
    back = bc.read_mesh(tmp_path / f"b{extension}")[0]
    np.testing.assert_array_equal(back, doubles.astype(np.float32).astype(np.float64))
