#!/usr/bin/env bash
# The load figures (issue 12): the default rig (30 Hz) against more cameras (poly8/12/20),
# 1280×720 images, octree levels 9 and 10, a consumer that sleeps 1 s per sample, and a
# recorder on a slow disk (`handclay record --write-limit`). Each case runs the rig for
# DURATION seconds (default 20) and reports its rate against the baseline run in the same
# script, its drops (frames captured that never became a pose), latency, and the consumer's or
# recorder's own drops. Usage: scripts/load.sh [DURATION]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh >/dev/null
cargo build --release --locked --workspace --quiet
cargo build --release --locked -p handclay-ipc-types --example slow_consumer --quiet
dur="${1:-20}"
hc=./target/release/handclay
work=$(mktemp -d /tmp/handclay-load.XXXXXX)
trap 'rm -rf "$work"' EXIT
# 1280×720: the thesis rig with its images (and focal length) enlarged.
sed -e 's/width = 640/width = 1280/; s/height = 480/height = 720/' \
    -e 's/fx = 700.0/fx = 1400.0/; s/fy = 700.0/fy = 1400.0/' \
    -e 's/cx = 320.0/cx = 640.0/; s/cy = 240.0/cy = 360.0/' \
    config/rigs/thesis4.toml > "$work/hd4.toml"
case_cfg() { # name, toml text
  printf '%s\n' "$2" > "$work/$1.toml"
  echo "$work/$1.toml"
}
run_case() { # name, config, [consumer command…]
  local name=$1 cfg=$2; shift 2
  local id="hcload$$${name//[^a-z0-9]/}"
  if [ $# -eq 0 ]; then
    "$hc" rig "$cfg" --duration "$dur" --json --run-id "$id" --export "$work/$name.obj" \
      > "$work/$name.json" 2> "$work/$name.err" || echo '{"failure": "see err"}' > "$work/$name.json"
  else
    "$hc" rig "$cfg" --duration "$dur" --json --run-id "$id" --export "$work/$name.obj" \
      > "$work/$name.json" 2> "$work/$name.err" &
    local rig=$!
    sleep 3
    "$@" --rig-id "$id" > "$work/$name.consumer.json" 2> "$work/$name.consumer.err" || true
    wait "$rig" || echo '{"failure": "see err"}' > "$work/$name.json"
  fi
}
run_case baseline "$(case_cfg baseline '')"
run_case poly8 "$(case_cfg poly8 $'[rig]\ncameras = "poly8"')"
run_case poly12 "$(case_cfg poly12 $'[rig]\ncameras = "poly12"')"
run_case poly20 "$(case_cfg poly20 $'[rig]\ncameras = "poly20"')"
run_case hd720 "$(case_cfg hd720 "[rig]
cameras = \"$work/hd4.toml\"")"
run_case level9 "$(case_cfg level9 $'[rig]\nlevel = 9')"
run_case level10 "$(case_cfg level10 $'[rig]\nlevel = 10')"
run_case sleeper "$(case_cfg sleeper '')" timeout $((dur - 8)) ./target/release/examples/slow_consumer --sleep-ms 1000
run_case slowdisk "$(case_cfg slowdisk '')" "$hc" record --out "$work/slow.mcap" --duration $((dur - 5)) --write-limit 1 --json
python3 - "$work" <<'PY'
import json, sys, pathlib
w = pathlib.Path(sys.argv[1])
def load(p):
    try:
        return json.loads(p.read_text())
    except Exception:
        return None
base = load(w / "baseline.json")
b_hz = base["throughput_hz"] if base else float("nan")
print(f"{'case':<10} {'poses/s':>8} {'vs base':>8} {'drops':>6} {'e2e p50':>8} {'p99 ms':>7}  consumer / notes")
for name in ["baseline", "poly8", "poly12", "poly20", "hd720", "level9", "level10", "sleeper", "slowdisk"]:
    d = load(w / f"{name}.json")
    if not d or "throughput_hz" not in d:
        err = (w / f"{name}.err").read_text().strip().splitlines()
        print(f"{name:<10} refused: {err[-1] if err else 'no output'}")
        continue
    hz = d["throughput_hz"]
    e = d["latency_ms"]["end_to_end"]
    note = ""
    c = load(w / f"{name}.consumer.json")
    if c and "frames_taken" in c:
        note = f"took {c['frames_taken']} frame sets, missed {c['frames_missed']}"
    elif c and "received" in c:
        rec = sum(c["received"].values()); drop = sum(c["dropped"].values())
        note = f"recorder: {drop} of {rec} samples dropped, {c.get('bytes', 0)/1e6:.0f} MB written"
    st = d.get("stages", {})
    skipped = ", ".join(f"{k} {v['dropped']}" for k, v in st.items() if v.get("dropped"))
    if skipped:
        note += ("; " if note else "") + "skipped by stage: " + skipped
    print(f"{name:<10} {hz:8.1f} {100*(hz/b_hz-1):+7.1f}% {d['drops']:6} {e['p50']:8.1f} {e['p99']:7.1f}  {note}")
PY
