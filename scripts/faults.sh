#!/usr/bin/env bash
# The fault-injection figures (issue 12), outside CI: the random-kill test with 100 cycles
# (HANDCLAY_KILL_CYCLES, seed HANDCLAY_KILL_SEED; CI runs 8), then the hang / SIGTERM-ignoring
# and start-order tests. Prints each test's figures (restarts, recovery mean/max, clay resumes).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
# The stage binaries and the slow consumer the tests start (`cargo test` builds neither in
# release by itself; from a fresh clone one test failed for want of the example).
cargo build --release --locked --workspace --quiet
cargo build --release --locked -p handclay-ipc-types --example slow_consumer --quiet
cycles="${1:-100}"
seed="${HANDCLAY_KILL_SEED:-$(date +%s)}"
echo "random kills: $cycles cycles, seed $seed"
HANDCLAY_KILL_CYCLES="$cycles" HANDCLAY_KILL_SEED="$seed" \
  cargo test --release --locked -p handclay --test faults -- --nocapture --test-threads 1 2>&1 \
  | grep -E "^(random kills|recoveries|fit [0-9]+ stopped|order |test |test result)"
