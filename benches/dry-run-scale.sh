#!/usr/bin/env bash
# 40 vehicles / 200 tasks: stub and executor as separate processes, CPU use of each.
set -u
B=${SWARM_EXEC:-target/release/swarm-exec}
cd "$(dirname "$0")/.."
/usr/bin/time -v $B sim --vehicles 40 --speedup 10 --duration-s 4000 --battery-endurance-s 4000 > benches/results/scale-sim.out 2> benches/results/scale-sim.time &
SIM=$!
# The stub binds one ephemeral port and prints it; the executor speaks first to it.
until PORT=$(grep -om1 'listening [0-9.]*:[0-9]*' benches/results/scale-sim.out | cut -d: -f2) && [ -n "$PORT" ]; do sleep 0.2; done
/usr/bin/time -v $B --mission mission/scale-n40-m200.json --speedup 10 --policy greedy --mode lf --connect udpout://127.0.0.1:$PORT --report benches/results/scale-report.json > benches/results/scale-exec.out 2> benches/results/scale-exec.time
pkill -INT -P $SIM; wait $SIM
echo done
