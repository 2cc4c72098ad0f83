#!/usr/bin/env bash
# Steady-state throughput of `tumble run` on a scene, on one thread: runs the scene twice, for
# WARM and for WARM + MEASURE steps, and divides the extra steps by the extra wall time, so the
# random start's relaxation, set-up and output are left out. The CPU time (user + system) of
# the runs is divided too: on a shared machine it is the steadier figure of the two.
#
#   benches/rate.sh SCENE.ron [WARM] [MEASURE] [THREADS]
#
# prints: scene, N, steady-state particle-steps/s by wall time and by CPU time, and the
# whole-run figure of summary.json.
set -euo pipefail
scene=$1
warm=${2:-4000}
measure=${3:-10000}
threads=${4:-1}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${TUMBLE:-$root/target/release/tumble}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
wall() { # steps -> wall seconds of the run (from summary.json), whole-run rate, CPU seconds
    sed -E "s/duration: *Steps\([0-9]+\)/duration: Steps($1)/; s/discard: *Steps\([0-9]+\)/discard: Steps($(($1 / 2)))/" \
        "$scene" >"$tmp/s$1.ron"
    /usr/bin/time -f "%U %S" -o "$tmp/t$1" \
        "$bin" run "$tmp/s$1.ron" --threads "$threads" --quiet --overwrite --output "$tmp/o$1" >/dev/null
    python3 -c "import json,sys; p=json.load(open(sys.argv[1]))['performance']; u,s=open(sys.argv[2]).read().split()[-2:]; print(p['wall_seconds'], p['particle_steps_per_second'], float(u)+float(s))" "$tmp/o$1/summary.json" "$tmp/t$1"
}
read -r w1 _ c1 < <(wall "$warm")
read -r w2 whole c2 < <(wall $((warm + measure)))
n=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['particles'])" "$tmp/o$((warm + measure))/summary.json")
python3 -c "
import sys
n, m, w1, w2, whole, c1, c2 = int(sys.argv[1]), int(sys.argv[2]), *map(float, sys.argv[3:8])
print(f'{sys.argv[8]}: N = {n}, steady state {n * m / (w2 - w1):.3e} particle-steps/s by wall time, {n * m / (c2 - c1):.3e} by CPU time (whole run {whole:.3e})')
" "$n" "$measure" "$w1" "$w2" "$whole" "$c1" "$c2" "$(basename "$scene" .ron)"
