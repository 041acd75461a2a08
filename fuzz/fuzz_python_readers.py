"""atheris fuzz targets for blendcore's pure-Python rig readers.

    python fuzz/fuzz_python_readers.py obj|obj_folder|gltf|usd|weights|markers|animation CORPUS_DIR [libFuzzer flags]

Each input is written to a private temporary folder and read back. The contract (as for the
C++ readers): a result, FileNotFoundError, or ValueError (RigFileError is one) naming the
problem; any other exception, a hang (-timeout) or memory beyond -rss_limit_mb is a finding.
`usd` needs usd-core (the optional extra); without it the target says so and exits 0.
`weights` and `markers` read motion files (weight-curve and marker CSVs), `animation` the
weights animation of a glTF file (blendcore.animation, blendcore.formats.gltf_animation).
"""

import os
import sys
import tempfile
from pathlib import Path

import atheris

with atheris.instrument_imports(include=["blendcore"]):
    import blendcore.animation.marker_takes
    import blendcore.animation.weight_curves
    import blendcore.formats.gltf
    import blendcore.formats.gltf_animation
    import blendcore.formats.obj_folder

import numpy as np

WORK = Path(tempfile.mkdtemp(prefix="blendcore-pyfuzz-"))
NEUTRAL = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n"


def check_rig(rig):
    assert np.isfinite(rig.neutral).all(), "non-finite neutral returned"
    assert np.isfinite(rig.targets).all(), "non-finite target returned"


def one_obj(data: bytes):
    path = WORK / "input.obj"
    path.write_bytes(data)
    try:
        mesh = blendcore.formats.obj_folder.read_obj(path)
    except (ValueError, FileNotFoundError):
        return
    assert np.isfinite(mesh.vertices).all(), "non-finite vertex returned"
    assert mesh.face_indices.min() >= 0 and mesh.face_indices.max() < len(mesh.vertices)


def one_obj_folder(data: bytes):
    folder = WORK / "rig"
    folder.mkdir(exist_ok=True)
    (folder / "neutral.obj").write_bytes(NEUTRAL)
    (folder / "shape.obj").write_bytes(data)
    try:
        check_rig(blendcore.formats.obj_folder.read_obj_folder(folder))
    except (ValueError, FileNotFoundError):
        return


def one_gltf(data: bytes):
    path = WORK / ("input.glb" if data[:4] == b"glTF" else "input.gltf")
    path.write_bytes(data)
    try:
        check_rig(blendcore.formats.gltf.read_gltf(path))
    except (ValueError, FileNotFoundError):
        return
    finally:
        path.unlink()


def one_usd(data: bytes):
    import blendcore.formats.usd
    path = WORK / "input.usda"
    path.write_bytes(data)
    try:
        check_rig(blendcore.formats.usd.read_usd(path))
    except (ValueError, FileNotFoundError):
        return


def one_weights(data: bytes):
    path = WORK / "weights.csv"
    path.write_bytes(data)
    try:
        curves = blendcore.animation.weight_curves.read_weight_curves(path, clip=bool(data[-1:] == b"\n"))
        animation, _ = curves.match(curves.names, clip=True)
    except (ValueError, FileNotFoundError):
        return
    assert np.isfinite(animation.weights).all() and animation.weights.min() >= 0 and animation.weights.max() <= 1


def one_markers(data: bytes):
    path = WORK / "markers.csv"
    path.write_bytes(data)
    try:
        take = blendcore.animation.marker_takes.read_markers(path, units="mm" if data[:5].lower() == b"frame" else None)
    except (ValueError, FileNotFoundError):
        return
    assert not np.isinf(take.positions).any(), "inf position returned"
    take.missing_report()


def one_animation(data: bytes):
    path = WORK / ("animation.glb" if data[:4] == b"glTF" else "animation.gltf")
    path.write_bytes(data)
    try:
        animation = blendcore.formats.gltf_animation.read_gltf_animation(path)
    except (ValueError, FileNotFoundError):
        return
    finally:
        path.unlink()
    assert np.isfinite(animation.weights).all(), "non-finite weight returned"


TARGETS = {"obj": one_obj, "obj_folder": one_obj_folder, "gltf": one_gltf, "usd": one_usd, "weights": one_weights,
           "markers": one_markers, "animation": one_animation}


def main():
    if len(sys.argv) < 2 or sys.argv[1] not in TARGETS:
        sys.exit(f"usage: {sys.argv[0]} {'|'.join(TARGETS)} [CORPUS] [libFuzzer flags]")
    name = sys.argv.pop(1)
    if name == "usd":
        try:
            import pxr  # noqa: F401
        except ImportError:
            print("fuzz_python_readers: usd-core is not installed; the USD target is skipped")
            return
    target = TARGETS[name]
    atheris.Setup(sys.argv, lambda data: target(bytes(data)))
    atheris.Fuzz()


if __name__ == "__main__":
    main()
