#!/usr/bin/env bash
# The executed makespan of dry runs with each planner in flight, at 10x on the stub: the default
# (the learned policy, sampling with search on top, re-planned from the live state) against
# `--policy search` (lf mode), on site-a (10 vehicles) and site-n8-m24 (8 vehicles, fewer than
# any training instance had: `generate --agents 8 --tasks 24 --seed 8` scaled to a 250 m site,
# durations x 10). Run it inside `unshare -n` on a shared machine. Usage: benches/planner-in-flight.sh [RUNS]
# (results: benches/results/planner-in-flight.txt)
set -eu
cd "$(dirname "$0")/.."
B=${SWARM_EXEC:-target/release/swarm-exec}
RUNS=${1:-1}
OUT=benches/results/planner-in-flight.txt
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
{
    echo "# $(date -u +%F) $(git rev-parse --short HEAD) ($B, $(nproc) cores)"
    echo "mission run planner predicted_s executed_s replayed_s min_separation_m tasks_done exit"
    for mission in site-a site-n8-m24; do
        for run in $(seq "$RUNS"); do
            for planner in default search; do
                flags=()
                [ "$planner" = search ] && flags=(--policy search)
                code=0
                $B --mission "mission/$mission.json" --dry-run --speedup 10 "${flags[@]}" --report "$TMP/r.json" \
                    > /dev/null 2>&1 || code=$?
                python3 - "$mission" "$run" "$planner" "$TMP/r.json" "$code" <<'PY'
import json, sys
mission, run, planner, path, code = sys.argv[1:]
r = json.load(open(path))
done = sum(1 for t in r["tasks"] if t.get("finish") is not None)
f = lambda v, digits=1: "-" if v is None else f"{v:.{digits}f}"
print(f"{mission} {run} {planner} {f(r.get('predicted_makespan'))} {f(r.get('makespan'))} "
      f"{f(r.get('replayed_makespan'))} {f(r.get('min_separation_m'), 2)} {done}/{len(r['tasks'])} {code}")
PY
            done
        done
    done
} | tee -a "$OUT"
