#!/usr/bin/env bash
# Benchmark (not a test): our CNN implementations and vo-infer next to OpenVINO's f32 and bf16
# hints on the same ONNX graph and weights (tools/crosscheck/deepvo_openvino.py), same run,
# 608 x 184, 2 threads, ROUNDS (default 3) alternations; ratios per round, then their medians.
#  - CNN (paper preset, hidden 16): ours per pair (engine bench, every implementation this
#    CPU runs) against OpenVINO over a 33-pair sequence in one call (its best case);
#  - whole model (hidden 1000): vo-infer per pair on a 60-frame folder (PNG decoding and the
#    LSTM included, `--cnn-impl fast|bf16`, `--lstm-impl f16`) against OpenVINO's whole
#    graph over the 59 pairs in one call.
# Installs `openvino` into the venv (tools/requirements-bench.txt) if it is not there.
# OpenVINO's bf16 hint runs where its CPU plugin reports BF16 (AMX or AVX512-BF16); ours where
# `--cnn-impl bf16` is available (AVX512-BF16), and `bf16-amx` where the CPU has AMX.
#   tools/bench/vs_openvino.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
rounds=${ROUNDS:-3}
py=${VO_PYTHON:-.venv/bin/python}
bin=${CARGO_TARGET_DIR:-target}/release
cargo build --release -q -p vo-engine -p vo-synth
"$py" -c "import openvino" 2>/dev/null || "$py" -m pip install --quiet -r tools/requirements-bench.txt
cargo bench -q -p vo-engine --bench engine --no-run 2>/dev/null
bench=$(ls -t "${CARGO_TARGET_DIR:-target}"/release/deps/engine-* | grep -v '\.d$' | head -1)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), family $(grep -m1 'cpu family' /proc/cpuinfo | cut -d: -f2 | xargs) model $(grep -m1 '^model\s' /proc/cpuinfo | cut -d: -f2 | xargs), $(nproc) CPUs"
echo "flags: $(grep -o -w -E 'avx2|fma|avx512f|avx512bw|avx512_bf16|amx_tile|amx_bf16' /proc/cpuinfo | sort -u | xargs)"
"$bin/vo-model" init --out "$work/cnn" --preset paper --width 608 --height 184 --hidden 16 --seed 1 >/dev/null
"$bin/vo-model" init --out "$work/m" --preset paper --width 608 --height 184 --hidden 1000 --seed 1 >/dev/null
"$bin/vo-synth" --out "$work/seq" --frames 60 --width 1216 --height 368 --seed 3 --quiet
# bf16 where this CPU runs it (the engine bench lists the implementations it could build).
cnns="fast"
probe=$("$bench" "$work/cnn" 2 1 2>/dev/null)
case $probe in *"encoder bf16 "*) cnns="$cnns bf16" ;; esac
case $probe in *"encoder bf16-amx "*) cnns="$cnns bf16-amx" ;; esac
ratio() { echo "$1 $2" | awk '{printf "%.2f", $1 / $2}'; }
for r in $(seq "$rounds"); do
  ours=$("$bench" "$work/cnn" 2 10)
  ov=$("$py" tools/crosscheck/deepvo_openvino.py bench "$work/cnn" 2 33 5)
  [ "$r" = 1 ] && echo "$ov" | head -1
  echo "$ours" | grep "ours encoder"
  echo "$ov" | grep "cnn"
  med() { echo "$1" | grep "$2" | sed -E 's/.*median ([0-9.]+) ms.*/\1/'; }
  for hint in f32 bf16; do
    o=$(med "$ov" "ov $hint cnn sequence")
    [ -n "$o" ] || continue
    for imp in $cnns; do
      x=$(med "$ours" "ours encoder $imp ")
      echo "RATIO round $r: CNN ours $imp / OpenVINO $hint $(ratio "$x" "$o")"
      echo "$(ratio "$x" "$o")" >>"$work/cnn-$imp-$hint"
    done
  done
  ovm=$("$py" tools/crosscheck/deepvo_openvino.py bench "$work/m" 2 59 3 | grep "model sequence")
  echo "$ovm"
  for imp in $cnns; do
    line=$("$bin/vo-infer" --model "$work/m" --images "$work/seq/image_2" --out "$work/t-$imp.txt" \
      --threads 2 --cnn-impl "$imp" --lstm-impl f16 2>&1 | grep "frames in")
    x=$(echo "$line" | sed -E 's/.*; ([0-9.]+) ms per pair:.*/\1/')
    echo "vo-infer --cnn-impl $imp --lstm-impl f16 round $r: $x ms per pair"
    for hint in f32 bf16; do
      o=$(med "$ovm" "ov $hint model sequence")
      [ -n "$o" ] || continue
      echo "RATIO round $r: whole model vo-infer $imp / OpenVINO $hint $(ratio "$x" "$o")"
      echo "$(ratio "$x" "$o")" >>"$work/model-$imp-$hint"
    done
  done
done
for f in "$work"/cnn-* "$work"/model-*; do
  [ -f "$f" ] || continue
  name=$(basename "$f")
  printf "MEDIAN RATIO over %s rounds, %s (ours / OpenVINO): %s\n" "$rounds" "$name" \
    "$(sort -g "$f" | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}')"
done
