"""The registry of transfer methods the command line (and scripts) can pick by name.

Each entry is one :class:`Method`: a name, the ``blendcore`` class it needs, a one-line
description and a factory that builds a ready-to-use transfer function from the source mesh,
the reference rig and the options. A method is listed by :func:`available_methods` only when
its class exists in ``blendcore`` at import time, so methods added to the library appear in
``blendcore transfer --method`` without touching the command line. To add one, append a
``Method`` to ``METHODS``.

Methods that work vertex by vertex on the reference's topology (delta, deformation and
contact-aware transfer) take a :class:`blendcore.Correspondence` (``options.correspondence``)
when the source has another topology: the command line fits one (``bc.fit_correspondence``) or
loads one (``--correspondence``). :data:`DEFAULT_METHOD` is the one that measures best in
docs/evaluation.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Dict, Optional, Sequence

import numpy as np

from .rig import BlendshapeSet

#: ``transfer(references (k, n_r, 3)) -> outputs (k, n, 3)``
TransferFunction = Callable[[np.ndarray], np.ndarray]


@dataclass
class TransferOptions:
    """Options shared by the methods; each method reads the ones it understands.

    Attributes:
        lam: λ, the weight of gradient maintenance (structure-aware).
        weighting: ``"uniform"`` or ``"area"`` gradient weighting (structure-aware).
        ordering: the factorization's fill-reducing ordering, ``"auto"``, ``"amd"`` or
            ``"metis"`` (structure-aware; same result to rounding, see docs/performance.md).
        absolute: structure-aware only: the paper's plain mode (no reference neutral).
        source_landmarks / reference_landmarks: vertex indices for landmark-based methods
            (and for the correspondence fit).
        correspondence: a ``blendcore.Correspondence`` from the source onto the reference, for
            the methods with ``uses_correspondence`` when the topologies differ.
        contact_shapes: contact-aware: reference targets ``(c, n_r, 3)`` in which lids and lips
            touch (None: none).
        extra: further method-specific keyword arguments passed to the class.
    """

    lam: float = 1.0
    weighting: str = "uniform"
    ordering: str = "auto"
    absolute: bool = False
    source_landmarks: Optional[np.ndarray] = None
    reference_landmarks: Optional[np.ndarray] = None
    correspondence: Optional[Any] = None
    contact_shapes: Optional[np.ndarray] = None
    extra: Dict[str, Any] = field(default_factory=dict)


@dataclass
class Method:
    """One registry entry. ``build(source, reference, options)`` returns a TransferFunction;
    ``class_name`` is the attribute of ``blendcore`` the method needs. ``uses_correspondence``:
    the method maps reference vertices onto source vertices, so it needs the reference topology
    or a correspondence."""

    name: str
    class_name: str
    description: str
    build: Callable[[BlendshapeSet, BlendshapeSet, TransferOptions], TransferFunction]
    uses_correspondence: bool = False

    @property
    def needs_same_topology(self) -> bool:
        """The former name of ``uses_correspondence`` (the reference topology, or a correspondence
        in ``options.correspondence`` / ``options.extra["correspondence"]``); kept for callers."""
        return self.uses_correspondence


def _bc():
    import blendcore
    return blendcore


def _structure_aware(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    solver = _bc().StructureAwareTransfer(source.neutral, source.triangles, lam=o.lam, weighting=o.weighting,
                                          ordering=o.ordering)
    neutral = None if o.absolute else reference.neutral
    return lambda refs: solver.transfer_many(refs, reference_neutral=neutral)


def _with_transfer_many(solver: Any) -> TransferFunction:
    if hasattr(solver, "transfer_many"):
        return lambda refs: np.asarray(solver.transfer_many(refs))
    return lambda refs: np.stack([solver.transfer(r) for r in refs])


def same_topology(source: BlendshapeSet, reference: BlendshapeSet) -> bool:
    """The same vertices and the same polygons, or the same triangles (a triangulated copy)."""
    if source.vertex_count != reference.vertex_count:
        return False
    return source.same_topology(reference) or np.array_equal(source.triangles, reference.triangles)


def _correspondence(o: TransferOptions) -> Dict[str, Any]:
    return {} if o.correspondence is None else {"correspondence": o.correspondence}


def _delta(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    return _with_transfer_many(_bc().DeltaTransfer(source.neutral, source.triangles, reference.neutral,
                                                   **_correspondence(o), **o.extra))


def _deformation(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    return _with_transfer_many(_bc().DeformationTransfer(source.neutral, source.triangles, reference.neutral,
                                                         reference.triangles, **_correspondence(o), **o.extra))


def _contact_aware(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    extra = dict(_correspondence(o), **o.extra)
    if o.contact_shapes is not None and len(o.contact_shapes):
        extra["contact_shapes"] = np.ascontiguousarray(o.contact_shapes, dtype=np.float64)
    return _with_transfer_many(_bc().ContactAwareTransfer(source.neutral, source.triangles, reference.neutral,
                                                          reference.triangles, **extra))


def _landmarks(o: TransferOptions, source: BlendshapeSet, reference: BlendshapeSet):
    if o.source_landmarks is None:
        raise ValueError("this method needs landmarks: pass --landmarks FILE (vertex indices, one set for both "
                         "meshes) or --source-landmarks and --reference-landmarks")
    src = np.asarray(o.source_landmarks, dtype=np.int64)
    ref = np.asarray(o.reference_landmarks if o.reference_landmarks is not None else src, dtype=np.int64)
    if src.shape != ref.shape:
        raise ValueError(f"{len(src)} source landmarks but {len(ref)} reference landmarks")
    if src.max() >= source.vertex_count or ref.max() >= reference.vertex_count or min(src.min(), ref.min()) < 0:
        raise ValueError("a landmark index is out of range of its mesh")
    return src, ref


def _expression_cloning(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    src, ref = _landmarks(o, source, reference)
    return _with_transfer_many(_bc().ExpressionCloning(source.neutral, source.triangles, reference.neutral,
                                                       reference.triangles, src, ref, **o.extra))


def _example_based(source: BlendshapeSet, reference: BlendshapeSet, o: TransferOptions) -> TransferFunction:
    # Pyun et al. need key shapes sculpted for the source, source_keys (k, n, 3), and the matching
    # reference keys (k, n_r, 3), both in options.extra (the command line's --source-keys RIG
    # gives the source rig's targets named like reference targets and those reference targets).
    extra = dict(o.extra)
    if "source_keys" not in extra or "reference_keys" not in extra:
        raise ValueError("example-based needs --source-keys RIG: key shapes sculpted for the source, "
                         "named like reference targets")
    source_keys, reference_keys = extra.pop("source_keys"), extra.pop("reference_keys")
    return _with_transfer_many(_bc().ExampleBasedCloning(source.neutral, source.triangles, source_keys,
                                                         reference.neutral, reference_keys, **extra))


METHODS: Sequence[Method] = (
    Method("structure-aware", "StructureAwareTransfer",
           "the paper's method: distribution transfer + gradient maintenance (relative to the reference "
           "neutral unless --absolute)", _structure_aware),
    Method("delta", "DeltaTransfer", "copy displacements s + (r - n) (through the correspondence)", _delta,
           uses_correspondence=True),
    Method("deformation", "DeformationTransfer", "Sumner & Popovic 2004 deformation transfer (through the "
           "correspondence)", _deformation, uses_correspondence=True),
    Method("contact-aware", "ContactAwareTransfer",
           "Saito 2013: deformation transfer that keeps lids and lips closing (through the correspondence; "
           "the default)", _contact_aware, uses_correspondence=True),
    Method("expression-cloning", "ExpressionCloning", "Noh & Neumann 2001 expression cloning (needs landmarks)",
           _expression_cloning),
    Method("example-based", "ExampleBasedCloning", "Pyun et al. 2003 example-based cloning (needs --source-keys)",
           _example_based),
)


#: the method ``blendcore transfer`` uses unless told otherwise: the one that measures best in
#: docs/evaluation.md (closest to the exact answer, lids and lips closed), on any topology
DEFAULT_METHOD = "contact-aware"


def available_methods() -> Dict[str, Method]:
    """``{name: Method}`` for every registry entry whose class exists in ``blendcore`` now."""
    bc = _bc()
    return {m.name: m for m in METHODS if hasattr(bc, m.class_name)}


def build_transfer(name: str, source: BlendshapeSet, reference: BlendshapeSet,
                   options: Optional[TransferOptions] = None) -> TransferFunction:
    """Build the transfer function of method ``name`` (KeyError listing the available ones;
    ValueError when the method cannot work on these meshes)."""
    methods = available_methods()
    if name not in methods:
        raise KeyError(f"unknown method {name!r} (available: {', '.join(methods)})")
    method = methods[name]
    options = options or TransferOptions()
    if method.uses_correspondence and options.correspondence is None and not same_topology(source, reference):
        raise ValueError(f"method {name} needs the reference's topology or a correspondence (source "
                         f"{source.vertex_count} vertices, reference {reference.vertex_count}); fit one with "
                         "blendcore.fit_correspondence or `blendcore correspond`")
    return method.build(source, reference, options)
