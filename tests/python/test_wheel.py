"""The self-contained wheel of scripts/build_wheel.sh: repaired by auditwheel, installed into a
fresh venv (no system site-packages, no PYTHONPATH, run from outside the repository), its
compiled module resolves OpenMesh and METIS inside the wheel's blendcore.libs/ (ldd), and the
installed ``blendcore`` command transfers the sample rig, giving what the API gives here."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import blendcore as bc
from conftest import SAMPLE
from wheel_build import installed_site_packages, repaired_wheel


def _clean_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LD_LIBRARY_PATH", "VIRTUAL_ENV")}
    return env


@pytest.fixture(scope="module")
def wheel() -> Path:
    return repaired_wheel()


@pytest.fixture(scope="module")
def venv(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel (and its dependencies from the package index) installed."""
    root = tmp_path_factory.mktemp("wheel-venv")
    subprocess.run([sys.executable, "-m", "venv", str(root)], check=True, env=_clean_env())
    python = root / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", str(wheel)],
                   check=True, env=_clean_env(), cwd=root)
    return root


def test_the_wheel_is_manylinux_and_bundles_openmesh_and_metis(wheel):
    assert wheel.name.startswith(f"blendcore-{bc.__version__}-cp311-cp311-manylinux_"), wheel.name
    names = zipfile.ZipFile(wheel).namelist()
    libs = [n for n in names if n.startswith("blendcore.libs/")]
    assert any(Path(n).name.startswith("libOpenMeshCore") for n in libs), libs
    assert any(Path(n).name.startswith("libmetis") for n in libs), libs
    assert sum(n.startswith("blendcore/_core") and n.endswith(".so") for n in names) == 1
    assert "blendcore/blender/operator.py" in names  # the Blender add-on travels in the wheel
    assert "blendcore/ict_landmarks.txt" in names  # package data: ICT's named landmarks
    assert "blendcore/data/ict_reference.npz" in names  # package data: the shipped reference rig ("ict")
    # The bundled libraries' notices (BSD-3-Clause, Apache-2.0) travel with them.
    notices = {Path(n).name: zipfile.ZipFile(wheel).read(n).decode() for n in names if n.endswith(".copyright")}
    assert "BSD" in notices["libopenmesh.copyright"] and "RWTH" in notices["libopenmesh.copyright"]
    assert "Apache-2.0" in notices["libmetis5.copyright"]


def test_ldd_resolves_openmesh_and_metis_inside_the_wheel(venv):
    site = installed_site_packages(venv / "bin" / "python")
    (core,) = (site / "blendcore").glob("_core*.so")
    ldd = subprocess.run(["ldd", str(core)], check=True, stdout=subprocess.PIPE, text=True,
                         env=_clean_env()).stdout
    resolved = {}
    for line in ldd.splitlines():
        if "=>" in line:
            name, _, rest = line.strip().partition("=>")
            resolved[name.strip()] = rest.strip().split(" (")[0]
    assert "not found" not in ldd, ldd
    for library in ("libOpenMeshCore", "libmetis"):
        matches = {n: p for n, p in resolved.items() if n.startswith(library)}
        assert len(matches) == 1, f"{library} in ldd output:\n{ldd}"
        (path,) = matches.values()
        assert Path(path).resolve().parent == (site / "blendcore.libs").resolve(), f"{library} -> {path}"


def _run_cli(venv: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(venv / "bin" / "blendcore"), *args], env=_clean_env(), cwd=cwd,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_the_installed_package_is_the_wheels(venv, tmp_path):
    where = subprocess.run([str(venv / "bin" / "python"), "-c", "import blendcore; print(blendcore.__file__)"],
                           check=True, stdout=subprocess.PIPE, text=True, env=_clean_env(), cwd=tmp_path).stdout
    assert Path(where.strip()).resolve().is_relative_to(venv.resolve()), where


def test_the_installed_cli_transfers_the_sample(venv, tmp_path):
    reference = bc.read_blendshapes(SAMPLE / "reference")
    source = bc.read_blendshapes(SAMPLE / "source_face.obj")

    done = _run_cli(venv, tmp_path, "transfer", str(SAMPLE / "reference"), str(SAMPLE / "source_face.obj"),
                    "-o", "out.glb")
    assert done.returncode == 0, done.stderr
    assert "wrote 5 shapes to out.glb" in done.stdout
    glb = bc.read_blendshapes(tmp_path / "out.glb")
    assert glb.names == reference.names and glb.vertex_count == source.vertex_count

    # The numbers, through the OBJ folder (whose coordinates are the rig's own, in any unit
    # policy), against this session's blendcore computed independently here.
    done = _run_cli(venv, tmp_path, "transfer", str(SAMPLE / "reference"), str(SAMPLE / "source_face.obj"),
                    "-o", "out_obj", "--method", "structure-aware")   # the default is contact-aware
    assert done.returncode == 0, done.stderr
    written = bc.read_blendshapes(tmp_path / "out_obj")
    solver = bc.StructureAwareTransfer(source.neutral, source.triangles, lam=1.0)
    expected = solver.transfer_many(reference.targets, reference_neutral=reference.neutral)
    assert sorted(written.names) == sorted(reference.names)
    size = np.linalg.norm(source.neutral.max(0) - source.neutral.min(0))
    for name in reference.names:
        np.testing.assert_allclose(written[name], expected[reference.names.index(name)], rtol=0,
                                   atol=1e-6 * size, err_msg=name)
    moved = np.linalg.norm(expected - source.neutral, axis=2).max()
    assert moved > 1e-3 * size  # the shapes really move: the comparison is not of neutrals
