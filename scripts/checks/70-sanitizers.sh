#!/usr/bin/env bash
# Sanitizer builds (issue 6), each in its own build directory:
#   1. AddressSanitizer + UndefinedBehaviorSanitizer: the library and every C++ test under
#      ctest, halting on the first report (leaks included);
#   2. the Python module built in the same ASan + UBSan directory (the library objects are
#      reused), and the core part of the Python tests run against it with libasan preloaded
#      (leak detection off: CPython keeps its interned objects until exit);
#   3. ThreadSanitizer: tests/cpp/test_concurrency.cpp (8 threads share one
#      StructureAwareTransfer, and read/write meshes, results bit-identical to a serial run)
#      and tests/cpp/linalg/test_split_solve.cpp (one solve split over a team of threads: barriers,
#      the row blocks' progress counters, concurrent callers with their own teams).
# GCC's sanitizer runtimes come with Debian's g++ (libasan8, libubsan1, libtsan2): nothing is
# installed. Run from the repository root (scripts/test.sh does).
set -euo pipefail
cd "$(dirname "$0")/../.."

jobs=$(nproc)
# BLENDCORE_SANITIZERS=address or =thread runs one half (default: both).
which=${BLENDCORE_SANITIZERS:-address,thread}
root=${BLENDCORE_SANITIZER_BUILD_ROOT:-build}
# -g1: line tables and function names, all that the sanitizers' stack traces print; full -g
# (variables, types) made the ASan build 2.6x slower to compile (marker_retargeter.cpp alone
# 163 s against 63 s) and nothing here reads it.
common="-O1 -g1 -fno-omit-frame-pointer"

if [[ $which == *address* ]]; then
  echo "sanitizers: ASan + UBSan build of the library and the C++ tests ($root/asan)"
  cmake -S . -B "$root/asan" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBLENDCORE_BUILD_TESTS=ON \
    -DBLENDCORE_BUILD_PYTHON=ON -Dpybind11_DIR="$(python -m pybind11 --cmakedir)" \
    -DPython_EXECUTABLE="$(command -v python)" \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$common -fsanitize=address,undefined -fno-sanitize-recover=all" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_SHARED_LINKER_FLAGS="-fsanitize=address,undefined" \
    -DCMAKE_MODULE_LINKER_FLAGS="-fsanitize=address,undefined" > /dev/null
  cmake --build "$root/asan" -j "$jobs"
  ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
    ctest --test-dir "$root/asan" --output-on-failure -j "$jobs"

  echo "sanitizers: the core Python tests against the ASan + UBSan module"
  package="$(cd "$root/asan" && pwd)/python-package"  # absolute: compared with __file__ below
  rm -rf "$package" && mkdir -p "$package"
  cp -r python/blendcore "$package/blendcore"
  cp "$root"/asan/_core*.so "$package/blendcore/"
  asan_python() {
    # libstdc++ too: python does not link it, and ASan must find the real __cxa_throw.
    LD_PRELOAD="$(g++ -print-file-name=libasan.so) $(g++ -print-file-name=libstdc++.so)" \
    PYTHONMALLOC=malloc PYTHONPATH="$package" \
    ASAN_OPTIONS=halt_on_error=1:abort_on_error=1:detect_leaks=0 \
    UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 python "$@"
  }
  # The tests must import this build, not the one installed in the environment.
  if ! asan_python -c "import blendcore, sys; sys.exit(0 if blendcore.__file__.startswith('$package') else 1)"; then
    echo "sanitizers: the tests would not import the ASan build in $package" >&2
    exit 1
  fi
  asan_python -m pytest -q -p no:cacheprovider tests/python/test_gradient_operator.py \
      tests/python/test_cdf_table.py tests/python/test_structure_aware_transfer.py \
      tests/python/test_transfer_error.py tests/python/test_mesh_io.py tests/python/test_bad_input.py \
      tests/python/test_fast_paths.py tests/python/test_deformation_transfer.py \
      tests/python/test_expression_cloning.py
fi

if [[ $which == *thread* ]]; then
  echo "sanitizers: ThreadSanitizer build of test_concurrency and test_split_solve ($root/tsan)"
  cmake -S . -B "$root/tsan" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBLENDCORE_BUILD_TESTS=ON \
    -DBLENDCORE_BUILD_PYTHON=OFF \
    -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$common -fsanitize=thread" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=thread" > /dev/null
  cmake --build "$root/tsan" -j "$jobs" --target test_concurrency test_split_solve
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 "$root/tsan"/tests/cpp/test_concurrency
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1 "$root/tsan"/tests/cpp/test_split_solve
fi
echo "sanitizers: no reports"
