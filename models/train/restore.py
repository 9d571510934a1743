"""Rebuilds a resumable run folder from the committed model files (run from models/train/).

Run folders (`runs/`) are not committed (but for the checkpoints of the recipe's runs in
progress, `runs/README.md`), so a fresh checkout cannot `train.py --resume` the run that
produced `models/dcmrta.onnx`. This writes `runs/NAME/checkpoint.pt` and `runs/NAME/log.csv`
from what is committed, as a run of `--recipe` that has reached the card's REINFORCE iteration
(append a stage to the recipe to train on from there):
  - the network and the baseline: the ONNX weights (the exported baseline's);
  - the run state (phase, iteration, episodes, replacements, wall times, each start's record,
    the held-out results): from the model card;
  - the log: `models/training_log.csv`, cut at the card's snapshot (`train.trim_log`).
Adam's moments are not exported, so the optimizer starts afresh, and the t-test round counter
restarts at the iteration number, which is above any round the run has used (one per
`--test-every` ≥ 1 iterations), so no earlier test set is reused. The rebuilt network must give
the fixture's recorded PyTorch logits (`models/dcmrta.fixture.json`) within its tolerance, or
nothing is written. Then: `train.py --recipe RECIPE --out runs/NAME --resume`.
"""
import argparse
import csv
import json
import os
import shutil
import tempfile

import numpy as np
import onnx
import onnx.numpy_helper
import torch

import recipe as recipes
import simenv
from export import MODELS, export_onnx
from net import Policy
from train import save, trim_log


def onnx_names(config):
    """ONNX initializer name -> (parameter name, transposed?), from exporting a probe network of
    this configuration: the exporter names the bias and LayerNorm initializers after the
    parameters, but folds each Linear weight into an anonymous transposed MatMul constant. With
    every parameter drawn at random (biases and LayerNorms start as constants), its values
    identify it."""
    net = Policy(**config)
    with torch.no_grad():
        for p in net.parameters():
            p.normal_()
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "probe.onnx")
        export_onnx(net, path)
        probe = onnx.load(path)
    params = {k: v.detach().numpy() for k, v in net.state_dict().items()}
    names = {}
    for init in probe.graph.initializer:
        value = onnx.numpy_helper.to_array(init)
        match = [(k, t) for k, p in params.items() for t, q in ((False, p), (True, p.T))
                 if (p.ndim == 2 or not t) and q.shape == value.shape and np.array_equal(q, value)]
        if len(match) != 1:
            raise SystemExit(f"initializer {init.name}: {len(match)} matching parameters, expected 1")
        names[init.name] = match[0]
    if sorted(k for k, _ in names.values()) != sorted(params):
        raise SystemExit("the probe export does not cover every parameter")
    return names


def load_onnx_weights(path, config):
    names = onnx_names(config)
    model = onnx.load(path)
    weights = {}
    for init in model.graph.initializer:
        if init.name not in names:
            raise SystemExit(f"{path}: initializer {init.name} is not in this code's export (a different net.py?)")
        key, transposed = names[init.name]
        value = onnx.numpy_helper.to_array(init)
        weights[key] = torch.tensor(value.T if transposed else value)
    net = Policy(**config)
    net.load_state_dict(weights)
    net.eval()
    return net


def check_fixture(net, fixture_path):
    """Worst |logit difference| against the fixture's recorded PyTorch logits (null = masked)."""
    fixture = json.load(open(fixture_path))
    if fixture["feature_version"] != simenv.FEATURE_VERSION:
        raise SystemExit(f"fixture feature layout {fixture['feature_version']}, simenv has {simenv.FEATURE_VERSION}")
    worst = 0.0
    with torch.no_grad():
        for case in fixture["cases"]:
            n, m1 = case["agents_n"], case["tasks_m"] + 1
            tasks = torch.tensor(case["tasks"], dtype=torch.float32).reshape(1, m1, -1)
            agents = torch.tensor(case["agents"], dtype=torch.float32).reshape(1, n, -1)
            mask = torch.tensor(case["mask"], dtype=torch.float32).reshape(1, m1)
            logits = net(tasks, agents, mask)[0].numpy()
            for got, want in zip(logits, case["logits"]):
                if want is not None:
                    worst = max(worst, abs(float(got) - want))
    if worst > fixture["tolerance"]:
        raise SystemExit(f"rebuilt network is off the fixture by {worst:.2e} (tolerance {fixture['tolerance']})")
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True, help="run folder to create, e.g. runs/feat3")
    parser.add_argument("--models", default=MODELS, help="folder with dcmrta.onnx, .json, .fixture.json and training_log.csv")
    parser.add_argument("--recipe", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "recipe.toml"),
                        help="the recipe the rebuilt run follows from the card's iteration on")
    args = parser.parse_args()
    recipe = recipes.load(args.recipe)
    ckpt_path = os.path.join(args.out, "checkpoint.pt")
    if os.path.exists(ckpt_path):
        raise SystemExit(f"{ckpt_path} exists: not overwriting a run")

    card = json.load(open(os.path.join(args.models, "dcmrta.json")))
    if card["features"]["version"] != simenv.FEATURE_VERSION:
        raise SystemExit(f"model feature layout {card['features']['version']}, simenv has {simenv.FEATURE_VERSION}")
    config = {k: v for k, v in card["network"].items() if k != "exported_weights"}
    net = load_onnx_weights(os.path.join(args.models, "dcmrta.onnx"), config)
    worst = check_fixture(net, os.path.join(args.models, "dcmrta.fixture.json"))

    training, held = card["training"], card["heldout"]
    iteration = training["reinforce"]["iterations"]
    state = {
        "phase": "rl", "iteration": iteration, "episodes": training["episodes"], "wall_s": training["wall_s"],
        "baseline_updates": training["reinforce"]["baseline_updates"], "test_round": iteration,
        "rl_wall_s": training["reinforce"]["wall_s"], "il_wall_s": training["imitation"]["wall_s"],
        "init_result": held["untrained"], "il_result": held["after_imitation"],
        # The card's training history records the rebuild beside the starts.
        "starts": training["starts"] + [{"phase": "rl", "iteration": iteration, "restored": {
            "from": "models/dcmrta.onnx and dcmrta.json", "card_commit": card["code"]["git_commit"],
            "optimizer": "fresh Adam (moments not exported)"}}],
    }
    index = recipe.locate_rl(iteration)
    optimizer = torch.optim.Adam(net.parameters(), lr=recipe.stages[min(index, len(recipe.stages) - 1)].lr)
    torch.manual_seed(recipe.seed + iteration)

    os.makedirs(args.out, exist_ok=True)
    log_path = os.path.join(args.out, "log.csv")
    shutil.copyfile(os.path.join(args.models, "training_log.csv"), log_path)
    trim_log(log_path, state["wall_s"])  # the cut a resume makes: rows after the exported snapshot
    rows = sum(1 for _ in csv.DictReader(open(log_path)))
    save(ckpt_path, {
        "net": net.state_dict(), "net_config": net.config, "baseline": net.state_dict(),
        "optimizer": optimizer.state_dict(), "state": state, "torch_rng": torch.get_rng_state(),
        "recipe": recipe.text, "smoke": False, "ablation": False, "final": False,
    })
    print(f"wrote {ckpt_path}: iteration {iteration}, {state['baseline_updates']} replacements, "
          f"fixture parity {worst:.2e}; {rows} log rows")


if __name__ == "__main__":
    main()
