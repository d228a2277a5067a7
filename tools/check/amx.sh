#!/usr/bin/env bash
# On a CPU with AMX-BF16: everything that proves `--cnn-impl bf16-amx`, in one run, so the
# first session on such a machine spends minutes, not hours (the kernel was written on CPUs
# without AMX; docs/inference.md#--cnn-impl-bf16-amx).
#   1. amx_probe: which sum order one TDPBF16PS follows (lanes counted per candidate; the
#      fifth is the tile model's, Bf16Kernel::Tiles);
#   2. the tile tests: AMX within rounding of the exact sum, then whether it gives the tile
#      model's bits (VO_AMX_BITS=1), the encoder's AMX = its twin, the daemon's swap to it;
#   3. the trajectory difference it makes (impl_accuracy: demo drive and KITTI 06 clip);
#   4. tools/bench/vs_openvino.sh (ROUNDS, default 3): its speed against OpenVINO's bf16.
# If the probe finds another order than the model's, the model (kernels/generic/tmul.rs)
# and the plain tiled sum (kernels/generic/bf16.rs, dot_tiled) are what to change. (Where
# there is no AMX at all, tools/check/amx_bochs runs the tile unit in Bochs's emulation.)
#   tools/check/amx.sh
set -uo pipefail
cd "$(dirname "$0")/../.."
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs); flags: $(grep -o -w -E 'avx512f|avx512_bf16|amx_tile|amx_bf16' /proc/cpuinfo | sort -u | xargs)"
grep -q -w amx_bf16 /proc/cpuinfo || { echo "skipped: this CPU has no AMX-BF16"; exit 0; }
bad=0
step() { echo "== $1"; shift; "$@" || { echo "FAILED: $*"; bad=1; }; }
step "probe" cargo run --release -q -p vo-cnn --example amx_probe
step "tile tests" cargo test --release -q -p vo-cnn --lib -- bf16 --nocapture --test-threads 1
step "tile model's bits (VO_AMX_BITS=1)" env VO_AMX_BITS=1 cargo test --release -q -p vo-cnn --lib -- amx_gives the_same_bits --nocapture
step "daemon swap" cargo test --release -q -p vo-daemon --test swap -- bf16
step "trajectories" cargo test --release -q -p vo-tests --test impl_accuracy -- --nocapture --test-threads 1
step "against OpenVINO" tools/bench/vs_openvino.sh
[ $bad = 0 ] && echo "amx.sh: every step passed" || echo "amx.sh: a step failed (above)"
exit $bad
