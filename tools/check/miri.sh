#!/usr/bin/env bash
# Miri over the tests that share one buffer between the worker threads (the portable kernels
# only: Miri runs no SIMD), so a `&mut` aliasing another thread's part is reported as the
# undefined behaviour it is. Needs the nightly toolchain with miri (`rustup component add
# --toolchain nightly miri rust-src`); about 10 minutes on 2 cores the first time (it builds
# faer under Miri), then seconds. Not part of .ci/run.
#
#   tools/check/miri.sh [TEST_FILTER]
set -euo pipefail
cd "$(dirname "$0")/../.."
filter=${1:-soundly}
# The worker pool's threads live as long as the process: not a leak to report.
export MIRIFLAGS="${MIRIFLAGS:-} -Zmiri-ignore-leaks"
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target/miri}
cargo +nightly miri test -p vo-threads --lib
cargo +nightly miri test -p vo-cnn --lib "$filter"
cargo +nightly miri test -p vo-lstm --lib "$filter"
