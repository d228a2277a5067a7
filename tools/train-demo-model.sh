#!/usr/bin/env bash
# Reproduces the bundled demo model models/deepvo-synth from nothing: renders 20 training
# drives (seeds 1-20) and two validation drives (seeds 21, 22) with vo-synth, trains with
# vo-train, and copies the best model, its loss curve and the training log into
# models/deepvo-synth. About 25 minutes on 2 cores.   Usage: bash tools/train-demo-model.sh [WORK_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-target/demo-model}
cargo build --release -p vo-io -p vo-train
bin=${CARGO_TARGET_DIR:-target}/release
mkdir -p "$work"
train=""
val=""
for s in $(seq 1 22); do
  # Rendered at twice the model's input, as the demo's camera does; the decoder resizes.
  [ -f "$work/drive$s/poses.txt" ] || "$bin/vo-synth" --out "$work/drive$s" --frames 300 \
    --width 384 --height 128 --seed "$s" --quiet
  if [ "$s" -le 20 ]; then train="$train${train:+,}$work/drive$s"; else val="$val${val:+,}$work/drive$s"; fi
done
rm -rf "$work/model"
"$bin/vo-train" --train "$train" --val "$val" \
  --height 64 --width 192 --hidden 64 --channel-div 4 \
  --optimizer adam --lr 0.0001 --dropout 0 --batch 8 --seq-len 5-7 --stride 3 \
  --warmup-epochs 6 --carry 100 --epochs 24 --patience 6 --seed 1 \
  --out "$work/model" 2>&1 | tee "$work/train.log"
dest=models/deepvo-synth
mkdir -p "$dest"
cp "$work/model/config.json" "$work/model/model.safetensors" "$work/model/loss.csv" \
   "$work/model/loss.png" "$dest/"
sed 's/\x1b\[[0-9;]*m//g' "$work/train.log" > "$dest/train.log"
echo "bundled model written to $dest"
