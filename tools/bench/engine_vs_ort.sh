#!/usr/bin/env bash
# Benchmark (not a test): our engine (each CNN implementation) and onnxruntime on the same
# weights, same run, at 608 x 184 and 1280 x 384, 1 and 2 threads; prints both, the ratios,
# and peak RSS. ROUNDS (default 2) alternates ours and ort to even out a noisy machine.
# Usage: tools/bench/engine_vs_ort.sh [SIZES...]   e.g. 608x184 1280x384 (default both)
set -euo pipefail
cd "$(dirname "$0")/../.."
sizes=${*:-"608x184 1280x384"}
rounds=${ROUNDS:-2}
py=.venv/bin/python
cargo build --release -q -p vo-engine --bin vo-model
cargo bench -q -p vo-engine --bench engine --no-run 2>/dev/null
bench=$(ls -t target/release/deps/engine-* | grep -v '\.d$' | head -1)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
grep -m1 "model name" /proc/cpuinfo
if grep -q -w avx512f /proc/cpuinfo; then echo "widest SIMD: avx512f"; elif grep -q -w avx2 /proc/cpuinfo; then echo "widest SIMD: avx2"; fi
for size in $sizes; do
  w=${size%x*}; h=${size#*x}
  dir="$work/m$size"
  ./target/release/vo-model init --out "$dir" --preset paper --width "$w" --height "$h" --hidden 1000 --seed 1 >/dev/null
  for t in 1 2; do
    for r in $(seq "$rounds"); do
      ours=$(/usr/bin/time -f "RSS %M" "$bench" "$dir" "$t" 10 2>&1)
      ort=$(/usr/bin/time -f "RSS %M" "$py" tools/crosscheck/deepvo_onnx.py bench "$dir" "$t" 10 2>&1)
      echo "$ours" | grep -E "^ours"
      echo "$ort" | grep -E "^ort"
      rc=$(echo "$ort" | awk '/ort encoder/ {print $7}')
      rl=$(echo "$ort" | awk '/ort lstm/ {print $11}')
      ol=$(echo "$ours" | awk '/ours lstm/ {print $11}')
      for imp in reference fast; do
        oc=$(echo "$ours" | awk -v i="$imp" '$3 == i {print $8}')
        printf "RATIO %s threads %s round %s: CNN %s/ort %.2f" "$size" "$t" "$r" "$imp" "$(echo "$oc/$rc" | bc -l)"
        [ "$imp" = fast ] && printf "   LSTM ours/ort %.2f   peak RSS ours %s MB, ort %s MB" "$(echo "$ol/$rl" | bc -l)" \
          "$(( $(echo "$ours" | awk '/^RSS/ {print $2}') / 1024 ))" "$(( $(echo "$ort" | awk '/^RSS/ {print $2}') / 1024 ))"
        echo
      done
    done
  done
done
