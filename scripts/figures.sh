#!/usr/bin/env bash
# Reruns every figure quoted in README.md and the issue notes, writing tables, JSON, CSV and
# pictures to out/figures/. Takes about half an hour on 2 cores (the soak is ten minutes). The random benchmark's seeds
# 1001, 2002, 3003 were not used while developing the fit (development used 1-21 and 101).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cargo build --release --locked --workspace
hc=./target/release/handclay
out=out/figures
mkdir -p "$out"
run() { local name=$1; shift; echo "== handclay $*" | tee "$out/$name.txt"; "$hc" "$@" | tee -a "$out/$name.txt"; }
json() { local name=$1; shift; echo "== handclay $* --json > $out/$name.json"; "$hc" "$@" --json > "$out/$name.json"; }

# Accuracy on poses drawn at random, from scratch and from the truth (the objective's floor).
for s in 1001 2002 3003; do
  run random-thesis4-$s eval random --seed $s --count 10 --csv "$out/random-thesis4-$s.csv"
done
run random-thesis4-truth eval random --seed 1001 --count 10 --start truth
run random-thesis4-flat eval random --seed 1001 --count 20 --kinds flat
run random-poly12-l9 eval random --seed 1001 --count 6 --rig poly12 --level 9
run random-poly12-l9-2002 eval random --seed 2002 --count 6 --rig poly12 --level 9
run random-poly12-l9-truth eval random --seed 1001 --count 6 --rig poly12 --level 9 --start truth
run random-rigs eval random --seed 1001 --count 8 --random-rigs 8 --cameras 4-12
run random-rigs-truth eval random --seed 1001 --count 8 --random-rigs 8 --cameras 6-12 --start truth
run random-noise eval random --seed 1001 --count 10 --noise-px 1
run random-calibration eval random --seed 1001 --count 10 --calibration-px 0.5
json random-thesis4-1001 eval random --seed 1001 --count 10 --png "$out/random-1001"
# The confidence on a population with many wrong fits: local fits from the open hand, no search.
run random-open-1001 eval random --seed 1001 --count 10 --start open
run random-open-2002 eval random --seed 2002 --count 10 --start open
run random-open-noise eval random --seed 3003 --count 10 --start open --noise-px 1
run random-open-rigs eval random --seed 1001 --count 8 --start open --random-rigs 8
# Tracking random motion (the wrist moving through the workspace too) and the scripted one.
for s in 1001 2002; do
  for step in 15 40; do
    run track-random-$s-$step eval track --random $s --keys 10 --step $step
  done
done
run track-random-poly12-40 eval track --random 1001 --keys 10 --step 40 --rig poly12
run eval-track-15 eval track --step 15 --png "$out/track15" --csv "$out/track15.csv"
run eval-track-40 eval track --step 40 --csv "$out/track40.csv"
# The thesis's reference cases: Pose-A…H from the open hand, ours and the thesis's method.
run eval-poses eval poses --png "$out/poses" --csv "$out/poses.csv"
run eval-poses-thesis eval poses --method thesis --csv "$out/poses-thesis.csv"
run eval-poses-voxels eval poses --method lm-voxels
run eval-poses-poly12-l9 eval poses --rig poly12 --level 9
run eval-sweep eval sweep --out "$out/sweep"
# Other people's hands (README: Your hand): the shipped model on them, calibrated offline from
# 8 other frames, and online along a random motion; the issue's four hands. Seeds 2026122x,
# 201 and 202 were not used while developing (development used 7, 11 and 1901-1905).
json hands-offline eval random --hands 5 --count 3 --calibrate 8 --seed 20261220
json hands-offline-8cam eval random --hands 5 --count 3 --calibrate 8 --seed 20261223 --random-rigs 1 --cameras 8
json hands-online eval random --hands 5 --calibrate online --seed 20261224
json hands-online-8cam eval random --hands 3 --calibrate online --seed 20261225 --random-rigs 1 --cameras 8
for s in 201 202; do json hands-uncalibrated-$s eval random --hands 6 --count 3 --seed $s; done
for h in smaller12 larger10 long-fingers thick-sections; do
  json true-hand-$h eval random --seed 20261226 --count 10 --true-hand tests/fixtures/hands/$h.toml
done
json true-hand-shipped eval random --seed 20261226 --count 10
json rig-smaller-hand rig --duration 14 --sim-hand tests/fixtures/hands/smaller12.toml
# Speed: each against its baseline in the same run.
run bench-geometry bench geometry
run bench-carve bench carve --repeat 31
for r in thesis4 poly12 poly20; do run bench-fit-$r bench fit --rig $r --scratch 0; done
run bench-fit bench fit
run bench-clay bench clay
for k in 1 2 3; do run bench-rig-$k bench rig; done
# The 1 mm-cell scene against numpy's dense carve (a venv from the registry).
bash scripts/peers/carve.sh | tee "$out/peers-carve.txt"
# The soak: ten minutes of the embedded default with its losses, per-minute windows.
json soak rig --duration 600 --window 60
echo "figures in $out"
