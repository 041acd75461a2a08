"""Length units: names, ``--units`` values, and the unit of a mesh whose file does not say.

A unit is a number of metres per coordinate unit (``meters_per_unit``, as USD's and
:class:`blendcore.BlendshapeSet`'s): 0.01 for centimetres, 1e-6 for micrometres.

Where a source mesh's file carries no unit (OBJ, PLY, OFF, STL) and the user gives none, the
unit is found from the face itself: a human face is about the size of the reference's (ICT-FaceKit,
centimetres), so the similarity a correspondence fit finds, ``scale`` source units per reference
unit, says how long a source unit is (:func:`unit_from_scale`: the reference's unit divided by the
scale), snapped to the nearest named unit (:data:`NAMED_UNITS`) when within
:data:`SNAP_TOLERANCE` of it (heads differ in size; units differ by factors of 2.5 to 1000), else
kept as it is and reported as a factor. Without a fit, the size of the mesh says it, to a power
of ten (:func:`unit_from_size`: a face is about 350 mm across its bounding box).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

#: ``--units`` names: (metres per unit, the unit's name in words).
NAMED_UNITS = {
    "um": (1e-6, "micrometres"),
    "mm": (1e-3, "millimetres"),
    "cm": (1e-2, "centimetres"),
    "dm": (1e-1, "decimetres"),
    "m": (1.0, "metres"),
    "in": (0.0254, "inches"),
    "ft": (0.3048, "feet"),
}
#: Other spellings ``--units`` takes.
ALIASES = {"µm": "um", "μm": "um", "micrometres": "um", "micrometers": "um", "millimetres": "mm",
           "millimeters": "mm", "centimetres": "cm", "centimeters": "cm", "decimetres": "dm",
           "decimeters": "dm", "metres": "m", "meters": "m", "inches": "in", "inch": "in", "feet": "ft",
           "foot": "ft"}

#: How far (as a ratio, either way) a found unit may be from a named one and be called by its name.
SNAP_TOLERANCE = 1.3


def parse_units(text: str) -> float:
    """Metres per unit from a ``--units`` value: a name of :data:`NAMED_UNITS` (or an alias:
    ``µm``, ``millimetres`` …) or a positive number of metres per unit (``1e-6``, ``0.0254``).
    Raises ValueError naming the value and the accepted names."""
    key = str(text).strip()
    key = ALIASES.get(key, ALIASES.get(key.lower(), key.lower()))
    if key in NAMED_UNITS:
        return NAMED_UNITS[key][0]
    try:
        value = float(key)
    except ValueError:
        raise ValueError(f"--units: {text!r} is neither a unit ({', '.join(NAMED_UNITS)}) nor a number of metres "
                         f"per unit (1e-6 for micrometres)") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"--units: metres per unit must be a positive number, got {text!r}")
    return value


def unit_name(meters_per_unit: float, words: bool = True) -> Optional[str]:
    """The named unit equal to ``meters_per_unit`` (to 1e-9 relative), in words (``"micrometres"``)
    or as its short name (``"um"``); None for any other factor."""
    for short, (value, long) in NAMED_UNITS.items():
        if math.isclose(meters_per_unit, value, rel_tol=1e-9):
            return long if words else short
    return None


def describe_unit(meters_per_unit: float) -> str:
    """``"centimetres"`` for a named unit, else ``"units of 3.2 mm"`` (or µm, m) for a factor."""
    name = unit_name(meters_per_unit)
    if name is not None:
        return name
    for scale, suffix in ((1.0, "m"), (1e-3, "mm"), (1e-6, "µm")):
        if meters_per_unit >= scale or suffix == "µm":
            return f"units of {meters_per_unit / scale:.3g} {suffix}"
    raise AssertionError  # pragma: no cover


def snap(meters_per_unit: float) -> Tuple[float, bool]:
    """``(unit, snapped)``: the named unit nearest to ``meters_per_unit`` (by ratio) when within
    :data:`SNAP_TOLERANCE` of it, else ``meters_per_unit`` itself."""
    best = min(NAMED_UNITS.values(), key=lambda u: abs(math.log(meters_per_unit / u[0])))[0]
    if max(best / meters_per_unit, meters_per_unit / best) <= SNAP_TOLERANCE:
        return best, True
    return float(meters_per_unit), False


def _figure(value: float) -> str:
    """Four significant digits, thousands separated: 10,030; 0.0099; 1.5e+09."""
    if not math.isfinite(value) or value <= 0 or value >= 1e9 or value < 1e-4:
        return f"{value:.4g}"
    rounded = float(f"{value:.4g}")
    return f"{rounded:,.0f}" if rounded >= 1000 else f"{rounded:g}"


@dataclass(frozen=True)
class FoundUnit:
    """A source's unit and where it came from: ``meters_per_unit``; ``origin`` one of
    ``"file"``, ``"--units"``, ``"fit"``, ``"similarity"``, ``"size"``, ``"reference"``; ``evidence`` the
    figure it was read from (the fit's scale in source units per reference unit, or the
    bounding-box diagonal in source units); ``reference`` the reference's metres per unit;
    ``option`` the command-line option that overrides it."""

    meters_per_unit: float
    origin: str
    evidence: float = float("nan")
    reference: float = 0.01
    option: str = "--units"

    def sentence(self) -> str:
        """How the report says it: ``micrometres (from the fit's scale 10,030 units per cm;
        --units to override)``."""
        name = describe_unit(self.meters_per_unit)
        if self.origin == "file":
            return f"{name} (the file says)"
        if self.origin == "--units":
            return f"{name} ({self.option})"
        per = unit_name(self.reference, words=False) or f"{self.reference:g} m"
        if self.origin == "similarity":
            return (f"{name} (from its similarity to the reference, {_figure(self.evidence)} units per {per}; "
                    f"{self.option} to override)")
        if self.origin == "fit":
            return f"{name} (from the fit's scale {_figure(self.evidence)} units per {per}; {self.option} to override)"
        if self.origin == "size":
            return f"{name} (from its size, {_figure(self.evidence)} units across; {self.option} to override)"
        return f"{name} (the reference's: the source has its size and pose; {self.option} to override)"


def unit_from_scale(scale: float, reference_meters_per_unit: float, origin: str = "fit") -> FoundUnit:
    """The source's unit from a fit's similarity ``scale`` (source units per reference unit),
    taking the source face to be about the reference's size: the reference's unit / scale,
    snapped (:func:`snap`). ``origin``: ``"fit"`` (a correspondence fit's scale) or
    ``"similarity"`` (the least-squares similarity between two meshes of one topology)."""
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a positive number, got {scale!r}")
    unit, _ = snap(reference_meters_per_unit / scale)
    return FoundUnit(unit, origin, float(scale), float(reference_meters_per_unit))


def unit_from_size(V: np.ndarray) -> FoundUnit:
    """The unit of a face mesh ``V`` (n, 3) from its size, when there is no fit to read it from:
    the power of ten that brings its bounding-box diagonal nearest to a face's (350 mm), as
    :func:`blendcore.contact_shapes.guess_unit_mm` guesses a rig's (coarser than the fit's scale:
    a size says less than a fit). Raises ValueError for an empty, non-finite or one-point mesh."""
    from .contact_shapes import guess_unit_mm

    V = np.asarray(V, dtype=np.float64)
    unit = guess_unit_mm(V) * 1e-3
    return FoundUnit(unit, "size", float(np.linalg.norm(V.max(axis=0) - V.min(axis=0))))
