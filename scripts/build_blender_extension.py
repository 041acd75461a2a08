#!/usr/bin/env python3
"""Build the blendcore Blender extension zip, installable into a stock Blender 4.2+ from
Preferences > Get Extensions > (menu) Install from Disk, with no compiler and no system package.

    python scripts/build_blender_extension.py [--wheel WHEEL] [--output-dir DIR]

The zip (``DIR/blendcore-<version>-linux_x64.zip``, default DIR build/blender_extension) holds:

* ``__init__.py`` (packaging/blender_extension/__init__.py), which forwards ``register`` and
  ``unregister`` to :mod:`blendcore.blender`;
* ``blender_manifest.toml`` (written here, fields documented in docs/user_guide.md);
* ``wheels/``: the self-contained blendcore wheel (scripts/build_wheel.sh, run here unless
  ``--wheel`` names one: OpenMesh and METIS are inside it, and the shipped reference rig
  ``blendcore/data/ict_reference.npz`` that "Add ARKit Shape Keys" uses, checked here) and the wheels of blendcore's
  run-time dependencies that Blender lacks (those of pyproject.toml's ``dependencies``, and
  theirs, downloaded from PyPI by pip for CPython 3.11 on manylinux x86-64). NumPy is left
  out: Blender bundles it, and a second copy would shadow Blender's. SciPy is held below 1.16
  so that its wheel accepts NumPy >= 1.23.5, older than any NumPy Blender 4.2+ ships.

Blender installs the bundled wheels itself; it resolves no dependencies, which is why every one
is listed. The wheels are CPython 3.11 builds for Linux x86-64, so the manifest says
``platforms = ["linux-x64"]`` and ``blender_version_max = "5.1.0"`` (Blender 4.2 to 5.0 run
Python 3.11). Prints the zip's path as its last line; the downloaded wheels stay in
``DIR/dependency-wheels`` (emptied at every run).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PYTHON_VERSION = "3.11"
PLATFORMS = ["manylinux_2_34_x86_64", "manylinux_2_28_x86_64", "manylinux_2_17_x86_64", "manylinux2014_x86_64"]
BLENDER_PROVIDES = {"numpy"}
#: Extra bounds on dependencies inside Blender (name -> requirement replacing pyproject's).
BLENDER_BOUNDS = {"scipy": "scipy>=1.11,<1.16"}
#: Package data the add-on needs inside the blendcore wheel: the shipped reference rig
#: (``bc.reference_rig("ict")``, what "Add ARKit Shape Keys" transfers) and ICT's named landmarks.
SHIPPED_DATA = ("blendcore/data/ict_reference.npz", "blendcore/ict_landmarks.txt")
#: The NumPy the dependencies are resolved against (bpy 4.2 to 4.5's; it is not bundled).
RESOLVE_WITH = "numpy==1.26.4"


def requirement_name(requirement: str) -> str:
    """The normalized project name of a PEP 508 requirement (``"scipy>=1.9"`` -> ``"scipy"``)."""
    return re.split(r"[\s<>=!~\[;(]", requirement.strip(), maxsplit=1)[0].lower().replace("_", "-")


def wheel_project(filename: str) -> str:
    """The normalized project name of a wheel file name."""
    return filename.split("-", 1)[0].lower().replace("_", "-")


def manifest_text(project: dict, wheels: list) -> str:
    """The blender_manifest.toml of the extension (schema 1.0.0)."""
    def quoted(text: str) -> str:
        return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'

    wheel_lines = "".join(f"  {quoted('./wheels/' + name)},\n" for name in wheels)
    return (
        'schema_version = "1.0.0"\n'
        'id = "blendcore"\n'
        f"version = {quoted(project['version'])}\n"
        'name = "blendcore"\n'
        'tagline = "Transfer facial shape keys onto a new character mesh"\n'
        'maintainer = "blendcore developers"\n'
        'type = "add-on"\n'
        'website = "https://github.com/blendcore/blendcore"\n'
        'tags = ["Animation", "Mesh", "Rigging"]\n'
        'blender_version_min = "4.2.0"\n'
        '# The bundled wheels are CPython 3.11 builds: Blender 4.2 to 5.0.\n'
        'blender_version_max = "5.1.0"\n'
        'license = ["SPDX:MIT"]\n'
        'copyright = ["2026 blendcore developers"]\n'
        'platforms = ["linux-x64"]\n'
        f"wheels = [\n{wheel_lines}]\n"
        "\n[permissions]\n"
        '# Animate Shape Keys from a Take reads the file the user picks\n'
        'files = "Read motion takes (CSV, glTF, USD) onto shape keys"\n'
    )


def build_wheel() -> Path:
    env = {**os.environ, "PYTHON": os.environ.get("PYTHON", sys.executable)}
    out = subprocess.run(["bash", str(REPO / "scripts" / "build_wheel.sh")], cwd=REPO, env=env, check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    return Path(out.strip().splitlines()[-1]).resolve()


def download_dependencies(requirements: list, folder: Path) -> list:
    """pip-download the wheels of ``requirements`` (and their dependencies) for CPython 3.11 on
    manylinux x86-64 into the emptied ``folder``; returns their paths, NumPy's left out."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    command = [sys.executable, "-m", "pip", "download", "--quiet", "--only-binary=:all:", "--dest", str(folder),
               "--python-version", PYTHON_VERSION, "--implementation", "cp", "--abi", "cp311", "--abi", "abi3",
               "--abi", "none"]
    for platform in PLATFORMS:
        command += ["--platform", platform]
    subprocess.run([*command, *requirements, RESOLVE_WITH], check=True, stdout=sys.stderr)
    return sorted(p for p in folder.glob("*.whl") if wheel_project(p.name) not in BLENDER_PROVIDES)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--wheel", type=Path, help="a blendcore wheel from scripts/build_wheel.sh (default: build one)")
    parser.add_argument("--output-dir", type=Path, default=REPO / "build" / "blender_extension")
    args = parser.parse_args(argv)

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    wheel = args.wheel.resolve() if args.wheel else build_wheel()
    if not wheel.is_file() or not re.match(rf"blendcore-{re.escape(project['version'])}-cp311-cp311-manylinux_",
                                           wheel.name):
        raise SystemExit(f"build_blender_extension: {wheel}: expected the repaired blendcore "
                         f"{project['version']} wheel for CPython 3.11 (blendcore-{project['version']}-cp311-cp311-"
                         "manylinux_*.whl from scripts/build_wheel.sh)")
    missing = [name for name in SHIPPED_DATA if name not in zipfile.ZipFile(wheel).namelist()]
    if missing:
        raise SystemExit(f"build_blender_extension: {wheel.name} lacks {', '.join(missing)} (package data the "
                         "add-on needs): rebuild the wheel")
    requirements = [BLENDER_BOUNDS.get(requirement_name(r), r) for r in project["dependencies"]
                    if requirement_name(r) not in BLENDER_PROVIDES]
    dependencies = download_dependencies(requirements, args.output_dir / "dependency-wheels")
    wheels = [wheel, *dependencies]

    args.output_dir.mkdir(parents=True, exist_ok=True)
    target = args.output_dir / f"blendcore-{project['version']}-linux_x64.zip"
    partial = target.with_suffix(".zip.partial")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("blender_manifest.toml", manifest_text(project, [w.name for w in wheels]))
        archive.write(REPO / "packaging" / "blender_extension" / "__init__.py", "__init__.py")
        for path in wheels:
            archive.write(path, f"wheels/{path.name}", compress_type=zipfile.ZIP_STORED)  # already compressed
    partial.replace(target)  # atomic: a failed build leaves no half zip
    for path in wheels:
        print(f"  bundled {path.name}", file=sys.stderr)
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
