#!/usr/bin/env bash
# Sets up everything (scripts/setup.sh --test) and runs the whole test suite:
#   1. the C++ library and its GoogleTest tests under ctest;
#   2. `cmake --install` into build/install and a consumer project built against it;
#   3. the Python tests under pytest;
#   4. every further check in scripts/checks/*.sh, in name order.
# Each stage prints its wall time when it ends, and a table of all of them is printed at the
# end (also after a failure, naming the stage that failed).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

stage_name=""
stage_start=$SECONDS
stage_times=()
# stage NAME: ends the running stage (recording its time) and starts NAME ("" starts none)
stage() {
  if [ -n "$stage_name" ]; then
    local took=$((SECONDS - stage_start))
    stage_times+=("$(printf '%6d s  %s' "$took" "$stage_name")")
    echo "== $stage_name: $took s"
  fi
  stage_name="$1"
  stage_start=$SECONDS
  if [ -n "$1" ]; then echo "== $1"; fi
}
print_stage_times() {
  local status=$?
  local failed="$stage_name"
  stage ""
  echo "== stage times (wall clock)"
  printf '%s\n' "${stage_times[@]}"
  printf '%6d s  total\n' "$SECONDS"
  if [ "$status" != 0 ]; then echo "== FAILED in stage: $failed"; fi
}
trap print_stage_times EXIT

stage "set-up (scripts/setup.sh --test)"
scripts/setup.sh --test
# shellcheck disable=SC1091
. .venv/bin/activate
jobs=$(nproc)

stage "C++ library and tests (ctest)"
cmake -S . -B build/cpp -G Ninja -DCMAKE_BUILD_TYPE=Release -DBLENDCORE_BUILD_TESTS=ON \
      -DCMAKE_INSTALL_PREFIX="$root/build/install"
cmake --build build/cpp -j "$jobs"
ctest --test-dir build/cpp --output-on-failure -j "$jobs"

stage "installed CMake package and a consumer project"
rm -rf build/install build/consumer
cmake --install build/cpp
cmake -S examples/cpp_consumer -B build/consumer -G Ninja -DCMAKE_PREFIX_PATH="$root/build/install"
cmake --build build/consumer
build/consumer/blendcore_consumer data/sample/source_face.obj data/sample/reference/jawOpen.obj \
  data/sample/reference/neutral.obj

stage "Python tests (pytest)"
python -m pytest

shopt -s nullglob
for check in scripts/checks/*.sh; do
  stage "$check"
  bash "$check"
done
stage ""
echo "== all tests passed"
