"""USD rigs (``.usda`` text, ``.usdc`` binary, ``.usd`` either) with UsdSkel blend shapes, through
``usd-core`` — the optional extra ``pip install 'blendcore[usd]'``.

Layout written (y up, as ICT-FaceKit and OBJ files are)::

    /Rig                 SkelRoot (default prim)
    /Rig/Skel            Skeleton (no joints: it only carries the blend-shape animation)
    /Rig/Skel/Anim       SkelAnimation: blendShapes = the target names, blendShapeWeights = 0
    /Rig/Mesh            Mesh: points (float32), faceVertexCounts/Indices (the original
                         polygons), SkelBindingAPI with skel:skeleton, skel:blendShapes (names)
                         and skel:blendShapeTargets (the BlendShape prims, in order)
    /Rig/Mesh/<name>     BlendShape: offsets (float32 deltas) and, when it moves fewer than
                         3/4 of the vertices, pointIndices (only the moved vertices)

Reading takes the first Mesh with ``skel:blendShapes`` (else the first Mesh), its points at
the default time (else the first time sample), and each BlendShape's offsets (at pointIndices
when authored). Inbetween shapes and transforms are not applied.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, Union

import numpy as np

from .._atomic import atomic_path
from ..rig import BlendshapeSet, RigFileError

PathLike = Union[str, Path]
USD_EXTRA_HINT = "USD support needs the optional extra: pip install 'blendcore[usd]' (it installs usd-core)"


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


def _pxr():
    try:
        from pxr import Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt
    except ImportError as err:
        raise MissingExtraError(USD_EXTRA_HINT) from err
    return Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt


def usd_available() -> bool:
    """True when usd-core (the ``pxr`` package) can be imported."""
    try:
        _pxr()
    except MissingExtraError:
        return False
    return True


def _prim_names(Tf, names: List[str]) -> List[str]:
    used, out = set(), []
    for name in names:
        base = Tf.MakeValidIdentifier(name) or "shape"
        candidate, i = base, 1
        while candidate in used or candidate in ("Mesh",):
            candidate, i = f"{base}_{i}", i + 1
        used.add(candidate)
        out.append(candidate)
    return out


def write_usd(path: PathLike, rig: BlendshapeSet) -> None:
    """Write ``rig`` as a UsdSkel rig to ``path`` (``.usda``, ``.usdc`` or ``.usd``), atomically.
    Raises MissingExtraError (an ImportError) naming ``blendcore[usd]`` without usd-core."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = Path(path)
    if path.suffix.lower() not in (".usd", ".usda", ".usdc"):
        raise RigFileError(path, f"not a USD file name (extension {path.suffix or 'none'})")
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    root = UsdSkel.Root.Define(stage, "/Rig")
    stage.SetDefaultPrim(root.GetPrim())
    neutral32 = np.ascontiguousarray(rig.neutral, dtype=np.float32)
    mesh = UsdGeom.Mesh.Define(stage, "/Rig/Mesh")
    points = Vt.Vec3fArray.FromNumpy(neutral32)
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(rig.face_counts, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(rig.face_indices, np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(points))

    skel = UsdSkel.Skeleton.Define(stage, "/Rig/Skel")
    anim = UsdSkel.Animation.Define(stage, "/Rig/Skel/Anim")
    names = Vt.TokenArray(list(rig.names))
    anim.CreateBlendShapesAttr(names)
    anim.CreateBlendShapeWeightsAttr(Vt.FloatArray(len(rig.names), 0.0))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])

    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
    binding.CreateBlendShapesAttr(names)
    shape_paths = []
    deltas32 = (rig.targets.astype(np.float32).astype(np.float64) - neutral32.astype(np.float64)).astype(np.float32)
    for prim_name, delta in zip(_prim_names(Tf, rig.names), deltas32):
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(prim_name))
        moved = np.flatnonzero(np.any(delta != 0, axis=1)).astype(np.int32)
        if moved.size < 0.75 * len(delta):
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(delta[moved])))
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved))
        else:
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(delta)))
        shape_paths.append(shape.GetPath())
    binding.CreateBlendShapeTargetsRel().SetTargets(shape_paths)
    with atomic_path(path) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise RigFileError(path, "USD could not write the file")


def _points(path: Path, Usd, attr) -> np.ndarray:
    value = attr.Get(Usd.TimeCode.Default())
    if value is None:
        samples = attr.GetTimeSamples()
        value = attr.Get(samples[0]) if samples else None
    if value is None:
        raise RigFileError(path, f"{attr.GetPath()} has no value")
    return np.array(value, dtype=np.float64).reshape(-1, 3)


def read_usd(path: PathLike) -> BlendshapeSet:
    """Read a rig from a USD file (see the module docstring for what is read).
    Raises MissingExtraError naming ``blendcore[usd]`` without usd-core, RigFileError naming the
    file and the problem for unreadable or inconsistent data."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:
        raise RigFileError(path, f"not a readable USD file ({str(err).strip().splitlines()[-1]})") from None
    if stage is None:
        raise RigFileError(path, "not a readable USD file")
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise RigFileError(path, "the USD file has no Mesh prim")
    with_shapes = [p for p in meshes if UsdSkel.BindingAPI(p).GetBlendShapesAttr().HasAuthoredValue()]
    prim = (with_shapes or meshes)[0]
    mesh = UsdGeom.Mesh(prim)
    neutral = _points(path, Usd, mesh.GetPointsAttr())
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int32)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int32)
    binding = UsdSkel.BindingAPI(prim)
    names = [str(t) for t in (binding.GetBlendShapesAttr().Get() or [])]
    shape_paths = binding.GetBlendShapeTargetsRel().GetTargets() if names else []
    if len(shape_paths) != len(names):
        raise RigFileError(path, f"{prim.GetPath()} has {len(names)} skel:blendShapes but "
                                 f"{len(shape_paths)} skel:blendShapeTargets")
    targets = np.repeat(neutral[None], len(names), axis=0)
    for i, shape_path in enumerate(shape_paths):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(shape_path))
        if not shape:
            raise RigFileError(path, f"blend shape target {shape_path} is not a BlendShape prim")
        offsets = np.array(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        point_indices = shape.GetPointIndicesAttr().Get() if shape.GetPointIndicesAttr().HasAuthoredValue() else None
        if point_indices is None:
            if len(offsets) != len(neutral):
                raise RigFileError(path, f"{shape_path} has {len(offsets)} offsets for {len(neutral)} points")
            targets[i] += offsets
        else:
            rows = np.array(point_indices, dtype=np.int64)
            if len(rows) != len(offsets) or (rows.size and (rows.min() < 0 or rows.max() >= len(neutral))):
                raise RigFileError(path, f"{shape_path} has bad pointIndices")
            targets[i, rows] += offsets
    try:
        return BlendshapeSet(neutral, counts, indices, names, targets)
    except ValueError as err:
        raise RigFileError(path, str(err)) from None
