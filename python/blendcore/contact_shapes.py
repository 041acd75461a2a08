"""Which blendshapes of a rig close the eyelids or the lips: the contact shapes of Saito's
contact-aware transfer, found from the rig itself.

A target is a contact shape when it brings at least ``min_pairs`` vertex pairs of one
connected surface (the skin, not an eyelash against an eyeball) within ``close`` of each other
although the neutral holds them at least ``apart`` apart: the lids of a blink, the lips of
``mouthClose``. The distances are physical -- by default 0.8 mm and 6 mm -- so the rig's length
unit matters: it is read from ``unit_mm`` or, by default, guessed from the size of the neutral
(:func:`guess_unit_mm`: a face or head is 15-60 cm across, so a neutral whose bounding-box
diagonal is ~38 units is in centimetres, ~380 in millimetres, ~0.38 in metres).

Calibration (ICT-FaceKit face region, 9,409 vertices, 53 ARKit-style targets): the defaults pick
eyeBlink_L/R (10 and 12 pairs), mouthClose (26), mouthRollLower (14), mouthRollUpper (8) and
mouthShrugLower (34); jawLeft/Right (3) are left out. The same six on the narrow face area and on
the whole 26,719-vertex head (whose eyelashes and eyeballs are other components), in cm, mm or m.
On identity_A of benchmarks/paper_tables.py, contact-aware transfer with these six gives the
same truth error (0.0567 relative) and lid/lip gaps (0.74 / 0.72 / 0.64 mm) as with the three
hand-picked eyeBlink_L/R + mouthClose (0.0568); taking every target with any touching pair at
2 mm (11 targets, jaw and pucker shapes too) makes it worse (0.0715): each contact row ties its
pair's offset to the reference's in every shape, which is only right for real closures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence

import numpy as np

#: typical bounding-box diagonal of a face or head rig, in millimetres (the ICT face region is
#: 379 mm, its narrow face area 271 mm, the whole ICT head 475 mm)
TYPICAL_FACE_DIAGONAL_MM = 350.0
CONTACT_CLOSE_MM = 0.8
CONTACT_APART_MM = 6.0
CONTACT_MIN_PAIRS = 5


def guess_unit_mm(neutral: np.ndarray) -> float:
    """Millimetres per unit of ``neutral`` (n, 3), guessed from its size: the power of ten that
    brings its bounding-box diagonal nearest to a face's (350 mm). 10 for centimetres, 1 for
    millimetres, 1000 for metres. Raises ValueError for an empty or flat-to-a-point mesh."""
    V = np.asarray(neutral, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0 or not np.isfinite(V).all():
        raise ValueError(f"neutral must be a finite (n, 3) array with n >= 1, got shape {V.shape}")
    diagonal = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    if not diagonal > 0:
        raise ValueError("neutral: all vertices coincide, its size (and length unit) is undefined")
    return 10.0 ** round(math.log10(TYPICAL_FACE_DIAGONAL_MM / diagonal))


@dataclass
class ContactShapeReport:
    """What :func:`find_contact_shapes` found: the chosen names, and for every target with any
    touching pair its pair count; the thresholds in the rig's units and the unit used."""

    names: List[str]
    pair_counts: Dict[str, int]
    close: float
    apart: float
    unit_mm: float
    unit_guessed: bool


def contact_pair_count(neutral: np.ndarray, target: np.ndarray, F: np.ndarray, close: float, apart: float) -> int:
    """How many vertex pairs of one connected component of (neutral, F) ``target`` brings within
    ``close`` that ``neutral`` holds at least ``apart`` apart (both (n, 3), same vertex order);
    the core's :func:`blendcore.contact_pair_counts` for one target."""
    from . import _core

    return int(_core.contact_pair_counts(neutral, F, np.asarray(target)[None], close, apart)[0])


def find_contact_shapes(neutral: np.ndarray, F: np.ndarray, targets: np.ndarray, names: Sequence[str],
                        unit_mm: Optional[float] = None, close_mm: float = CONTACT_CLOSE_MM,
                        apart_mm: float = CONTACT_APART_MM, min_pairs: int = CONTACT_MIN_PAIRS
                        ) -> ContactShapeReport:
    """The targets that close lids or lips (see the module docstring).

    neutral (n, 3), F (m, 3) its triangles, targets (k, n, 3) full positions, names k strings.
    unit_mm: millimetres per unit of the rig (None: :func:`guess_unit_mm`). Raises ValueError
    for mismatched shapes, a non-positive unit or thresholds, or ``close_mm >= apart_mm``.
    """
    V = np.asarray(neutral, dtype=np.float64)
    T = np.asarray(targets, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) == 0:
        raise ValueError(f"neutral must have shape (n, 3) with n >= 1, got {V.shape}")
    if T.ndim != 3 or T.shape[1:] != V.shape:
        raise ValueError(f"targets must have shape (k, {len(V)}, 3), got {T.shape}")
    if len(names) != len(T):
        raise ValueError(f"names: {len(names)} names for {len(T)} targets")
    if F.ndim != 2 or F.shape[1] != 3 or (len(F) and (F.min() < 0 or F.max() >= len(V))):
        raise ValueError(f"F must be (m, 3) vertex indices below {len(V)}")
    if not (close_mm > 0 and apart_mm > close_mm and math.isfinite(apart_mm)):
        raise ValueError(f"close_mm and apart_mm must satisfy 0 < close_mm < apart_mm, got {close_mm}, {apart_mm}")
    if min_pairs < 1:
        raise ValueError(f"min_pairs must be at least 1, got {min_pairs}")
    guessed = unit_mm is None
    unit = guess_unit_mm(V) if guessed else float(unit_mm)
    if not (unit > 0 and math.isfinite(unit)):
        raise ValueError(f"unit_mm must be a positive number of millimetres per unit, got {unit_mm}")
    close, apart = close_mm / unit, apart_mm / unit
    from . import _core

    # The pair search is the core's (geometry/contact_shapes): exact, over every target in parallel.
    pair_counts = _core.contact_pair_counts(V, F, T, close, apart)
    counts: Dict[str, int] = {str(name): int(c) for name, c in zip(names, pair_counts) if c}
    chosen = [str(n) for n in names if counts.get(str(n), 0) >= min_pairs]
    return ContactShapeReport(chosen, counts, close, apart, unit, guessed)
