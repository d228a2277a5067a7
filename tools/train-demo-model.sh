#!/usr/bin/env bash
# Reproduces the bundled demo model models/deepvo-synth from nothing: renders its training and
# validation drives with vo-synth, trains with vo-train, and copies the best model, its loss
# curve and the training log into models/deepvo-synth. About 40 minutes on 2 cores.
#
#   bash tools/train-demo-model.sh [WORK_DIR]
#
# VARIANT picks the drives (the ablation of docs/training.md, "The bundled model on real
# frames"); only the default, lanes-grid, writes models/deepvo-synth (DEST=dir writes elsewhere):
#   grid    20 drives through the street grid (seeds 1-20; validation 21, 22), colour (the
#           bundled model until 2026-12-19)
#   motion  10 grid drives (seeds 1-10) and 10 along KITTI ground truth (sequences 00, 02, 05,
#           08, 09, two windows of 300 frames each; 06 and 01 never), colour; validation: grid
#           seed 21 and KITTI 07
#   looks   the motion drives, each with its own randomised exposure, gamma and noise, and
#           every other one (even seeds) grayscale as KITTI's odometry frames
#   mixed   the 20 grid drives of `grid` as they are, and the 10 KITTI-motion drives of
#           `looks`; validation: grid seeds 21, 22 and KITTI 07 (bundled 2026-12-19/20)
#   more    `mixed` with 10 more KITTI-motion windows (00, 02, 05, 08, 09 again, and 10) and
#           36 epochs instead of 24
#   speed   `mixed` and `more`'s 10 extra windows driven at twice the speed (every other pose
#           row: `--every 2`), 24 epochs (bundled 2026-12-20)
#   mirror  `speed`'s drives, each also seen in a mirror (`vo-train --mirror`: frames flipped,
#           turns and sideways moves reflected), 12 epochs of twice the windows (the same
#           number of steps as `speed`'s 24), warm-up 3: the bundled model 2026-12-20 to 24
#           (best epoch 5, stopped at 11)
#   trees   `mirror` in a city with trees along the streets and in the parks, and finer grass
#           (`vo-synth --trees`), every drive, validation too
#   textures `mirror` with every training drive of an odd seed (half of them) given random
#           surface textures (`vo-synth --textures`); the validation drives plain
#   lanes   `mirror` with every KITTI-motion training drive keeping to the right lane, 1.5 to
#           3.5 m right of the road's centre by seed (`vo-synth --keep-right`), as KITTI's car
#           does (the mirror adds the left lane); grid and validation drives in the middle
#   lanes-grid `lanes` with the odd-seed grid drives keeping right too, 1.5 to 3 m by seed
#           (`vo-synth --keep-right` in the grid); the even ones and validation in the middle;
#           by default seed 2 and the weights' moving average (AVERAGE=0.999): the bundled
#           model since 2026-12-24 (best epoch 8 of 12); seed 1 without the average was
#           bundled earlier that day (`SEED=1 AVERAGE= `)
# PATIENCE=N overrides the early stop's patience (6), SEED=N the training seed (1; lanes-grid
# 2); AVERAGE=D validates and keeps the weights' moving average with decay D per step
# (`vo-train --average`; lanes-grid 0.999 unless AVERAGE is set, to nothing for none).
# Every drive has KITTI's intrinsics scaled to 384 x 128 (the decoder resizes to 192 x 64).
set -euo pipefail
cd "$(dirname "$0")/.."
variant=${VARIANT:-lanes-grid}
work=${1:-target/demo-model-$variant}
poses=${KITTI_POSES:-../shared/data/kitti-poses/poses}
cargo build --release -p vo-synth -p vo-train
bin=${CARGO_TARGET_DIR:-target}/release
mkdir -p "$work"
case $variant in
  grid | motion | looks | mixed | more | speed | mirror | trees | textures | lanes | lanes-grid) ;;
  *) echo "VARIANT is grid, motion, looks, mixed, more, speed, mirror, trees, textures or lanes" >&2; exit 2 ;;
esac
# One drive: NAME SEED [POSES START [EVERY]].
render() {
  local name=$1 seed=$2 extra=()
  [ $# -gt 2 ] && extra=(--poses "$poses/$3.txt" --start "$4" --every "${5:-1}")
  if [ "$variant" = looks ] || { [ "$variant" != motion ] && [ $# -gt 2 ]; }; then
    extra+=(--looks "$seed")
    [ $((seed % 2)) -eq 0 ] && extra+=(--grayscale)
  fi
  [ "$variant" = trees ] && extra+=(--trees)
  case $variant in lanes | lanes-grid)
    if [ $# -gt 2 ] && [ "$name" != kitti07-0 ]; then
      extra+=(--keep-right "$(awk -v s="$seed" 'BEGIN { print 1.5 + (s % 5) * 0.5 }')")
    elif [ "$variant" = lanes-grid ] && [ $((seed % 2)) -eq 1 ] && [ "$seed" -le 20 ]; then
      extra+=(--keep-right "$(awk -v s="$seed" 'BEGIN { print 1.5 + (int(s / 2) % 4) * 0.5 }')")
    fi ;;
  esac
  if [ "$variant" = textures ] && [ $((seed % 2)) -eq 1 ]; then
    case $name in drive21 | drive22 | kitti07-0) ;; *) extra+=(--textures) ;; esac
  fi
  [ -f "$work/$name/poses.txt" ] || "$bin/vo-synth" --out "$work/$name" --frames 300 \
    --width 384 --height 128 --seed "$seed" --quiet "${extra[@]}"
}
train="" val=""
add() { if [ "$1" = train ]; then train="$train${train:+,}$work/$2"; else val="$val${val:+,}$work/$2"; fi; }
if [ "$variant" = grid ]; then
  for s in $(seq 1 22); do
    render "drive$s" "$s"
    if [ "$s" -le 20 ]; then add train "drive$s"; else add val "drive$s"; fi
  done
else
  [ -d "$poses" ] || { echo "KITTI ground truth not found at $poses (set KITTI_POSES)" >&2; exit 1; }
  # Seeds: the KITTI-motion drives 11-20 (validation 22) beside 10 grid drives, 101-110
  # (validation 111) beside 20, so that no city is both trained on and validated on.
  # `more`'s extra windows take seeds 112-121, after the validation drive's.
  grid=10 s=10 vs=22
  case $variant in mixed | more | speed | mirror | trees | textures | lanes | lanes-grid) grid=20 s=100 vs=111 ;; esac
  windows="00:0 00:2000 02:0 02:2500 05:0 05:1500 08:0 08:2000 09:0 09:1000"
  [ "$variant" = more ] && windows="$windows - 00:1000 00:3500 02:1200 02:3800 05:700 05:2300 08:1000 08:3200 09:500 10:0"
  # Twice as fast: 600 rows for 300 frames (05 from 2100, so that they fit).
  case $variant in
    speed | mirror | trees | textures | lanes | lanes-grid) windows="$windows - 00:1000:2 00:3500:2 02:1200:2 02:3800:2 05:700:2 05:2100:2 08:1000:2 08:3200:2 09:500:2 10:0:2" ;;
  esac
  for g in $(seq 1 $grid); do render "drive$g" "$g"; add train "drive$g"; done
  for w in $windows; do
    [ "$w" = - ] && { s=$vs; continue; }
    IFS=: read -r seq row every <<< "$w"
    name=kitti$seq-$row${every:+x$every}
    s=$((s + 1)); render "$name" "$s" "$seq" "$row" "${every:-1}"; add train "$name"
  done
  render drive21 21; add val drive21
  [ "$grid" = 20 ] && { render drive22 22; add val drive22; }
  render kitti07-0 $vs 07 0; add val kitti07-0
fi
epochs=24 warmup=6 patience=6 extra=()
[ "$variant" = more ] && epochs=36
case $variant in mirror | trees | textures | lanes | lanes-grid) epochs=12 warmup=3 extra=(--mirror) ;; esac
patience=${PATIENCE:-$patience}
seed=${SEED:-1} average=${AVERAGE:-}
[ "$variant" = lanes-grid ] && seed=${SEED:-2} average=${AVERAGE-0.999}
[ -n "$average" ] && extra+=(--average "$average")
rm -rf "$work/model"
"$bin/vo-train" --train "$train" --val "$val" \
  --height 64 --width 192 --hidden 64 --channel-div 4 \
  --optimizer adam --lr 0.0001 --dropout 0 --batch 8 --seq-len 5-7 --stride 3 \
  --warmup-epochs "$warmup" --carry 100 --epochs "$epochs" --patience "$patience" --seed "$seed" \
  "${extra[@]}" --out "$work/model" 2>&1 | tee "$work/train.log"
dest=${DEST:-}
[ -z "$dest" ] && [ "$variant" = lanes-grid ] && dest=models/deepvo-synth
if [ -n "$dest" ]; then
  mkdir -p "$dest"
  cp "$work/model/config.json" "$work/model/model.safetensors" "$work/model/loss.csv" \
     "$work/model/loss.png" "$dest/"
  sed 's/\x1b\[[0-9;]*m//g' "$work/train.log" > "$dest/train.log"
  echo "model written to $dest"
fi
