#!/usr/bin/env bash
# Same bits before and after a change: vo-synth's demo drive and vo-infer's trajectories
# (every --cnn-impl x --lstm-impl, at the detected ISA, at VO_ISA=avx2 below AVX-512, and at
# VO_ISA=generic; bf16 at the detected ISA where the CPU has AVX512-BF16, bf16-amx where it
# has AMX) on that drive and on the KITTI 06 clip, from two builds' binaries, compared with cmp.
#
#   tools/check/same_trajectories.sh OLD_BIN_DIR NEW_BIN_DIR [MODEL]
#
# e.g. build the previous commit in a worktree with CARGO_TARGET_DIR=/tmp/old-target, then
# `tools/check/same_trajectories.sh /tmp/old-target/release target/release`.
set -euo pipefail
old=$(realpath "$1"); new=$(realpath "$2")
root=$(cd "$(dirname "$0")/../.." && pwd)
model=${3:-$root/models/deepvo-synth}
clip=$root/../shared/data/kitti06-clip/image_l
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cpu=$(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)
echo "CPU: $cpu; SIMD: $(grep -o -w -E 'avx2|avx512f|avx512_bf16|amx_tile' /proc/cpuinfo | sort -u | xargs)"
for side in old new; do
  bin=${!side}
  "$bin/vo-synth" --out "$work/$side-drive" --frames 120 --seed 2026 --width 640 --height 192 >/dev/null 2>&1
done
diff -r "$work/old-drive" "$work/new-drive" >/dev/null && echo "same   vo-synth drive (120 frames, seed 2026)" \
  || { echo "DIFFERENT vo-synth drive"; exit 1; }
inputs=("drive:$work/new-drive/image_2")
if [ -d "$clip" ]; then inputs+=("kitti06:$clip"); else echo "skipped: $clip absent (the KITTI 06 clip)"; fi
bad=0
for input in "${inputs[@]}"; do
  name=${input%%:*}; images=${input#*:}
  isas="detected generic"
  grep -q -w avx512f /proc/cpuinfo && isas="detected avx2 generic"
  for isa in $isas; do
    cnns="fast reference"
    [ $isa = detected ] && grep -q -w avx512_bf16 /proc/cpuinfo && cnns="$cnns bf16"
    # bf16-amx where the CPU has AMX and both builds know the name.
    [ $isa = detected ] && grep -q -w amx_bf16 /proc/cpuinfo && "$old/vo-infer" --help 2>&1 | grep -q bf16-amx \
      && cnns="$cnns bf16-amx"
    for cnn in $cnns; do
      for lstm in f32 f16; do
        for side in old new; do
          bin=${!side}
          env $([ $isa != detected ] && echo VO_ISA=$isa) "$bin/vo-infer" --model "$model" --images "$images" \
            --out "$work/$side.txt" --cnn-impl $cnn --lstm-impl $lstm >/dev/null 2>&1
        done
        if cmp -s "$work/old.txt" "$work/new.txt"; then r=same; else r=DIFFERENT; bad=1; fi
        printf '%-9s %-8s isa %-8s --cnn-impl %-9s --lstm-impl %s\n' "$r" "$name" $isa $cnn $lstm
      done
    done
  done
done
exit $bad
