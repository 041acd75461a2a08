"""Regenerate the sample rig in this folder from the repository's ICT-FaceKit subset (data/ict).

Writes the face region (first 9,409 vertices and 9,230 polygons, mostly quads) of
  reference/neutral.obj            the generic neutral (the reference rig's neutral)
  reference/<expression>.obj       five ARKit-style expressions of the reference rig
  source_face.obj                  a new identity: neutral + 3 (identity000 - neutral)
                                   - 2 (identity001 - neutral) + 2 (identity002 - neutral)
Run from the repository root:  python data/sample/make_sample.py
(or with the full ICT-FaceKit folder as argument: the same files come out, byte for byte).
tests/python/test_ict_subset.py checks that the committed files are what this script writes.
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "ict"))
import ict_facekit  # noqa: E402

FACE_VERTICES = 9409
FACE_POLYGONS = 9230
EXPRESSIONS = ["jawOpen", "mouthSmile_L", "eyeBlink_L", "eyeBlink_R", "mouthClose"]
IDENTITY_WEIGHTS = {0: 3.0, 1: -2.0, 2: 2.0}


def write_obj(path: Path, vertices: np.ndarray, polygons: np.ndarray, comment: str) -> None:
    lines = [f"# {comment}", "# ICT-FaceKit, USC ICT (MIT licence, see LICENSE)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    for polygon in polygons:
        corners = [str(i + 1) for i in polygon if i >= 0]
        lines.append("f " + " ".join(corners))
    path.write_text("\n".join(lines) + "\n")


def main(ict_folder=None, here: Path = Path(__file__).resolve().parent) -> None:
    """Write the sample into ``here``; ict_folder None reads data/ict, else a full ICT-FaceKit folder."""
    data = ict_facekit.load(ict_folder)
    (here / "reference").mkdir(exist_ok=True)
    polygons = data["polygons"][:FACE_POLYGONS]
    assert polygons.max() < FACE_VERTICES
    neutral = data["neutral"][:FACE_VERTICES].astype(np.float64)
    write_obj(here / "reference" / "neutral.obj", neutral, polygons, "reference neutral")
    names = list(data["expression_names"])
    for name in EXPRESSIONS:
        shape = data["expressions"][names.index(name)][:FACE_VERTICES]
        write_obj(here / "reference" / f"{name}.obj", shape, polygons, f"reference {name}")
    source = neutral.copy()
    for index, weight in IDENTITY_WEIGHTS.items():
        source += weight * (data["identities"][index][:FACE_VERTICES] - neutral)
    write_obj(here / "source_face.obj", source, polygons, "source face (new identity)")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
