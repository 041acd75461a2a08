"""The transfer behind the Blender operator, without Blender: reference shape keys in, the
target's new shape keys out, as arrays.

Vocabulary: in Blender's terms (as ``object.shape_key_transfer``) the *target* is the mesh that
receives new shape keys and the *reference* the mesh that has them; in blendcore's terms the
target is the *source mesh* (the new character) and the reference the *reference rig*. All
positions are float64 ``(n, 3)`` in one coordinate frame (the caller picks it: the target's
object space). Topology is given as polygons (``face_counts``, ``face_indices``), fan-triangulated
exactly as :func:`blendcore.read_mesh` and :class:`blendcore.BlendshapeSet` do, so a transfer
here gives what the Python API gives on the same rig.

Methods are the command line's (:mod:`blendcore.methods`), run through the one pipeline
:func:`blendcore.transfer_rig`: those that need one topology on both meshes (delta, deformation,
contact-aware) get a vertex correspondence fitted when the meshes differ.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from .. import methods as registry
from ..named_landmarks import LANDMARK_NAMES, is_ict_reference, landmark_pairs
from ..rig import BlendshapeSet

#: ``progress(done, total)``: called after every batch of keys (and with done = 0 first).
ProgressCallback = Callable[[int, int], None]


@dataclass
class KeyTransferResult:
    """What :func:`transfer_keys` made.

    Attributes:
        names: the reference key names, in the order given.
        positions: float64 ``(k, n, 3)``, the target's new key positions (full positions, not
            deltas), in the frame of the target neutral that was passed in.
        correspondence: the fitted correspondence object when the topologies differed and one
            was fitted, else None.
    """

    names: List[str]
    positions: np.ndarray
    correspondence: Optional[object] = None


@dataclass
class KeyTransferSettings:
    """The operator's options, by the registry's names.

    Attributes:
        method: a name of :func:`blendcore.methods.available_methods` (``"structure-aware"`` …).
        options: the registry's :class:`~blendcore.methods.TransferOptions` (λ, weighting,
            ordering, absolute, landmarks, extra keyword arguments).
        batch: keys solved together between two progress updates (>= 1).
        fit_landmarks: ``(target indices, reference indices)`` for the correspondence fit
            (:func:`named_landmark_pairs`), or None for the automatic fit alone.
        source_keys: example-based: the target's own key shapes, named like reference keys.
    """

    method: str = registry.DEFAULT_METHOD
    options: registry.TransferOptions = field(default_factory=registry.TransferOptions)
    batch: int = 8
    fit_landmarks: Optional[Tuple[np.ndarray, np.ndarray]] = None
    source_keys: Optional[BlendshapeSet] = None


def transfer_keys(target: BlendshapeSet, reference: BlendshapeSet, settings: KeyTransferSettings,
                  progress: Optional[ProgressCallback] = None) -> KeyTransferResult:
    """Transfer every target of ``reference`` (its neutral is the Basis) onto ``target``'s neutral,
    through :func:`blendcore.transfer_rig`, the pipeline the command line uses.

    Args:
        target: the mesh receiving the keys; only its neutral and polygons are used.
        reference: the reference mesh with its keys as targets (full positions).
        settings: method, options and batch size.
        progress: optional ``progress(done, total)`` callback.

    Returns:
        :class:`KeyTransferResult` with ``positions`` ``(k, n_target, 3)``.

    Raises:
        KeyError: unknown method (the message lists the available ones).
        ValueError: bad options, a fit that fails, or bad meshes (from the core).
    """
    from ..rig_transfer import transfer_rig

    if len(reference) == 0:
        raise ValueError("the reference has no shape keys besides its Basis")
    # Blender's object space has no unit of its own: both meshes are taken in the reference's.
    unit = reference.meters_per_unit or target.meters_per_unit or 0.01
    reference = reference._replace(meters_per_unit=reference.meters_per_unit or unit)
    target = target._replace(meters_per_unit=target.meters_per_unit or unit)
    o = settings.options
    paper = settings.method == "structure-aware"
    landmarks, reference_landmarks = (settings.fit_landmarks if settings.fit_landmarks is not None
                                      else (o.source_landmarks, o.reference_landmarks))
    keys = settings.source_keys
    if keys is not None:
        keys = keys._replace(meters_per_unit=keys.meters_per_unit or unit)
    calls = {"transfer": progress} if progress is not None else {}

    def stage_progress(stage: str, done: int, total: int) -> None:
        if stage in calls:
            calls[stage](done, total)

    rig, report = transfer_rig(
        reference, target, method=settings.method, landmarks=landmarks, reference_landmarks=reference_landmarks,
        contact_shapes=None if o.contact_shapes is None else _contact_names(reference, o.contact_shapes),
        lam=o.lam if paper else None, weighting=o.weighting if paper else None,
        ordering=o.ordering if paper else None, absolute=o.absolute if paper else False, source_keys=keys,
        align_same_topology=False, batch=settings.batch, progress=stage_progress)
    origin = report.correspondence_origin
    return KeyTransferResult(list(report.shapes), rig.skin.mesh.targets,
                             report.correspondence if origin == "fitted" else None)


def _contact_names(reference: BlendshapeSet, shapes: np.ndarray) -> List[str]:
    """The names of the reference targets given as contact-shape positions."""
    names = []
    for shape in np.asarray(shapes):
        matches = [n for n, t in zip(reference.names, reference.targets) if np.array_equal(t, shape)]
        if not matches:
            raise ValueError("contact_shapes: a contact shape is not one of the reference's keys")
        names.append(matches[0])
    return names


def landmark_indices(target_group: Sequence[int], reference_group: Optional[Sequence[int]],
                     target_count: int, reference_count: int) -> tuple:
    """Landmarks for the landmark-based methods from vertex groups: the target group's vertex
    indices (ascending) paired in order with the reference group's, or with the same indices
    when the reference has no such group (same topology). Returns ``(source, reference)``
    int64 arrays. Raises ValueError for an empty group, different counts or out-of-range
    indices."""
    src = np.sort(np.asarray(target_group, dtype=np.int64))
    ref = src if reference_group is None else np.sort(np.asarray(reference_group, dtype=np.int64))
    if src.size == 0:
        raise ValueError("the landmark vertex group of the target is empty")
    if src.size != ref.size:
        raise ValueError(f"the landmark vertex groups differ in size: target {src.size}, reference {ref.size}")
    if src.max() >= target_count or ref.max() >= reference_count:
        raise ValueError("a landmark vertex index lies outside its mesh (the reference has no group of that name "
                         "and fewer vertices than the target)")
    return src, ref


# --- named landmarks (blendcore.named_landmarks) from vertex groups or a selection ---------
def landmarks_from_groups(groups: Mapping[str, Sequence[int]], positions: np.ndarray,
                          mesh: str = "the target") -> Dict[str, int]:
    """Named landmarks from vertex groups: ``groups`` maps each landmark name the object has a
    vertex group for to that group's vertex indices; ``positions`` (n, 3) are the mesh's. A
    group of one vertex gives that vertex; a group of several (a small painted patch) gives
    the vertex nearest to their centroid. Raises ValueError naming an empty group."""
    V = np.asarray(positions, dtype=np.float64)
    out: Dict[str, int] = {}
    for name in LANDMARK_NAMES:
        if name not in groups:
            continue
        members = np.unique(np.asarray(groups[name], dtype=np.int64))
        if members.size == 0:
            raise ValueError(f"the vertex group {name!r} of {mesh} holds no vertex: assign the landmark's vertex "
                             "to it (or delete the group)")
        if members.size == 1:
            out[name] = int(members[0])
        else:
            centre = V[members].mean(axis=0)
            out[name] = int(members[np.argmin(np.linalg.norm(V[members] - centre, axis=1))])
    return out


def landmarks_from_selection(history: Sequence[int], mesh: str = "the target") -> Dict[str, int]:
    """Named landmarks from vertices selected one by one: ``history`` is the vertex indices in
    the order they were selected (Blender's select history), which must be all eight, in the
    order of :data:`~blendcore.named_landmarks.LANDMARK_NAMES` (the face read on screen, front
    view: right eye outer and inner corner, left eye inner and outer, nose tip, right and left
    mouth corner, chin; right and left the character's own). Raises ValueError otherwise."""
    order = ", ".join(LANDMARK_NAMES)
    indices = [int(i) for i in history]
    if len(indices) != len(LANDMARK_NAMES):
        raise ValueError(f"named landmarks from the selection need the {len(LANDMARK_NAMES)} vertices selected one "
                         f"by one on {mesh}, in this order: {order}; {len(indices)} "
                         f"{'is' if len(indices) == 1 else 'are'} in its selection history (or give vertex groups "
                         "named by these names, any 3 or more)")
    if len(set(indices)) != len(indices):
        raise ValueError(f"the selection history of {mesh} holds a vertex twice")
    return dict(zip(LANDMARK_NAMES, indices))


def named_landmark_pairs(target: Mapping[str, int], target_count: int, reference_V: np.ndarray,
                         reference: Optional[Mapping[str, int]]) -> Tuple[np.ndarray, np.ndarray]:
    """``(target indices, reference indices)`` for the fit from named landmarks: the
    reference's are ``reference`` (its own vertex groups) or, when it has none and is ICT's face
    (:func:`~blendcore.named_landmarks.is_ict_reference`), the shipped ICT ones. Raises
    ValueError (naming the landmark or what is missing) otherwise."""
    if not reference and is_ict_reference(reference_V):
        reference = None
    elif not reference:
        raise ValueError(f"the reference ({len(reference_V)} vertices) is not ICT-FaceKit's face, whose landmarks "
                         f"blendcore knows: give it vertex groups named like the target's "
                         f"({', '.join(n for n in LANDMARK_NAMES if n in target)})")
    return landmark_pairs(target, target_count, reference_V, reference)
