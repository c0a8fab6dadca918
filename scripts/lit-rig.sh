#!/usr/bin/env bash
# The rig over camera images lit as real ones are (`sim --images --lighting real`), frames that
# change: RIG's cameras see Pose-A, Pose-C, Pose-E, each held 1 s, after 6 frames of the empty
# scene; the capture stage decodes and segments every frame (adaptive model). Prints the rig's
# summary (rate, drops, segmentation ms per view, lowest view confidence, tracking).
# Usage: [LIGHTING=flat] bash scripts/lit-rig.sh [RIG] [SECONDS] [extra `handclay rig` arguments…]
set -euo pipefail
cd "$(dirname "$0")/.."
rig=${1:-thesis4}
secs=${2:-8}
shift $(( $# > 2 ? 2 : $# ))
cargo build --release --locked -p handclay -p handclay-rig-node --bins
h=./target/release/handclay
dir=$(mktemp -d "${TMPDIR:-/tmp}/handclay-lit-XXXXXX")
trap 'rm -rf "$dir"' EXIT
p=0
for pose in Pose-A Pose-C Pose-E; do
    $h sim --images --lighting "${LIGHTING:-real}" --seed 77 --rig "$rig" --pose "$pose" --out "$dir/pose$p" >/dev/null
    p=$((p + 1))
done
for img in "$dir"/pose0/images/*.png; do
    cam=$(basename "$img" .png)
    mkdir -p "$dir/seq/$cam"
    n=0
    for k in 0 1 2 0 1 2; do
        f="$dir/pose0/background/$cam.png"
        [ "$k" != 0 ] && f="$dir/pose0/background/$cam-$k.png"
        ln "$f" "$dir/seq/$cam/$(printf %04d $n).png"; n=$((n + 1))
    done
    for q in 0 1 2; do
        for _ in $(seq 30); do
            ln "$dir/pose$q/images/$cam.png" "$dir/seq/$cam/$(printf %04d $n).png"; n=$((n + 1))
        done
    done
done
cat > "$dir/rig.toml" <<TOML
[rig]
cameras = "$rig"

[capture]
source = "images"
folder = "$dir/seq"

[capture.segment]
background = "$dir/pose0/background"

[clay]
enabled = false
TOML
$h rig --duration "$secs" "$dir/rig.toml" "$@"
