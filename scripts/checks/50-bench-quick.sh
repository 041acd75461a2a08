#!/usr/bin/env bash
# The transfer benchmark on the small mesh (face region), so it cannot rot (issue 5).
# Run by scripts/test.sh from the repository root with .venv active. It prints timings but
# asserts none: speed is recorded in docs/performance.md, never tested.
set -euo pipefail
python benchmarks/bench_transfer.py --quick
