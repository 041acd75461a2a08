"""Blendshape animation in USD: a ``UsdSkel.Animation`` with ``blendShapes`` and
``blendShapeWeights`` time samples, bound to the rig, and reading it back.

UsdSkel applies blend-shape weights only through a skeleton: the mesh names its Skeleton
(``skel:skeleton``), the Skeleton names its animation (``skel:animationSource``). So a rig
written with an animation (``write_usd(..., animation=)``) gets, beside the layout of
:mod:`blendcore.formats.usd`::

    /Rig/Skeleton        Skeleton with no joints (a face rig has none), SkelBindingAPI with
                         skel:animationSource = </Rig/Animation>
    /Rig/Animation       SkelAnimation: blendShapes (the rig's target names, in the mesh's
                         order) and blendShapeWeights, one time sample per frame
    /Rig/Mesh            SkelBindingAPI with skel:skeleton = </Rig/Skeleton> (and its blend
                         shapes as before)

Time codes are frame numbers: ``timeCodesPerSecond`` and ``framesPerSecond`` are the
animation's fps, ``startTimeCode``/``endTimeCode`` its first and last frame. A rig without
animation keeps having no Skeleton. Blender imports the Skeleton as an (empty) armature and
the weights as shape-key F-curves (see docs/animation.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Optional, Sequence, Union

import numpy as np

from ..animation.shape_animation import ShapeAnimation
from ..rig import RigFileError

PathLike = Union[str, Path]
SKELETON_PATH = "/Rig/Skeleton"
ANIMATION_PATH = "/Rig/Animation"


def author_animation(stage: Any, mesh_prim: Any, target_names: Sequence[str], animation: ShapeAnimation) -> None:
    """Author the Skeleton, the SkelAnimation and the bindings of ``animation`` on ``stage``,
    whose ``mesh_prim`` (or every prim of a sequence of them, a character's parts) carries the
    blend shapes ``target_names`` (see the module docstring)."""
    if not isinstance(animation, ShapeAnimation):
        raise ValueError(f"animation must be a ShapeAnimation, got {type(animation).__name__}")
    author_weights(stage, mesh_prim, target_names, animation)


def author_weights(stage: Any, mesh_prims: Any, target_names: Sequence[str],
                   animation: Optional[ShapeAnimation] = None) -> None:
    """The Skeleton and SkelAnimation of :func:`author_animation`, bound to ``mesh_prims`` (a
    prim or a sequence of prims): with ``animation``, its weights as time samples; without,
    ``blendShapeWeights`` all 0 as the default value (no time samples), so a tool has one set of
    weights to drive every mesh bound to the Skeleton."""
    from pxr import Sdf, UsdSkel, Vt

    if not target_names:
        raise ValueError("animation: the rig has no blendshapes to animate")
    prims = list(mesh_prims) if isinstance(mesh_prims, (list, tuple)) else [mesh_prims]
    skeleton = UsdSkel.Skeleton.Define(stage, SKELETON_PATH)
    skeleton.CreateJointsAttr(Vt.TokenArray([]))
    skel_anim = UsdSkel.Animation.Define(stage, ANIMATION_PATH)
    skel_anim.CreateBlendShapesAttr(Vt.TokenArray(list(target_names)))
    attr = skel_anim.CreateBlendShapeWeightsAttr()
    if animation is None:
        attr.Set(Vt.FloatArray.FromNumpy(np.zeros(len(target_names), np.float32)))
    else:
        weights = animation.weights_for(target_names).astype(np.float32)
        stage.SetTimeCodesPerSecond(animation.fps)
        stage.SetFramesPerSecond(animation.fps)
        stage.SetStartTimeCode(float(animation.start_frame))
        stage.SetEndTimeCode(float(animation.end_frame))
        for frame, row in zip(animation.frames.tolist(), weights):
            attr.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(row)), float(frame))
    UsdSkel.BindingAPI.Apply(skeleton.GetPrim()).CreateAnimationSourceRel().SetTargets([Sdf.Path(ANIMATION_PATH)])
    for prim in prims:
        UsdSkel.BindingAPI(prim).CreateSkeletonRel().SetTargets([Sdf.Path(SKELETON_PATH)])


def read_usd_animation(path: PathLike) -> ShapeAnimation:
    """The blend-shape animation of a USD file as a ShapeAnimation: the first SkelAnimation
    with ``blendShapeWeights`` time samples (its ``blendShapes`` names), at the stage's
    ``timeCodesPerSecond``; time samples must fall on consecutive whole frames (as blendcore
    and Blender write them). RigFileError naming the file and the problem otherwise."""
    from .usd import _pxr, open_stage

    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = Path(path)
    stage = open_stage(path)
    for prim in stage.Traverse():
        if not prim.IsA(UsdSkel.Animation):
            continue
        skel_anim = UsdSkel.Animation(prim)
        attr = skel_anim.GetBlendShapeWeightsAttr()
        samples = list(attr.GetTimeSamples())
        names = [str(n) for n in (skel_anim.GetBlendShapesAttr().Get() or [])]
        if not samples or not names:
            continue
        codes = np.array(samples, dtype=np.float64)
        start = int(round(codes[0]))
        if not np.allclose(codes, start + np.arange(codes.size), atol=1e-6):
            raise RigFileError(path, f"{prim.GetPath()}: blendShapeWeights are not sampled on consecutive whole "
                                     "frames; blendcore reads uniformly sampled animation")
        weights = np.empty((codes.size, len(names)))
        for i, code in enumerate(samples):
            row = np.array(attr.Get(code), dtype=np.float64)
            if row.size != len(names):
                raise RigFileError(path, f"{prim.GetPath()}: {row.size} weights at time {code:g} for "
                                         f"{len(names)} blendShapes")
            weights[i] = row
        try:
            return ShapeAnimation(weights, tuple(names), float(stage.GetTimeCodesPerSecond()), start)
        except ValueError as err:
            raise RigFileError(path, f"{prim.GetPath()}: {err}") from None
    raise RigFileError(path, "the file has no SkelAnimation with blendShapeWeights time samples")
