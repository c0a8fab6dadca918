#!/usr/bin/env bash
# The main job on its embedded default: the whole rig — simulated 4-camera capture playing the
# scripted manipulative motion, carve at level 8, fit, clay — as a supervised process group for
# 10 s (live status, then a summary and the clay exported to out/ with a picture of it,
# out/rig-clay.png), then the accuracy tables:
# a few poses drawn at random anywhere in the workspace and fitted with no start (pictures in
# out/eval-random/), and the thesis's Pose-A…H (pictures in out/eval-poses/). Extra arguments
# go to `handclay rig`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace
mkdir -p out/eval-poses out/eval-random
./target/release/handclay rig --duration 10 --export out/rig-clay.obj "$@"
# What the motion sculpted (the README's picture is one of these).
./target/release/handclay clay render out/rig-clay.obj --out out/rig-clay.png
echo
./target/release/handclay eval random --seed 1 --count 3 --png out/eval-random
echo
exec ./target/release/handclay eval poses --png out/eval-poses --csv out/eval-poses/poses.csv
