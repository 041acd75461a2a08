"""Shared fixtures: real ICT-FaceKit meshes and small meshes built in code.

Everything comes from inside the repository: the ICT-FaceKit model from its compact subset in
data/ict (read by data/ict/ict_facekit.py, bit for bit the full model's arrays, 20 of its 100
identity modes), the shipped sample rig from data/sample.

``ICT`` is a folder laid out as ICT-FaceKit's: ``ICT / "obj"`` holds its six OBJ files byte for
byte (unpacked from data/ict/obj.tar.xz when this module is imported), ``ICT / "README.md"``
lists the 68 landmarks, ``ICT / "landmarks.txt"`` has them alone.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "data" / "sample"
ICT = REPO / "data" / "ict"
sys.path.insert(0, str(ICT))
import ict_facekit  # noqa: E402

ict_facekit.obj_folder()  # ICT / "obj": the six OBJ files, unpacked once
FACE_VERTICES = ict_facekit.FACE_VERTICES
FACE_POLYGONS = ict_facekit.FACE_POLYGONS


def triangulate(polygons: np.ndarray) -> np.ndarray:
    """Fan-triangulate ICT polygons (-1 marks a triangle's missing 4th corner), in order."""
    quads = polygons[:, 3] >= 0
    first = polygons[:, [0, 1, 2]]
    second = polygons[:, [0, 2, 3]]
    out = np.empty((len(polygons) + quads.sum(), 3), dtype=np.int64)
    rows = np.arange(len(polygons)) + np.concatenate([[0], np.cumsum(quads)[:-1]])
    out[rows] = first
    out[rows[quads] + 1] = second[quads]
    return out


class IctModel:
    """The ICT-FaceKit linear model as float64 arrays: neutral (26719, 3), polygons (26384, 4)
    (-1 pads triangles), F (52220, 3) fan triangles, expressions (53, 26719, 3) with their
    expression_names, identities (20, 26719, 3) (modes 0-19), face_F the face region's triangles.
    Centimetres, y up. ``path`` None: the repository subset; else a full ICT-FaceKit folder."""

    def __init__(self, path=None):
        data = ict_facekit.load(path)
        self.neutral = data["neutral"].astype(np.float64)
        self.polygons = data["polygons"].astype(np.int64)
        self.F = triangulate(self.polygons)
        self.expression_names = [str(n) for n in data["expression_names"]]
        self.expressions = data["expressions"].astype(np.float64)
        self.identities = data["identities"].astype(np.float64)
        self.face_F = triangulate(self.polygons[:FACE_POLYGONS])

    def expression(self, name: str) -> np.ndarray:
        return self.expressions[self.expression_names.index(name)]

    def identity(self, weights: dict) -> np.ndarray:
        """neutral + Σ w_i (identity_i − neutral), the full head."""
        out = self.neutral.copy()
        for index, weight in weights.items():
            out += weight * (self.identities[index] - self.neutral)
        return out


@pytest.fixture(scope="session")
def ict() -> IctModel:
    return IctModel()


@pytest.fixture(scope="session")
def face(ict):
    """(V, F) of the ICT face region: one open surface, 9,409 vertices, 4 boundary loops."""
    return ict.neutral[:FACE_VERTICES], ict.face_F


@pytest.fixture(scope="session")
def head(ict):
    """(V, F) of the full ICT head: 26,719 vertices, 56 connected components."""
    return ict.neutral, ict.F


def grid(rows: int = 6, cols: int = 7, wave: float = 0.3):
    """A wavy (rows+1) x (cols+1) grid triangulated into 2·rows·cols triangles."""
    y, x = np.mgrid[0 : rows + 1, 0 : cols + 1]
    x = x / cols
    y = y / rows
    V = np.column_stack([x.ravel(), y.ravel(), wave * np.sin(3 * x.ravel()) * np.cos(2 * y.ravel())])
    F = []
    for i in range(rows):
        for j in range(cols):
            a = i * (cols + 1) + j
            b, c, d = a + 1, a + cols + 1, a + cols + 2
            F += [[a, b, d], [a, d, c]]
    return V.astype(np.float64), np.array(F, dtype=np.int64)


@pytest.fixture
def small_grid():
    return grid()
