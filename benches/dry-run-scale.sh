#!/usr/bin/env bash
# 40 vehicles / 200 tasks: stub and executor as separate processes, CPU use of each.
set -u
B=${SWARM_EXEC:-target/release/swarm-exec}
cd "$(dirname "$0")/.."
/usr/bin/time -v $B sim --vehicles 40 --speedup 10 --duration-s 4000 --battery-endurance-s 4000 > benches/results/scale-sim.out 2> benches/results/scale-sim.time &
SIM=$!
sleep 2
/usr/bin/time -v $B --mission mission/scale-n40-m200.json --speedup 10 --policy greedy --mode lf --report benches/results/scale-report.json > benches/results/scale-exec.out 2> benches/results/scale-exec.time
pkill -INT -P $SIM; wait $SIM
echo done
