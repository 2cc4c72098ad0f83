#!/usr/bin/env bash
# Every row of the speed targets, measured as `tumble run SCENE --threads T --quiet` runs it
# (steady state, benches/rate.sh), for one or more builds one after the other, so that their
# ratios come from one go:
#
#   benches/rows.sh [BINARY ...]     # default: target/release/tumble
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
[ $# -gt 0 ] || set -- "$root/target/release/tumble"
s=$root/benches/scenes
# scene, warm-up steps, measured steps, threads
rows=(
    "disks 2000 20000 1"
    "sc-alpha0.001 2000 20000 1"
    "sc-alpha1 2000 20000 1"
    "sc-alpha4 2000 20000 1"
    "ellipsoids 2000 6000 1"
    "sc-alpha1-n16384 500 2000 1"
    "sc-alpha1-n65536 200 600 1"
    "sc-alpha1-n16384 500 2000 2"
)
for row in "${rows[@]}"; do
    read -r scene warm measure threads <<<"$row"
    for bin in "$@"; do
        printf '%s, %s thread(s): ' "$(basename "$bin")" "$threads"
        TUMBLE=$bin "$root/benches/rate.sh" "$s/$scene.ron" "$warm" "$measure" "$threads"
    done
done
