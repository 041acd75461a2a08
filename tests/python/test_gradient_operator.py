"""gradient_operator / gradient_energy / face_areas against libigl on real and small meshes."""

import igl
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as sla

import blendcore as bc
from conftest import grid


def relative_difference(A, B) -> float:
    return sla.norm(sp.csr_matrix(A) - sp.csr_matrix(B)) / sla.norm(sp.csr_matrix(B))


@pytest.fixture(params=["grid", "face", "head"])
def mesh(request, small_grid):
    if request.param == "grid":
        return small_grid
    return request.getfixturevalue(request.param)


def test_gradient_operator_equals_igl_grad(mesh):
    V, F = mesh
    G = bc.gradient_operator(V, F)
    expected = igl.grad(V, F)
    assert G.shape == (3 * len(F), len(V))
    assert relative_difference(G, expected) < 1e-10


def test_area_energy_equals_negative_cotmatrix(mesh):
    V, F = mesh
    K = bc.gradient_energy(V, F, weighting="area")
    assert relative_difference(K, -igl.cotmatrix(V, F)) < 1e-10


def test_uniform_energy_is_gradient_normal_matrix(mesh):
    V, F = mesh
    G = igl.grad(V, F)
    assert relative_difference(bc.gradient_energy(V, F), (G.T @ G)) < 1e-10
    assert relative_difference(bc.gradient_energy(V, F, "uniform"), (G.T @ G)) < 1e-10


def test_face_areas_equal_half_igl_doublearea(mesh):
    V, F = mesh
    np.testing.assert_allclose(bc.face_areas(V, F), 0.5 * igl.doublearea(V, F).ravel(), rtol=1e-12)


def test_gradient_of_linear_function_is_exact():
    # On a curved surface the gradient of u(x) = a·x on face f is a projected onto the face.
    V, F = grid(5, 4, wave=0.5)
    a = np.array([0.3, -1.2, 2.0])
    G = bc.gradient_operator(V, F)
    m = len(F)
    g = (G @ (V @ a)).reshape(3, m).T
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    expected = a - (normals @ a)[:, None] * normals
    np.testing.assert_allclose(g, expected, atol=1e-12)


@pytest.mark.parametrize("weighting", ["uniform", "area"])
def test_energy_is_symmetric_psd_and_kills_constants(weighting):
    V, F = grid(4, 5)
    K = bc.gradient_energy(V, F, weighting).toarray()
    np.testing.assert_allclose(K, K.T, atol=1e-13)
    np.testing.assert_allclose(K @ np.ones(len(V)), 0.0, atol=1e-11)
    eigenvalues = np.linalg.eigvalsh(K)
    assert eigenvalues.min() > -1e-10
    assert np.sum(eigenvalues < 1e-10) == 1  # one component: only constants in the kernel


def test_uniform_energy_scales_as_inverse_length_squared_area_does_not(face):
    V, F = face
    for weighting, power in [("uniform", -2.0), ("area", 0.0)]:
        K1 = bc.gradient_energy(V, F, weighting)
        K10 = bc.gradient_energy(10.0 * V, F, weighting)
        assert relative_difference(K10, (10.0**power) * K1) < 1e-10


def test_head_has_one_kernel_vector_per_component(head):
    V, F = head
    K = bc.gradient_energy(V, F)
    components, labels = sp.csgraph.connected_components(igl.adjacency_matrix(F))
    assert components == 56
    # Each component's indicator is in the kernel of K.
    for c in range(components):
        indicator = (labels == c).astype(np.float64)
        assert np.abs(K @ indicator).max() < 1e-9
