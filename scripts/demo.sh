#!/usr/bin/env bash
# Sets up blendcore (scripts/setup.sh) and transfers the sample reference blendshapes in
# data/sample/reference onto data/sample/source_face.obj, writing OBJ files to out/demo.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
# shellcheck disable=SC1091
. .venv/bin/activate
python examples/transfer_sample.py data/sample/reference data/sample/source_face.obj -o out/demo "$@"
