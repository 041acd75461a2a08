#!/usr/bin/env bash
# Installs what blendcore needs on a Debian 12 machine and builds the Python package into
# .venv. Run as root (or with sudo available). Idempotent: a second run only rebuilds.
#   scripts/setup.sh          the library and its runtime dependencies
#   scripts/setup.sh --test   also the test dependencies (libigl, pytest, pymeshlab, GoogleTest,
#                             bpy and the libraries it loads, auditwheel and patchelf)
set -euo pipefail
cd "$(dirname "$0")/.."

with_tests=0
[ "${1:-}" = "--test" ] && with_tests=1

packages=(build-essential git python3 python3-dev python3-venv libeigen3-dev libopenmesh-dev
          libmetis-dev)
# the system OpenGL libraries that pymeshlab (requirements-test.txt: it re-makes data/sample/new_head.obj
# in tests/python/test_new_head.py) links against; its wheel bundles the rest. bpy (Blender as a
# module) loads the X11/GL client libraries even headless; auditwheel (the self-contained wheel
# test) runs patchelf from PyPI and needs nothing more.
[ "$with_tests" = 1 ] && packages+=(libgtest-dev libgl1 libopengl0 libsm6 libice6 libx11-6 libxext6
                                    libxfixes3 libxi6 libxkbcommon0 libxrender1)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  echo "setup: installing Debian packages: ${missing[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  echo "setup: creating .venv"
  python3 -m venv .venv
fi
# shellcheck disable=SC1091
. .venv/bin/activate
python -m pip install -q --upgrade pip
python -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" "cmake>=3.18" ninja numpy scipy
if [ "$with_tests" = 1 ]; then
  python -m pip install -q -r requirements-test.txt
fi
echo "setup: building and installing blendcore into .venv"
python -m pip install -q --no-build-isolation ".[preview]"   # matplotlib for the previews
