#!/usr/bin/env bash
# A large fleet flown against `swarm-exec sim` in a process of its own, so that the executor's
# and the stub's CPU are measured apart (`/usr/bin/time`). Greedy plans (the learned policy
# plans a fleet this size too slowly for flight, docs/results.md), the default ceiling (120 m),
# the stub's battery at 4000 s. A fleet of more than PER vehicles is split over MAVLink networks
# of PER each (the stub serves each on its own socket, the executor connects to each).
# Per run: executed / simulated makespan (the same decisions), holds, minimum separation (the
# stub's record: every pair, every physics step, take-off to the last landing), highest
# altitude flown (the stub's tracks, above the depot), largest setpoint gap (mission time), tasks done, each process's CPU
# (user + system) and the wall time.
# Usage: benches/dry-run-scale.sh MISSION SPEEDUP [PER] [RUNS]
#   e.g. benches/dry-run-scale.sh scale-n300-m1000 2 150   (results: benches/results/dry-run-scale.txt)
set -eu
cd "$(dirname "$0")/.."
B=${SWARM_EXEC:-target/release/swarm-exec}
MISSION=$1 SPEEDUP=$2 PER=${3:-253} RUNS=${4:-1}
OUT=benches/results/dry-run-scale.txt
N=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['fleet']['size'])" "mission/$MISSION.json")
# The last run's logs and report stay here (the stub's record, large, does not).
TMP=$(mktemp -d)
SIM=
trap '[ -n "$SIM" ] && kill "$SIM" 2>/dev/null; rm -f "$TMP/record.json"; echo "logs: $TMP" >&2' EXIT
{
    echo "# $(date -u +%F) $(git describe --always --dirty) ($B, $(nproc) cores)"
    echo "mission vehicles networks speedup run executed_s simulated_s ratio holds hold_s max_hold_s min_separation_m highest_m max_setpoint_gap_ms tasks_done exec_cpu_s stub_cpu_s wall_s"
    for run in $(seq "$RUNS"); do
        /usr/bin/time -f "%U %S %e" -o "$TMP/sim.time" $B sim --vehicles "$N" --vehicles-per-network "$PER" \
            --speedup "$SPEEDUP" --battery-endurance-s 4000 --record "$TMP/record.json" > "$TMP/sim.out" 2> "$TMP/sim.err" &
        SIM=$!
        # One shared socket per network, printed on the network's `sysid 1` line once bound.
        NETWORKS=$(( (N + PER - 1) / PER ))
        until [ "$(grep -c 'sysid 1: listening' "$TMP/sim.out")" -ge "$NETWORKS" ]; do
            kill -0 "$SIM" || { cat "$TMP/sim.err" >&2; exit 1; }
            sleep 0.2
        done
        CONNECT=$(grep 'sysid 1: listening' "$TMP/sim.out" |
            sed -E 's/.*network ([0-9]+) sysid 1: listening ([0-9.:]+).*/--connect \1=udpout:\/\/\2/')
        /usr/bin/time -f "%U %S %e" -o "$TMP/exec.time" $B --mission "mission/$MISSION.json" --speedup "$SPEEDUP" \
            --policy greedy --vehicles-per-network "$PER" $CONNECT --report "$TMP/r.json" \
            > "$TMP/exec.out" 2> "$TMP/exec.err" || echo "executor exit $? (log: last lines below)" >&2
        # SIGINT to the stub itself (a background job's `time` ignores it): it writes its record.
        pkill -INT -P "$SIM"; wait "$SIM" || true; SIM=
        tail -3 "$TMP/exec.err" >&2
        python3 - "$MISSION" "$N" "$NETWORKS" "$SPEEDUP" "$run" "$TMP" <<'PY'
import json, sys
name, n, networks, speedup, run, tmp = sys.argv[1:]
r = json.load(open(f"{tmp}/r.json"))
record = json.load(open(f"{tmp}/record.json"))
cpu = lambda f: sum(float(x) for x in open(f"{tmp}/{f}").read().split()[-3:-1])
wall = float(open(f"{tmp}/exec.time").read().split()[-1])
done = sum(1 for t in r["tasks"] if t.get("finish") is not None)
executed, simulated = r["makespan"], r["replayed_makespan"]
ratio = executed / simulated if executed and simulated else float("nan")
closest = (record["closest_approach"] or {}).get("distance_m", float("nan"))
highest = max((s["position_enu_m"]["up"] for t in record["tracks"] for s in t["samples"]), default=float("nan"))
h = r["holds"]
print(f"{name} {n} {networks} {speedup} {run} {executed or float('nan'):.1f} {simulated or float('nan'):.1f} "
      f"{ratio:.4f} {h['count']} {h['total_s']:.0f} {h['max_s']:.0f} {closest:.2f} "
      f"{highest:.1f} {r['max_setpoint_gap_ms']:.0f} {done}/{len(r['tasks'])} {cpu('exec.time'):.1f} "
      f"{cpu('sim.time'):.1f} {wall:.1f}")
PY
    done
} | tee -a "$OUT"
