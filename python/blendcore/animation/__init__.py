"""Animating a rig: motion (facial marker capture, ARKit-style weight curves) turned into
blendshape weights over time, and those weights written as animation (glTF, USD).

- ``retargeting`` — :class:`MarkerRetargeter` (over the C++ ``animation/`` subsystem): marker
  positions per frame to rig weights, by bounded least squares or Deng et al. 2006's PCA + RBF
  cross-mapping, with the head's rigid motion removed first; :func:`propose_marker_layout`.
- ``weight_curves`` — Live Link Face and plain weight CSVs, matched to a rig's shapes by name.
- ``marker_takes`` — marker capture files (CSV, C3D) as ``(T, m, 3)`` positions.
- ``shape_animation`` — :class:`ShapeAnimation`, weights over time, what the rig writers take.
"""

# Motion files in, animation out (weight curves, marker takes, the ShapeAnimation the writers take).
from .shape_animation import ShapeAnimation
from .weight_curves import ARKIT_NAMES, ARKIT_TO_ICT, NameMatchReport, WeightCurves, WeightMatch, read_weight_curves
from .marker_takes import MarkerGap, MarkerTake, read_markers
from ._csv_table import MotionFileError

# Marker solving (over the C++ animation/ subsystem).
from .retargeting import MarkerRetargeter, MarkerSolution, propose_marker_layout
