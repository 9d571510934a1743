#!/usr/bin/env bash
# The learned policy's rows of the README's results table, beside same-run baselines: every
# Table II scenario, 50 instances (bench seed 0). Outputs in benches/results/. About 25 minutes
# on 2 idle cores. The /ort rows need ONNX Runtime: ORT_DYLIB_PATH, or the wheel that
# tests/onnxruntime.sh installs.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=target/release/swarm-exec
out=benches/results
ort="${ORT_DYLIB_PATH:-$(ls tests/.venv-onnxruntime/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* | head -n 1)}"
echo "ONNX Runtime: $ort"

$bin bench --policy onnx --mode lf                                  > $out/onnx-lf.txt
$bin bench --policy onnx --mode lf --onnx-backend onnxruntime:$ort  > $out/onnx-ort-lf.txt
$bin bench --policy onnx --mode ia --onnx-backend onnxruntime:$ort  > $out/onnx-ort-ia.txt
$bin bench --policy onnx --mode lf --onnx-backend onnxruntime:$ort --samples 100000 --budget-ms 1000 > $out/onnx-ort-lf-sampled-1000.txt
$bin bench --policy greedy --mode lf                                > $out/greedy-lf.txt
$bin bench --policy greedy --mode ia                                > $out/greedy-ia.txt
$bin bench --policy search --mode lf --budget-ms 1000               > $out/search-lf-1000.txt

# 300 agents / 1000 tasks, greedy decoding, on both backends.
$bin generate --agents 300 --tasks 1000 --seed 1 > /tmp/swarm-exec-n300-m1000.json
for backend in tract onnxruntime:$ort; do
    $bin plan --mission /tmp/swarm-exec-n300-m1000.json --policy onnx --mode lf --onnx-backend $backend --json \
        | python3 -c "import json, sys; r = json.load(sys.stdin); print('n300-m1000 onnx lf $backend'.replace('$ort', 'ORT'), 'success', r['success'], 'makespan %.3f' % r['makespan'], 'plan %.0f ms' % r['plan_time_ms'], 'decisions', r['decisions'], 'per decision %.1f ms' % (r['plan_time_ms'] / r['decisions']))"
done > $out/onnx-n300-m1000.txt
cat $out/onnx-n300-m1000.txt
