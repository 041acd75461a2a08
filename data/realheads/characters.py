"""Multi-part characters for issue 21 (the parts moving with the face), built at run time from
this folder's open data as :class:`blendcore.Character` objects:

* ``mh-head-parts``: MakeHuman's head (CC0; its skin cut above the shoulders, as ``mh-head``) with
  its helper groups as parts, each group its own mesh, named as in base.obj: both eyes, the upper
  and lower teeth, the tongue and the four eyelash meshes;
* ``ict-character``: the sample's remeshed ICT-FaceKit identity (data/sample/new_head.obj, MIT)
  as the skin, with that identity's own teeth, gums and tongue, eyeballs, eye occlusion,
  lacrimal fluid and lashes from the linear model (the same identity weights as
  data/sample/make_new_head.py), named as a game export would name them.

    sys.path.insert(0, "data/realheads"); import characters
    character = characters.build("mh-head-parts")

Needs numpy and blendcore.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Dict

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "ict"))
import realheads  # noqa: E402

#: the identity of data/sample/new_head.obj (make_new_head.py): weights of identity modes
NEW_HEAD_IDENTITY = {3: 1.5, 5: -1.5, 8: 1.0, 12: 1.0}
#: ICT-FaceKit parts given to ict-character, with export-style names
ICT_PARTS = {"upper_teeth": "Teeth_Upper", "lower_teeth": "Teeth_Lower", "upper_gums": "Gums_Upper",
             "lower_gums_and_tongue": "Tongue_And_Gums_Lower", "eyeball_left": "Eye_L", "eyeball_right": "Eye_R",
             "eye_occlusion_left": "EyeOcclusion_L", "eye_occlusion_right": "EyeOcclusion_R",
             "lacrimal_fluid_left": "TearLine_L", "lacrimal_fluid_right": "TearLine_R",
             "eyelashes_left": "Eyelashes_L", "eyelashes_right": "Eyelashes_R"}


def _part(name: str, V: np.ndarray, F: np.ndarray):
    import blendcore as bc

    used, local = np.unique(F, return_inverse=True)
    return bc.Part(name, bc.BlendshapeSet.from_triangles(V[used], local.reshape(-1, 3)))


def makehuman_head_parts():
    """MakeHuman's head skin and its nine helper groups, as parts, in MakeHuman's decimetres."""
    import blendcore as bc

    V, groups = realheads.makehuman_base()
    parts = [_part("head", V, realheads.head_triangles())]
    parts += [_part(g, V, groups[g]) for g in realheads.HELPER_GROUPS]
    return bc.Character(parts, realheads.MAKEHUMAN_MM_PER_UNIT / 1000.0)


def ict_character():
    """The sample's remeshed ICT identity with that identity's own parts."""
    import blendcore as bc
    import ict_facekit

    model = ict_facekit.load()
    neutral = model["neutral"].astype(np.float64)
    identity = neutral.copy()
    for mode, weight in NEW_HEAD_IDENTITY.items():
        identity += weight * (model["identities"][mode] - neutral)
    skin = bc.read_blendshapes(HERE.parent / "sample" / "new_head.obj")
    reference = bc.reference_rig("ict")
    parts = [bc.Part("Head", skin.with_targets([], np.zeros((0, skin.vertex_count, 3))))]
    # every ICT part's vertices are found again in the full model by their neutral positions
    lookup = {tuple(v): i for i, v in enumerate(np.round(neutral, 6))}
    for source_name, name in ICT_PARTS.items():
        mesh = reference.part(source_name).mesh
        rows = np.array([lookup[tuple(v)] for v in np.round(mesh.neutral, 6)])
        parts.append(bc.Part(name, bc.BlendshapeSet(identity[rows], mesh.face_counts, mesh.face_indices)))
    return bc.Character(parts, 0.01)


BUILDERS: Dict[str, Callable] = {"mh-head-parts": makehuman_head_parts, "ict-character": ict_character}


def build(name: str):
    if name not in BUILDERS:
        raise KeyError(f"no character {name!r} (known: {', '.join(BUILDERS)})")
    return BUILDERS[name]()


def main(argv=None) -> int:
    """``python data/realheads/characters.py NAME OUT``: write a character (any rig format)."""
    import argparse

    import blendcore as bc

    parser = argparse.ArgumentParser(description="write a multi-part character of the development set")
    parser.add_argument("name", choices=sorted(BUILDERS))
    parser.add_argument("output", type=Path, help="a .glb/.gltf, .usda/.usdc, .obj (groups) or a folder")
    args = parser.parse_args(argv)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    bc.write_character(args.output, build(args.name))
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
