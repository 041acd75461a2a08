"""A character's parts moving with its face: which kind of part each is
(:mod:`~blendcore.parts.classification`: by where it sits against the fitted face, its name a
hint) and how each kind moves with the transferred skin (:mod:`~blendcore.parts.motion`: riding
the skin, following the reference's jaw or eyes, staying with the skull). The numerics are the
C++ core's (``parts/``: ``SurfaceBinding``, ``RigidPartMotion``); this package decides and
assembles."""

from .classification import PartPlacement, classify_parts, name_hint
from .motion import move_parts

__all__ = ["PartPlacement", "classify_parts", "move_parts", "name_hint"]
