"""Compares training checkpoints by what they are used for (run from models/train/): each one's
exported network is benched by swarm-exec (greedy decoding, `--mode ia`, ONNX Runtime) on every
Table II scenario, beside the greedy heuristic on the same instances, and ranked by the mean
makespan ratio to it. The bench seed defaults to 1, so the instances are not the README table's
(seed 0): a model chosen here is judged there on instances it was not chosen on.

  .venv/bin/python choose.py runs/main/baselines/update-0{37,38,39}.pt runs/main/checkpoint-session5-end.pt

Needs a release build of swarm-exec and ONNX Runtime: the library in ORT_DYLIB_PATH, or the wheel
that tests/onnxruntime.sh installs (as benches/learned.sh finds it).
"""
import argparse
import glob
import json
import os
import subprocess
import tempfile

import numpy as np

from export import MODELS, export_onnx, load_exported

ROOT = os.path.dirname(MODELS)


def bench(*flags):
    run = subprocess.run([os.path.join(ROOT, "target/release/swarm-exec"), "bench", "--json", *flags],
                         capture_output=True, text=True, cwd=ROOT)
    if run.returncode != 0:
        raise SystemExit(f"swarm-exec bench {' '.join(flags)} failed (exit {run.returncode}):\n{run.stderr.strip()}")
    return {row["scenario"]: row for row in json.loads(run.stdout)}


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("checkpoints", nargs="+")
    # 25 instances could not tell update-057 from 059 (0.1 % apart, the other way round at 100).
    parser.add_argument("--instances", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    ort = [os.environ["ORT_DYLIB_PATH"]] if os.environ.get("ORT_DYLIB_PATH") else sorted(
        glob.glob(os.path.join(ROOT, "tests/.venv-onnxruntime/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.*")))
    if not ort:
        raise SystemExit("ONNX Runtime not found: set ORT_DYLIB_PATH, or run tests/onnxruntime.sh once to install it")
    common = ["--mode", "ia", "--instances", str(args.instances), "--seed", str(args.seed)]
    greedy = bench("--policy", "greedy", *common)
    scenarios = list(greedy)
    print("checkpoint".ljust(44), *(s.rjust(9) for s in scenarios), "mean".rjust(7), "success")
    ranked = []
    for path in args.checkpoints:
        _, net, _ = load_exported(path)
        with tempfile.TemporaryDirectory() as tmp:
            onnx = os.path.join(tmp, "probe.onnx")
            export_onnx(net, onnx)
            rows = bench("--policy", f"onnx:{onnx}", "--onnx-backend", f"onnxruntime:{ort[0]}", *common)
        ratio = [rows[s]["makespan"] / greedy[s]["makespan"] - 1 for s in scenarios]
        success = min(rows[s]["success"] for s in scenarios)
        ranked.append((success < 1, np.mean(ratio), path))
        print(path.ljust(44), *(f"{100 * r:+8.1f}%" for r in ratio), f"{100 * np.mean(ratio):+6.2f}%", f"{success:.2f}", flush=True)
    print("best (full success first, then lowest mean):", min(ranked)[2])


if __name__ == "__main__":
    main()
