"""Small heads for the batch's tests (tests/python/test_batch*.py): ICT-FaceKit identities on the
reference's own topology (data/sample/reference is ICT's face region: no fit needed, fast), the
remeshed sample head (data/sample/new_head.obj: a fit), and heads that must fail."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

import blendcore as bc
from conftest import FACE_VERTICES, SAMPLE, IctModel

REFERENCE = SAMPLE / "reference"
NEW_HEAD = SAMPLE / "new_head.obj"
SHAPES = ["eyeBlink_L", "jawOpen"]
#: where the blendcore package under test lives (the worktree's or the installed one)
PACKAGE_ROOT = Path(bc.__file__).resolve().parents[1]

_ICT = None


def ict_model() -> IctModel:
    global _ICT
    if _ICT is None:
        _ICT = IctModel()
    return _ICT


def identity_head(path: Path, seed: int) -> Path:
    """An ICT identity (a random mix of its 20 modes, each weight in [-1, 1]) on the reference's
    face topology, written as an OBJ."""
    ict = ict_model()
    rng = np.random.default_rng(seed)
    V = ict.identity({i: float(w) for i, w in enumerate(rng.uniform(-1, 1, len(ict.identities)))})[:FACE_VERTICES]
    reference = bc.read_blendshapes(REFERENCE / "neutral.obj")
    bc.write_mesh(str(path), V, np.asarray(reference.triangles))
    return path


def sphere(path: Path, radius: float = 10.0, subdivisions: int = 3) -> Path:
    """An icosphere about a face's size (cm): a head the correspondence fit refuses."""
    t = (1 + 5 ** 0.5) / 2
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions):
        cache, faces = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = V[a] + V[b]
                V.append(m / np.linalg.norm(m))
                cache[key] = len(V) - 1
            return cache[key]

        for a, b, c in F:
            ab, bc_, ca = mid(a, b), mid(b, c), mid(c, a)
            faces += [(a, ab, ca), (b, bc_, ab), (c, ca, bc_), (ab, bc_, ca)]
        F = faces
    bc.write_mesh(str(path), radius * np.array(V), np.array(F, dtype=np.int64))
    return path


def cli_env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update({k: str(v) for k, v in extra.items()})
    return env


def run_cli(*args, env=None, timeout=600):
    """``python -m blendcore.cli ARGS`` in a subprocess, on the package under test."""
    return subprocess.run([sys.executable, "-m", "blendcore.cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, env=env or cli_env(), check=False)
