#!/usr/bin/env bash
# The main job on its embedded default: the thesis's Pose-A…H rendered by the simulated 4-camera
# rig, carved at level 8 and fitted, with the accuracy table printed and pictures written to
# out/eval-poses/. Extra arguments go to `handclay eval poses`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked -p handclay
mkdir -p out/eval-poses
exec ./target/release/handclay eval poses --png out/eval-poses --csv out/eval-poses/poses.csv "$@"
