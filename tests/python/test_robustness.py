"""The bad-input matrix of issue 6 (docs/robustness.md): every public function and reader,
fed wrong shapes and dtypes, non-contiguous arrays, NaN/±inf, bad indices, degenerate and
odd meshes, extreme scales, and truncated, garbage or absurd files. Each case ends in a
correct result or a ValueError / FileNotFoundError naming the problem — never a crash, a
hang, a silent NaN or unbounded memory."""

import os
import shutil
import struct
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc
from conftest import grid

V, F = grid(4, 5)
N = len(V)
R = V * [1.1, 0.9, 1.3] + [0.0, 0.05, -0.02]  # a reference blendshape (any count works)
SOLVER = bc.StructureAwareTransfer(V, F, lam=0.5)


# ---- every array argument of every public function ---------------------------------------
# Each entry: name, call(vertices_like, faces_like) substituting the argument under test, and
# which argument ("V"-like or "F") the call takes from its parameters.
def _calls():
    return {
        "gradient_operator.V": (lambda x: bc.gradient_operator(x, F), "V"),
        "gradient_operator.F": (lambda x: bc.gradient_operator(V, x), "F"),
        "gradient_energy.V": (lambda x: bc.gradient_energy(V=x, F=F), "V"),
        "gradient_energy.F": (lambda x: bc.gradient_energy(V, x, "area"), "F"),
        "face_areas.V": (lambda x: bc.face_areas(x, F), "V"),
        "face_areas.F": (lambda x: bc.face_areas(V, x), "F"),
        "StructureAwareTransfer.V": (lambda x: bc.StructureAwareTransfer(x, F), "V"),
        "StructureAwareTransfer.F": (lambda x: bc.StructureAwareTransfer(V, x), "F"),
        "cdf_transfer.source_V": (lambda x: bc.cdf_transfer(x, R), "source_V"),
        "cdf_transfer.reference_V": (lambda x: bc.cdf_transfer(V, x), "reference_V"),
        "distribution_error.output_V": (lambda x: bc.distribution_error(x, R), "output_V"),
        "distribution_error.reference_V": (lambda x: bc.distribution_error(V, x), "reference_V"),
        "transfer_error.output_V": (lambda x: bc.transfer_error(x, R, V, F), "output_V"),
        "transfer_error.reference_V": (lambda x: bc.transfer_error(V, x, V, F), "reference_V"),
        "transfer_error.source_V": (lambda x: bc.transfer_error(V, R, x, F), "source_V"),
        "transfer_error.F": (lambda x: bc.transfer_error(V, R, V, x), "F"),
        "CdfTable.V": (lambda x: bc.CdfTable(x), "V"),
        "transfer.reference_V": (lambda x: SOLVER.transfer(x), "reference_V"),
        "transfer.reference_neutral": (lambda x: SOLVER.transfer(R, reference_neutral=x),
                                       "reference_neutral"),
        "maintain_gradients.f": (lambda x: SOLVER.maintain_gradients(x), "f"),
    }


CALLS = _calls()
VERTEX_CALLS = [k for k, (_, arg) in CALLS.items() if arg != "F"]
FACE_CALLS = [k for k, (_, arg) in CALLS.items() if arg == "F"]


def _with(value, index, axis, base):
    out = np.array(base, dtype=np.float64, copy=True)
    out[index, axis] = value
    return out


def _base_for(call):
    """The good value of the argument under test (f and reference_neutral need N rows)."""
    return R if call.endswith(("reference_V", "reference_neutral")) and "transfer." in call else V


BAD_VERTICES = {
    "two columns": (lambda b: b[:, :2], r"shape"),
    "four columns": (lambda b: np.hstack([b, b[:, :1]]), r"shape"),
    "one-dimensional": (lambda b: b.ravel(), r"shape"),
    "three-dimensional": (lambda b: b[None], r"shape"),
    "empty": (lambda b: np.empty((0, 3)), r"n >= 1|shape"),
    "NaN": (lambda b: _with(np.nan, 3, 1, b), r"non-finite.*nan"),
    "+inf": (lambda b: _with(np.inf, 2, 0, b), r"non-finite.*inf"),
    "-inf": (lambda b: _with(-np.inf, 0, 2, b), r"non-finite.*-inf"),
    "complex": (lambda b: b.astype(np.complex128), r"real numbers"),
    "bool": (lambda b: b > 0.5, r"real numbers"),
    "strings": (lambda b: b.astype(str), r"real numbers"),
    "objects": (lambda b: b.astype(object), r"real numbers"),
    "None": (lambda b: None, r"real numbers|array"),
    "ragged list": (lambda b: [[0.0, 0.0, 0.0], [1.0, 0.0]], r"array|shape|real"),
    "float overflow": (lambda b: _with(1e308, 1, 1, b).astype(np.longdouble) * 10, r"non-finite|could not be converted to float64: .*overflow"),
}


@pytest.mark.parametrize("case", list(BAD_VERTICES))
@pytest.mark.parametrize("call", VERTEX_CALLS)
def test_bad_vertex_arrays_raise_value_error_naming_the_argument(call, case):
    function, argument = CALLS[call]
    make, message = BAD_VERTICES[case]
    if case == "None" and call == "transfer.reference_neutral":
        # Not bad input: None is the documented absolute mode, so it must give a result.
        result = function(None)
        assert result.shape == (len(V), 3) and np.isfinite(result).all()
        return
    with pytest.raises(ValueError, match=message) as info:
        function(make(_base_for(call)))
    assert argument in str(info.value)


def _faces_with(value, face, corner):
    out = F.copy()
    out[face, corner] = value
    return out


BAD_FACES = {
    "two columns": (F[:, :2], r"shape \(m, 3\)"),
    "four columns": (np.hstack([F, F[:, :1]]), r"shape \(m, 3\)"),
    "one-dimensional": (F.ravel(), r"shape \(m, 3\)"),
    "empty": (np.empty((0, 3), dtype=np.int64), r"m >= 1"),
    "float dtype": (F.astype(np.float64), r"integer vertex indices"),
    "bool dtype": (F > 3, r"integer vertex indices"),
    "index == n": (_faces_with(N, 2, 1), rf"vertex index {N} at face 2.*out of range"),
    "negative index": (_faces_with(-1, 4, 0), r"vertex index -1 at face 4"),
    "index beyond int32": (_faces_with(2**40, 0, 2), r"vertex index 1099511627776"),
    "uint64 beyond int64": (np.full((1, 3), 2**63 + 5, dtype=np.uint64), r"vertex index"),
    "repeated corner": (_faces_with(F[3, 0], 3, 1), r"degenerate.*face 3"),
    "strings": (F.astype(str), r"integer vertex indices"),
}


@pytest.mark.parametrize("case", list(BAD_FACES))
@pytest.mark.parametrize("call", FACE_CALLS)
def test_bad_face_arrays_raise_value_error_naming_the_argument(call, case):
    function, _ = CALLS[call]
    bad, message = BAD_FACES[case]
    with pytest.raises(ValueError, match=message) as info:
        function(bad)
    assert "F" in str(info.value)


# ---- accepted layouts and dtypes give exactly the float64 C-contiguous result -------------
def _layouts(base):
    big = np.zeros((2 * len(base), 3))
    big[::2] = base
    wide = np.zeros((len(base), 6))
    wide[:, ::2] = base
    readonly = base.copy()
    readonly.setflags(write=False)
    return {
        "fortran order": (np.asfortranarray(base), base),
        "row-strided view": (big[::2], base),
        "column-strided view": (wide[:, ::2], base),
        "big-endian float64": (base.astype(">f8"), base),
        "read-only": (readonly, base),
        "nested lists": (base.tolist(), base),
        "float32": (base.astype(np.float32), base.astype(np.float32).astype(np.float64)),
        # Scaled so that rounding to integers keeps every triangle of the grid non-degenerate.
        "integer": (np.round(base * 1000).astype(np.int16), np.round(base * 1000)),
    }


@pytest.mark.parametrize("layout", list(_layouts(V)))
@pytest.mark.parametrize("call", VERTEX_CALLS)
def test_vertex_layouts_and_dtypes_are_converted_exactly(call, layout):
    function, _ = CALLS[call]
    given, equivalent = _layouts(_base_for(call))[layout]
    got, expected = function(given), function(equivalent)
    _assert_identical(got, expected)


@pytest.mark.parametrize("layout", ["fortran", "strided", "int32", "uint16", "big-endian", "lists"])
@pytest.mark.parametrize("call", FACE_CALLS)
def test_face_layouts_and_dtypes_are_converted_exactly(call, layout):
    function, _ = CALLS[call]
    big = np.zeros((len(F), 6), dtype=np.int64)
    big[:, ::2] = F
    given = {"fortran": np.asfortranarray(F), "strided": big[:, ::2], "int32": F.astype(np.int32),
             "uint16": F.astype(np.uint16), "big-endian": F.astype(">i8"), "lists": F.tolist()}[layout]
    _assert_identical(function(given), function(F))


def _assert_identical(a, b):
    if isinstance(a, bc.StructureAwareTransfer):
        a, b = a.transfer(R), b.transfer(R)
    if isinstance(a, bc.CdfTable):
        a, b = (a.sorted, a.levels), (b.sorted, b.levels)
    if isinstance(a, bc.TransferError):
        a, b = tuple(a), tuple(b)
    if hasattr(a, "toarray"):
        a, b = a.toarray(), b.toarray()
    np.testing.assert_array_equal(np.asarray(a, dtype=object if isinstance(a, tuple) else None),
                                  np.asarray(b, dtype=object if isinstance(b, tuple) else None))


def test_stacked_references_bad_shapes():
    with pytest.raises(ValueError, match=r"references must have shape \(k, n, 3\)"):
        SOLVER.transfer_many(R)
    with pytest.raises(ValueError, match=r"references must have shape \(k, n, 3\)"):
        SOLVER.transfer_many(np.stack([R[:, :2]] * 2))
    with pytest.raises(ValueError, match=r"non-finite"):
        SOLVER.transfer_many(np.stack([R, _with(np.nan, 0, 0, R)]))
    with pytest.raises(ValueError, match=r"reference_neutral"):
        SOLVER.transfer_many(np.stack([R, R]), reference_neutral=R[:-1])
    empty = SOLVER.transfer_many(np.empty((0, len(R), 3)))
    assert empty.shape[0] == 0
    out = SOLVER.transfer_many(np.asfortranarray(np.stack([R, R + 0.01]).astype(np.float32)))
    assert out.shape == (2, N, 3) and np.isfinite(out).all()


@pytest.mark.parametrize("lam", [0.0, -1.0, np.nan, np.inf, -np.inf])
def test_bad_lambda(lam):
    with pytest.raises(ValueError, match=r"lam must be finite and > 0"):
        bc.StructureAwareTransfer(V, F, lam=lam)


# ---- odd but valid meshes: a correct, finite result ----------------------------------------
def _check_solver(Vm, Fm, lam=1.0):
    solver = bc.StructureAwareTransfer(Vm, Fm, lam=lam)
    reference = Vm * 1.2 + 0.1
    out = solver.transfer(reference)
    assert out.shape == Vm.shape and np.isfinite(out).all()
    # Relative mode: transferring the reference's own neutral returns the source.
    np.testing.assert_allclose(solver.transfer(reference, reference_neutral=reference), Vm,
                               atol=1e-9 * (1 + np.abs(Vm).max()))
    for w in ("uniform", "area"):
        K = bc.gradient_energy(Vm, Fm, w)
        assert np.isfinite(K.data).all()
        np.testing.assert_allclose(K @ np.ones(len(Vm)), 0, atol=1e-8 * abs(K).max())
    e = bc.transfer_error(out, reference, Vm, Fm, lam=lam)
    assert all(np.isfinite(list(e)))
    return solver, out


def test_single_triangle():
    Vm = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    _check_solver(Vm, [[0, 1, 2]])


def test_isolated_vertices_have_no_gradient_term():
    Vm = np.vstack([V, [[5.0, 5, 5], [-2, 3, 1]]])
    solver, _ = _check_solver(Vm, F)
    A = solver.system_matrix().toarray()
    for i in (N, N + 1):  # identity rows: I + λK stays SPD and o = f there
        np.testing.assert_array_equal(A[i], np.eye(len(Vm))[i])
    f = Vm + 0.25
    np.testing.assert_allclose(solver.maintain_gradients(f)[N:], f[N:], atol=1e-12)


def test_duplicate_faces_count_twice():
    K = bc.gradient_energy(V, F).toarray()
    K2 = bc.gradient_energy(V, np.vstack([F, F])).toarray()
    np.testing.assert_allclose(K2, 2 * K, atol=1e-12)
    _check_solver(V, np.vstack([F, F[:3]]))


def test_non_manifold_edge_and_vertex():
    # Three triangles on one edge (0, 1), and a bowtie touching at vertex 0.
    Vm = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0.2], [0.5, 0, 1],
                   [-1, 0.5, 0], [-1, -0.5, 0.3]])
    Fm = [[0, 1, 2], [1, 0, 3], [0, 1, 4], [0, 5, 6]]
    _check_solver(Vm, Fm)


def test_many_components():
    tri = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    Vm = np.vstack([tri * (1 + 0.01 * k) + [3.0 * k, 0, 0.1 * k] for k in range(300)])
    Fm = np.arange(900).reshape(300, 3)
    _check_solver(Vm, Fm)


def test_zero_area_triangle_is_rejected():
    Vm = V.copy()
    Vm[F[5, 2]] = 0.5 * (Vm[F[5, 0]] + Vm[F[5, 1]])
    for call in (bc.gradient_operator, bc.gradient_energy, bc.face_areas, bc.StructureAwareTransfer):
        with pytest.raises(ValueError, match=r"degenerate \(zero-area\).*face 5"):
            call(Vm, F)


NEEDLE_F = np.array([[0, 1, 2], [1, 0, 3], [1, 4, 2]])


def _needle(height):
    return np.array([[0.0, 0, 0], [1, 0, 0], [0.5, height, 0], [0.5, -1, 0], [1.5, 0.5, 0]])


def _eq6_residual(solver, Vm, Fm, weighting):
    f = Vm + [[0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1], [0.05, 0.05, 0], [0, 0, 0]]
    o = solver.maintain_gradients(f)
    assert np.isfinite(o).all()
    rhs = f + solver.lam * (bc.gradient_energy(Vm, Fm, weighting) @ Vm)
    return np.linalg.norm(solver.system_matrix() @ o - rhs) / np.linalg.norm(rhs)


@pytest.mark.parametrize("weighting", ["uniform", "area"])
@pytest.mark.parametrize("height", [1e-2, 1e-4, 1e-6])
def test_needle_triangles_solve_eq6_to_1e_minus_8(height, weighting):
    Vm = _needle(height)
    solver = bc.StructureAwareTransfer(Vm, NEEDLE_F, 1.0, weighting)
    assert _eq6_residual(solver, Vm, NEEDLE_F, weighting) < 1e-8
    out = solver.transfer(Vm * 1.1)
    assert np.isfinite(out).all()


@pytest.mark.parametrize("height", [1e-10, 1e-11])
def test_extreme_needles_solve_or_report_the_failed_factorization(height):
    # Above the degeneracy threshold but with K ~ 1/height²: I + λK is numerically singular.
    # The solver must then say so (RuntimeError from the factorization), never return NaN.
    Vm = _needle(height)
    try:
        solver = bc.StructureAwareTransfer(Vm, NEEDLE_F, 1.0)
    except RuntimeError as error:
        assert "factorization" in str(error) or "positive definite" in str(error)
        return
    assert _eq6_residual(solver, Vm, NEEDLE_F, "uniform") < 1e-6


def test_needle_below_the_threshold_is_rejected():
    Vm = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 1e-14, 0]])
    with pytest.raises(ValueError, match=r"degenerate"):
        bc.StructureAwareTransfer(Vm, [[0, 1, 2]])


@pytest.mark.parametrize("scale", [1e-4, 1e-2, 1.0, 1e2, 1e4])
def test_scales_from_1e_minus_4_to_1e4(scale):
    # Area weighting is scale-invariant: o(sV, sR) = s·o(V, R), to rounding. Uniform weighting
    # carries units of length² in λ: o(sV, sR, λ) = s·o(V, R, λ/s²); at small scales λ/s² is
    # large and I + λK ill-conditioned (cond ~ λ‖K‖/s²), hence the looser tolerance there.
    o_area = bc.StructureAwareTransfer(V, F, 0.5, "area").transfer(R)
    s_area = bc.StructureAwareTransfer(scale * V, F, 0.5, "area").transfer(scale * R)
    np.testing.assert_allclose(s_area / scale, o_area, rtol=0, atol=1e-9 * np.abs(o_area).max())
    o_uni = bc.StructureAwareTransfer(V, F, 0.5 / scale**2).transfer(R)
    s_uni = bc.StructureAwareTransfer(scale * V, F, 0.5).transfer(scale * R)
    tolerance = (1e-9 if scale >= 1 else 1e-5) * np.abs(o_uni).max()
    np.testing.assert_allclose(s_uni / scale, o_uni, rtol=0, atol=tolerance)
    for out in (s_area, s_uni):
        assert np.isfinite(out).all()
    np.testing.assert_allclose(bc.face_areas(scale * V, F), scale**2 * bc.face_areas(V, F),
                               rtol=1e-12)
    assert np.isfinite(bc.gradient_operator(scale * V, F).data).all()


# ---- files --------------------------------------------------------------------------------
PLY_HEADER = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
              "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n")
TRIANGLE = {
    ".obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    ".off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
    ".ply": (PLY_HEADER + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n").encode(),
    ".stl": b"solid t\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n"
            b"endloop\nendfacet\nendsolid t\n",
}
LE = struct.Struct("<I")

BAD_FILES = {
    # absurd counts: must fail fast, without allocating for the claimed size
    "off 10^12 vertices": (".off", b"OFF\n1000000000000 1 0\n0 0 0\n", r"three non-negative integers"),
    "off 2^31 vertices": (".off", b"OFF\n2147483647 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"claims 2147483647 vertices"),
    "off 4e9 faces": (".off", b"OFF\n3 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", r"claims 4000000000 faces"),
    "off 2e9 corners": (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2000000000 0 1 2\n", r"claims 2000000000 corners"),
    "off binary 2^32-1 vertices": (".off", b"OFF BINARY\n" + LE.pack(0xFFFFFFFF) + LE.pack(1) + LE.pack(0), r"claims 4294967295 vertices"),
    "off negative count": (".off", b"OFF\n-3 1 0\n0 0 0\n", r"three non-negative integers"),
    "ply 10^12 vertices": (".ply", PLY_HEADER.replace("vertex 3", "vertex 1000000000000").encode(), r"32-bit integer"),
    "ply 2e9 vertices": (".ply", PLY_HEADER.replace("vertex 3", "vertex 2000000000").encode() + b"0 0 0\n", r"claims 2000000000 vertex"),
    "ply binary 2e9 corners": (".ply", PLY_HEADER.replace("ascii", "binary_little_endian").replace("uchar int", "int int").encode()
                               + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<i", 2_000_000_000), r"claims 2000000000 entries"),
    "ply no end_header": (".ply", b"ply\nformat ascii 1.0\nelement vertex 3\n", r"no end_header"),
    "ply property first": (".ply", b"ply\nformat ascii 1.0\nproperty float x\nend_header\n", r"property comes before any element"),
    "ply bad format": (".ply", b"ply\nformat ascii x\nend_header\n", r"format"),
    "stl binary count mismatch": (".stl", b"\0" * 80 + LE.pack(4_000_000_000) + b"\0" * 50, r"no vertices|not a valid"),
    # truncated
    "obj truncated": (".obj", TRIANGLE[".obj"][:-3], r"could be read"),
    "off truncated": (".off", TRIANGLE[".off"][:-4], r"truncated"),
    "ply truncated": (".ply", TRIANGLE[".ply"][:-6], r"truncated"),
    "stl truncated": (".stl", TRIANGLE[".stl"][:60], r"truncated|must be 'vertex x y z'"),
    # garbage
    "obj garbage": (".obj", bytes(range(256)) * 4, r"no vertices|not a valid|could be read"),
    "off garbage": (".off", bytes(range(256)) * 4, r"first line must be the OFF keyword"),
    "ply garbage": (".ply", bytes(range(256)) * 4, r"first line must be 'ply'"),
    "stl garbage": (".stl", bytes(range(256)) * 4, r"no vertices|not a valid"),
    "empty obj": (".obj", b"", r"is empty"),
    "empty ply": (".ply", b"", r"is empty"),
    # bad values and indices
    "obj out-of-range index": (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", r"could be read"),
    "obj zero index": (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n", r"could be read"),
    "obj texture before vertex": (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf /1 2 3\n", r"no vertex index"),
    # a vertex index that overflows int is skipped by OpenMesh, so "/1" then has no vertex
    "obj overflowing index then texture": (".obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 77777777777777777777 /1 2 3\n",
                                           r"no vertex index"),
    "obj NaN": (".obj", b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", r"could be read"),
    "obj overflow": (".obj", b"v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n", r"could be read|non-finite"),
    "obj duplicate face": (".obj", TRIANGLE[".obj"] + b"f 1 2 3\n", r"non-manifold"),
    "off NaN": (".off", b"OFF\n3 1 0\n0 0 0\nnan 0 0\n0 1 0\n3 0 1 2\n", r"non-numeric or non-finite"),
    "off out-of-range index": (".off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", r"vertex index '3'"),
    "ply binary NaN": (".ply", PLY_HEADER.replace("ascii", "binary_little_endian").encode()
                       + struct.pack("<9f", 0, 0, 0, float("nan"), 0, 0, 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2), r"non-finite"),
    "ply negative index": (".ply", (PLY_HEADER + "0 0 0\n1 0 0\n0 1 0\n3 0 1 -1\n").encode(), r"vertex index '-1'"),
    "stl NaN": (".stl", TRIANGLE[".stl"].replace(b"vertex 1 0 0", b"vertex nan 0 0"), r"finite numbers"),
    "stl binary inf": (".stl", b"\0" * 80 + LE.pack(1) + struct.pack("<12fH", 0, 0, 1, 0, 0, 0, float("inf"), 0, 0, 0, 1, 0, 0), r"non-finite"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_files_raise_value_error_naming_file_and_problem(tmp_path, case):
    extension, content, message = BAD_FILES[case]
    path = tmp_path / f"bad{extension}"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=message) as info:
        bc.read_mesh(path)
    assert str(path) in str(info.value)


def test_absurd_headers_do_not_allocate(tmp_path):
    """The absurd-count files again, in a child process limited to 1 GiB of address space: a
    reader that reserves for the claimed counts dies of MemoryError there instead of
    passing."""
    cases = {k: v for k, v in BAD_FILES.items() if any(w in k for w in ("10^12", "2^3", "4e9", "2e9"))}
    for name, (extension, content, _) in cases.items():
        (tmp_path / f"{name.replace(' ', '_').replace('^', '')}{extension}").write_bytes(content)
    script = textwrap.dedent("""
        import resource, sys
        from pathlib import Path
        import blendcore as bc
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
        for path in sorted(Path(sys.argv[1]).iterdir()):
            try:
                bc.read_mesh(path)
                print("READ", path.name)
            except ValueError:
                print("ValueError", path.name)
            except BaseException as error:
                print(type(error).__name__, path.name)
    """)
    result = subprocess.run([sys.executable, "-c", script, str(tmp_path)], capture_output=True,
                            text=True, timeout=300)
    lines = result.stdout.split("\n")
    assert result.returncode == 0, result.stderr
    assert sorted(line.split()[0] for line in lines if line) == ["ValueError"] * len(cases), result.stdout


def test_readers_accept_the_good_triangles(tmp_path):
    for extension, content in TRIANGLE.items():
        path = tmp_path / f"t{extension}"
        path.write_bytes(content)
        Vr, Fr = bc.read_mesh(path)
        assert Vr.shape == (3, 3) and Fr.shape == (1, 3) and np.isfinite(Vr).all()


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"missing\.obj"):
        bc.read_mesh(tmp_path / "missing.obj")
    (tmp_path / "folder.obj").mkdir()
    with pytest.raises(FileNotFoundError, match=r"folder\.obj"):
        bc.read_mesh(tmp_path / "folder.obj")
    (tmp_path / "mesh.xyz").write_bytes(TRIANGLE[".obj"])
    with pytest.raises(ValueError, match=r"unsupported extension"):
        bc.read_mesh(tmp_path / "mesh.xyz")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_material_libraries_are_never_opened_from_the_users_folder(tmp_path):
    # OpenMesh reads a private in-memory copy of the checked bytes: an mtllib beside the
    # file (here a FIFO, which would block any reader forever) is not opened at all.
    os.mkfifo(tmp_path / "trap.mtl")
    path = tmp_path / "m.obj"
    path.write_bytes(b"mtllib trap.mtl\n" + TRIANGLE[".obj"])
    Vr, Fr = bc.read_mesh(path)
    assert Vr.shape == (3, 3) and Fr.shape == (1, 3)


def test_material_library_paths_to_devices_are_refused(tmp_path):
    path = tmp_path / "m.obj"
    path.write_bytes(b"mtllib " + b"../" * 40 + b"dev/zero\n" + TRIANGLE[".obj"])
    with pytest.raises(ValueError, match=r"material library .*dev/zero.* is not a regular file"):
        bc.read_mesh(path)


def test_openmesh_messages_become_part_of_the_error(tmp_path, capfd):
    path = tmp_path / "dup.obj"
    path.write_bytes(TRIANGLE[".obj"] + b"f 1 2 3\n")
    with pytest.raises(ValueError, match=r"OpenMesh: .*complex edge"):
        bc.read_mesh(path)
    out, err = capfd.readouterr()
    assert "complex edge" not in err and "complex edge" not in out


# ---- writes: all or nothing ----------------------------------------------------------------
def test_failed_writes_leave_nothing_behind(tmp_path):
    (tmp_path / "taken.obj").mkdir()
    with pytest.raises(ValueError, match=r"taken\.obj could not be written"):
        bc.write_mesh(tmp_path / "taken.obj", V, F)
    with pytest.raises(ValueError, match=r"could not be written"):
        bc.write_mesh(tmp_path / "missing" / "m.obj", V, F)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"could not be written"):
        bc.write_mesh(tmp_path / "file" / "m.obj", V, F)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "taken.obj"]
    assert list((tmp_path / "taken.obj").iterdir()) == []


def _write_as(uid, path):
    """bc.write_mesh(path) in a forked child running as `uid` (None: this user); returns the
    child's verdict: "ValueError: ..." when the write was refused with ValueError, "written"
    when it succeeded, or the other exception's name."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: report through the pipe, never return into pytest
        verdict = "written"
        try:
            if uid is not None:
                os.setgid(uid)
                os.setuid(uid)
            bc.write_mesh(path, V, F)
        except ValueError as err:
            verdict = f"ValueError: {err}"
        except BaseException as err:  # noqa: BLE001 - reported to the parent
            verdict = type(err).__name__
        os.write(write, verdict.encode())
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as pipe:
        verdict = pipe.read()
    os.waitpid(pid, 0)
    return verdict


def test_unwritable_directory():
    # Root ignores directory permissions, so as root the write is tried by a child process that
    # has dropped to the unprivileged user "nobody" (65534); as anyone else, by this user.
    base = Path(tempfile.mkdtemp())
    try:
        base.chmod(0o755)
        locked = base / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        verdict = _write_as(65534 if os.geteuid() == 0 else None, locked / "m.obj")
        assert verdict.startswith("ValueError") and "could not be written" in verdict, verdict
        assert list(locked.iterdir()) == []
    finally:
        (base / "locked").chmod(0o755)
        shutil.rmtree(base)


@pytest.mark.parametrize("bad", ["nan", "index", "shape"])
def test_bad_arrays_are_not_written(tmp_path, bad):
    Vb, Fb = V.copy(), F.copy()
    if bad == "nan":
        Vb[0, 0] = np.nan
    elif bad == "index":
        Fb[0, 0] = N
    else:
        Vb = Vb[:, :2]
    with pytest.raises(ValueError):
        bc.write_mesh(tmp_path / "m.ply", Vb, Fb)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("extension", [".obj", ".off", ".ply", ".stl"])
def test_overwrite_replaces_the_whole_file(tmp_path, extension):
    path = tmp_path / f"m{extension}"
    big_V, big_F = grid(12, 12)
    bc.write_mesh(path, big_V, big_F)
    bc.write_mesh(path, V, F)
    Vr, Fr = bc.read_mesh(path)
    assert len(Fr) == len(F)
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
