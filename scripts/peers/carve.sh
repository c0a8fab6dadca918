#!/usr/bin/env bash
# handclay's carve against the dense look-up-table carve a user would write in numpy, on the
# same scene in the same run: a hand-sized scene seen by 4 cameras, a 256 mm cube at 1 mm cells
# (256³). `handclay bench carve` carries the same dense carve in Rust as its own baseline; this
# adds numpy's (installed into .venv-peers from the package registry). Arguments: the pose
# (default Pose-H). Writes out/peers/carve.json.
set -euo pipefail
cd "$(dirname "$0")/../.."
pose="${1:-Pose-H}"
bash scripts/setup.sh
cargo build --release --locked -p handclay
if [ ! -x .venv-peers/bin/python ]; then
    python3 -m venv .venv-peers
    .venv-peers/bin/pip install -q numpy
fi
mkdir -p out/peers
scene=out/peers/scene
./target/release/handclay sim --pose "$pose" --out "$scene" >/dev/null
# The hand's box centre (from the truth's keypoints), rounded to the millimetre.
read -r cx cy cz < <(python3 -c "
import json; k = json.load(open('$scene/truth.json'))['keypoints'].values()
print(*[round((min(p[i] for p in k) + max(p[i] for p in k)) / 2) for i in range(3)])")
./target/release/handclay bench carve --silhouettes "$scene" --side 256 --centre "$cx" "$cy" "$cz" \
    --level 8 --repeat 21 --json > out/peers/handclay.json
.venv-peers/bin/python scripts/peers/carve_numpy.py --scene "$scene" --side 256 \
    --centre "$cx" "$cy" "$cz" --level 8 --repeat 5 > out/peers/numpy.json
python3 - <<'PY'
import json
h = json.load(open("out/peers/handclay.json")); n = json.load(open("out/peers/numpy.json"))
rows = {r["variant"]: r for r in h["rows"]}
d = h["dense"][0]
ours = {
    "summed areas, one thread": rows["summed areas"]["carve_with_maps_ms"],
    "summed areas, two threads": rows["summed areas"]["two_threads_with_maps_ms"],
    "sums + tables, two threads": rows["sums + tables"]["two_threads_with_maps_ms"],
}
print(f"scene: {h['pose']}, 256 mm cube at 1 mm cells ({d['voxels']} voxels), 4 cameras; warm medians, maps included")
print(f"  numpy dense look-up-table carve: {n['carve_ms']:.1f} ms ({n['inside']} voxels inside)")
print(f"  Rust dense look-up-table carve:  {d['dense_ms']:.1f} ms ({d['inside']} inside, {d['violations']} outside our inner..outer)")
for k, v in ours.items():
    print(f"  handclay octree, {k}: {v:.2f} ms -> {n['carve_ms'] / v:.0f}x numpy, {d['dense_ms'] / v:.0f}x Rust dense")
json.dump({"numpy": n, "rust_dense": d, "ours_ms": ours}, open("out/peers/carve.json", "w"), indent=1)
PY
