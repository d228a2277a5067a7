#!/usr/bin/env bash
# Runs every test of the workspace. Python oracles (evo, numpy, onnx, onnxruntime, safetensors)
# go into .venv; tests that need them (or ../shared/data) say "skipped: ..." when they are
# missing, fail instead when CI is set, and are listed in the summary at the end.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ] || ! .venv/bin/python -c "import evo, numpy, onnx, onnxruntime, safetensors, rerun, cyclonedds, mcap, mcap_ros2, PIL" 2>/dev/null; then
  echo "setting up .venv with the Python reference tools (evo, numpy, onnx, onnxruntime, safetensors, rerun-sdk, cyclonedds, mcap)"
  python3 -m venv .venv
  .venv/bin/pip install --quiet --disable-pip-version-check -r tools/requirements-oracles.txt
fi
export VO_PYTHON="$PWD/.venv/bin/python"
mkdir -p target
export VO_SKIP_LOG="$PWD/target/skipped-tests.txt"
: > "$VO_SKIP_LOG"
status=0
# With rerun (vo-view's feature), so the viewer's tests run against rerun-sdk's reader, and ROS 2
# (vo-daemon's), so the daemon's DDS tests run against Cyclone DDS.
cargo test --workspace --release --features vo-view/rerun,vo-daemon/ros2 || status=$?
if [ -s "$VO_SKIP_LOG" ]; then
  echo "== $(wc -l < "$VO_SKIP_LOG") test part(s) skipped:"
  sort "$VO_SKIP_LOG" | uniq -c
else
  echo "== nothing skipped"
fi
exit $status
