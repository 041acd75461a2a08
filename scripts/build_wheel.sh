#!/usr/bin/env bash
# Builds a self-contained blendcore wheel: compiles the C++ core and the bindings into a wheel
# (pip wheel, scikit-build-core, no build isolation) and repairs it with auditwheel, which copies
# the shared libraries the module links that are not part of the manylinux base (OpenMesh's
# libOpenMeshCore, METIS's libmetis and whatever they link) into blendcore.libs/ inside the
# wheel and points the module's RPATH at them. The result installs and runs on any Linux with
# glibc >= the tag's version (manylinux_2_34_x86_64 on Debian 12) and needs no Debian package.
#
#   scripts/build_wheel.sh [OUT_DIR]      default OUT_DIR: build/wheel
#
# Prints the repaired wheel's path as its last line. Needs, in the Python that runs it
# ($PYTHON, default: python3 on PATH, e.g. an activated .venv): scikit-build-core, pybind11,
# cmake, ninja, auditwheel and patchelf (`pip install -r requirements-test.txt` and
# scripts/setup.sh install them), and the C++ dependencies (libeigen3-dev, libopenmesh-dev,
# libmetis-dev). The compile step is incremental: scikit-build-core keeps its CMake build in
# build/<wheel tag>/, so a second run after a Python-only change takes seconds.
# BLENDCORE_WHEEL_PLAT picks auditwheel's --plat (default: auto, the best tag the wheel passes).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
out=${1:-build/wheel}
plat=${BLENDCORE_WHEEL_PLAT:-auto}

for module in scikit_build_core pybind11 auditwheel; do
  if ! "$python" -c "import $module" 2>/dev/null; then
    echo "build_wheel: $python lacks $module: pip install -r requirements-test.txt" >&2
    exit 1
  fi
done
command -v patchelf >/dev/null || [ -x "$(dirname "$("$python" -c 'import sys; print(sys.executable)')")/patchelf" ] || {
  echo "build_wheel: patchelf not found: pip install patchelf" >&2; exit 1; }
# auditwheel runs patchelf from PATH: the Python's own bin folder first (a venv's patchelf).
PATH="$(dirname "$("$python" -c 'import sys; print(sys.executable)')"):$PATH"

raw="$out/unrepaired"
rm -rf "$raw"
mkdir -p "$raw" "$out"
# The licences of the libraries auditwheel will bundle travel in the wheel's .dist-info/licenses/
# (BSD-3-Clause and Apache-2.0 ask for their notices with binary copies): the Debian packages'
# copyright files, which name every licence in those libraries.
licenses=build/wheel-licenses
rm -rf "$licenses"
mkdir -p "$licenses"
for package in libopenmesh-dev libmetis5; do
  if [ -f "/usr/share/doc/$package/copyright" ]; then
    cp "/usr/share/doc/$package/copyright" "$licenses/${package%-dev}.copyright"
  fi
done
echo "build_wheel: compiling (pip wheel, ${CMAKE_BUILD_PARALLEL_LEVEL:-2} jobs)" >&2
CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2} \
  "$python" -m pip wheel --no-build-isolation --no-deps -q -w "$raw" \
  -C "wheel.license-files=LICEN[CS]E*;COPYING*;NOTICE*;$licenses/*" .
wheel=$(ls "$raw"/blendcore-*.whl)
echo "build_wheel: repairing $wheel (auditwheel, --plat $plat)" >&2
rm -f "$out"/blendcore-*.whl
"$python" -m auditwheel repair --plat "$plat" -w "$out" "$wheel" >&2
rm -rf "$raw"
ls "$out"/blendcore-*.whl
