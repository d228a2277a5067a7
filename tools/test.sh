#!/usr/bin/env bash
# Runs every test of the workspace. Python oracles (evo, numpy, onnxruntime) go into .venv;
# tests that need them find it there (or at $VO_PYTHON) and skip with a reason otherwise.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import evo, numpy, onnx, onnxruntime, safetensors" 2>/dev/null; then
  echo "setting up .venv with the Python reference tools (evo, numpy, onnx, onnxruntime, safetensors)"
  python3 -m venv .venv
  .venv/bin/pip install --quiet --disable-pip-version-check -r tools/requirements-oracles.txt
fi
export VO_PYTHON="$PWD/.venv/bin/python"
cargo test --workspace --release
