#!/usr/bin/env bash
# Peak RSS (VmHWM) of the daemon and of each stage process while it poses a short drive, for a
# model of WIDTHxHEIGHT and hidden size (default 608x184, 1000): each stage loads only its part.
# Usage: tools/bench/stage_rss.sh [WIDTHxHEIGHT] [HIDDEN]
set -euo pipefail
cd "$(dirname "$0")/../.."
size=${1:-608x184}; hidden=${2:-1000}
w=${size%x*}; h=${size#*x}
cargo build --release -q -p vo-daemon -p vo-engine -p vo-synth
bin=target/release
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
"$bin/vo-model" init --out "$work/m" --width "$w" --height "$h" --hidden "$hidden" >/dev/null
"$bin/vo-synth" --out "$work/seq" --frames 12 --width "$w" --height "$h" --seed 3 --quiet 2>/dev/null
"$bin/vo-daemon" run --camera-dir "$work/seq/image_2" --model "$work/m" --out "$work/t.txt" --exit-after-idle 2 2>/dev/null &
pid=$!
declare -A peak
while kill -0 "$pid" 2>/dev/null; do
  for c in $(pgrep -P "$pid") "$pid"; do
    n=$(tr '\0' ' ' < "/proc/$c/cmdline" 2>/dev/null | grep -oE " (decode|cnn|lstm) " | tr -d ' ' || true)
    v=$(awk '/VmHWM/ {print $2}' "/proc/$c/status" 2>/dev/null || true)
    [ -n "$v" ] && peak[${n:-daemon}]=$v
  done
  sleep 0.1
done
grep -m1 "model name" /proc/cpuinfo
echo "model ${w}x${h}, hidden $hidden ($(du -m "$work/m/model.safetensors" | cut -f1) MB of weights)"
for k in daemon decode cnn lstm; do printf "  %-7s peak RSS %6d MB\n" "$k" $(( ${peak[$k]:-0} / 1024 )); done
/usr/bin/time -f "  vo-infer (whole model, one process) peak RSS %M kB" "$bin/vo-infer" --model "$work/m" --images "$work/seq/image_2" --out "$work/r.txt" 2>&1 | tail -1
