#!/usr/bin/env bash
# Steady-state throughput of `tumble run` on a scene, on one thread: runs the scene twice, for
# WARM and for WARM + MEASURE steps, and divides the extra steps by the extra wall time, so the
# random start's relaxation, set-up and output are left out.
#
#   benches/rate.sh SCENE.ron [WARM] [MEASURE] [THREADS]
#
# prints: scene, N, steady-state particle-steps/s, and the whole-run figure of summary.json.
set -euo pipefail
scene=$1
warm=${2:-4000}
measure=${3:-10000}
threads=${4:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${TUMBLE:-$root/target/release/tumble}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
wall() { # steps -> wall seconds of the run (from summary.json)
    sed -E "s/duration: *Steps\([0-9]+\)/duration: Steps($1)/; s/discard: *Steps\([0-9]+\)/discard: Steps($(($1 / 2)))/" \
        "$scene" >"$tmp/s$1.ron"
    "$bin" run "$tmp/s$1.ron" --threads "$threads" --quiet --overwrite --output "$tmp/o$1" >/dev/null
    python3 -c "import json,sys; p=json.load(open(sys.argv[1]))['performance']; print(p['wall_seconds'], p['particle_steps_per_second'])" "$tmp/o$1/summary.json"
}
read -r w1 _ < <(wall "$warm")
read -r w2 whole < <(wall $((warm + measure)))
n=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['particles'])" "$tmp/o$((warm + measure))/summary.json")
python3 -c "
import sys
n, m, w1, w2, whole = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
print(f'{sys.argv[6]}: N = {n}, steady state {n * m / (w2 - w1):.3e} particle-steps/s (whole run {whole:.3e})')
" "$n" "$measure" "$w1" "$w2" "$whole" "$(basename "$scene" .ron)"
