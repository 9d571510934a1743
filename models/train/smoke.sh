#!/usr/bin/env bash
# The training recipe's smoke, end to end (CI runs it; also the setup of a training machine):
# the pinned Python environment in models/train/.venv, the simulator bindings built into it,
# `train.py --smoke` (every stage of recipe.toml on tiny instances, then the export, into a
# temporary folder: models/ is not touched), the same with `--ablation`, then the recipe's tests (test_recipe.py: parsing,
# and interrupted runs resumed to the same log and weights as that uninterrupted one).
set -euo pipefail
cd "$(dirname "$0")"

if [ ! -x .venv/bin/python ]; then
    python3 -m venv .venv
fi
# pip skips what is installed at the pinned version already.
.venv/bin/pip install --quiet -r requirements.txt
(cd simenv && ../.venv/bin/maturin develop --release --quiet)

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
start=$(date +%s)
.venv/bin/python train.py --recipe recipe.toml --smoke --out "$out/run" --export "$out/export"
for f in dcmrta.onnx dcmrta.json dcmrta.fixture.json training_log.csv training_curve.png; do
    [ -s "$out/export/$f" ] || { echo "smoke: export wrote no $f" >&2; exit 1; }
done
echo "smoke: recipe trained and exported in $(( $(date +%s) - start )) s"
# The ablation's run the same way: its card must say so.
.venv/bin/python train.py --recipe recipe.toml --smoke --ablation --out "$out/ablation" --export "$out/ablation-export" > /dev/null
.venv/bin/python -c 'import json, sys; t = json.load(open(sys.argv[1]))["training"]; assert t["ablation"] and "--ablation" in t["command"], t["command"]' \
    "$out/ablation-export/dcmrta.json"
.venv/bin/python test_recipe.py "$out/tests"
