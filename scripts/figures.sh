#!/usr/bin/env bash
# Reruns every figure quoted in README.md and the issue notes, writing tables, JSON, CSV and
# pictures to out/figures/. Takes several minutes on 2 cores (the sweep is the longest part).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace
hc=./target/release/handclay
out=out/figures
mkdir -p "$out"
run() { local name=$1; shift; echo "== handclay $*" | tee "$out/$name.txt"; "$hc" "$@" | tee -a "$out/$name.txt"; }
run bench-geometry bench geometry
run bench-carve bench carve --repeat 31
run bench-fit bench fit
run bench-clay bench clay
run eval-poses eval poses --png "$out/poses" --csv "$out/poses.csv"
run eval-poses-thesis eval poses --method thesis --csv "$out/poses-thesis.csv"
run eval-poses-poly12-l9 eval poses --rig poly12 --level 9
run eval-track-15 eval track --step 15 --png "$out/track15" --csv "$out/track15.csv"
run eval-track-40 eval track --step 40 --csv "$out/track40.csv"
run eval-track-40-poly12 eval track --step 40 --rig poly12
run eval-sweep eval sweep --out "$out/sweep"
run bench-rig bench rig
echo "figures in $out"
