#!/usr/bin/env bash
# Benchmark (not a test): image in -> odometry out on ROS 2 (a topic camera) against a folder
# camera in the same run, 10 Hz at 608 x 184 (hidden 1000), p50/p99; then the rgb8 bandwidth
# a topic camera's subscription sustains at 1280 x 384. Cyclone DDS (Python) is the camera
# and the listener; see tools/bench/ros2_latency.py. Everything runs in a network namespace
# of its own with loopback only (root), so no DDS traffic leaves the machine.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q --workspace --features vo-view/rerun,vo-daemon/ros2
ns="vobench$$"
ip netns add "$ns"
trap 'ip netns delete "$ns"' EXIT
ip -n "$ns" link set lo up multicast on
ip -n "$ns" route add 224.0.0.0/4 dev lo
ip netns exec "$ns" .venv/bin/python tools/bench/ros2_latency.py --bin target/release "$@"
