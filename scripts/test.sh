#!/usr/bin/env bash
# Sets up everything (scripts/setup.sh --test) and runs the whole test suite:
#   1. the C++ library and its GoogleTest tests under ctest;
#   2. `cmake --install` into build/install and a consumer project built against it;
#   3. the Python tests under pytest;
#   4. every further check in scripts/checks/*.sh, in name order.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

scripts/setup.sh --test
# shellcheck disable=SC1091
. .venv/bin/activate
jobs=$(nproc)

echo "== C++ library and tests (ctest)"
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release -DBLENDCORE_BUILD_TESTS=ON \
      -DCMAKE_INSTALL_PREFIX="$root/build/install"
cmake --build build/cpp -j "$jobs"
ctest --test-dir build/cpp --output-on-failure -j "$jobs"

echo "== installed CMake package and a consumer project"
rm -rf build/install build/consumer
cmake --install build/cpp
cmake -S examples/cpp_consumer -B build/consumer -G Ninja -DCMAKE_PREFIX_PATH="$root/build/install"
cmake --build build/consumer
build/consumer/blendcore_consumer data/sample/source_face.obj data/sample/reference/jawOpen.obj \
  data/sample/reference/neutral.obj

echo "== Python tests (pytest)"
python -m pytest

shopt -s nullglob
for check in scripts/checks/*.sh; do
  echo "== $check"
  bash "$check"
done
echo "== all tests passed"
