#!/usr/bin/env bash
# The real-heads benchmark (issue 20) on two small heads, and the fit-scaling benchmark on the
# smallest source, so that neither can rot. Run by scripts/test.sh from the repository root with
# .venv active. It prints the figures and asserts none: the numbers are recorded in
# benchmarks/results/real_heads.md, benchmarks/results/fit_scaling.md and docs/real_heads.md,
# never tested.
set -euo pipefail
out="$(mktemp -d)"
python benchmarks/real_heads.py --heads mh-head,mediapipe-face --no-images --results "$out"
python benchmarks/fit_scaling.py --sizes mh-body --results "$out/fit_scaling.md"
