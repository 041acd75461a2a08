"""A character: a rig made of parts — the skin, and the meshes that move with it (eyeballs,
teeth, tongue, lashes, brows …) — each a :class:`~blendcore.rig.BlendshapeSet` on its own
topology, all in one coordinate frame and one unit, all with the same shape names.

A single mesh is a character of one part (the skin); writing such a character gives exactly
the file :func:`blendcore.write_blendshapes` gives for that mesh.

The part kinds say how a part moves when the character makes a shape (``PART_KINDS``):

===============  ===========================================================================
``skin``         the face the correspondence is fitted on; its shapes are transferred
``surface``      rides the skin (lashes, brows, eye occlusion, hair cards): bound to the
                 transferred skin surface
``jaw``          the lower teeth, lower gums, tongue: the rigid motion of the reference's
                 lower teeth, shape by shape
``skull``        the upper teeth and gums: stay with the skull (no motion)
``eye_left`` /   an eyeball: the rigid motion of the reference's eyeball on that side (the
``eye_right``    character's own left and right)
``static``       does not move (a part nothing in the reference explains, left unkeyed)
===============  ===========================================================================
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass, field
from typing import Dict, Iterator, List, Optional, Sequence, Tuple, Tuple

import numpy as np

from .rig import BlendshapeSet, RigFormatWarning

#: how a part can move (see the module's table)
PART_KINDS = ("skin", "surface", "jaw", "skull", "eye_left", "eye_right", "static")


def check_kind(kind: str, what: str = "kind") -> str:
    """``kind`` if it is one of :data:`PART_KINDS`, else ValueError naming ``what``."""
    if kind not in PART_KINDS:
        raise ValueError(f"{what}: unknown part kind {kind!r} (known: {', '.join(PART_KINDS)})")
    return kind


@dataclass
class Part:
    """One mesh of a character.

    Attributes:
        name: unique within the character (a glTF mesh's or node's name, a USD prim's name,
            an OBJ group's name, a Blender object's name).
        mesh: the part's neutral, polygons, UVs, materials and targets.
        kind: one of :data:`PART_KINDS`, or None when not classified yet.
    """

    name: str
    mesh: BlendshapeSet
    kind: Optional[str] = None

    def __post_init__(self) -> None:
        self.name = str(self.name)
        if not self.name:
            raise ValueError("a part needs a name")
        if self.kind is not None:
            check_kind(self.kind, f"part {self.name!r}")

    @property
    def vertex_count(self) -> int:
        """The part's vertex count."""
        return self.mesh.vertex_count


@dataclass
class Character:
    """A character: its parts, in one frame and one unit.

    Attributes:
        parts: at least one, unique names; the shape names of every part are the same when
            the character is a rig (:attr:`names`), or every part has none (a character
            before its transfer).
        meters_per_unit: the unit, or None when the file does not say.
        linings: the names of the parts that continue the skin's surface (a reference's mouth
            and eye sockets, its head and neck): where a character's solid parts sit (teeth in
            the mouth, eyes in their sockets), never what one of its parts is
            (:mod:`blendcore.parts.classification`).
    """

    parts: List[Part] = field(default_factory=list)
    meters_per_unit: Optional[float] = None
    linings: Tuple[str, ...] = ()

    def __post_init__(self) -> None:
        self.parts = list(self.parts)
        if not self.parts:
            raise ValueError("a character needs at least one part")
        names = [p.name for p in self.parts]
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"part names must be unique, repeated: {', '.join(dup)}")
        skins = [p.name for p in self.parts if p.kind == "skin"]
        if len(skins) > 1:
            raise ValueError(f"a character has one skin part, got {', '.join(skins)}")
        if self.meters_per_unit is not None:
            mpu = float(self.meters_per_unit)
            if not (np.isfinite(mpu) and mpu > 0):
                raise ValueError(f"meters_per_unit must be a positive number, got {self.meters_per_unit!r}")
            self.meters_per_unit = mpu
        self.linings = tuple(str(n) for n in self.linings)
        unknown = [n for n in self.linings if n not in names]
        if unknown:
            raise ValueError(f"linings: no part called {', '.join(unknown)}")

    # -- construction -----------------------------------------------------------------
    @classmethod
    def of_mesh(cls, mesh: BlendshapeSet, name: str = "skin") -> "Character":
        """A character of one part, the skin."""
        return cls([Part(name, mesh, "skin")], mesh.meters_per_unit)

    # -- access -----------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self.parts)

    def __iter__(self) -> Iterator[Part]:
        return iter(self.parts)

    @property
    def part_names(self) -> List[str]:
        """The parts' names, in order."""
        return [p.name for p in self.parts]

    def part(self, name: str) -> Part:
        """The part called ``name`` (KeyError listing the parts)."""
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"no part called {name!r} (the character has {', '.join(self.part_names)})")

    @property
    def skin_index(self) -> int:
        """The index of the skin part: the one of kind ``skin``, else the part with the most
        surface area (the body or the head, not an eyeball)."""
        for i, p in enumerate(self.parts):
            if p.kind == "skin":
                return i
        return int(np.argmax([_area(p.mesh) for p in self.parts]))

    @property
    def skin(self) -> Part:
        """The skin part (see :attr:`skin_index`)."""
        return self.parts[self.skin_index]

    @property
    def names(self) -> List[str]:
        """The shape names (the skin's)."""
        return list(self.skin.mesh.names)

    @property
    def vertex_count(self) -> int:
        """The vertex count of all parts together."""
        return sum(p.vertex_count for p in self.parts)

    def kinds(self) -> Dict[str, Optional[str]]:
        """``{part name: kind}``."""
        return {p.name: p.kind for p in self.parts}

    # -- derived characters -------------------------------------------------------------
    def with_parts(self, parts: Sequence[Part]) -> "Character":
        """This character (its unit) with other parts."""
        return dataclasses.replace(self, parts=list(parts))

    def with_kinds(self, kinds: Dict[str, str]) -> "Character":
        """This character with some parts' kinds set (KeyError for an unknown part name)."""
        for name in kinds:
            self.part(name)
        return self.with_parts([dataclasses.replace(p, kind=kinds.get(p.name, p.kind)) for p in self.parts])

    def in_units(self, meters_per_unit: float) -> "Character":
        """Every part in another unit (the character's taken as each part's when it says none)."""
        parts = []
        for p in self.parts:
            mesh = p.mesh if p.mesh.meters_per_unit is not None or self.meters_per_unit is None else \
                p.mesh._replace(meters_per_unit=self.meters_per_unit)
            parts.append(dataclasses.replace(p, mesh=mesh.in_units(meters_per_unit)))
        return Character(parts, float(meters_per_unit), self.linings)

    def without_targets(self) -> "Character":
        """Every part with its neutral only (a character before its transfer)."""
        return self.with_parts([dataclasses.replace(p, mesh=p.mesh.with_targets([], np.zeros((0, p.vertex_count, 3))))
                                for p in self.parts])

    def select(self, names: Sequence[str]) -> "Character":
        """Every part with only the named shapes (KeyError naming a missing one)."""
        return self.with_parts([dataclasses.replace(p, mesh=p.mesh.select(names)) for p in self.parts])

    def __repr__(self) -> str:
        parts = ", ".join(f"{p.name}[{p.kind or '?'}]:{p.vertex_count}" for p in self.parts)
        return f"Character({parts}; {len(self.names)} shapes)"


def unique_names(names: Sequence[str]) -> List[str]:
    """``names`` with each repeat of a name made unique by a suffix ``_1``, ``_2`` … (never
    one of the other names): what readers do with parts that share a name in one file."""
    given = set(names)
    used: set = set()
    out = []
    for name in names:
        candidate, i = name, 1
        while candidate in used or (candidate != name and candidate in given):
            candidate, i = f"{name}_{i}", i + 1
        used.add(candidate)
        out.append(candidate)
    return out


def same_shapes(parts: Sequence[Tuple[str, BlendshapeSet]], where: str) -> List[Tuple[str, BlendshapeSet]]:
    """The parts (name, mesh) with the same shape names, in order of first appearance over the
    parts: a part without a shape gets its neutral for it (it does not move), with a
    RigFormatWarning naming ``where`` and the part when the part has other shapes (a part with
    none is common: the eyes and teeth of a head whose morph targets are on the skin only)."""
    names: List[str] = []
    for _, mesh in parts:
        names += [n for n in mesh.names if n not in names]
    out = []
    for part_name, mesh in parts:
        if mesh.names == names:
            out.append((part_name, mesh))
            continue
        missing = [n for n in names if n not in mesh.names]
        if missing and mesh.names:
            warnings.warn(f"{where}: part {part_name!r} has no shape {', '.join(missing[:5])}"
                          f"{' …' if len(missing) > 5 else ''}; it keeps its neutral for them", RigFormatWarning,
                          stacklevel=3)
        targets = np.stack([mesh[n] if n in mesh.names else mesh.neutral for n in names]) if names else \
            np.zeros((0, mesh.vertex_count, 3))
        out.append((part_name, mesh.with_targets(names, targets, mesh.inbetweens)))
    return out


def _area(mesh: BlendshapeSet) -> float:
    V, F = mesh.neutral, mesh.triangles
    return float(0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum())
