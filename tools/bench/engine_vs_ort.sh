#!/usr/bin/env bash
# Benchmark (not a test): our engine and onnxruntime on the same weights, same run, at
# 608 x 184 and 1280 x 384, 1 and 2 threads; prints both, the ratio, and peak RSS.
# Usage: tools/bench/engine_vs_ort.sh [SIZES...]   e.g. 608x184 1280x384 (default both)
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes=${*:-"608x184 1280x384"}
py=.venv/bin/python
cargo build --release -q -p vo-daemon --bin vo-model
cargo bench -q -p vo-daemon --bench engine --no-run 2>/dev/null
bench=$(ls -t target/release/deps/engine-* | grep -v '\.d$' | head -1)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for size in $sizes; do
  w=${size%x*}; h=${size#*x}
  dir="$work/m$size"
  ./target/release/vo-model init --out "$dir" --preset paper --width "$w" --height "$h" --hidden 1000 --seed 1 >/dev/null
  for t in 1 2; do
    ours=$(/usr/bin/time -f "RSS %M" "$bench" "$dir" "$t" 10 2>&1)
    ort=$(/usr/bin/time -f "RSS %M" "$py" tools/crosscheck/deepvo_onnx.py bench "$dir" "$t" 10 2>&1)
    echo "$ours" | grep -E "^ours"
    echo "$ort" | grep -E "^ort"
    oc=$(echo "$ours" | awk '/ours encoder/ {print $7}'); rc=$(echo "$ort" | awk '/ort encoder/ {print $7}')
    ol=$(echo "$ours" | awk '/ours lstm/ {print $11}'); rl=$(echo "$ort" | awk '/ort lstm/ {print $11}')
    printf "RATIO %s threads %s: CNN ours/ort %.2f   LSTM ours/ort %.2f   peak RSS ours %s MB, ort %s MB\n" "$size" "$t" \
      "$(echo "$oc/$rc" | bc -l)" "$(echo "$ol/$rl" | bc -l)" \
      "$(( $(echo "$ours" | awk '/^RSS/ {print $2}') / 1024 ))" "$(( $(echo "$ort" | awk '/^RSS/ {print $2}') / 1024 ))"
  done
done
