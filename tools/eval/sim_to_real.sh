#!/usr/bin/env bash
# What a model does on real frames and on unseen synthetic drives, as tables:
#  1. the KITTI 06 clip (51 real frames): distance travelled, APE unaligned and Sim(3), beside
#     standing still and straight ahead at the true mean speed (`vo-eval baselines`);
#  2. 7 unseen drives of 250 frames at 384 x 128, colour: 5 through the street grid (seeds
#     3001-3005) and 2 along KITTI ground truth no model trains on (03 and 04 from frame 0):
#     t_rel of each model and of the mean-motion predictor (the grid training drives' mean
#     step, tools/eval/mean_motion.py), then the mean and the worst;
#  3. the demo's drive (seed 2026, 600 frames at 384 x 128, what `vo-daemon demo` renders):
#     t_rel, as the demo prints it;
#  4. the second check the bundled model's training holds KITTI 01 back for: a drive along
#     01's ground truth (the highway, 250 frames from frame 0, seed 4001), t_rel of each model
#     and of the mean-motion predictor (not in the mean of 2: faster than anything trained on).
#
#   tools/eval/sim_to_real.sh NAME=MODEL_DIR [NAME=MODEL_DIR ...]
set -euo pipefail
cd "$(dirname "$0")/../.."
data=${SHARED_DATA:-../shared/data}
py=${VO_PYTHON:-.venv/bin/python}
bin=${CARGO_TARGET_DIR:-target}/release
cargo build --release -p vo-synth -p vo-engine -p vo-eval >/dev/null 2>&1
work=${WORK:-target/sim-to-real}
mkdir -p "$work"
[ -d "$data/kitti06-clip" ] || { echo "skipped: $data/kitti06-clip absent (the KITTI 06 clip)"; exit 0; }
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
ests=()
for m in "$@"; do
  name=${m%%=*}; dir=${m#*=}
  "$bin/vo-infer" --model "$dir" --images "$data/kitti06-clip/image_l" --out "$work/clip-$name.txt" >/dev/null 2>&1
  ests+=("$name=$work/clip-$name.txt")
done
echo; echo "KITTI 06 clip (real, 1226 x 370 grayscale):"
"$bin/vo-eval" baselines --gt "$data/kitti-poses/poses/06.txt" --est "$(IFS=,; echo "${ests[*]}")"
# The grid training drives the mean-motion predictor is taken from (seeds 1-20, 300 frames).
train=""
for s in $(seq 1 20); do
  [ -f "$work/train$s/poses.txt" ] || "$bin/vo-synth" --out "$work/train$s" --frames 300 --width 384 \
    --height 128 --seed "$s" --quiet >/dev/null 2>&1
  train="$train${train:+,}$work/train$s"
done
drives=(3001 3002 3003 3004 3005 kitti03 kitti04)
t_rel() { "$bin/vo-eval" kitti --gt "$1" --est "$2" --json 2>/dev/null | "$py" -c "import json,sys; print(f\"{json.load(sys.stdin)['t_rel_pct']:.2f}\")"; }
names="mean motion"
for m in "$@"; do names="$names,${m%%=*}"; done
: > "$work/t_rel.tsv"
for d in "${drives[@]}"; do
  dir=$work/held-$d
  if [ ! -f "$dir/poses.txt" ]; then
    case $d in
      kitti*) "$bin/vo-synth" --out "$dir" --frames 250 --width 384 --height 128 --seed 40${d#kitti} \
                --poses "$data/kitti-poses/poses/${d#kitti}.txt" --quiet >/dev/null 2>&1 ;;
      *) "$bin/vo-synth" --out "$dir" --frames 250 --width 384 --height 128 --seed "$d" --quiet >/dev/null 2>&1 ;;
    esac
  fi
  "$py" tools/eval/mean_motion.py --train "$train" --frames 250 --out "$dir/mean.txt"
  row="$d $(t_rel "$dir/poses.txt" "$dir/mean.txt")"
  for m in "$@"; do
    "$bin/vo-infer" --model "${m#*=}" --images "$dir/image_2" --out "$dir/${m%%=*}.txt" >/dev/null 2>&1
    row="$row $(t_rel "$dir/poses.txt" "$dir/${m%%=*}.txt")"
  done
  echo "$row" >> "$work/t_rel.tsv"
done
echo; echo "Unseen synthetic drives (colour, 250 frames), t_rel (%):"
"$py" - "$work/t_rel.tsv" "$names" <<'PY'
import sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
names = sys.argv[2].split(",")
print("| drive | " + " | ".join(names) + " |")
print("| --- |" + " ---: |" * len(names))
for r in rows:
    print(f"| {r[0]} | " + " | ".join(r[1:]) + " |")
cols = list(zip(*[[float(v) for v in r[1:]] for r in rows]))
print("| mean | " + " | ".join(f"{sum(c) / len(c):.2f}" for c in cols) + " |")
print("| worst | " + " | ".join(f"{max(c):.2f}" for c in cols) + " |")
PY
demo=$work/demo-2026
[ -f "$demo/poses.txt" ] || "$bin/vo-synth" --out "$demo" --frames 600 --width 384 --height 128 --seed 2026 --quiet >/dev/null 2>&1
echo; echo "The demo drive (seed 2026, 600 frames), t_rel (%):"
for m in "$@"; do
  "$bin/vo-infer" --model "${m#*=}" --images "$demo/image_2" --out "$demo/${m%%=*}.txt" >/dev/null 2>&1
  echo "  ${m%%=*}: $(t_rel "$demo/poses.txt" "$demo/${m%%=*}.txt")"
done
held=$work/held-kitti01
[ -f "$held/poses.txt" ] || "$bin/vo-synth" --out "$held" --frames 250 --width 384 --height 128 --seed 4001 \
  --poses "$data/kitti-poses/poses/01.txt" --quiet >/dev/null 2>&1
"$py" tools/eval/mean_motion.py --train "$train" --frames 250 --out "$held/mean.txt"
echo; echo "Along KITTI 01's path (held back from training; 250 frames), t_rel (%):"
echo "  mean motion: $(t_rel "$held/poses.txt" "$held/mean.txt")"
for m in "$@"; do
  "$bin/vo-infer" --model "${m#*=}" --images "$held/image_2" --out "$held/${m%%=*}.txt" >/dev/null 2>&1
  echo "  ${m%%=*}: $(t_rel "$held/poses.txt" "$held/${m%%=*}.txt")"
done
