"""The ICT-FaceKit model shipped in this folder, as the same arrays as the full model's npz.

One loader for the tests (tests/python/conftest.py), the benchmarks (benchmarks/*.py) and the
data scripts (data/sample/*.py); it needs numpy only, not blendcore. Import it with this folder
on ``sys.path``::

    sys.path.insert(0, str(REPO / "data" / "ict"))
    import ict_facekit
    model = ict_facekit.load()            # the repository subset (20 identity modes)
    model = ict_facekit.load(full_folder)  # or the full model: a folder with ict_facekit.npz

Arrays (all meshes share one topology; centimetres, y up, face looking down +z):
  neutral          (26719, 3) float32   generic neutral vertices
  polygons         (26384, 4) int32     0-based vertex indices; a triangle has -1 as 4th entry
  expression_names (53,) str            ARKit-style names, in the model's order
  expressions      (53, 26719, 3) float32  blendshape targets (full positions, not deltas)
  identity_names   (k,) str             identity000 ...
  identities       (k, 26719, 3) float32   identity shape modes (full positions); k = 20 here, 100 in the full model

The subset is lossless for what it keeps: ``load()`` gives back the full model's arrays bit for
bit (the first 20 identity modes of its 100), which manifest.json records as SHA-256 digests
and tests/python/test_ict_subset.py checks. make_subset.py in this folder made it.
"""

import hashlib
import json
import os
import tarfile
import tempfile
from pathlib import Path
from typing import Dict, Optional, Union

import numpy as np

HERE = Path(__file__).resolve().parent
SUBSET = HERE / "model.npz"
OBJ_ARCHIVE = HERE / "obj.tar.xz"
MANIFEST = HERE / "manifest.json"
LANDMARKS_FILE = HERE / "landmarks.txt"
#: where obj_folder() unpacks OBJ_ARCHIVE (git-ignored)
OBJ_FOLDER = HERE / "obj"

VERTICES, POLYGONS = 26719, 26384
FACE_VERTICES, FACE_POLYGONS = 9409, 9230        # ICT "full face area": one open surface
NARROW_VERTICES, NARROW_POLYGONS = 6706, 6560    # ICT "narrow face area"
ARRAYS = ("neutral", "polygons", "expression_names", "expressions", "identity_names", "identities")


def triangulate(polygons: np.ndarray) -> np.ndarray:
    """(T, 3) int64 triangles of ICT polygons (P, 4) (-1 marks a triangle's missing 4th corner),
    in order: a triangle stays, a quad (a, b, c, d) becomes (a, b, c), (a, c, d)."""
    quads = polygons[:, 3] >= 0
    out = np.empty((len(polygons) + quads.sum(), 3), dtype=np.int64)
    rows = np.arange(len(polygons)) + np.concatenate([[0], np.cumsum(quads)[:-1]])
    out[rows] = polygons[:, [0, 1, 2]]
    out[rows[quads] + 1] = polygons[quads][:, [0, 2, 3]]
    return out


def landmarks() -> np.ndarray:
    """The 68 Multi-PIE facial landmarks of the ICT face: (68,) int64 vertex indices, 0-based,
    all inside the narrow face area (landmarks.txt, one line of whitespace-separated integers)."""
    return np.array(LANDMARKS_FILE.read_text().split(), dtype=np.int64)


def load(folder: Optional[Union[str, Path]] = None) -> Dict[str, np.ndarray]:
    """The model's arrays by name (see the module docstring), as numpy arrays.

    folder=None reads this repository's subset (model.npz); otherwise ``folder`` is the full
    ICT-FaceKit folder and its ``ict_facekit.npz`` is read as is (100 identity modes).
    Raises FileNotFoundError naming the file when it is missing.
    """
    if folder is not None:
        path = Path(folder) / "ict_facekit.npz"
        if not path.is_file():
            raise FileNotFoundError(f"folder: no ICT-FaceKit model at {path} (expected the full model's "
                                    "ict_facekit.npz, or leave folder out for the repository's subset)")
        with np.load(path) as full:
            return {name: full[name] for name in ARRAYS}
    return load_subset(SUBSET)


def load_subset(path: Union[str, Path]) -> Dict[str, np.ndarray]:
    """The arrays of a subset file written by make_subset.py (model.npz), expressions restored:
    each starts as the neutral and its moved vertices get their stored exact values."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"path: no ICT-FaceKit subset at {path}")
    with np.load(path) as z:
        neutral = z["neutral"]
        moved = np.unpackbits(z["expression_moved"], axis=1, count=len(neutral)).astype(bool)
        rows = z["expression_rows"]
        if rows.shape != (moved.sum(), 3):
            raise ValueError(f"path: {path} is inconsistent: {moved.sum()} moved vertices but "
                             f"expression_rows has shape {rows.shape}")
        expressions = np.repeat(neutral[None], len(moved), axis=0)
        expressions[moved] = rows
        return {"neutral": neutral, "polygons": z["polygons"], "expression_names": z["expression_names"],
                "expressions": expressions, "identity_names": z["identity_names"],
                "identities": z["identities"]}


def array_digest(array: np.ndarray) -> str:
    """SHA-256 of an array's dtype, shape and C-order bytes (str arrays: their UTF-8 lines)."""
    array = np.asarray(array)
    h = hashlib.sha256()
    if array.dtype.kind == "U":
        h.update(("str" + repr(array.shape) + "\n" + "\n".join(array.tolist())).encode())
    else:
        h.update((array.dtype.str + repr(array.shape)).encode())
        h.update(np.ascontiguousarray(array).tobytes())
    return h.hexdigest()


def file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def manifest() -> dict:
    """manifest.json: {"arrays": {name: array_digest}, "obj": {file name: file_digest}, ...}."""
    return json.loads(MANIFEST.read_text())


def obj_folder() -> Path:
    """The folder of the six ICT-FaceKit OBJ files, byte for byte as distributed (with UVs and
    a material line): generic_neutral_mesh.obj, eyeBlink_L.obj, jawOpen.obj, mouthSmile_L.obj,
    identity000.obj, identity001.obj.

    They are kept compressed in obj.tar.xz; the first call unpacks them into OBJ_FOLDER
    (git-ignored). Each file is written to a temporary name and renamed, and a file whose
    SHA-256 does not match manifest.json is written again, so an interrupted or concurrent
    unpacking leaves no half file behind.
    """
    wanted = manifest()["obj"]
    if all((OBJ_FOLDER / name).is_file() and file_digest(OBJ_FOLDER / name) == digest
           for name, digest in wanted.items()):
        return OBJ_FOLDER
    OBJ_FOLDER.mkdir(exist_ok=True)
    with tarfile.open(OBJ_ARCHIVE, "r:xz") as archive:
        for member in archive.getmembers():
            name = Path(member.name).name
            if name not in wanted or not member.isfile():
                continue  # only the listed plain files, never a path outside OBJ_FOLDER
            content = archive.extractfile(member).read()
            if hashlib.sha256(content).hexdigest() != wanted[name]:
                raise RuntimeError(f"{OBJ_ARCHIVE}: {name} does not match manifest.json")
            fd, tmp = tempfile.mkstemp(dir=OBJ_FOLDER, prefix=f".{name}.")
            with os.fdopen(fd, "wb") as fh:
                fh.write(content)
            os.replace(tmp, OBJ_FOLDER / name)
    missing = [name for name in wanted if not (OBJ_FOLDER / name).is_file()]
    if missing:
        raise RuntimeError(f"{OBJ_ARCHIVE}: lacks {missing}")
    return OBJ_FOLDER
