"""USD rigs (``.usda`` text, ``.usdc`` binary, ``.usd`` either) with UsdSkel blend shapes, through
``usd-core`` — the optional extra ``pip install 'blendcore[usd]'``.

Layout written (y up; ``metersPerUnit`` the rig's unit, centimetres when unknown)::

    /Rig                 SkelRoot (default prim)
    /Rig/Mesh            Mesh: points (float32), faceVertexCounts/Indices (the original
                         polygons), normals (the rig's, faceVarying, else smooth per vertex),
                         primvars:st (faceVarying, indexed: UV seams need no split vertices),
                         SkelBindingAPI with skel:blendShapes (names) and
                         skel:blendShapeTargets (the BlendShape prims, in order)
    /Rig/Mesh/<name>     BlendShape: offsets (float32 deltas) and, when it moves fewer than
                         3/4 of the vertices, pointIndices (only the moved vertices); inbetween
                         shapes as ``inbetweens:<name>`` with their weight
    /Rig/Mesh/<mat>      GeomSubset per material (familyName materialBind) bound to
    /Rig/<mat>           Material with a UsdPreviewSurface (diffuseColor, or a UsdUVTexture
                         of the material's texture file reading st)

There is no Skeleton: UsdSkel applies blend shapes without one, and Blender builds an armature
for every Skeleton (an empty one here, since a face rig has no joints). Blender imports the
mesh with one shape key per target, under an empty for the SkelRoot.

Reading takes the first Mesh with ``skel:blendShapes`` (else the first Mesh), its points at
the default time (else the first time sample) in world space (the prim's local-to-world
transform is applied, and a z-up stage is turned to y up, blendcore's axes), each BlendShape's offsets (at
pointIndices when authored) and inbetweens, the UVs (``primvars:st`` or another texCoord2f
primvar; vertex or faceVarying, indexed or not), normals, materialBind subsets and the stage's
``metersPerUnit`` (USD's fallback, centimetres, when not authored).
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Dict, List, Optional, TYPE_CHECKING, Union

import numpy as np

from .._atomic import atomic_path
from ..rig import BlendshapeSet, Inbetween, Material, RigFileError, RigFormatWarning

if TYPE_CHECKING:
    from ..animation.shape_animation import ShapeAnimation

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


def _prim_names(Tf, names: List[str], taken: Optional[set] = None) -> List[str]:
    used, out = set(taken or ()), []
    for name in names:
        base = Tf.MakeValidIdentifier(name) or "shape"
        candidate, i = base, 1
        while candidate in used or candidate in ("Mesh",):
            candidate, i = f"{base}_{i}", i + 1
        used.add(candidate)
        out.append(candidate)
    return out


def _unit_normals(rig: BlendshapeSet) -> np.ndarray:
    from .gltf import vertex_normals
    return vertex_normals(rig.neutral, rig.triangles)


def _author_materials(stage, path: Path, rig: BlendshapeSet, mesh, Tf, Sdf, UsdGeom, Vt, taken: set,
                      shared: Optional[Dict[str, object]] = None) -> List[str]:
    """GeomSubsets of ``mesh`` and Material prims under /Rig for the rig's materials, named
    apart from ``taken``; returns the Material prim names made. ``shared`` (material name →
    Material prim path, extended here) binds a material of a name already written (by another
    mesh of the stage) to that prim instead of making another."""
    from pxr import UsdShade

    if rig.face_materials is None or not rig.materials:
        return []
    used = sorted(int(m) for m in np.unique(rig.face_materials) if m >= 0)
    prim_names = _prim_names(Tf, [rig.materials[i].name for i in used], taken | {"Rig"})
    family_type = UsdGeom.Tokens.partition if (rig.face_materials >= 0).all() else UsdGeom.Tokens.nonOverlapping
    made = []
    for material_index, prim_name in zip(used, prim_names):
        material = rig.materials[material_index]
        faces = np.flatnonzero(rig.face_materials == material_index).astype(np.int32)
        subset = UsdGeom.Subset.Define(stage, mesh.GetPath().AppendChild(prim_name))
        subset.CreateElementTypeAttr(UsdGeom.Tokens.face)
        subset.CreateFamilyNameAttr("materialBind")
        subset.CreateIndicesAttr(Vt.IntArray.FromNumpy(faces))
        if shared is not None and material.name in shared:
            UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(UsdShade.Material.Get(stage, shared[material.name]))
            continue
        made.append(prim_name)
        look = UsdShade.Material.Define(stage, Sdf.Path("/Rig").AppendChild(prim_name))
        if shared is not None:
            shared[material.name] = look.GetPath()
        shader = UsdShade.Shader.Define(stage, look.GetPath().AppendChild("PreviewSurface"))
        shader.CreateIdAttr("UsdPreviewSurface")
        color = material.base_color or (0.8, 0.8, 0.8, 1.0)
        diffuse = shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f)
        shader.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
        shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.5)
        texture_file = material.texture_path if material.texture_path is not None and material.texture_path.is_file() \
            else None
        if material.has_texture and texture_file is None:
            warnings.warn(f"{path}: the texture of material {material.name!r} is "
                          f"{'missing' if material.texture_path is not None else 'embedded in the source'}; "
                          "USD references texture files, so it is left out (the base colour is kept)",
                          RigFormatWarning, stacklevel=4)
        if texture_file is not None:
            reader = UsdShade.Shader.Define(stage, look.GetPath().AppendChild("st"))
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st")
            texture = UsdShade.Shader.Define(stage, look.GetPath().AppendChild("BaseColor"))
            texture.CreateIdAttr("UsdUVTexture")
            try:
                asset = os.path.relpath(texture_file.resolve(), path.parent.resolve())
            except ValueError:  # another drive
                asset = str(texture_file.resolve())
            texture.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(Path(asset).as_posix()))
            texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
                reader.ConnectableAPI(), "result")
            texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
            diffuse.ConnectToSource(texture.ConnectableAPI(), "rgb")
        else:
            diffuse.Set(tuple(float(c) for c in color[:3]))
        look.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
        UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(look)
    UsdGeom.Subset.SetFamilyType(mesh, "materialBind", family_type)
    return made


def write_usd(path: PathLike, rig: BlendshapeSet, animation: Optional["ShapeAnimation"] = None) -> None:
    """Write ``rig`` as a UsdSkel rig to ``path`` (``.usda``, ``.usdc`` or ``.usd``), atomically
    (see the module docstring for the layout), with the blend-shape animation ``animation``
    (a ShapeAnimation: a Skeleton and a SkelAnimation, :mod:`blendcore.formats.usd_animation`)
    when given. Raises MissingExtraError (an ImportError) naming ``blendcore[usd]`` without
    usd-core."""
    path = usd_file_name(path)
    stage = new_stage(rig.unit_or_default)
    mesh, _ = author_mesh(stage, path, rig, "/Rig/Mesh")
    if animation is not None:
        from .usd_animation import author_animation
        author_animation(stage, mesh.GetPrim(), rig.names, animation)
    export_stage(stage, path)


def usd_file_name(path: PathLike) -> Path:
    """``path`` as a Path, RigFileError unless it ends in .usd, .usda or .usdc."""
    _pxr()
    path = Path(path)
    if path.suffix.lower() not in (".usd", ".usda", ".usdc"):
        raise RigFileError(path, f"not a USD file name (extension {path.suffix or 'none'})")
    return path


def new_stage(meters_per_unit: float):
    """An in-memory stage, y up, in ``meters_per_unit``, with the SkelRoot ``/Rig`` as its
    default prim."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters_per_unit)
    root = UsdSkel.Root.Define(stage, "/Rig")
    stage.SetDefaultPrim(root.GetPrim())
    return stage


def export_stage(stage, path: Path) -> None:
    """Write ``stage``'s root layer to ``path`` atomically."""
    with atomic_path(path) as tmp:
        if not stage.GetRootLayer().Export(str(tmp)):
            raise RigFileError(path, "USD could not write the file")


def author_mesh(stage, path: Path, rig: BlendshapeSet, mesh_path: str, taken: Optional[set] = None,
                shared_materials: Optional[Dict[str, object]] = None):
    """Author ``rig`` as the Mesh ``mesh_path`` with its BlendShape children and materials (see
    the module docstring); Material prims under /Rig are named apart from ``taken`` (names
    already used there), and a material named in ``shared_materials`` (name → Material prim
    path, extended here) is bound to that prim. Returns (the UsdGeom.Mesh, the Material prim
    names made)."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    neutral32 = np.ascontiguousarray(rig.neutral, dtype=np.float32)
    mesh = UsdGeom.Mesh.Define(stage, mesh_path)
    points = Vt.Vec3fArray.FromNumpy(neutral32)
    mesh.CreatePointsAttr(points)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(rig.face_counts, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.ascontiguousarray(rig.face_indices, np.int32)))
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(points))
    primvars = UsdGeom.PrimvarsAPI(mesh.GetPrim())
    if rig.normals is not None:
        normals = primvars.CreatePrimvar("normals", Sdf.ValueTypeNames.Normal3fArray, UsdGeom.Tokens.faceVarying)
        normals.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(rig.normals, np.float32)))
        normals.SetIndices(Vt.IntArray.FromNumpy(rig.normal_indices))
    else:
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(_unit_normals(rig))))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    if rig.uvs is not None:
        st = primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying)
        st.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(rig.uvs, np.float32)))
        st.SetIndices(Vt.IntArray.FromNumpy(rig.uv_indices))

    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    names = Vt.TokenArray(list(rig.names))
    binding.CreateBlendShapesAttr(names)
    shape_paths = []
    base64 = neutral32.astype(np.float64)

    def delta(positions: np.ndarray) -> np.ndarray:
        # Against the float32 neutral, so neutral + delta gives back the shape to float32 precision.
        return (positions.astype(np.float32).astype(np.float64) - base64).astype(np.float32)

    shape_prims = _prim_names(Tf, rig.names)
    for name, prim_name, target in zip(rig.names, shape_prims, rig.targets):
        shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(prim_name))
        between = rig.inbetweens.get(name, [])
        main = delta(target)
        between_deltas = [delta(b.positions) for b in between]
        moved = np.flatnonzero(np.any(np.stack([main] + between_deltas) != 0, axis=(0, 2))).astype(np.int32)
        rows = moved if moved.size < 0.75 * len(main) else None
        pick = (lambda d: d[rows]) if rows is not None else (lambda d: d)
        shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pick(main))))
        if rows is not None:
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(rows))
        for b, b_delta, b_prim in zip(between, between_deltas, _prim_names(Tf, [b.name for b in between])):
            inbetween = shape.CreateInbetween(b_prim)
            inbetween.SetWeight(b.weight)
            inbetween.SetOffsets(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pick(b_delta))))
        shape_paths.append(shape.GetPath())
    binding.CreateBlendShapeTargetsRel().SetTargets(shape_paths)
    materials = _author_materials(stage, path, rig, mesh, Tf, Sdf, UsdGeom, Vt, set(shape_prims) | set(taken or ()),
                                  shared_materials)
    return mesh, materials


def _value(Usd, attr):
    value = attr.Get(Usd.TimeCode.Default())
    if value is None:
        samples = attr.GetTimeSamples()
        value = attr.Get(samples[0]) if samples else None
    return value


def _points(path: Path, Usd, attr) -> np.ndarray:
    value = _value(Usd, attr)
    if value is None:
        raise RigFileError(path, f"{attr.GetPath()} has no value")
    return np.array(value, dtype=np.float64).reshape(-1, 3)


def _corner_primvar(path: Path, Usd, UsdGeom, primvar, width: int, counts: np.ndarray, indices: np.ndarray):
    """(values, per-corner indices) of a vertex/varying/faceVarying/uniform/constant primvar,
    or None with a warning when its size does not fit its interpolation."""
    values = _value(Usd, primvar.GetAttr())
    if values is None:
        return None
    values = np.array(values, dtype=np.float64).reshape(-1, width)
    own = np.array(primvar.GetIndices(), dtype=np.int64) if primvar.IsIndexed() else np.arange(len(values))
    interpolation = primvar.GetInterpolation()
    corners = indices.size
    if interpolation in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        per_corner = own[indices] if own.size > indices.max() else None
    elif interpolation == UsdGeom.Tokens.faceVarying:
        per_corner = own if own.size == corners else None
    elif interpolation == UsdGeom.Tokens.uniform:
        per_corner = np.repeat(own, counts) if own.size == counts.size else None
    else:  # constant
        per_corner = np.full(corners, own[0]) if own.size else None
    if per_corner is None or not len(values) or per_corner.max(initial=0) >= len(values) or per_corner.min(initial=0) < 0:
        warnings.warn(f"{path}: {primvar.GetAttr().GetPath()} does not fit the mesh ({interpolation}, {own.size} "
                      "entries); it is left out", RigFormatWarning, stacklevel=4)
        return None
    return values, per_corner


def _read_materials(path: Path, stage, prim, face_count: int):
    from pxr import UsdGeom, UsdShade

    subsets = UsdGeom.Subset.GetGeomSubsets(UsdGeom.Imageable(prim), UsdGeom.Tokens.face, "materialBind")
    if not subsets:
        return [], None
    materials: List[Material] = []
    face_materials = np.full(face_count, -1, np.int32)
    for subset in subsets:
        bound, _ = UsdShade.MaterialBindingAPI(subset.GetPrim()).ComputeBoundMaterial()
        name = bound.GetPrim().GetName() if bound else subset.GetPrim().GetName()
        color, texture = None, None
        if bound:
            surface = bound.ComputeSurfaceSource()[0]
            if surface:
                diffuse = surface.GetInput("diffuseColor")
                if diffuse:
                    source = diffuse.GetConnectedSources()[0] if diffuse.HasConnectedSource() else []
                    if source:
                        file_input = UsdShade.Shader(source[0].source.GetPrim()).GetInput("file")
                        asset = file_input.Get() if file_input else None
                        if asset is not None and (asset.resolvedPath or asset.path):
                            texture = Path(asset.resolvedPath or (path.parent / asset.path))
                    elif diffuse.Get() is not None:
                        color = tuple(float(c) for c in diffuse.Get()) + (1.0,)
        faces = np.array(subset.GetIndicesAttr().Get() or [], dtype=np.int64)
        if faces.size and (faces.min() < 0 or faces.max() >= face_count):
            raise RigFileError(path, f"{subset.GetPath()} names faces outside the mesh")
        face_materials[faces] = len(materials)
        materials.append(Material(name, base_color=color, texture_path=texture))  # type: ignore[arg-type]
    return materials, face_materials


def open_stage(path: Path):
    """The USD stage of ``path``: FileNotFoundError for a missing file, RigFileError naming it
    for one usd-core cannot open."""
    _, Tf, Usd, _, _, _ = _pxr()
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as err:
        raise RigFileError(path, f"not a readable USD file ({str(err).strip().splitlines()[-1]})") from None
    if stage is None:
        raise RigFileError(path, "not a readable USD file")
    return stage


def read_usd(path: PathLike) -> BlendshapeSet:
    """Read a rig from a USD file (see the module docstring for what is read).
    Raises MissingExtraError naming ``blendcore[usd]`` without usd-core, RigFileError naming the
    file and the problem for unreadable or inconsistent data."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    path = Path(path)
    stage = open_stage(path)
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    if not meshes:
        raise RigFileError(path, "the USD file has no Mesh prim")
    with_shapes = [p for p in meshes if UsdSkel.BindingAPI(p).GetBlendShapesAttr().HasAuthoredValue()]
    if len(with_shapes) > 1:
        listed = ", ".join(str(p.GetPath()) for p in with_shapes[:5])
        raise RigFileError(path, f"the file has {len(with_shapes)} meshes with blend shapes ({listed}); blendcore "
                                 "reads one rig: join them into one mesh first")
    return read_mesh_prim(path, stage, (with_shapes or meshes)[0])


def read_mesh_prim(path: Path, stage, prim) -> BlendshapeSet:
    """The rig of one Mesh prim of ``stage`` (opened from ``path``), as :func:`read_usd` reads
    it: world space, y up, the stage's unit."""
    Sdf, Tf, Usd, UsdGeom, UsdSkel, Vt = _pxr()
    mesh = UsdGeom.Mesh(prim)
    neutral = _points(path, Usd, mesh.GetPointsAttr())
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get() or [], dtype=np.int32)
    indices = np.array(mesh.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int32)
    if counts.size == 0 or int(counts.sum()) != indices.size or (indices.size and (indices.min() < 0 or
                                                                                   indices.max() >= len(neutral))):
        raise RigFileError(path, f"{prim.GetPath()} has inconsistent faceVertexCounts/faceVertexIndices")
    binding = UsdSkel.BindingAPI(prim)
    names = [str(t) for t in (binding.GetBlendShapesAttr().Get() or [])]
    shape_paths = binding.GetBlendShapeTargetsRel().GetTargets() if names else []
    if len(shape_paths) != len(names):
        raise RigFileError(path, f"{prim.GetPath()} has {len(names)} skel:blendShapes but "
                                 f"{len(shape_paths)} skel:blendShapeTargets")
    n = len(neutral)
    deltas = np.zeros((len(names), n, 3))
    inbetween_deltas: Dict[str, List[tuple]] = {}

    def place(shape_path, offsets, rows) -> np.ndarray:
        full = np.zeros((n, 3))
        if rows is None:
            if len(offsets) != n:
                raise RigFileError(path, f"{shape_path} has {len(offsets)} offsets for {n} points")
            full[:] = offsets
        else:
            if len(rows) != len(offsets) or (rows.size and (rows.min() < 0 or rows.max() >= n)):
                raise RigFileError(path, f"{shape_path} has bad pointIndices")
            full[rows] = offsets
        return full

    for i, shape_path in enumerate(shape_paths):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(shape_path))
        if not shape:
            raise RigFileError(path, f"blend shape target {shape_path} is not a BlendShape prim")
        offsets = np.array(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
        rows = (np.array(shape.GetPointIndicesAttr().Get(), dtype=np.int64)
                if shape.GetPointIndicesAttr().HasAuthoredValue() else None)
        deltas[i] = place(shape_path, offsets, rows)
        for inbetween in shape.GetInbetweens():
            weight = inbetween.GetWeight()
            values = inbetween.GetOffsets()
            if weight is None or values is None:
                raise RigFileError(path, f"{shape_path}: inbetween {inbetween.GetAttr().GetName()} has no weight or offsets")
            b_offsets = np.array(values, dtype=np.float64).reshape(-1, 3)
            name = inbetween.GetAttr().GetName().split(":", 1)[-1]
            inbetween_deltas.setdefault(names[i], []).append((name, float(weight), place(shape_path, b_offsets, rows)))

    world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.Default()), dtype=np.float64)
    linear = world[:3, :3].T  # USD matrices are row-vector: p' = p @ M
    shift = world[3, :3]
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        # blendcore's rigs are y up (as OBJ, glTF and ICT-FaceKit): (x, y, z) z up is (x, z, -y) y up.
        turn = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
        linear, shift = turn @ linear, turn @ shift
    moved = not (np.allclose(linear, np.eye(3)) and np.allclose(shift, 0))
    if moved:
        if abs(np.linalg.det(linear)) < 1e-300:
            raise RigFileError(path, f"{prim.GetPath()} has a singular transform")
        neutral = neutral @ linear.T + shift
        deltas = deltas @ linear.T
        inbetween_deltas = {k: [(a, w, d @ linear.T) for a, w, d in v] for k, v in inbetween_deltas.items()}

    fields: Dict[str, object] = {}
    primvars = UsdGeom.PrimvarsAPI(prim)
    st = primvars.GetPrimvar("st")
    if not (st and st.HasAuthoredValue()):
        st = next((p for p in primvars.GetPrimvars() if p.GetTypeName().role == "TextureCoordinate"
                   and p.HasAuthoredValue()), None)
    if st:
        got = _corner_primvar(path, Usd, UsdGeom, st, 2, counts, indices)
        if got is not None:
            fields["uvs"], fields["uv_indices"] = got
    normals_primvar = primvars.GetPrimvar("normals")
    got = None
    if normals_primvar and normals_primvar.HasAuthoredValue():
        got = _corner_primvar(path, Usd, UsdGeom, normals_primvar, 3, counts, indices)
    elif mesh.GetNormalsAttr().HasAuthoredValue():
        got = _corner_primvar(path, Usd, UsdGeom, UsdGeom.Primvar(mesh.GetNormalsAttr()), 3, counts, indices)
    if got is not None:
        values, rows = got
        if moved:
            values = values @ np.linalg.inv(linear)
        length = np.linalg.norm(values, axis=1, keepdims=True)
        fields["normals"], fields["normal_indices"] = np.where(length > 0, values / np.where(length > 0, length, 1),
                                                               values), rows
    materials, face_materials = _read_materials(path, stage, prim, counts.size)
    try:
        return BlendshapeSet(
            neutral, counts, indices, names, neutral[None] + deltas, materials=materials,
            face_materials=face_materials, meters_per_unit=UsdGeom.GetStageMetersPerUnit(stage),
            inbetweens={k: [Inbetween(a, w, neutral + d) for a, w, d in v] for k, v in inbetween_deltas.items()},
            **fields)  # type: ignore[arg-type]
    except ValueError as err:
        raise RigFileError(path, str(err)) from None
