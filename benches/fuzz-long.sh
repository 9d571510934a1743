#!/usr/bin/env bash
# A long fuzzing run of the MAVLink receive path (crates/fleet/src/fuzz.rs) and the mission parser
# (tests/properties.rs): batches with distinct seeds until MINUTES have passed (default 60),
# at low priority, one thread. Prints one line per batch and a total; exit 1 on any failure.
set -u
MINUTES=${1:-60}
cd "$(dirname "$0")/.."
bins=$(cargo test --release --workspace --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json,sys
for l in sys.stdin:
    m=json.loads(l)
    if m.get("reason")=="compiler-artifact" and m.get("executable") and m["target"]["name"] in ("swarm_fleet","properties") and m["target"]["kind"]!=["bin"]:
        print(m["target"]["name"], m["executable"])')
lib=$(echo "$bins" | awk '$1=="swarm_fleet"{print $2}'); props=$(echo "$bins" | awk '$1=="properties"{print $2}')
# A filter that matches nothing passes: make sure both selections hold tests.
for check in "$lib fuzz::" "$props the_mission_parser"; do
  $check --list 2>/dev/null | grep -q ': test$' || { echo "no tests found for: $check" >&2; exit 1; }
done
start=$(date +%s); batch=0; ingress=0; parser=0; fails=0
while [ $(( $(date +%s) - start )) -lt $(( MINUTES * 60 )) ]; do
  batch=$((batch + 1))
  PROPTEST_RNG_SEED=$((1000 + batch)) PROPTEST_CASES=500000 nice -n 19 "$lib" --test-threads=1 fuzz:: > /dev/null 2>&1 || fails=$((fails + 1))
  PROPTEST_RNG_SEED=$((2000 + batch)) PROPTEST_CASES=100000 nice -n 19 "$props" --test-threads=1 the_mission_parser one_arbitrary > /dev/null 2>&1 || fails=$((fails + 1))
  ingress=$((ingress + 3 * 500000)); parser=$((parser + 3 * 100000))
  echo "batch $batch at $(( $(date +%s) - start )) s: ingress cases $ingress, parser cases $parser, failed batches $fails"
done
echo "end $(date -u +%FT%TZ): $(( $(date +%s) - start )) s, $batch batches, ingress cases $ingress, parser cases $parser, failed batches $fails"
[ "$fails" -eq 0 ]
