"""The factorization's fill-reducing ordering (StructureAwareTransfer(..., ordering=...)):
"amd" and "metis" give the same transfer, "auto" picks by size, bad values raise ValueError."""

import numpy as np
import pytest

import blendcore as bc
from conftest import FACE_VERTICES, grid


def relative_error(a, b) -> float:
    return np.linalg.norm(a - b) / np.linalg.norm(b)


@pytest.fixture(scope="module")
def metis():
    """Skips METIS-only tests in a build without METIS, after checking that asking for it
    there is an error rather than a silent fallback."""
    if not bc.metis_available():
        V, F = grid(2, 2)
        with pytest.raises(ValueError, match=r"built without METIS"):
            bc.StructureAwareTransfer(V, F, ordering="metis")
        pytest.skip("blendcore was built without METIS (BLENDCORE_WITH_METIS=OFF)")


def test_metis_available_is_a_bool():
    assert isinstance(bc.metis_available(), bool)
    assert "metis_available" in bc.__all__


def test_metis_and_amd_give_the_same_transfer_on_the_face(metis, ict, face):
    V, F = face
    amd = bc.StructureAwareTransfer(V, F, lam=1.0, ordering="amd")
    nd = bc.StructureAwareTransfer(V, F, lam=1.0, ordering="metis")
    assert amd.fill_ordering == "amd" and nd.fill_ordering == "metis"
    assert 'fill_ordering="metis"' in repr(nd)
    # Two different factors of the same matrix (nnz(L) about the same on 9k vertices).
    assert nd.factor_nonzeros != amd.factor_nonzeros
    assert 0.67 < nd.factor_nonzeros / amd.factor_nonzeros < 1.5
    neutral = ict.neutral[:FACE_VERTICES]
    references = np.stack([ict.expression(name)[:FACE_VERTICES]
                           for name in ("jawOpen", "mouthSmile_L", "eyeBlink_R")])
    for method in ("fast", "reference"):
        a = amd.transfer(references[0], method=method)
        m = nd.transfer(references[0], method=method)
        assert relative_error(m, a) < 1e-10
        a = amd.transfer_many(references, reference_neutral=neutral, method=method)
        m = nd.transfer_many(references, reference_neutral=neutral, method=method)
        assert relative_error(m, a) < 1e-10
    f = references[1] + 0.01
    assert relative_error(nd.maintain_gradients(f), amd.maintain_gradients(f)) < 1e-10


def test_metis_and_amd_agree_on_the_head_with_its_56_components(metis, ict, head):
    V, F = head
    reference = ict.expression("mouthSmile_L")
    a = bc.StructureAwareTransfer(V, F, ordering="amd").transfer(reference, reference_neutral=V)
    m = bc.StructureAwareTransfer(V, F, ordering="metis").transfer(reference, reference_neutral=V)
    assert relative_error(m, a) < 1e-10


def test_auto_is_amd_on_small_meshes(small_grid, face):
    for V, F in (small_grid, face):
        solver = bc.StructureAwareTransfer(V, F)
        assert solver.fill_ordering == "amd"
        assert bc.StructureAwareTransfer(V, F, ordering="auto").fill_ordering == "amd"
        assert solver.factor_nonzeros == bc.StructureAwareTransfer(V, F, ordering="amd").factor_nonzeros


def test_auto_is_metis_from_150k_vertices(metis):
    V, F = grid(388, 388, wave=0.2)  # 151,321 vertices
    assert len(V) >= 150_000
    solver = bc.StructureAwareTransfer(V, F, lam=0.5)
    assert solver.fill_ordering == "metis"
    # The reason for the switch: a smaller factor than AMD's on a large mesh.
    amd = bc.StructureAwareTransfer(V, F, lam=0.5, ordering="amd")
    assert solver.factor_nonzeros < amd.factor_nonzeros
    reference = V * [1.1, 0.9, 1.3]
    assert relative_error(solver.transfer(reference), amd.transfer(reference)) < 1e-10


@pytest.mark.parametrize("ordering", ["", "AMD", "automatic", "nested", "metis "])
def test_bad_ordering_raises_value_error_naming_it(small_grid, ordering):
    V, F = small_grid
    with pytest.raises(ValueError, match=r'ordering must be "auto", "amd" or "metis", got "'):
        bc.StructureAwareTransfer(V, F, ordering=ordering)


def test_ordering_is_keyword_and_fifth_positional(small_grid):
    V, F = small_grid
    assert bc.StructureAwareTransfer(V, F, 1.0, "uniform", "amd").fill_ordering == "amd"
    with pytest.raises(AttributeError):
        bc.StructureAwareTransfer(V, F).fill_ordering = "metis"  # read-only
