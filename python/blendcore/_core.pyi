"""Type stubs for blendcore._core, the compiled C++ core (pybind11). Keep in step with
python/bindings/*.cpp and cpp/include/blendcore/*.hpp; docstrings are the modules' own.

Conventions: vertices are float64 (n, 3) (any real dtype is accepted and converted once);
faces are integer (m, 3) triangles; sparse results are scipy.sparse.csc_matrix.
"""

import os
from typing import Any, Iterator, List, Literal, Optional, Tuple, Union, overload

import numpy as np
import numpy.typing as npt
import scipy.sparse

__version__: str

_Array = npt.ArrayLike
_Weighting = Literal["uniform", "area"]
_Ordering = Literal["auto", "amd", "metis"]
_Path = Union[str, bytes, os.PathLike]

def read_mesh(path: _Path) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.int32]]:
    """Read a mesh (OBJ/PLY/OFF/STL): V float64 (n, 3) in file order, F int32 (m, 3) fan-triangulated."""

def write_mesh(path: _Path, V: _Array, F: _Array) -> None:
    """Write V (n, 3) and F (m, 3) atomically (format by extension, 17 significant digits)."""

def gradient_operator(V: _Array, F: _Array) -> scipy.sparse.csc_matrix:
    """The per-face gradient operator (3m, n), rows stacked [Dx; Dy; Dz]."""

def gradient_energy(V: _Array, F: _Array, weighting: _Weighting = "uniform") -> scipy.sparse.csc_matrix:
    """K = Dxᵀ W Dx + Dyᵀ W Dy + Dzᵀ W Dz (Eq. 7), (n, n)."""

def face_areas(V: _Array, F: _Array) -> npt.NDArray[np.float64]:
    """The area of every triangle, (m,)."""

def cdf_transfer(source_V: _Array, reference_V: _Array) -> npt.NDArray[np.float64]:
    """The per-axis distribution transfer of Eq. 4, (n, 3)."""

def distribution_error(output_V: _Array, reference_V: _Array) -> float:
    """The distribution term of Eq. 8."""

def transfer_error(output_V: _Array, reference_V: _Array, source_V: _Array, F: _Array, lam: float = 1.0,
                   weighting: _Weighting = "uniform") -> TransferError:
    """Eq. 8: e = e_distribution + lam * e_gradient (unpackable as e, e_distribution, e_gradient)."""

class TransferError:
    """The three numbers of Eq. 8."""

    @property
    def total(self) -> float: ...
    @property
    def distribution(self) -> float: ...
    @property
    def gradient(self) -> float: ...
    def __iter__(self) -> Iterator[float]: ...
    def __len__(self) -> int: ...
    def __getitem__(self, i: int) -> float: ...

class CdfTable:
    """Per-axis CDF lookup table of a point set (n, 3)."""

    def __init__(self, V: _Array) -> None: ...
    @property
    def size(self) -> int: ...
    @property
    def sorted(self) -> npt.NDArray[np.float64]: ...
    @property
    def levels(self) -> npt.NDArray[np.float64]: ...
    def quantile(self, axis: int, u: float) -> float: ...
    def cdf(self, axis: int, x: float) -> float: ...
    def __len__(self) -> int: ...

class StructureAwareTransfer:
    """The paper's method for one source mesh (V, F), factorized once; immutable and thread-safe."""

    def __init__(self, V: _Array, F: _Array, lam: float = 1.0, weighting: _Weighting = "uniform",
                 ordering: _Ordering = "auto") -> None:
        """ordering: the factorization's fill-reducing ordering, "amd", "metis" (nested
        dissection; only where metis_available()) or "auto" ("metis" from 150,000 vertices)."""
    def transfer(self, reference_V: _Array, reference_neutral: Optional[_Array] = None,
                 method: Literal["fast", "reference"] = "fast",
                 threads: int = 0) -> npt.NDArray[np.float64]:
        """One blendshape (n_r, 3) -> (n, 3); relative mode with reference_neutral.
        method="reference" takes the per-column Eigen path (same result to rounding)."""
    def transfer_many(self, references: _Array,
                      reference_neutral: Optional[_Array] = None,
                      method: Literal["fast", "reference"] = "fast",
                      threads: int = 0) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3) in one multi-column solve."""
    def maintain_gradients(self, f: _Array) -> npt.NDArray[np.float64]:
        """The gradient-maintenance step (Eq. 6) alone for an intermediate f (n, 3)."""
    def system_matrix(self) -> scipy.sparse.csc_matrix:
        """I + lam K, the factorized matrix (a copy)."""
    @property
    def vertex_count(self) -> int: ...
    @property
    def face_count(self) -> int: ...
    @property
    def lam(self) -> float: ...
    @property
    def weighting(self) -> str: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def factor_nonzeros(self) -> int: ...
    @property
    def fill_ordering(self) -> Literal["amd", "metis"]:
        """The ordering the factorization used ("auto" resolved)."""

def metis_available() -> bool:
    """Whether this build has METIS, i.e. whether ordering="metis" works."""

# --- baselines of the paper's comparison (expression_cloning.hpp, example_based_cloning.hpp,
# rbf_warp.hpp, closest_point.hpp) ---------------------------------------------------------
_Kernel = str  # "multiquadric" (default) or another kernel name the core accepts

class RbfWarp:
    """An RBF warp mapping landmark centers (L, 3) exactly onto targets (L, 3), affine part included."""

    def __init__(self, centers: _Array, targets: _Array, kernel: _Kernel = "multiquadric") -> None: ...
    def apply(self, X: _Array) -> npt.NDArray[np.float64]:
        """The warp applied to points X (p, 3)."""
    @property
    def affine_matrix(self) -> npt.NDArray[np.float64]: ...
    @property
    def affine_offset(self) -> npt.NDArray[np.float64]: ...
    @property
    def center_count(self) -> int: ...
    @property
    def kernel(self) -> str: ...

def closest_points(V: _Array, F: _Array, P: _Array) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64],
                                                             npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """For points P (p, 3) on the triangle mesh (V, F): (face, barycentric (p, 3), closest (p, 3), distance)."""

class ExpressionCloning:
    """Noh & Neumann 2001 expression cloning from landmark pairs (topologies may differ)."""

    def __init__(self, source_V: _Array, source_F: _Array, reference_neutral: _Array, reference_F: _Array,
                 source_landmarks: _Array, reference_landmarks: _Array, kernel: _Kernel = "multiquadric",
                 adjustment_rings: int = 4, projection_min_cosine: float = 0.0) -> None: ...
    def transfer(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """One reference blendshape (n_r, 3) -> (n, 3)."""
    def transfer_many(self, references: _Array) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3)."""
    @property
    def adjustment_rings(self) -> int: ...
    @property
    def correspondence_barycentrics(self) -> npt.NDArray[np.float64]: ...
    @property
    def correspondence_faces(self) -> npt.NDArray[Any]: ...
    @property
    def face_count(self) -> int: ...
    @property
    def kernel(self) -> str: ...
    @property
    def landmark_count(self) -> int: ...
    @property
    def local_scales(self) -> npt.NDArray[np.float64]: ...
    @property
    def local_transforms(self) -> npt.NDArray[np.float64]: ...
    @property
    def projection_distances(self) -> npt.NDArray[np.float64]: ...
    @property
    def projection_min_cosine(self) -> float: ...
    @property
    def reference_vertex_count(self) -> int: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def warped_reference(self) -> npt.NDArray[np.float64]: ...

class ExampleBasedCloning:
    """Pyun et al. 2003 example-based cloning from k key shapes sculpted for the source."""

    def __init__(self, source_neutral: _Array, source_F: _Array, source_keys: _Array, reference_neutral: _Array,
                 reference_keys: _Array) -> None: ...
    def transfer(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """One reference blendshape (n_r, 3) -> (n, 3)."""
    def transfer_many(self, references: _Array) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3)."""
    def weights(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """The key weights (k,) that express reference_V through the reference keys."""
    @property
    def face_count(self) -> int: ...
    @property
    def key_count(self) -> int: ...
    @property
    def reference_vertex_count(self) -> int: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def vertex_count(self) -> int: ...

class DeltaTransfer:
    """Copy the reference's displacements: o = s + (r - n) (same vertex order), or through a
    correspondence o = s + scale R (w * sample(r - n)) for any topology."""

    def __init__(self, source_V: _Array, source_F: _Array, reference_neutral: _Array, *,
                 correspondence: Optional[Correspondence] = None, falloff_band: float = 0.0) -> None: ...
    def transfer(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """One reference blendshape (n_r, 3) -> (n, 3)."""
    def transfer_many(self, references: _Array) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3)."""
    @property
    def face_count(self) -> int: ...
    @property
    def falloff(self) -> npt.NDArray[np.float64]: ...
    @property
    def reference_vertex_count(self) -> int: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def vertex_count(self) -> int: ...

class DeformationTransfer:
    """Sumner & Popović 2004 deformation transfer, factorized once per source mesh."""

    def __init__(self, source_V: _Array, source_F: _Array, reference_neutral: _Array, reference_F: _Array,
                 triangle_correspondence: Optional[_Array] = None, *,
                 correspondence: Optional[Correspondence] = None, falloff_band: float = 0.0) -> None: ...
    def transfer(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """One reference blendshape (n_r, 3) -> (n, 3)."""
    def transfer_many(self, references: _Array) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3)."""
    @property
    def anchors(self) -> list[int]: ...
    @property
    def component_count(self) -> int: ...
    @property
    def face_count(self) -> int: ...
    @property
    def factor_nonzeros(self) -> int: ...
    @property
    def reference_vertex_count(self) -> int: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def system_size(self) -> int: ...
    @property
    def triangle_correspondence(self) -> list[int]: ...
    @property
    def vertex_count(self) -> int: ...

_Contacts = Tuple[npt.NDArray[np.int32], npt.NDArray[np.int32], npt.NDArray[np.float64], npt.NDArray[np.float64]]

class ContactAwareTransfer:
    """Saito 2013: deformation transfer + virtual triangles over the openings, contact rows and a
    Laplacian term (same topology as the reference, or through a correspondence)."""

    def __init__(self, source_V: _Array, source_F: _Array, reference_neutral: _Array, reference_F: _Array,
                 openings: Optional[list[_Array]] = None, contact_shapes: Optional[_Array] = None,
                 virtual_weight: float = 1.0, contact_weight: float = 10.0, laplacian_weight: float = 0.1,
                 contact_distance: float = 0.0, min_separation: float = 0.0,
                 min_virtual_quality: float = 0.01, correspondence: Optional[Correspondence] = None,
                 falloff_band: float = 0.0, bridge_openings: bool = True) -> None: ...
    def transfer(self, reference_V: _Array) -> npt.NDArray[np.float64]:
        """One reference blendshape (n_r, 3) -> (n, 3)."""
    def transfer_many(self, references: _Array) -> npt.NDArray[np.float64]:
        """A stack (k, n_r, 3) -> (k, n, 3)."""
    @property
    def anchors(self) -> list[int]: ...
    @property
    def bridged_faces(self) -> list[int]: ...
    @property
    def closed_openings(self) -> list[npt.NDArray[np.int32]]: ...
    @property
    def component_count(self) -> int: ...
    @property
    def contact_weight(self) -> float: ...
    @property
    def contacts(self) -> _Contacts: ...
    @property
    def face_count(self) -> int: ...
    @property
    def factor_nonzeros(self) -> int: ...
    @property
    def laplacian_weight(self) -> float: ...
    @property
    def openings(self) -> list[npt.NDArray[np.int32]]: ...
    @property
    def source_vertices(self) -> npt.NDArray[np.float64]: ...
    @property
    def system_size(self) -> int: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def virtual_faces(self) -> npt.NDArray[np.int32]: ...
    @property
    def virtual_weight(self) -> float: ...

def boundary_loops(F: _Array, vertex_count: int) -> list[npt.NDArray[np.int32]]: ...
def find_openings(V: _Array, F: _Array) -> list[npt.NDArray[np.int32]]: ...
def span_opening(V: _Array, loop: _Array) -> npt.NDArray[np.int32]: ...
def find_contacts(neutral: _Array, F: _Array, blendshape: _Array, contact_distance: float = 0.0,
                  min_separation: float = 0.0) -> _Contacts: ...
def contact_pair_counts(neutral: _Array, F: _Array, targets: _Array, close: float, apart: float,
                        threads: int = 0) -> npt.NDArray[np.int64]: ...
def contact_gaps(V: _Array, F: _Array, vertex: _Array, face: _Array, barycentric: _Array) -> npt.NDArray[np.float64]: ...
def distance_to_covered(V: _Array, F: _Array, covered: _Array) -> npt.NDArray[np.float64]: ...
def coverage_falloff(V: _Array, F: _Array, covered: _Array, band: float) -> npt.NDArray[np.float64]: ...

class _CorrespondenceBase:
    """A dense correspondence: for every source vertex a point on the reference surface."""
    def __init__(self, reference_triangles: _Array, barycentric: _Array, covered: _Array, scale: float,
                 rotation: _Array, translation: _Array, fitted_reference: _Array,
                 reference_faces: _Array) -> None: ...
    @property
    def source_vertex_count(self) -> int: ...
    @property
    def reference_vertex_count(self) -> int: ...
    @property
    def reference_triangles(self) -> npt.NDArray[np.int64]: ...
    @property
    def barycentric(self) -> npt.NDArray[np.float64]: ...
    @property
    def covered(self) -> npt.NDArray[np.bool_]: ...
    @property
    def scale(self) -> float: ...
    @property
    def rotation(self) -> npt.NDArray[np.float64]: ...
    @property
    def translation(self) -> npt.NDArray[np.float64]: ...
    @property
    def fitted_reference(self) -> npt.NDArray[np.float64]: ...
    @property
    def reference_faces(self) -> npt.NDArray[np.int32]: ...
    def sample(self, X: _Array) -> npt.NDArray[np.float64]:
        """(n_r, 3) -> (n, 3) or (k, n_r, 3) -> (k, n, 3): reference data at the source points."""

class FitReference:
    """The reference's side of the correspondence fit, prepared once for many sources
    (blendcore.prepare_fit_reference)."""
    def __init__(self, reference_V: _Array, reference_F: _Array, node_count: int = 200, threads: int = 0) -> None: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def face_count(self) -> int: ...
    @property
    def node_count(self) -> int: ...
    @property
    def mean_edge_length(self) -> float: ...

def _fit_correspondence(source_V: _Array, source_F: _Array, reference_V: _Array, reference_F: _Array,
                       source_landmarks: Optional[_Array] = None, reference_landmarks: Optional[_Array] = None,
                       **options: Any) -> Tuple[_CorrespondenceBase, dict]:
    """The fit (see blendcore.fit_correspondence, which wraps the result with its report)."""

class _MarkerRetargeterBase:
    """Marker capture to blendshape weights (see blendcore.MarkerRetargeter)."""
    def __init__(self, neutral: _Array, targets: _Array, marker_vertices: _Array, method: str = "least-squares",
                 key_frames: Optional[_Array] = None, key_weights: Optional[_Array] = None,
                 performer_neutral: Optional[_Array] = None, stable_markers: Optional[_Array] = None,
                 temporal: float = 0.003, sparsity: float = 0.0003, min_markers: Optional[int] = None,
                 rigid_refinements: int = 1, variance_kept: float = 0.999, ridge: float = 1e-6,
                 reject_outliers: bool = False, smoothing: str = "causal", chunk_frames: int = 256) -> None: ...
    def _solve(self, frames: _Array, threads: int = 0) -> dict:
        """frames (T, m, 3) -> {weights (T, k), head_rotation (T, 3, 3), head_translation (T, 3),
        residual (T,), missing (T,), rejected (T,)}."""
    @property
    def method(self) -> str: ...
    @property
    def smoothing(self) -> str: ...
    @property
    def chunk_frames(self) -> int: ...
    @property
    def marker_count(self) -> int: ...
    @property
    def target_count(self) -> int: ...
    @property
    def marker_vertices(self) -> npt.NDArray[np.int64]: ...
    @property
    def stable_markers(self) -> npt.NDArray[np.int64]: ...
    @property
    def min_markers(self) -> int: ...
    @property
    def regularizer_scale(self) -> float: ...
    @property
    def temporal_weight(self) -> float: ...
    @property
    def sparsity_weight(self) -> float: ...
    @property
    def performer_scale(self) -> float: ...
    @property
    def ridge(self) -> float: ...
    @property
    def pca_components(self) -> int: ...
    @property
    def kernel_width(self) -> float: ...
    @property
    def key_pose_count(self) -> int: ...
    @property
    def rest_markers(self) -> npt.NDArray[np.float64]: ...

def _propose_marker_layout(neutral: _Array, faces: _Array, targets: _Array,
                           count: int = 60, noise: float = 0.1, spacing: float = 0.8) -> npt.NDArray[np.int64]:
    """(count,) marker vertex indices (see blendcore.propose_marker_layout)."""

# --- parts/ (a character's parts moving with its face) ---------------------------------------
class SurfaceBinding:
    """Points of a part (lashes, brows, an eye-occlusion mesh) bound to a skin so that they ride it:
    each anchored on the skin (a part mesh by its roots), offsets turned with the skin around it."""

    @overload
    def __init__(self, points: _Array, skin_V: _Array, skin_F: _Array) -> None: ...
    @overload
    def __init__(self, points: _Array, part_F: _Array, skin_V: _Array, skin_F: _Array) -> None: ...
    def apply(self, deformed_skin_V: _Array) -> npt.NDArray[np.float64]:
        """The bound points (p, 3) on the skin at deformed_skin_V (n, 3)."""
    def apply_many(self, deformed_skins: _Array) -> npt.NDArray[np.float64]:
        """apply() for k skins (k, n, 3) -> (k, p, 3)."""
    @property
    def point_count(self) -> int: ...
    @property
    def faces(self) -> List[int]:
        """The skin triangle each point is anchored on (p,)."""
    @property
    def roots(self) -> List[int]:
        """Whether each point is its own anchor (p,)."""
    @property
    def offsets(self) -> npt.NDArray[np.float64]:
        """Each point's distance to its anchor on the neutral skin (p,)."""

def keep_in_front(rest: _Array, moved: _Array, skin_rest: _Array, skin_moved: _Array, F: _Array,
                  margin: float = 0.0) -> Tuple[npt.NDArray[np.float64], int]:
    """The part's points in one shape with those that went behind the moved skin (in front at rest)
    put back onto it, ``margin`` in front: (points (p, 3), how many were put back)."""

class RigidPartMotion:
    """The reference part's rigid motion in every shape (Kabsch), carried onto a character's part."""

    def __init__(self, rest: _Array, shapes: _Array) -> None: ...
    @property
    def shape_count(self) -> int: ...
    def rotation(self, j: int) -> npt.NDArray[np.float64]:
        """Shape j's rotation (3, 3), in the reference's frame."""
    def translation(self, j: int) -> npt.NDArray[np.float64]:
        """Shape j's translation (3,)."""
    def residual(self, j: int) -> float:
        """The RMS distance of the reference part's shape j from its rigid fit."""
    def rotation_degrees(self, j: int) -> float: ...
    def apply_many(self, points: _Array, scale: float, rotation: _Array,
                   translation: _Array) -> npt.NDArray[np.float64]:
        """The character's part (p, 3) moved by every shape's motion, conjugated by the placement
        x = scale · rotation · x_reference + translation: (k, p, 3)."""
