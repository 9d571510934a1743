#!/usr/bin/env bash
# The learned policy's speed on tract, this tree's build against another build in the same run
# (runs interleaved, medians): `benches/learned-speed.sh [BEFORE_BIN] [RUNS]`.
#  1. `bench --policy onnx --mode ia|lf` on n20-m50 and n40-m200 (50 instances, bench seed 0):
#     the median time per plan and per decision, and the mean makespan (the same decisions give
#     the same makespan to the last digit);
#  2. `plan --policy onnx` of `generate --agents 20 --tasks 50 --seed 7`, ia and lf, RUNS runs
#     (default 11): medians of the plan time and of the whole process's wall time;
#  3. `plan --policy onnx --mode lf` of `generate --agents 300 --tasks 1000 --seed 1`, once.
# Appends to benches/results/learned-speed.txt. Measure on a quiet machine.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
after=target/release/swarm-exec
before="${1:-}"
runs="${2:-11}"
out=benches/results/learned-speed.txt
tmp="$(mktemp -d)"
bins=("$after"); [[ -n "$before" ]] && bins=("$before" "$after")
name() { [[ "$1" == "$after" ]] && echo "this tree" || echo "$1"; }

{
echo "== $(date -u +%Y-%m-%dT%H:%MZ) $(git describe --always --dirty) $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg); before: ${before:-none}"
for scenario in ${SCENARIOS-n20-m50 n40-m200}; do
    for mode in ia lf; do
        for bin in "${bins[@]}"; do
            "$bin" bench --scenario "$scenario" --policy onnx --mode "$mode" --json 2>/dev/null \
                | python3 -c "import json, sys; r = json.load(sys.stdin)[0]; print('bench %s %s [%s]: median %.1f ms per plan, %.3f ms per decision, makespan %.6f' % (sys.argv[1], sys.argv[2], sys.argv[3], r['time_s_median'] * 1e3, r['decision_ms_median'], r['makespan']))" \
                    "$scenario" "$mode" "$(name "$bin")"
        done
    done
done
"$after" generate --agents 20 --tasks 50 --seed 7 > "$tmp/n20-m50.json"
for mode in ia lf; do
    for i in $(seq "$runs"); do
        for bin in "${bins[@]}"; do
            start=$(date +%s.%N)
            "$bin" plan --mission "$tmp/n20-m50.json" --policy onnx --mode "$mode" --json > "$tmp/plan.json"
            wall=$(echo "$(date +%s.%N) - $start" | bc)
            python3 -c "import json, sys; r = json.load(open(sys.argv[1])); print(sys.argv[2], r['plan_time_ms'], float(sys.argv[3]) * 1e3, r['decisions'], r['makespan'])" \
                "$tmp/plan.json" "$(name "$bin" | tr ' ' _)" "$wall" >> "$tmp/plans-$mode.txt"
        done
    done
    python3 - "$tmp/plans-$mode.txt" "$mode" <<'PY'
import statistics, sys
rows = {}
for line in open(sys.argv[1]):
    name, plan, wall, decisions, makespan = line.split()
    rows.setdefault(name, []).append((float(plan), float(wall), int(decisions), float(makespan)))
for name, r in rows.items():
    print("plan generate 20/50 seed 7 %s [%s]: %d runs, median plan %.1f ms (%.1f-%.1f), median wall %.0f ms, %d decisions, makespan %.6f" % (
        sys.argv[2], name.replace("_", " "), len(r), statistics.median(x[0] for x in r), min(x[0] for x in r), max(x[0] for x in r),
        statistics.median(x[1] for x in r), r[0][2], r[0][3]))
PY
done
[[ -n "${SKIP_300:-}" ]] || {
"$after" generate --agents 300 --tasks 1000 --seed 1 > "$tmp/n300-m1000.json"
for bin in "${bins[@]}"; do
    "$bin" plan --mission "$tmp/n300-m1000.json" --policy onnx --mode lf --json \
        | python3 -c "import json, sys; r = json.load(sys.stdin); print('plan n300-m1000 lf [%s]: %.1f s, %d decisions, %.1f ms per decision, makespan %.6f' % (sys.argv[1], r['plan_time_ms'] / 1e3, r['decisions'], r['plan_time_ms'] / r['decisions'], r['makespan']))" "$(name "$bin")"
done
}
} | tee -a "$out"
rm -rf "$tmp"
