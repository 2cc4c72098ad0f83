#!/usr/bin/env bash
# Instructions per particle-step of `tumble run` in the steady state, counted by callgrind
# (repeatable where wall time is not): runs the scene for WARM and WARM + MEASURE steps under
# callgrind and divides the difference by MEASURE * N; prints the top functions of the
# difference too (self cost, inlined code attributed to its source file).
#
#   benches/callgrind.sh SCENE.ron [WARM] [MEASURE] [TOP]
set -euo pipefail
scene=$1
warm=${2:-1000}
measure=${3:-2000}
top=${4:-15}
root=$(cd "$(dirname "$0")/.." && pwd)
bin=${TUMBLE:-$root/target/release/tumble}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
count() {
    sed -E "s/duration: *Steps\([0-9]+\)/duration: Steps($1)/; s/discard: *Steps\([0-9]+\)/discard: Steps($(($1 / 2)))/" \
        "$scene" >"$tmp/s$1.ron"
    valgrind --tool=callgrind --callgrind-out-file="$tmp/cg$1" "$bin" run "$tmp/s$1.ron" \
        --threads 1 --quiet --overwrite --output "$tmp/o$1" >/dev/null 2>&1
}
count "$warm" &
count $((warm + measure))
wait
n=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['particles'])" "$tmp/o$((warm + measure))/summary.json")
python3 - "$tmp/cg$warm" "$tmp/cg$((warm + measure))" "$measure" "$n" "$top" "$(basename "$scene" .ron)" <<'PY'
import re, subprocess, sys
def load(path):
    out = subprocess.run(["callgrind_annotate", "--inclusive=no", "--auto=no", "--threshold=100", path],
                         capture_output=True, text=True).stdout
    total, rows = None, {}
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+) \([^)]*\)\s+(\S.*)$", line)
        if not m:
            continue
        v, name = int(m.group(1).replace(",", "")), m.group(2)
        if "PROGRAM TOTALS" in name:
            total = v
        else:
            name = re.sub(r" \[.*\]$", "", name)
            # Inlined code is charged to its source file: group by the function it ran in.
            name = name.split(":", 1)[-1] if ":" in name else name
            rows[name] = rows.get(name, 0) + v
    return total, rows
(t1, a), (t2, b) = load(sys.argv[1]), load(sys.argv[2])
steps, n, top, name = int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
per = (t2 - t1) / (steps * n)
print(f"{name}: N = {n}, {per:.1f} instructions per particle-step (steady state, {steps} steps)")
rows = sorted(((b.get(k, 0) - a.get(k, 0), k) for k in set(a) | set(b)), reverse=True)
for v, k in rows[:top]:
    print(f"  {100 * v / (t2 - t1):5.1f}% {v / (steps * n):7.1f}  {k[:140]}")
PY
