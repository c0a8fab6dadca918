#!/usr/bin/env bash
# What consumers cost the rig, and what a recording costs: the embedded default rig for 20 s,
# alone and with a recorder (default topics, no images, poses only), the robot bridge, and the
# same unthrottled. Every row is one run; the table gives each configuration's median over
# REPEAT runs (default 3). Writes out/consumers/*.json and prints the table.
set -euo pipefail
cd "$(dirname "$0")/.."
repeat="${1:-3}"
bash scripts/setup.sh
cargo build --release --locked --workspace
H=./target/release/handclay
B=./target/release/handclay-robot-bridge
out=out/consumers
rm -rf "$out"
mkdir -p "$out"
# Unthrottled as `handclay bench rig` runs it: the embedded default's pins, no dropouts (at
# 250 frames/s the motion's dropouts would make half the frames empty).
printf '[capture]\nrate_hz = 0\ndropout_period = 0\ncpu = 0\n[carve]\ncpu = 0\n[fit]\ncpu = 1\n[clay]\ncpu = 0\n' \
    > "$out/unthrottled.toml"

# run NAME CONFIG CONSUMER...: the rig for 20 s, the consumer attached 2 s in for 15 s.
run() {
    local name="$1" config="$2"
    shift 2
    local id="hccons$$${name//[^a-z0-9]/}$3"
    $H rig $config --json --run-id "$id" --duration 20 --export "$out/clay.obj" \
        > "$out/$name.rig.json" 2>/dev/null &
    local rig=$!
    sleep 2
    case "$1" in
        none) ;;
        record) $H record --rig-id "$id" --duration 15 --json --force --out "$out/$name.mcap" \
                    --topics "$2" > "$out/$name.rec.json" 2>/dev/null ;;
        bridge) $B --rig-id "$id" --duration 15 --json --mapping config/robots/five-finger.toml \
                    --log "$out/$name.jsonl" > "$out/$name.rec.json" 2>/dev/null ;;
    esac
    wait $rig
}
for r in $(seq 1 "$repeat"); do
    run "alone-$r" "" none - "$r"
    run "record-$r" "" record default "$r"
    run "noimages-$r" "" record frames,pose,stats,voxels,hand,clay-scene "$r"
    run "poses-$r" "" record pose,stats,hand "$r"
    run "bridge-$r" "" bridge - "$r"
    run "fast-alone-$r" "$out/unthrottled.toml" none - "$r"
    run "fast-record-$r" "$out/unthrottled.toml" record default "$r"
done
python3 - "$out" "$repeat" <<'PY'
import json, statistics, sys
out, n = sys.argv[1], int(sys.argv[2])
med = lambda v: statistics.median(v) if v else float("nan")
print(f"{'configuration':<22} {'poses/s':>8} {'e2e p50':>8} {'p99 ms':>8} {'drops':>6} {'MB/min':>8} {'cpu ms/frame':>13} {'rec drops':>9}")
for name in ["alone", "record", "noimages", "poses", "bridge", "fast-alone", "fast-record"]:
    rigs = [json.load(open(f"{out}/{name}-{r}.rig.json")) for r in range(1, n + 1)]
    recs = []
    for r in range(1, n + 1):
        try:
            recs.append(json.load(open(f"{out}/{name}-{r}.rec.json")))
        except FileNotFoundError:
            pass
    hz = med([x["throughput_hz"] for x in rigs])
    p50 = med([x["latency_ms"]["end_to_end"]["p50"] for x in rigs])
    p99 = med([x["latency_ms"]["end_to_end"]["p99"] for x in rigs])
    drops = med([x["drops"] for x in rigs])
    mb = cpu = rd = float("nan")
    if recs and "bytes" in recs[0]:
        mb = med([x["bytes"] / 1e6 / x["seconds"] * 60 for x in recs])
        frames = lambda x: max(1, x["received"].get("/handclay/frames", x["received"].get("/handclay/pose", 1)))
        cpu = med([x["cpu_s"] * 1e3 / frames(x) for x in recs])
        rd = med([sum(x["dropped"].values()) + x.get("frames_missed", 0) for x in recs])
    print(f"{name:<22} {hz:8.1f} {p50:8.2f} {p99:8.2f} {drops:6.0f} {mb:8.1f} {cpu:13.2f} {rd:9.0f}")
PY
