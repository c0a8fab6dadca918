#!/usr/bin/env bash
# The main job on its embedded default: the whole rig — simulated 4-camera capture playing the
# scripted manipulative motion, carve at level 8, fit, clay — as a supervised process group for
# 10 s (live status, then a summary and the clay exported to out/), then the thesis's Pose-A…H
# accuracy table with pictures in out/eval-poses/. Extra arguments go to `handclay rig`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace
mkdir -p out/eval-poses
./target/release/handclay rig --duration 10 --export out/rig-clay.obj "$@"
echo
exec ./target/release/handclay eval poses --png out/eval-poses --csv out/eval-poses/poses.csv
