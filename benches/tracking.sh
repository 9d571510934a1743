#!/usr/bin/env bash
# Executed makespan against the simulator's on the same decisions (`replayed_makespan`), in dry
# runs on the stub (PX4's position control): site-a (10 vehicles, default planner) and
# scale-n40-m200 (40 vehicles, greedy). Run it inside `unshare -n` on a shared machine.
# Usage: benches/tracking.sh [RUNS]   (results: benches/results/tracking.txt)
set -eu
cd "$(dirname "$0")/.."
B=${SWARM_EXEC:-target/release/swarm-exec}
RUNS=${1:-3}
OUT=benches/results/tracking.txt
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
{
    echo "# $(date -u +%F) $(git rev-parse --short HEAD) ($B, $(nproc) cores)"
    echo "mission vehicles run executed_s replayed_s ratio max_setpoint_gap_ms min_separation_m tasks_done"
    for spec in "site-a 10" "scale-n40-m200 40"; do
        set -- $spec
        extra=()
        [ "$1" = scale-n40-m200 ] && extra=(--policy greedy --battery-endurance-s 4000)
        for run in $(seq "$RUNS"); do
            $B --mission "mission/$1.json" --dry-run --speedup 10 "${extra[@]}" --report "$TMP/r.json" > /dev/null 2>&1 || true
            python3 - "$1" "$2" "$run" "$TMP/r.json" <<'PY'
import json, sys
name, n, run, path = sys.argv[1:]
r = json.load(open(path))
done = sum(1 for t in r["tasks"] if t.get("finish") is not None)
ratio = r["makespan"] / r["replayed_makespan"] if r.get("replayed_makespan") else float("nan")
print(f"{name} {n} {run} {r['makespan']:.1f} {r['replayed_makespan'] or float('nan'):.1f} {ratio:.4f} "
      f"{r['max_setpoint_gap_ms']:.0f} {r['min_separation_m']:.2f} {done}/{len(r['tasks'])}")
PY
        done
    done
} | tee -a "$OUT"
