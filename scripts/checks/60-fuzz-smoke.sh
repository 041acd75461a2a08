#!/usr/bin/env bash
# Fuzz smoke run (issue 6), about 70 seconds of fuzzing in all:
#   * libFuzzer + ASan/UBSan on blendcore::read_mesh for each C++ reader (obj, ply, off, stl),
#     12 s each, seeded from fuzz/corpus and the crash regressions in fuzz/regressions;
#   * atheris on the pure-Python readers (OBJ file, OBJ folder, glTF; USD when usd-core is
#     installed; weight-curve and marker CSVs and glTF animation), 3 s each (21 s in all).
# Any crash, sanitizer report, uncaught exception, hang (> 10 s per input) or memory beyond
# 2 GiB fails the C++ part, and any finding in the Python part fails it too
# (BLENDCORE_FUZZ_PYTHON=report only reports them; past findings: fuzz/regressions-python/).
# Run from the repository root with .venv active (scripts/test.sh does both). Installs clang
# and libclang-rt-14-dev (for -fsanitize=fuzzer) and atheris when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."

build=${BLENDCORE_FUZZ_BUILD:-build/fuzz}
seconds=${BLENDCORE_FUZZ_SECONDS:-12}

have_libfuzzer() {
  command -v clang++ > /dev/null || return 1
  local probe
  probe=$(mktemp -d)
  printf 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }\n' \
    > "$probe/p.cpp"
  clang++ -fsanitize=fuzzer,address "$probe/p.cpp" -o "$probe/p" > /dev/null 2>&1
  local rc=$?
  rm -rf "$probe"
  return $rc
}
if ! have_libfuzzer; then
  sudo=""
  [ "$(id -u)" = 0 ] || sudo="sudo"
  echo "fuzz-smoke: installing clang and libclang-rt-14-dev"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
    clang libclang-rt-14-dev > /dev/null
fi

CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DBLENDCORE_BUILD_TESTS=OFF -DBLENDCORE_BUILD_PYTHON=OFF -DBLENDCORE_BUILD_FUZZERS=ON > /dev/null
cmake --build "$build" --target fuzz_read_obj fuzz_read_ply fuzz_read_off fuzz_read_stl

status=0
for format in obj ply off stl; do
  corpus="$build/corpus-$format"
  rm -rf "$corpus" && mkdir -p "$corpus"
  cp fuzz/corpus/"$format"/* "$corpus"/
  cp fuzz/regressions/*."$format" "$corpus"/ 2> /dev/null || true
  log="$build/fuzz-$format.log"
  if "$build/fuzz/fuzz_read_$format" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
      -max_len=8192 -dict="fuzz/$format.dict" -print_final_stats=1 \
      -artifact_prefix="$build/crash-$format-" "$corpus" > "$log" 2>&1; then
    echo "fuzz-smoke: read_mesh .$format: $(grep -o 'number_of_executed_units: [0-9]*' "$log" \
      | grep -o '[0-9]*') executions in ${seconds} s, no findings"
  else
    echo "fuzz-smoke: read_mesh .$format: FINDING (log $log, input $build/crash-$format-*)"
    grep -E "ERROR|SUMMARY|contract|Assertion|uncaught|terminate" "$log" | head -5 || true
    status=1
  fi
done

# ---- Python readers (atheris) ------------------------------------------------------------
in_venv=$(python -c 'import sys; print(int(sys.prefix != sys.base_prefix))' 2> /dev/null || echo 0)
if ! python -c "import atheris" 2> /dev/null; then
  if [ "$in_venv" = 1 ]; then  # never into a system Python
    python -m pip install -q atheris || echo "fuzz-smoke: atheris could not be installed"
  fi
fi
if ! python -c "import blendcore.formats.gltf, blendcore.formats.obj_folder" 2> /dev/null; then
  echo "fuzz-smoke: the blendcore package with its rig readers is not importable; Python readers not fuzzed"
elif python -c "import atheris" 2> /dev/null; then
  py_corpus="$build/corpus-python"
  rm -rf "$py_corpus" && mkdir -p "$py_corpus/obj" "$py_corpus/gltf" "$py_corpus/weights" "$py_corpus/markers" \
    "$py_corpus/animation"
  cp fuzz/corpus/obj/* "$py_corpus/obj/"
  python - "$py_corpus" <<'PY'
import sys
import numpy as np
from blendcore.animation import ShapeAnimation
from blendcore.formats.gltf import write_gltf
from blendcore.rig import BlendshapeSet
corpus = sys.argv[1]
V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0.5]], float)
rig = BlendshapeSet(V, [3, 3], [0, 1, 2, 1, 3, 2], ["a"], (V + 0.1)[None])
write_gltf(f"{corpus}/gltf/seed.gltf", rig)
write_gltf(f"{corpus}/gltf/seed.glb", rig)
animation = ShapeAnimation([[0.0], [0.5], [1.0]], ["a"], 30, start_frame=2)
write_gltf(f"{corpus}/animation/seed.gltf", rig, animation=animation)
write_gltf(f"{corpus}/animation/seed.glb", rig, animation=animation)
seeds = {
    "weights/plain.csv": "frame,jawOpen,eyeBlink_L\n0,0.5,0.1\n1,0.6,0.2\n3,0.1,0\n",
    "weights/timed.csv": "time,jawOpen\n0.0,0.1\n0.0333333,0.2\n0.0666667,0.3\n",
    "weights/live_link.csv": "Timecode,BlendShapeCount,EyeBlinkLeft,JawOpen,HeadYaw,HeadPitch,HeadRoll\n"
                             "12:00:00:58.500,61,0.1,0.2,0.1,0.2,0.3\n12:00:00:59.000,61,0.1,0.2,0.1,0.2,0.3\n"
                             "12:00:01:00.000,61,0.1,0.2,0.1,0.2,0.3\n",
    "markers/vicon.csv": "Trajectories\n100\n,,A,,,B,,\nFrame,Sub Frame,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm\n"
                         "1,0,1,2,3,4,5,6\n2,0,,,,4,5,6\n",
    "markers/optitrack.csv": "Format Version,1.23,Export Frame Rate,120,Length Units,Meters\n\n,Type,Marker,Marker,Marker\n"
                             ",Name,A,A,A\n,ID,1,1,1\n,,Position,Position,Position\nFrame,Time (Seconds),X,Y,Z\n"
                             "0,0,1,2,3\n1,0.1,1,2,3\n",
    "markers/plain.csv": "frame,a_x,a_y,a_z\n0,1,2,3\n1,,,\n",
}
for name, text in seeds.items():
    with open(f"{corpus}/{name}", "w") as f:
        f.write(text)
PY
  py_status=0
  for target in obj:obj obj_folder:obj gltf:gltf usd:gltf weights:weights markers:markers animation:animation; do
    name=${target%%:*}
    log="$build/fuzz-python-$name.log"
    if python fuzz/fuzz_python_readers.py "$name" "$py_corpus/${target#*:}" -max_total_time=3 \
        -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$build/crash-python-$name-" > "$log" 2>&1; then
      echo "fuzz-smoke: python $name: $(grep -o 'number_of_executed_units: [0-9]*' "$log" \
        | grep -o '[0-9]*' || echo 0) executions, no findings $(grep -o 'usd-core is not installed.*' "$log" || true)"
    else
      echo "fuzz-smoke: python $name: FINDING (log $log):" \
        "$(grep -E '^[A-Za-z]*(Error|Exception):' "$log" | head -1)"
      py_status=1
    fi
  done
  if [ "$py_status" != 0 ] && [ "${BLENDCORE_FUZZ_PYTHON:-strict}" = strict ]; then status=1; fi
else
  echo "fuzz-smoke: atheris unavailable (activate the project's .venv), Python readers not fuzzed"
fi

exit $status
