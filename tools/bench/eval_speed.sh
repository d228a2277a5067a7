#!/usr/bin/env bash
# Benchmark (not a test): `vo-eval kitti` and `vo-eval ape` against evo_ape on KITTI 00
# (4541 poses), same files, same run. Usage: tools/bench/eval_speed.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/../.."
runs=${1:-5}
T=${VO_SHARED_DATA:-../shared/data}/trajectories
cargo build --release -q -p vo-eval
evo_ape=.venv/bin/evo_ape
[ -x "$evo_ape" ] || { echo "no $evo_ape: run tools/test.sh first"; exit 1; }
time_cmd() { # prints mean wall seconds of $runs runs
  local start end
  start=$(date +%s.%N)
  for _ in $(seq "$runs"); do "$@" >/dev/null 2>&1; done
  end=$(date +%s.%N)
  echo "($end - $start) / $runs" | bc -l
}
ours_kitti=$(time_cmd ./target/release/vo-eval kitti --gt "$T/KITTI_00_gt.txt" --est "$T/KITTI_00_ORB.txt" --align sim3)
ours_ape=$(time_cmd ./target/release/vo-eval ape --gt "$T/KITTI_00_gt.txt" --est "$T/KITTI_00_ORB.txt" --align sim3)
evo=$(time_cmd "$evo_ape" kitti "$T/KITTI_00_gt.txt" "$T/KITTI_00_ORB.txt" -as)
printf "vo-eval kitti (t_rel/r_rel + ATE, sim3): %8.1f ms\n" "$(echo "$ours_kitti*1000" | bc -l)"
printf "vo-eval ape (sim3):                      %8.1f ms\n" "$(echo "$ours_ape*1000" | bc -l)"
printf "evo_ape kitti -as:                       %8.1f ms\n" "$(echo "$evo*1000" | bc -l)"
printf "ratio evo_ape / vo-eval ape:             %8.1f x\n" "$(echo "$evo/$ours_ape" | bc -l)"
