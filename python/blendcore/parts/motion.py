"""How each kind of part moves with the transferred skin, shape by shape:

* ``surface`` (lashes, brows, eye occlusion, hair cards): bound to the skin by
  ``SurfaceBinding`` (the part mesh by its roots) and carried by the transferred skin's shapes; in
  the contact shapes (where lids or lips meet) a point that went behind the skin although it was
  in front of it at rest is put back on it, 0.1 mm in front (``keep_in_front``; not the roots,
  which go where their lid goes);
* ``jaw`` (lower teeth, lower gums, tongue): the reference's lower teeth's rigid motion in every
  shape (``RigidPartMotion``), carried into the character's frame by the fit's similarity,
  shifted to where the character's part sits against the reference's;
* ``eye_left`` / ``eye_right``: the same with the reference's eyeball on that side;
* ``skull``: no motion (keyed, every shape its neutral);
* ``static``: no motion, left unkeyed; a part not placed (kind None) is left unkeyed too, with a
  warning naming it.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Mapping, Optional

import numpy as np

from ..character import Character, Part
from ..rig import BlendshapeSet
from .classification import PartPlacement, classify_parts

#: the reference part that drives each rigid kind, by preference (else the largest of that kind)
DRIVERS = {"jaw": ("lower_teeth",), "eye_left": ("eyeball_left",), "eye_right": ("eyeball_right",)}


def _driver(reference: Character, kind: str) -> Optional[Part]:
    for name in DRIVERS.get(kind, ()):
        for p in reference.parts:
            if p.name == name and p.kind == kind:
                return p
    candidates = [p for p in reference.parts if p.kind == kind]
    return max(candidates, key=lambda p: p.vertex_count) if candidates else None


def _unkeyed(part: Part, kind: Optional[str]) -> Part:
    return dataclasses.replace(part, mesh=part.mesh.with_targets([], np.zeros((0, part.vertex_count, 3))), kind=kind)


def _keyed(part: Part, kind: str, names, positions: np.ndarray) -> Part:
    return dataclasses.replace(part, mesh=part.mesh.with_targets(list(names), positions), kind=kind)


def move_parts(reference: Optional[Character], character: Character, skin_index: int, skin_rig: BlendshapeSet,
               reference_rig: BlendshapeSet, correspondence, overrides: Mapping[str, str], report) -> List[Part]:
    """The character's parts with the shapes of ``skin_rig`` (the transferred skin, its names):
    the skin itself, and every other part moved by its kind (module docstring). ``report`` (a
    :class:`blendcore.rig_transfer.TransferReport`) gets the kinds, how each was found and the
    warnings. ``reference_rig`` is the reference skin the transfer used."""
    import blendcore as bc

    placements = classify_parts(reference, character, correspondence, overrides, skin_index=skin_index,
                                reference_skin=reference_rig)
    names = list(skin_rig.names)
    k = len(names)
    out: List[Part] = []
    kinds: Dict[str, Optional[str]] = {}
    sources: Dict[str, str] = {}
    for part, placement in zip(character.parts, placements):
        kind = placement.kind
        sources[part.name] = placement.how
        if kind == "skin":
            out.append(dataclasses.replace(part, mesh=skin_rig, kind="skin"))
        elif kind == "surface":
            binding = bc.SurfaceBinding(part.mesh.neutral, part.mesh.triangles, skin_rig.neutral, skin_rig.triangles)
            positions = binding.apply_many(skin_rig.targets) if k else np.zeros((0, part.vertex_count, 3))
            # where the lids (or lips) meet, what rides one must not pass behind the other
            margin = 1e-4 / (report.source_unit.meters_per_unit if report.source_unit else 0.01)  # 0.1 mm
            free = ~np.asarray(binding.roots, bool)  # the roots go where their lid goes
            for j, name in enumerate(names):
                if name in report.contact_shapes and free.any():
                    positions[j][free], _ = bc.keep_in_front(part.mesh.neutral[free], positions[j][free],
                                                             skin_rig.neutral, skin_rig.targets[j],
                                                             skin_rig.triangles, margin)
            out.append(_keyed(part, kind, names, positions))
        elif kind in ("jaw", "eye_left", "eye_right"):
            moved = _rigid(reference, kind, part, placement, correspondence, reference_rig, names)
            if isinstance(moved, str):
                report.warnings.append(f"part {part.name!r} ({kind}): {moved}; left unkeyed")
                out.append(_unkeyed(part, None))
                kind = None
            else:
                out.append(_keyed(part, kind, names, moved))
        elif kind == "skull":
            out.append(_keyed(part, kind, names, np.repeat(part.mesh.neutral[None], k, axis=0)))
        elif kind == "static":
            out.append(_unkeyed(part, "static"))
        else:
            report.warnings.append(f"part {part.name!r}: not placed: {placement.reason}; left unkeyed")
            out.append(_unkeyed(part, None))
        kinds[part.name] = kind
    report.parts = kinds
    report.part_sources = sources
    report.part_nearest = {p.name: p.nearest for p in placements if p.nearest is not None}
    return out


def _rigid(reference: Optional[Character], kind: str, part: Part, placement: PartPlacement, correspondence,
           reference_rig: BlendshapeSet, names) -> "np.ndarray | str":
    """The part moved by the reference driver's rigid motion in every shape, or why it cannot be."""
    import blendcore as bc

    if reference is None:
        return "the reference rig has no parts to follow (use a reference with its parts, e.g. the shipped 'ict')"
    driver = _driver(reference, kind)
    if driver is None:
        return f"the reference rig has no {kind} part to follow"
    missing = [n for n in names if n not in driver.mesh.names]
    if missing:
        return f"the reference's {driver.name} has no shape {missing[0]!r}"
    motion = bc.RigidPartMotion(driver.mesh.neutral, driver.mesh.select(names).targets)
    if correspondence is None:
        scale, rotation, translation = 1.0, np.eye(3), np.zeros(3)
    else:
        scale = float(correspondence.scale)
        rotation = np.asarray(correspondence.rotation)
        translation = np.asarray(correspondence.translation)
    rows = placement.samples if placement.points is not None else np.arange(part.vertex_count)
    points = placement.points
    if points is None:
        from .classification import reference_frame_points

        points = reference_frame_points(part.mesh.neutral, correspondence, reference_rig.neutral,
                                        reference_rig.triangles)
    # where the part sits against the similarity's image of the reference: the placement's shift
    shift = (part.mesh.neutral[rows] - (scale * points @ rotation.T + translation)).mean(axis=0)
    return motion.apply_many(part.mesh.neutral, scale, rotation, translation + shift)
