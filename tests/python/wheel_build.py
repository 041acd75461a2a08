"""Builds the self-contained blendcore wheel (scripts/build_wheel.sh) once per test session,
for test_wheel.py and test_blender_addon.py (the extension zip bundles it).

The compile is incremental (scikit-build-core's build/<wheel tag>/, shared with
``pip install .`` in scripts/setup.sh), so after setup.sh the build is mostly auditwheel's
repair. The wheel lands in build/wheel/ of the repository.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
WHEEL_DIR = REPO / "build" / "wheel"


@functools.lru_cache(maxsize=None)
def repaired_wheel() -> Path:
    """The path of the repaired wheel, built by this session's first call."""
    env = {**os.environ, "PYTHON": sys.executable}
    env.pop("PYTHONPATH", None)
    done = subprocess.run(["bash", str(REPO / "scripts" / "build_wheel.sh"), str(WHEEL_DIR)], cwd=REPO, env=env,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(f"scripts/build_wheel.sh failed ({done.returncode}):\n{done.stderr[-4000:]}")
    return Path(done.stdout.strip().splitlines()[-1]).resolve()


def installed_site_packages(python: Path) -> Path:
    """The site-packages folder of the venv whose interpreter is ``python``."""
    out = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['platlib'])"],
                         check=True, stdout=subprocess.PIPE, text=True).stdout
    return Path(out.strip())
