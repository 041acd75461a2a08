#!/usr/bin/env bash
# The real-heads benchmark (issue 20) on two small heads, so it cannot rot. Run by scripts/test.sh
# from the repository root with .venv active. It prints the figures and asserts none: the numbers
# are recorded in benchmarks/results/real_heads.md and docs/real_heads.md, never tested.
set -euo pipefail
python benchmarks/real_heads.py --heads mh-head,mediapipe-face --no-images --results "$(mktemp -d)"
