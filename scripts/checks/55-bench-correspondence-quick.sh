#!/usr/bin/env bash
# The correspondence benchmark on its smallest source, so it cannot rot (issue 11). Run by
# scripts/test.sh from the repository root with .venv active. It prints timings and errors but
# asserts none: the numbers are recorded in README.md, never tested.
set -euo pipefail
python benchmarks/bench_correspondence.py --quick --no-trimesh --cache "$(mktemp -d)"
