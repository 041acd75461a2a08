"""Multi-part characters in files (read_character / write_character): round trips through
glTF, USD and OBJ folders (part names, positions to float32 precision, shape names, UVs), a
one-part character read and written exactly as read_blendshapes / write_blendshapes do (same
rig, same bytes), MakeHuman's base.obj groups as parts (against data/realheads' own group
reader), glTF checked with pygltflib (one mesh and node per part, one animation whose channels
share one key-time accessor), USD checked with usd-core's validators and UsdSkel's own binding
queries (one Skeleton and SkelAnimation whose weights reach every mesh), several files read
together, and bad input named. Blender's side: test_blender_character.py."""

import hashlib
import lzma
import sys
import warnings

import numpy as np
import pygltflib
import pytest
from pxr import Usd, UsdGeom, UsdSkel

import blendcore as bc
from blendcore.formats.obj_groups import face_groups, part_of
from blendcore.rig import RigFileError, RigFormatWarning
from conftest import ICT, REPO, SAMPLE
from test_rig_usd import assert_float32_precision, validation_errors

sys.path.insert(0, str(REPO / "data" / "realheads"))
import realheads  # noqa: E402

SHAPES = ["eyeBlink_L", "jawOpen", "mouthSmile_L"]
NAMES = ["skin", "helper-l-eye", "helper-upper-teeth"]


def split(rig, names=NAMES, shift=4.0):
    """``rig``'s polygons as parts: the first half, then quarters, each moved ``shift`` further
    along z, so the parts are apart."""
    m = rig.polygon_count
    pieces = np.array_split(np.arange(m), [m // 2] + [m // 2 + (i + 1) * (m - m // 2) // (len(names) - 1)
                                                       for i in range(len(names) - 2)])
    parts = []
    for i, (name, polygons) in enumerate(zip(names, pieces)):
        mesh = part_of(rig, polygons)
        offset = np.array([0.0, 0.0, shift * i])
        mesh = mesh._replace(neutral=mesh.neutral + offset, targets=mesh.targets + offset)
        parts.append(bc.Part(name, mesh))
    return bc.Character(parts, rig.meters_per_unit)


@pytest.fixture(scope="module")
def sample():
    return bc.read_blendshapes(SAMPLE / "reference").select(SHAPES)


@pytest.fixture(scope="module")
def character(sample):
    return split(sample._replace(meters_per_unit=0.01))


@pytest.fixture(scope="module")
def ict_character():
    """The ICT head (UVs with seams, 12 materials, quads) in three parts."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RigFormatWarning)
        # (sorted: an OBJ folder's shapes come back in file-name order)
        rig = bc.read_blendshapes(ICT / "obj", neutral="generic_neutral_mesh", shapes=["eyeBlink_L", "jawOpen"])
    return split(rig)


def animation_for(names, frames=5):
    weights = np.zeros((frames, len(names)))
    weights[2, names.index("jawOpen")] = 1.0
    weights[3, names.index("eyeBlink_L")] = 0.25
    return bc.ShapeAnimation(weights, tuple(names), 30.0, 10)


def check_same_parts(back, character, unit=0.01, steps=2):
    assert back.part_names == character.part_names
    assert back.names == character.names
    assert [p.kind for p in back.parts] == [None] * len(character)
    for got, want in zip(back.parts, character.parts):
        mesh = got.mesh.in_units(unit) if got.mesh.meters_per_unit is not None else got.mesh
        assert mesh.names == want.mesh.names and mesh.same_topology(want.mesh)
        assert_float32_precision(mesh, want.mesh, steps=steps)


# --- round trips -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["c.glb", "c.gltf", "c.usda", "c.usdc", "folder"])
def test_round_trip_keeps_parts_positions_and_shapes(tmp_path, character, name):
    bc.write_character(tmp_path / name, character)
    back = bc.read_character(tmp_path / name)
    # glTF goes through metres in float32: a step more than USD's float32 centimetres
    check_same_parts(back, character, steps=3 if "gl" in name else 2)
    if name == "folder":
        # OBJ: the exact float64 text
        for got, want in zip(back.parts, character.parts):
            np.testing.assert_array_equal(got.mesh.targets, want.mesh.targets)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temporary file left


@pytest.mark.parametrize("name", ["c.glb", "c.usda", "folder"])
def test_round_trip_keeps_uvs_and_materials_per_part(tmp_path, ict_character, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RigFormatWarning)
        bc.write_character(tmp_path / name, ict_character)
        back = bc.read_character(tmp_path / name)
    check_same_parts(back, ict_character, steps=3)
    for got, want in zip(back.parts, ict_character.parts):
        np.testing.assert_allclose(got.mesh.corner_uvs(), want.mesh.corner_uvs(), atol=1e-6)
        assert [m.name for m in got.mesh.materials] == [m.name for m in want.mesh.materials]
        np.testing.assert_array_equal(got.mesh.face_materials, want.mesh.face_materials)
    assert len(ict_character.parts[0].mesh.materials) >= 2  # the split kept several materials on a part


def test_round_trip_with_animation(tmp_path, character):
    animation = animation_for(character.names)
    for name in ("c.glb", "c.usda"):
        bc.write_character(tmp_path / name, character, animation=animation)
        back = bc.read_animation(tmp_path / name)
        assert back.names == tuple(character.names)
        np.testing.assert_allclose(back.weights, animation.weights, atol=1e-7)
        assert back.start_frame == 10 and back.fps == pytest.approx(30.0)
    with pytest.raises(RigFileError, match="cannot hold animation"):
        bc.write_character(tmp_path / "folder", character, animation=animation)


# --- one part: what read_blendshapes / write_blendshapes do ------------------------------------
def digest(path):
    if path.is_dir():
        return hashlib.sha1(b"".join(p.name.encode() + p.read_bytes() for p in sorted(path.iterdir()))).hexdigest()
    return hashlib.sha1(path.read_bytes()).hexdigest()


def assert_same_rig(a, b):
    assert a.names == b.names and a.same_topology(b)
    np.testing.assert_array_equal(a.neutral, b.neutral)
    np.testing.assert_array_equal(a.targets, b.targets)
    for field in ("uvs", "uv_indices", "normals", "normal_indices", "face_materials"):
        x, y = getattr(a, field), getattr(b, field)
        assert (x is None) == (y is None), field
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert a.meters_per_unit == b.meters_per_unit and a.template == b.template
    assert [m.name for m in a.materials] == [m.name for m in b.materials]


@pytest.mark.parametrize("name", ["rig.glb", "rig.gltf", "rig.usda", "folder"])
def test_one_part_is_written_and_read_as_a_single_mesh(tmp_path, sample, name):
    one = bc.Character([bc.Part("face", sample)])
    bc.write_character(tmp_path / f"char_{name}", one)
    bc.write_blendshapes(tmp_path / f"rig_{name}", sample)
    assert digest(tmp_path / f"char_{name}") == digest(tmp_path / f"rig_{name}")
    back = bc.read_character(tmp_path / f"char_{name}")
    assert len(back) == 1
    assert_same_rig(back.parts[0].mesh, bc.read_blendshapes(tmp_path / f"char_{name}"))


def test_one_part_obj_and_obj_with_one_group_read_as_read_blendshapes(tmp_path):
    source = SAMPLE / "reference" / "neutral.obj"
    back = bc.read_character(source)
    assert back.part_names == ["neutral"]  # no groups: the file's stem
    assert_same_rig(back.parts[0].mesh, bc.read_blendshapes(source))
    grouped = tmp_path / "grouped.obj"
    text = source.read_text()
    first_face = text.index("\nf ") + 1
    grouped.write_text("g default\n" + text[:first_face] + "g face\n" + text[first_face:])
    back = bc.read_character(grouped)
    assert back.part_names == ["face"]
    assert_same_rig(back.parts[0].mesh, bc.read_blendshapes(grouped))


# --- OBJ groups ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def makehuman_obj(tmp_path_factory):
    path = tmp_path_factory.mktemp("makehuman") / "base.obj"
    path.write_bytes(lzma.decompress(realheads.MAKEHUMAN_OBJ.read_bytes()))
    return path


def test_makehuman_helper_groups_become_parts(makehuman_obj):
    V, groups = realheads.read_obj_groups(makehuman_obj)
    character = bc.read_character(makehuman_obj)
    assert character.part_names == list(groups)  # every group, in file order
    assert set(realheads.HELPER_GROUPS) <= set(character.part_names) and "body" in character.part_names
    for name in ("body",) + realheads.HELPER_GROUPS:
        part = character.part(name)
        used = np.unique(np.concatenate([np.asarray(p) for p in groups[name]]))
        np.testing.assert_array_equal(part.mesh.neutral, V[used])  # compacted, in file order
        assert part.mesh.polygon_count == len(groups[name])
        # polygons: the group's own, renumbered
        np.testing.assert_array_equal(used[part.mesh.face_indices], np.concatenate(groups[name]))
        assert part.mesh.uvs is not None and part.mesh.uv_indices.size == part.mesh.face_indices.size
    assert character.skin.name == "body"  # the largest part
    eye = character.part("helper-l-eye").mesh
    assert 0 < eye.vertex_count < 1000 and len(eye.uvs) <= eye.uv_indices.size


def test_obj_with_groups_round_trips_through_a_folder(tmp_path, character):
    bc.write_character(tmp_path / "rig", character)
    neutral = (tmp_path / "rig" / "neutral.obj").read_bytes()
    names, group = face_groups(neutral)
    assert names == character.part_names
    assert np.array_equal(np.bincount(group), [p.mesh.polygon_count for p in character.parts])
    for shape in character.names:
        assert face_groups((tmp_path / "rig" / f"{shape}.obj").read_bytes())[0] == character.part_names
    # a single OBJ of the parts (no shapes)
    bc.write_character(tmp_path / "parts.obj", character.without_targets())
    back = bc.read_character(tmp_path / "parts.obj")
    assert back.part_names == character.part_names
    for got, want in zip(back.parts, character.parts):
        np.testing.assert_array_equal(got.mesh.neutral, want.mesh.neutral)


def test_o_lines_split_when_there_are_no_g_lines(tmp_path):
    path = tmp_path / "two.obj"
    path.write_text("o first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\no second\nv 0 0 1\nv 1 0 1\nv 0 1 1\nf 4 5 6\n")
    character = bc.read_character(path)
    assert character.part_names == ["first", "second"]
    np.testing.assert_array_equal(character.part("second").mesh.neutral, [[0, 0, 1], [1, 0, 1], [0, 1, 1]])
    np.testing.assert_array_equal(character.part("second").mesh.face_indices, [0, 1, 2])


# --- glTF structure --------------------------------------------------------------------------
def test_gltf_layout_one_mesh_and_node_per_part_and_one_animation(tmp_path, character):
    animation = animation_for(character.names)
    path = tmp_path / "c.glb"
    bc.write_character(path, character, animation=animation)
    doc = pygltflib.GLTF2().load(str(path))
    assert [n.name for n in doc.nodes] == character.part_names
    assert [doc.meshes[n.mesh].name for n in doc.nodes] == character.part_names
    assert doc.scenes[doc.scene].nodes == list(range(len(character)))
    for mesh, part in zip(doc.meshes, character.parts):
        assert mesh.extras["targetNames"] == character.names
        assert mesh.weights == [0.0] * len(character.names)
        assert all(len(p.targets) == len(character.names) for p in mesh.primitives)
    assert len(doc.animations) == 1
    anim = doc.animations[0]
    assert sorted(c.target.node for c in anim.channels) == list(range(len(character)))
    assert {c.target.path for c in anim.channels} == {"weights"}
    assert len({anim.samplers[c.sampler].input for c in anim.channels}) == 1  # one time accessor
    assert len({anim.samplers[c.sampler].output for c in anim.channels}) == 1  # one weight curve


def test_gltf_mesh_shown_by_two_nodes_is_two_placed_parts(tmp_path, sample):
    path = tmp_path / "eye.glb"
    bc.write_blendshapes(path, sample)
    doc = pygltflib.GLTF2().load(str(path))
    doc.nodes[0].name = "eye_L"
    doc.nodes.append(pygltflib.Node(mesh=0, name="eye_R", translation=[0.5, 0.0, 0.0]))
    doc.nodes.append(pygltflib.Node(mesh=0, name="eye_R", translation=[0.0, 0.25, 0.0], rotation=[0, 0, 1, 0]))
    doc.scenes[0].nodes = [0, 1, 2]
    doc.save(str(path))
    character = bc.read_character(path).in_units(0.01)  # pygltflib's generator: read in metres
    assert character.part_names == ["eye_L", "eye_R", "eye_R_1"]  # a repeated name made unique
    base = character.parts[0].mesh
    np.testing.assert_allclose(base.neutral, sample.neutral, atol=1e-5)
    np.testing.assert_allclose(character.parts[1].mesh.neutral, base.neutral + [50.0, 0, 0], atol=1e-5)
    turned = base.neutral * [-1, -1, 1] + [0, 25.0, 0]  # 180 degrees about z
    np.testing.assert_allclose(character.parts[2].mesh.neutral, turned, atol=1e-5)
    np.testing.assert_allclose(character.parts[2].mesh.deltas, base.deltas * [-1, -1, 1], atol=1e-5)


# --- USD structure ---------------------------------------------------------------------------
@pytest.mark.parametrize("animated", [False, True])
def test_usd_is_valid_with_one_skeleton_driving_every_mesh(tmp_path, character, animated):
    path = tmp_path / "c.usda"
    animation = animation_for(character.names) if animated else None
    bc.write_character(path, character, animation=animation)
    assert validation_errors(path) == []
    stage = Usd.Stage.Open(str(path))
    assert stage.GetDefaultPrim().IsA(UsdSkel.Root)
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01 and UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    skeletons = [p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    animations = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(skeletons) == 1 and len(animations) == 1 and len(meshes) == len(character)
    assert [m.GetCustomDataByKey("blendcorePartName") for m in meshes] == character.part_names
    assert list(UsdSkel.Animation(animations[0]).GetBlendShapesAttr().Get()) == character.names
    # UsdSkel's own binding: every mesh is skinned by the one skeleton, and the animation's
    # weights reach each mesh's blend shapes by name
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetDefaultPrim())
    cache.Populate(root, Usd.TraverseInstanceProxies())
    bindings = cache.ComputeSkelBindings(root, Usd.TraverseInstanceProxies())
    assert len(bindings) == 1
    skel_query = cache.GetSkelQuery(bindings[0].GetSkeleton())
    time = 12.0 if animated else Usd.TimeCode.Default()
    weights = skel_query.GetAnimQuery().ComputeBlendShapeWeights(time)
    expected = animation.weights[2] if animated else np.zeros(len(character.names))
    np.testing.assert_allclose(np.array(weights), expected)
    skinned = [q.GetPrim().GetPath() for q in bindings[0].GetSkinningTargets()]
    assert sorted(map(str, skinned)) == sorted(str(m.GetPath()) for m in meshes)
    for query in bindings[0].GetSkinningTargets():
        # the animation's weights in this mesh's skel:blendShapes order
        mapped = np.array(query.GetBlendShapeMapper().Remap(weights))
        order = [character.names.index(str(n)) for n in query.GetBlendShapeOrder()]
        np.testing.assert_allclose(mapped, expected[order])


# --- several files ---------------------------------------------------------------------------
def test_several_files_are_one_character(tmp_path, sample, character):
    bc.write_character(tmp_path / "head.glb", character.with_parts(character.parts[:2]))
    eye = tmp_path / "eyes.obj"
    bc.write_blendshapes(eye, bc.BlendshapeSet(character.parts[1].mesh.neutral, character.parts[1].mesh.face_counts,
                                               character.parts[1].mesh.face_indices))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a part with no shapes at all is not warned about
        both = bc.read_character([tmp_path / "head.glb", eye])
    assert both.part_names == ["skin", "helper-l-eye", "eyes"]
    assert both.meters_per_unit == 0.01  # the glTF's recorded unit; the OBJ assumed centimetres
    assert both.names == character.names
    still = both.part("eyes").mesh
    np.testing.assert_array_equal(still.targets, np.broadcast_to(still.neutral, still.targets.shape))
    # a clash of names: the later file's part is prefixed with its stem
    bc.write_character(tmp_path / "again.glb", character.with_parts(character.parts[:2]))
    clash = bc.read_character([tmp_path / "head.glb", tmp_path / "again.glb"])
    assert clash.part_names == ["skin", "helper-l-eye", "again_skin", "again_helper-l-eye"]


def test_a_part_missing_some_shapes_is_warned_and_kept_still(tmp_path, character):
    a = tmp_path / "a.glb"
    bc.write_character(a, character.select(["jawOpen", "eyeBlink_L"]))
    b = tmp_path / "b.glb"
    bc.write_blendshapes(b, character.parts[1].mesh.select(["jawOpen"]))
    with pytest.warns(RigFormatWarning, match="part 'blendshapes' has no shape eyeBlink_L"):
        both = bc.read_character([a, b])
    assert both.part("blendshapes").mesh.names == ["jawOpen", "eyeBlink_L"]


# --- bad input -------------------------------------------------------------------------------
def test_mismatched_shape_names_are_refused_naming_the_part(tmp_path, character):
    parts = list(character.parts)
    parts[2] = bc.Part(parts[2].name, parts[2].mesh.select(["jawOpen"]))
    bad = character.with_parts(parts)
    for name in ("c.glb", "c.usda", "folder"):
        with pytest.raises(ValueError, match="part 'helper-upper-teeth'.*lacks eyeBlink_L"):
            bc.write_character(tmp_path / name, bad)
    assert list(tmp_path.iterdir()) == []
    # the same names in another order are written in the skin's order
    parts[2] = bc.Part(parts[2].name, character.parts[2].mesh.select(character.names[::-1]))
    bc.write_character(tmp_path / "c.glb", character.with_parts(parts))
    assert bc.read_character(tmp_path / "c.glb").parts[2].mesh.names == character.names


def test_duplicate_part_names_are_refused(tmp_path, character):
    with pytest.raises(ValueError, match="repeated: skin"):
        bc.Character([character.parts[0], bc.Part("skin", character.parts[1].mesh)])
    mutated = character.with_parts(character.parts)
    mutated.parts.append(bc.Part("skin", character.parts[1].mesh))
    with pytest.raises(ValueError, match="part names must be unique, repeated: skin"):
        bc.write_character(tmp_path / "c.glb", mutated)
    assert list(tmp_path.iterdir()) == []


def test_an_obj_group_without_faces_is_named(tmp_path):
    path = tmp_path / "empty.obj"
    path.write_text("g default\nv 0 0 0\nv 1 0 0\nv 0 1 0\ng body\nf 1 2 3\ng helper-tongue\ng eyes\nf 1 3 2\n")
    with pytest.raises(RigFileError, match="group 'helper-tongue' has no faces"):
        bc.read_character(path)


def test_bad_arguments(tmp_path, character):
    with pytest.raises(ValueError, match="paths: no file given"):
        bc.read_character([])
    with pytest.raises(FileNotFoundError):
        bc.read_character(tmp_path / "missing.glb")
    # neutral= names an OBJ folder's neutral and is ignored elsewhere, as by read_blendshapes
    assert bc.read_character(SAMPLE / "reference" / "neutral.obj", neutral="x").part_names == ["neutral"]
    with pytest.raises(ValueError, match="character must be a Character"):
        bc.write_character(tmp_path / "c.glb", character.parts[0].mesh)
    with pytest.raises(RigFileError, match="holds one mesh"):
        bc.write_character(tmp_path / "c.ply", character.without_targets())
    with pytest.raises(RigFileError, match="single OBJ file cannot hold"):
        bc.write_character(tmp_path / "c.obj", character)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["c.glb", "c.usda", "folder", "new_folder"])
def test_a_failed_write_leaves_no_file(tmp_path, character, monkeypatch, name):
    """The last step of every atomic write (the rename of the finished file over the target)
    fails: the old file is untouched and nothing half-written is left beside it."""
    from blendcore import _atomic

    target = tmp_path / name
    before = None
    if name != "new_folder":
        bc.write_character(target, character.select(["jawOpen"]))
        before = digest(target)

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(_atomic.os, "replace", boom)
    with pytest.raises(OSError, match="disk full"):
        bc.write_character(target, character)
    monkeypatch.undo()
    if before is None:
        assert list(tmp_path.iterdir()) == []
    else:
        assert digest(target) == before  # the old file untouched
        assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no half-written file beside it
