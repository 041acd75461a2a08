"""Make this folder's compact ICT-FaceKit subset from the full model, and check it is lossless.

Run from the repository root:
    python data/ict/make_subset.py PATH/TO/ict-facekit
where PATH/TO/ict-facekit is the full model's folder (ict_facekit.npz, 37 MB, and obj/, six OBJ
files, 15 MB; on the development machines it is ../shared/data/ict-facekit).

Writes (reproducibly: the same input gives the same bytes)
  model.npz      a zip of .npy members compressed with LZMA (np.load reads it as any npz):
                   neutral (26719, 3) float32 and polygons (26384, 4) int32, in full;
                   expression_names (53,) and, for the 53 expressions, expression_moved
                   (53, 3340) uint8 = np.packbits of "vertex differs from the neutral in any
                   coordinate's bits" and expression_rows (M, 3) float32, the exact values of
                   those vertices, expression by expression in vertex order;
                   identity_names and identities of the first IDENTITY_MODES modes, in full.
  obj.tar.xz     the six OBJ files of obj/, byte for byte
  manifest.json  SHA-256 of every array ict_facekit.load() gives back (computed on the FULL
                 model's arrays) and of every OBJ file
and then checks that ict_facekit.load() and ict_facekit.obj_folder() give back the full
model's data bit for bit (the first IDENTITY_MODES identities of its 100).
"""

import io
import json
import lzma
import sys
import tarfile
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import ict_facekit  # noqa: E402

#: identity modes kept: benchmarks/paper_tables.py draws its sources from the first 20, the
#: tests use modes 0-7
IDENTITY_MODES = 20
OBJ_FILES = ["generic_neutral_mesh.obj", "eyeBlink_L.obj", "identity000.obj", "identity001.obj", "jawOpen.obj",
             "mouthSmile_L.obj"]
FIXED_TIME = (1980, 1, 1, 0, 0, 0)  # zip and tar entries carry no build date


def subset_arrays(full: dict) -> dict:
    """The arrays stored in model.npz (see the module docstring)."""
    neutral, expressions = full["neutral"], full["expressions"]
    assert neutral.dtype == np.float32 and expressions.dtype == np.float32
    # bitwise comparison: -0.0 and 0.0 differ, so the stored rows restore every bit
    moved = (expressions.view(np.uint32) != neutral.view(np.uint32)[None]).any(axis=2)
    return {
        "neutral": neutral,
        "polygons": full["polygons"],
        "expression_names": full["expression_names"],
        "expression_moved": np.packbits(moved, axis=1),
        "expression_rows": expressions[moved],
        "identity_names": full["identity_names"][:IDENTITY_MODES],
        "identities": full["identities"][:IDENTITY_MODES],
    }


def write_npz_lzma(path: Path, arrays: dict) -> None:
    """An npz whose members are LZMA-compressed (zipfile, hence np.load, reads them)."""
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as zf:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(name + ".npy", date_time=FIXED_TIME)
            info.compress_type = zipfile.ZIP_LZMA
            member = io.BytesIO()
            np.lib.format.write_array(member, np.ascontiguousarray(array), allow_pickle=False)
            zf.writestr(info, member.getvalue())
    path.write_bytes(buffer.getvalue())


def write_obj_archive(path: Path, obj_dir: Path) -> None:
    buffer = io.BytesIO()
    with lzma.open(buffer, "wb", preset=9 | lzma.PRESET_EXTREME) as xz:
        with tarfile.open(fileobj=xz, mode="w", format=tarfile.PAX_FORMAT) as tar:
            for name in OBJ_FILES:
                content = (obj_dir / name).read_bytes()
                info = tarfile.TarInfo(name)
                info.size, info.mode, info.mtime = len(content), 0o644, 0
                tar.addfile(info, io.BytesIO(content))
    path.write_bytes(buffer.getvalue())


def main(full_folder: str) -> None:
    full_folder = Path(full_folder)
    full = ict_facekit.load(full_folder)
    kept = dict(full, identity_names=full["identity_names"][:IDENTITY_MODES],
                identities=full["identities"][:IDENTITY_MODES])
    write_npz_lzma(ict_facekit.SUBSET, subset_arrays(full))
    write_obj_archive(ict_facekit.OBJ_ARCHIVE, full_folder / "obj")
    manifest = {
        "source": "ICT-FaceKit, USC ICT (MIT licence): ict_facekit.npz and obj/ of the full model",
        "identity_modes": IDENTITY_MODES,
        "arrays": {name: ict_facekit.array_digest(kept[name]) for name in ict_facekit.ARRAYS},
        "obj": {name: ict_facekit.file_digest(full_folder / "obj" / name) for name in OBJ_FILES},
    }
    ict_facekit.MANIFEST.write_text(json.dumps(manifest, indent=2) + "\n")

    # the round trip, bit for bit
    back = ict_facekit.load()
    for name in ict_facekit.ARRAYS:
        assert back[name].dtype == kept[name].dtype and back[name].shape == kept[name].shape, name
        assert np.array_equal(back[name].view(np.uint8) if back[name].dtype.kind == "f" else back[name],
                              kept[name].view(np.uint8) if kept[name].dtype.kind == "f" else kept[name]), name
    folder = ict_facekit.obj_folder()
    for name in OBJ_FILES:
        assert (folder / name).read_bytes() == (full_folder / "obj" / name).read_bytes(), name
    moved = np.unpackbits(subset_arrays(full)["expression_moved"], axis=1, count=len(full["neutral"]))
    sizes = {p.name: p.stat().st_size for p in (ict_facekit.SUBSET, ict_facekit.OBJ_ARCHIVE)}
    print(f"wrote {', '.join(f'{k} ({v / 1e6:.2f} MB)' for k, v in sizes.items())}, manifest.json; "
          f"expressions move {moved.sum(axis=1).min()}-{moved.sum(axis=1).max()} of {len(full['neutral'])} "
          f"vertices (mean {moved.sum(axis=1).mean():.0f}); round trip bit for bit: ok")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
