#!/usr/bin/env bash
# The results table (docs/results.md): the learned policy's rows beside greedy and search, every Table II
# scenario, 50 instances (bench seed 0); JSON per row, table.md and paired.md in benches/results/. About
# 35 minutes on 2 idle cores (SKIP_BASELINES=1 leaves out greedy and search). The /ort rows need
# ONNX Runtime: ORT_DYLIB_PATH, or the wheel that tests/onnxruntime.sh installs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/swarm-exec
out=benches/results
ort="${ORT_DYLIB_PATH:-$(ls tests/.venv-onnxruntime/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* | head -n 1)}"
echo "ONNX Runtime: $ort"

bench() { name=$1; shift; echo "== $name: bench $*"; $bin bench --json "$@" > $out/$name.json; }
bench onnx-lf                 --policy onnx --mode lf
bench onnx-ort-lf             --policy onnx --mode lf --onnx-backend onnxruntime:$ort
bench onnx-ort-ia             --policy onnx --mode ia --onnx-backend onnxruntime:$ort
bench onnx-ort-lf-sampled-1000 --policy onnx --mode lf --onnx-backend onnxruntime:$ort --samples 100000 --budget-ms 1000
bench onnx-ort-lf-sampled-search-1000 --policy onnx --mode lf --onnx-backend onnxruntime:$ort --samples 100000 --budget-ms 1000 --with-search
[[ -n "${SKIP_BASELINES:-}" ]] || {
    bench greedy-lf           --policy greedy --mode lf
    bench greedy-ia           --policy greedy --mode ia
    bench search-lf-1000      --policy search --mode lf --budget-ms 1000
}
python3 benches/table.py $out/{onnx-lf,onnx-ort-lf,onnx-ort-ia,onnx-ort-lf-sampled-1000,onnx-ort-lf-sampled-search-1000,greedy-lf,greedy-ia,search-lf-1000}.json > $out/table.md
# The targets' comparisons instance by instance (same seed, same instances).
[[ -n "${SKIP_BASELINES:-}" ]] || { python3 benches/paired.py $out/onnx-ort-ia.json $out/greedy-ia.json; echo
  python3 benches/paired.py $out/onnx-ort-lf-sampled-search-1000.json $out/search-lf-1000.json; } > $out/paired.md

# 300 agents / 1000 tasks, greedy decoding, on both backends.
$bin generate --agents 300 --tasks 1000 --seed 1 > /tmp/swarm-exec-n300-m1000.json
for backend in tract onnxruntime:$ort; do
    $bin plan --mission /tmp/swarm-exec-n300-m1000.json --policy onnx --mode lf --onnx-backend $backend --json \
        | python3 -c "import json, sys; r = json.load(sys.stdin); print('n300-m1000 onnx lf $backend'.replace('$ort', 'ORT'), 'success', r['success'], 'makespan %.3f' % r['makespan'], 'plan %.0f ms' % r['plan_time_ms'], 'decisions', r['decisions'], 'per decision %.1f ms' % (r['plan_time_ms'] / r['decisions']))"
done > $out/onnx-n300-m1000.txt
cat $out/onnx-n300-m1000.txt
