"""Whole characters (issue 21): every part of a character moves with its face, each the way a
rigger would make it, through ``bc.transfer_rig("ict", character)``.

Two characters from open data (data/realheads/characters.py): MakeHuman's head with its helper
groups as parts (CC0), and the sample's remeshed ICT identity with that identity's own parts,
whose truth is exact (the linear model). The figures are benchmarks/character_parts.py's, on the
shapes that matter here; the targets are the issue's.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
sys.path.insert(0, str(REPO / "data" / "realheads"))
import character_parts  # noqa: E402
import characters  # noqa: E402

SHAPES = ["jawOpen", "mouthClose", "eyeBlink_L", "eyeBlink_R", "eyeLookUp_L", "browInnerUp_L", "jawLeft"]
EXPECTED_KINDS = {
    "mh-head-parts": {"head": "skin", "helper-l-eye": "eye_left", "helper-r-eye": "eye_right",
                      "helper-upper-teeth": "skull", "helper-lower-teeth": "jaw", "helper-tongue": "jaw",
                      "helper-l-eyelashes-1": "surface", "helper-l-eyelashes-2": "surface",
                      "helper-r-eyelashes-1": "surface", "helper-r-eyelashes-2": "surface"},
    "ict-character": {"Head": "skin", "Teeth_Upper": "skull", "Teeth_Lower": "jaw", "Gums_Upper": "skull",
                      "Tongue_And_Gums_Lower": "jaw", "Eye_L": "eye_left", "Eye_R": "eye_right",
                      "EyeOcclusion_L": "surface", "EyeOcclusion_R": "surface", "TearLine_L": "surface",
                      "TearLine_R": "surface", "Eyelashes_L": "surface", "Eyelashes_R": "surface"},
}


@pytest.fixture(scope="module", params=sorted(EXPECTED_KINDS))
def measured(request):
    return character_parts.measure(request.param, shapes=SHAPES)


@pytest.fixture(scope="module")
def reference_lids():
    return character_parts.reference_through_lid()


def test_every_part_is_classified_as_a_rigger_would(measured):
    kinds = {name: row["kind"] for name, row in measured["parts"].items()}
    assert kinds == EXPECTED_KINDS[measured["name"]]
    assert measured["warnings"] == []


def test_the_jaw_parts_turn_rigidly_by_the_reference_lower_teeth_angle(measured):
    jaw = {n: r for n, r in measured["parts"].items() if r["kind"] == "jaw"}
    assert jaw
    for name, row in jaw.items():
        assert row["jaw_rigid_residual_mm"] <= 0.1, name
        assert abs(row["jaw_angle_deg"] - row["reference_jaw_angle_deg"]) <= 1.0, name
        assert row["reference_jaw_angle_deg"] > 20.0  # ICT's jawOpen turns its lower teeth 25°
        assert row["max_motion_mm"] > 20.0, name  # they do follow the jaw


def test_the_upper_teeth_and_the_eyeballs_stay(measured):
    for name, row in measured["parts"].items():
        if row["kind"] == "skull":
            assert row["max_motion_mm"] <= 0.1, name
        if row["kind"] in ("eye_left", "eye_right"):
            assert row["eye_motion_where_reference_still_mm"] <= 0.1, name


def test_no_tooth_or_tongue_vertex_comes_out_through_the_lips(measured):
    checked = 0
    for name, row in measured["parts"].items():
        if row["kind"] in ("jaw", "skull"):
            assert row["vertices_out_through_lips"] == {"mouthClose": 0, "mouthClose+jawOpen": 0}, name
            checked += 1
    assert checked >= 2


def test_lash_roots_stay_on_the_lids_and_no_lash_goes_through_the_other_lid(
        measured, reference_lids):
    lashes = {n: r for n, r in measured["parts"].items() if "lash" in n.lower()}
    assert len(lashes) >= 2
    for name, row in lashes.items():
        assert row["root_drift_mm"] <= 0.3, name
        assert row["max_motion_mm"] > 2.0, name  # they ride the closing lid
        for blink, (count, depth) in row["vertices_through_lid"].items():
            own_count, own_depth = reference_lids[blink]
            assert own_count > 0  # the measure is strict: ICT-FaceKit's own lashes fail it
            assert count == 0, (name, blink, count, depth)


def test_the_ict_identity_parts_against_their_exact_truth():
    result = character_parts.measure("ict-character", shapes=["jawOpen", "eyeBlink_L"])
    errors = {name: row["error_vs_truth_mm"] for name, row in result["parts"].items() if "error_vs_truth_mm" in row}
    # the lower teeth follow the jaw as the model's own lower teeth do (its motion is rigid to 0.2 mm)
    assert errors["Teeth_Lower"]["jawOpen"] <= 2.0
    # what stays, stays
    for name in ("Teeth_Upper", "Gums_Upper", "Eye_L", "Eye_R"):
        assert max(errors[name].values()) <= 0.01, name
    # the lashes ride the closing lid as the model's artist-made lashes do, to a few mm (of 18 mm)
    assert errors["Eyelashes_L"]["eyeBlink_L"] <= 4.0
    assert errors["Eyelashes_R"]["eyeBlink_L"] <= 0.5


def test_the_parts_cost_little_beside_the_fit(measured):
    # not a timing target (benchmarks/character_parts.py measures it): the parts' work must not be of
    # the fit's order on a machine where both are measured alike
    assert measured["seconds"]["parts"] < measured["seconds"]["fit"]


# --- classification by name, overrides and parts that cannot be placed --------------------------
def _small_character():
    character = characters.build("ict-character")
    keep = {"Head", "Teeth_Lower", "Eyelashes_L"}
    return bc.Character([p for p in character.parts if p.name in keep], character.meters_per_unit)


@pytest.fixture(scope="module")
def fitted_small():
    character = _small_character()
    _, report = bc.transfer_rig("ict", character, shapes=["jawOpen"])
    return character, report.correspondence


def test_an_override_by_name_wins(fitted_small):
    character, corr = fitted_small
    rig, report = bc.transfer_rig("ict", character, shapes=["jawOpen"], correspondence=corr,
                                  parts={"Teeth_Lower": "skull"})
    assert report.parts["Teeth_Lower"] == "skull" and report.part_sources["Teeth_Lower"] == "given"
    teeth = rig.part("Teeth_Lower").mesh
    np.testing.assert_array_equal(teeth["jawOpen"], teeth.neutral)
    with pytest.raises(ValueError, match=r"parts\['Teeth_Lower'\].*bogus"):
        bc.transfer_rig("ict", character, shapes=["jawOpen"], correspondence=corr, parts={"Teeth_Lower": "bogus"})
    with pytest.raises(ValueError, match="parts: .*no part called 'Nope'"):
        bc.transfer_rig("ict", character, shapes=["jawOpen"], correspondence=corr, parts={"Nope": "jaw"})


def test_a_part_nothing_explains_is_left_unkeyed_with_a_warning_never_moved(fitted_small):
    character, corr = fitted_small
    # a small box floating 4 cm in front of the nose: no reference part is there, it is not on the skin
    box = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float) * 0.8 + [0.0, 1.0, 16.0]
    faces = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                      [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    stray = bc.Part("Widget", bc.BlendshapeSet.from_triangles(box, faces))
    rig, report = bc.transfer_rig("ict", character.with_parts([*character.parts, stray]), shapes=["jawOpen"],
                                  correspondence=corr)
    assert report.parts["Widget"] is None
    assert any("Widget" in w and "not placed" in w for w in report.warnings)
    widget = rig.part("Widget").mesh
    assert len(widget.names) == 0
    np.testing.assert_array_equal(widget.neutral, box)
    assert report.parts["Teeth_Lower"] == "jaw"  # the others are done


def test_a_reference_without_parts_cannot_move_the_jaw_parts_and_says_so():
    character = _small_character()
    rig, report = bc.transfer_rig(REPO / "data" / "sample" / "reference", character, shapes=["jawOpen"])
    assert report.parts["Teeth_Lower"] is None
    assert any("Teeth_Lower" in w and "ict" in w for w in report.warnings)
    assert report.parts["Eyelashes_L"] == "surface"  # a lash rides the skin with any reference
    assert len(rig.part("Eyelashes_L").mesh.names) == 1


@pytest.mark.parametrize("name, kinds", [
    ("helper-l-eyelashes-1", ("surface",)), ("Brows", ("surface",)), ("TearLine_R", ("surface",)),
    ("EyeOcclusion_L", ("surface",)), ("Teeth_Lower", ("jaw",)), ("upperTeeth", ("skull",)),
    ("teeth", ("jaw", "skull")), ("Tongue", ("jaw",)), ("Eye_L", ("eye_left", "eye_right")),
    ("eyeball.R", ("eye_left", "eye_right")), ("joint-jaw", ("static",)), ("Body", ("skin",)), ("Cube.001", ()),
])
def test_name_hints(name, kinds):
    assert bc.parts.name_hint(name) == kinds


# --- one mesh holding the parts as separate components -------------------------------------------
def test_a_mesh_with_parts_as_components_is_fitted_on_its_skin_and_its_parts_move_in_the_same_mesh(tmp_path):
    character = characters.build("mh-head-parts")
    offsets = np.cumsum([0] + [p.vertex_count for p in character.parts])
    V = np.concatenate([p.mesh.neutral for p in character.parts])
    F = np.concatenate([p.mesh.triangles + o for p, o in zip(character.parts, offsets[:-1])])
    mesh = bc.BlendshapeSet.from_triangles(V, F)._replace(meters_per_unit=character.meters_per_unit)
    rig, report = bc.transfer_rig("ict", mesh, shapes=["jawOpen", "eyeBlink_L"])
    assert len(rig) == 1 and rig.skin.mesh.vertex_count == len(V)  # the mesh the user gave, whole
    assert report.source_vertices == character.parts[0].vertex_count  # fitted on the skin alone
    kinds = sorted(k for k in report.parts.values() if k != "skin")
    assert kinds == sorted(k for n, k in EXPECTED_KINDS["mh-head-parts"].items() if n != "head")
    # the lower teeth's component turns rigidly with the jaw, the upper teeth's stays
    names = [p.name for p in character.parts]
    lower = slice(offsets[names.index("helper-lower-teeth")], offsets[names.index("helper-lower-teeth") + 1])
    upper = slice(offsets[names.index("helper-upper-teeth")], offsets[names.index("helper-upper-teeth") + 1])
    jaw = rig.skin.mesh["jawOpen"]
    motion = bc.RigidPartMotion(V[lower], jaw[lower][None])
    assert motion.residual(0) < 1e-9 and abs(motion.rotation_degrees(0) - 25.33) < 1.0
    np.testing.assert_array_equal(jaw[upper], V[upper])
    # landmarks are the whole mesh's vertices, mapped onto the skin; one on an eye is refused by name
    with pytest.raises(ValueError, match="landmarks: .*separate component"):
        bc.transfer_rig("ict", mesh, shapes=["jawOpen"], landmarks={"nose_tip": int(offsets[1]), "chin": 0,
                                                                     "mouth_corner_left": 1})
    # its correspondence is the skin's: saved and given again, the same rig
    again, _ = bc.transfer_rig("ict", mesh, shapes=["jawOpen", "eyeBlink_L"], correspondence=report.correspondence)
    np.testing.assert_array_equal(again.skin.mesh.targets, rig.skin.mesh.targets)
    whole, whole_report = bc.transfer_rig("ict", mesh, shapes=["jawOpen"], split_components=False)
    assert whole_report.source_vertices == len(V) and whole_report.parts == {"skin": "skin"}
