#!/usr/bin/env bash
# Separation under the ceiling (`src/exec/airspace.rs`) in dry runs on the stub, greedy, 10x:
# site-a at the default ceiling (43 levels for 10 vehicles) and at 25 m (5 levels: two
# vehicles to a level), the 40-, 100- vehicle site missions at the default ceiling. Per run:
# executed / simulated makespan (the same decisions), holds, minimum separation (the stub's
# record), highest altitude flown, largest setpoint gap, tasks done, CPU (user + system) over
# the wall time of the one process (executor and stub). Run it inside `unshare -n`.
# Usage: benches/airspace.sh [RUNS]   (results: benches/results/airspace.txt)
set -eu
cd "$(dirname "$0")/.."
B=${SWARM_EXEC:-target/release/swarm-exec}
RUNS=${1:-1}
OUT=benches/results/airspace.txt
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
{
    echo "# $(date -u +%F) $(git rev-parse --short HEAD) ($B, $(nproc) cores)"
    echo "mission vehicles ceiling_m run executed_s simulated_s ratio holds hold_s max_hold_s min_separation_m highest_m max_setpoint_gap_ms tasks_done cpu_s wall_s"
    for spec in "site-a 10 120" "site-a 10 25" "scale-n40-m200 40 120" "scale-n100-m300 100 120"; do
        set -- $spec
        for run in $(seq "$RUNS"); do
            /usr/bin/time -f "%U %S %e" -o "$TMP/time" $B --mission "mission/$1.json" --dry-run --speedup 10 \
                --policy greedy --battery-endurance-s 4000 --ceiling-m "$3" --report "$TMP/r.json" > /dev/null 2>&1 || true
            python3 - "$1" "$2" "$3" "$run" "$TMP/r.json" "$TMP/time" <<'PY'
import json, sys
name, n, ceiling, run, path, timing = sys.argv[1:]
r = json.load(open(path))
user, system, wall = (float(x) for x in open(timing).read().split()[-3:])
done = sum(1 for t in r["tasks"] if t.get("finish") is not None)
executed, simulated = r["makespan"], r["replayed_makespan"]
ratio = executed / simulated if executed and simulated else float("nan")
highest = max((p[3] for track in r["tracks"] for p in track), default=float("nan"))
h = r["holds"]
print(f"{name} {n} {ceiling} {run} {executed or float('nan'):.1f} {simulated or float('nan'):.1f} {ratio:.4f} "
      f"{h['count']} {h['total_s']:.0f} {h['max_s']:.0f} {r['min_separation_m']:.2f} {highest:.1f} "
      f"{r['max_setpoint_gap_ms']:.0f} {done}/{len(r['tasks'])} {user + system:.1f} {wall:.1f}")
PY
        done
    done
} | tee -a "$OUT"
