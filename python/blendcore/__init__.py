"""blendcore — structure-aware transfer of facial blendshapes.

Implements Mousas & Anagnostopoulos, "Structure-Aware Transfer of Facial Blendshapes":
a per-axis distribution transfer ``T(x) = G⁻¹(P(x))`` (Eq. 2–4) followed by gradient
maintenance ``(I + λK) o = f + λ K s`` (Eq. 5–7) on the source mesh's gradient operator, and
the paper's error metric (Eq. 8). The numerics live in the C++ core (``blendcore._core``);
this package re-exports it with documentation.

Conventions: vertices are float64 arrays of shape (n, 3) (other real dtypes are converted
once); faces are integer arrays of shape (m, 3) (triangles, counter-clockwise). Bad input
raises ValueError naming the argument; a missing mesh file raises FileNotFoundError.

Example::

    import blendcore as bc
    V, F = bc.read_mesh("source_face.obj")
    r, _ = bc.read_mesh("reference/jawOpen.obj")
    n, _ = bc.read_mesh("reference/neutral.obj")
    solver = bc.StructureAwareTransfer(V, F, lam=1.0)       # factorizes once
    o = solver.transfer(r, reference_neutral=n)             # (n, 3)
    e, e_distribution, e_gradient = bc.transfer_error(o, r, V, F)
"""

from ._core import (
    CdfTable,
    StructureAwareTransfer,
    TransferError,
    __version__,
    cdf_transfer,
    distribution_error,
    face_areas,
    gradient_energy,
    gradient_operator,
    metis_available,
    read_mesh,
    transfer_error,
    write_mesh,
)
__all__ = [
    "CdfTable",
    "StructureAwareTransfer",
    "TransferError",
    "__version__",
    "cdf_transfer",
    "distribution_error",
    "face_areas",
    "gradient_energy",
    "gradient_operator",
    "metis_available",
    "read_mesh",
    "transfer_error",
    "write_mesh",
]

# Rigs in files — OBJ folders, glTF 2.0 morph targets, USD blend shapes (pure-Python I/O glue;
# rig.py and the formats/ subpackage: rig_io.py, obj_folder.py, gltf.py, usd.py). The command line is blendcore.cli.
from .rig import BlendshapeSet, Inbetween, Material, RigFileError, RigFormatWarning
from .formats.rig_io import read_blendshapes, write_blendshapes

__all__ += ["BlendshapeSet", "Inbetween", "Material", "RigFileError", "RigFormatWarning", "read_blendshapes",
            "write_blendshapes"]

# Whole characters in files (issue 21): a rig of several meshes (skin, eyes, teeth, tongue, lashes;
# bc.Character, exported below), one part per OBJ group, glTF mesh node or USD Mesh prim
# (formats/character_io.py over obj_groups.py, gltf_character.py, usd_character.py); one weight
# drives every part.
from .formats.character_io import read_character, write_character

__all__ += ["read_character", "write_character"]

# Baselines of the paper's comparison (section 4): Noh & Neumann 2001 expression cloning and
# Pyun et al. 2003 example-based cloning, with their building blocks (RBF warp, closest points).
from ._core import ExampleBasedCloning, ExpressionCloning, RbfWarp, closest_points

__all__ += ["ExampleBasedCloning", "ExpressionCloning", "RbfWarp", "closest_points"]

# Baselines of the paper's comparison (section 4): copying displacements, Sumner & Popović 2004
# deformation transfer and Saito 2013 contact-aware transfer, with their building blocks
# (boundary loops and openings, virtual triangles, contact detection).
from ._core import (
    ContactAwareTransfer,
    DeformationTransfer,
    DeltaTransfer,
    boundary_loops,
    contact_gaps,
    contact_pair_counts,
    coverage_falloff,
    distance_to_covered,
    find_contacts,
    find_openings,
    span_opening,
)

__all__ += [
    "ContactAwareTransfer",
    "DeformationTransfer",
    "DeltaTransfer",
    "boundary_loops",
    "contact_gaps",
    "contact_pair_counts",
    "coverage_falloff",
    "distance_to_covered",
    "find_contacts",
    "find_openings",
    "span_opening",
]

# Dense correspondence between meshes of any topology (correspondence.py over the C++
# correspondence/ subsystem): the result type, its .npz files and the automatic fit.
from .correspondence import (Correspondence, FitReference, fit_correspondence, load_correspondence,
                             prepare_fit_reference)

__all__ += ["Correspondence", "FitReference", "fit_correspondence", "load_correspondence", "prepare_fit_reference"]

# Named landmarks (named_landmarks.py): the eight points any face has (eye corners, nose tip, mouth
# corners, chin) that fit_correspondence(landmarks={name: vertex}) takes, with ICT-FaceKit's shipped.
from .named_landmarks import LANDMARK_NAMES

__all__ += ["LANDMARK_NAMES"]

# Animation in files (issue 14): motion files in (Live Link Face / plain weight CSVs, Vicon /
# OptiTrack / plain marker CSVs, C3D) and blendshape animation out (glTF weights, USD
# SkelAnimation) through write_blendshapes(..., animation=); previews of an animation.
from .animation.shape_animation import ShapeAnimation
from .animation.weight_curves import WeightCurves, read_weight_curves
from .animation.marker_takes import MarkerTake, read_markers
from .formats.rig_io import read_animation
from .preview import write_animation_preview

__all__ += ["MarkerTake", "ShapeAnimation", "WeightCurves", "read_animation", "read_markers", "read_weight_curves",
            "write_animation_preview"]

# Marker solving (animation/retargeting.py over the C++ animation/ subsystem): capture markers
# to blendshape weights (bounded least squares, Deng et al. 2006), and proposed marker layouts.
from .animation.retargeting import MarkerRetargeter, MarkerSolution, propose_marker_layout

__all__ += ["MarkerRetargeter", "MarkerSolution", "propose_marker_layout"]

# Characters and the one pipeline of a rig transfer (issue 21): a character is a rig of parts
# (character.py); bc.transfer_rig (rig_transfer.py) is what the command line, the Blender add-on
# and the batch command run; the reference rigs shipped by name ("ict": reference_rigs.py).
from .character import PART_KINDS, Character, Part
from .reference_rigs import REFERENCE_RIGS, reference_rig
from .rig_transfer import PreparedReference, TransferReport, TransferRigError, transfer_rig
from ._core import RigidPartMotion, SurfaceBinding, keep_in_front
from .parts import classify_parts

__all__ += ["PART_KINDS", "Character", "Part", "PreparedReference", "REFERENCE_RIGS", "RigidPartMotion",
            "SurfaceBinding", "TransferReport", "TransferRigError", "classify_parts", "keep_in_front", "reference_rig",
            "transfer_rig"]

# The rig factory (issue 22): transfer_rig over a folder, glob or manifest of heads, on a local
# process pool or Dask (batch/). bc.batch is the function; its modules: blendcore.batch.manifest …
from .batch import BatchReport, batch

__all__ += ["BatchReport", "batch"]
