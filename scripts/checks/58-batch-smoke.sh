#!/usr/bin/env bash
# The rig factory (issue 22) both ways, the local process pool (the default) and a Dask
# LocalCluster (blendcore[dask], installed by requirements-test.txt), on the shipped sample: a
# head of the reference's topology, the remeshed sample head (a fit) and a missing head (a row of
# the report), so each run must exit 3 with two heads done. The tests (tests/python/test_batch*.py)
# check the details; this is the command as a user runs it. Run by scripts/test.sh with .venv active.
set -euo pipefail
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for engine in "--workers 2" "--scheduler local:2"; do
  rm -rf "$out/rigs"
  set +e
  # shellcheck disable=SC2086
  python -m blendcore.cli batch data/sample/reference data/sample/source_face.obj data/sample/new_head.obj \
    "$out/missing.obj" -o "$out/rigs" --shapes eyeBlink_L,jawOpen $engine
  status=$?
  set -e
  if [ "$status" != 3 ]; then echo "batch ($engine): exit $status, expected 3"; exit 1; fi
  test -s "$out/rigs/source_face.glb" && test -s "$out/rigs/new_head.glb"
  test -s "$out/rigs/new_head.correspondence.npz" && test -s "$out/rigs/batch_report.csv"
  echo "batch ($engine): ok"
done
