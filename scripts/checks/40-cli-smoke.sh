#!/usr/bin/env bash
# Smoke test of the installed `blendcore` console script on the shipped sample: transfer to
# every rig format, read each result back with `info`, and render a preview. Run by
# scripts/test.sh from the repository root with .venv active.
set -euo pipefail
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT

blendcore --version
blendcore --help > /dev/null
for target in "$out/rig" "$out/rig.glb" "$out/rig.gltf" "$out/rig.usda" "$out/rig.usdc"; do
  blendcore transfer data/sample/reference data/sample/source_face.obj -o "$target"
  blendcore info "$target" | grep -q "shapes          5"
done
blendcore preview "$out/rig.glb" --compare data/sample/reference --displacement -o "$out/preview.png"
test -s "$out/preview.png"
# a head of another topology: the correspondence is fitted, saved, reused and shown
blendcore correspond data/sample/reference data/sample/new_head.obj -o "$out/corr.npz"
blendcore transfer data/sample/reference data/sample/new_head.obj -o "$out/head.glb" --correspondence "$out/corr.npz"
blendcore info "$out/head.glb" | grep -q "vertices        7911"
blendcore preview data/sample/new_head.obj --correspondence "$out/corr.npz" -o "$out/fit.png"
test -s "$out/fit.png"
blendcore transfer data/sample/reference data/sample/source_face.obj -o "$out/paper.glb" --method structure-aware
# bad input: exit code 1 and one line naming the file
set +e
blendcore info "$out/missing.obj" 2> "$out/err.txt"
rc=$?
set -e
test "$rc" = 1 && grep -q "missing.obj" "$out/err.txt"
echo "cli smoke: ok"
