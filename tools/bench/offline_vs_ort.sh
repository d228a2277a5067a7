#!/usr/bin/env bash
# Benchmark (not a test): `vo-infer` on a recorded 60-frame folder (608 x 184 model, hidden
# 1000, 2 threads) next to onnxruntime running the same weights over the same sequence in one
# call (the CNN batched over the 59 pairs, the LSTM as one sequence op), same run, ROUNDS
# (default 3) alternations. Ours is wall time per pair from the first frame taken to the last
# pose, decoding every PNG included (vo-infer's log; the setup that packs the weights is
# printed apart, as ort's session creation is not timed either); ort's is the session call
# alone (random input of the same shape). Prints both and the ratio per round, then the
# median of the per-round ratios (each round's pair ran within seconds of each other).
# Usage: tools/bench/offline_vs_ort.sh [LSTM_IMPL...]   (default: f32 f16)
set -euo pipefail
cd "$(dirname "$0")/../.."
impls=${*:-"f32 f16"}
rounds=${ROUNDS:-3}
py=.venv/bin/python
cargo build --release -q -p vo-engine -p vo-synth
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
grep -m1 "model name" /proc/cpuinfo
./target/release/vo-synth --out "$work/seq" --frames 60 --width 1216 --height 368 --seed 3 --quiet
./target/release/vo-model init --out "$work/m" --preset paper --width 608 --height 184 --hidden 1000 --seed 1 >/dev/null
for r in $(seq "$rounds"); do
  for imp in $impls; do
    line=$(./target/release/vo-infer --model "$work/m" --images "$work/seq/image_2" --out "$work/t-$imp.txt" \
      --threads 2 --lstm-impl "$imp" 2>&1 | grep "frames in")
    ours=$(echo "$line" | sed -E 's/.*; ([0-9.]+) ms per pair:.*/\1/')
    printf "ours %s round %s: %s\n" "$imp" "$r" "$(echo "$line" | sed -E 's/.*; ([0-9.]+ ms per pair[^)]*)\).*/\1/')"
    eval "ours_$imp=$ours"
  done
  ort=$("$py" tools/crosscheck/deepvo_onnx.py seq-bench "$work/m" 2 59 3 | awk '{for (i = 1; i < NF; i++) if ($i == "median") print $(i + 1)}')
  echo "ort round $r: $ort ms per pair (whole sequence in one call, median of 3)"
  for imp in $impls; do
    v="ours_$imp"
    ratio=$(echo "${!v}/$ort" | bc -l)
    printf "RATIO round %s: vo-infer (lstm %s) / ort %.2f\n" "$r" "$imp" "$ratio"
    echo "$ratio" >>"$work/ratios-$imp"
  done
done
for imp in $impls; do
  printf "MEDIAN RATIO over %s rounds: vo-infer (lstm %s) / ort %.3f\n" "$rounds" "$imp" \
    "$(sort -g "$work/ratios-$imp" | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}')"
done
