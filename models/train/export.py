"""Exports a training checkpoint to the files swarm-exec loads (run from models/train/; train.py
calls it at the end of a recipe, into the run's `export/` unless told otherwise):

  models/dcmrta.onnx          the network (ONNX opset 17, TorchScript exporter, dynamic B, M, N)
  models/dcmrta.json          model card: feature layout, normalisation, training config and
                              length, code commit, held-out results
  models/dcmrta.fixture.json  parity fixture: recorded observations and PyTorch's logits, which
                              tests/onnx_parity.rs compares with the Rust (ort) output
  models/training_log.csv, models/training_curve.png   the run's log and learning curve

The exported weights are the checkpoint's baseline network (the last policy that passed the
paired t-test, or the imitation result if none did), which is what the held-out results in the
checkpoint were measured on. The card holds the recipe the run followed (its text and SHA-256),
how far through its stages the checkpoint is, and the git commit of each start and of the export.
"""
import argparse
import hashlib
import json
import os
import shutil
import subprocess

import numpy as np
import onnxruntime
import torch

import recipe as recipes
import simenv
from episodes import heldout, rollout
from net import AGENT_FEATURES, MASKED, TASK_FEATURES, Policy

MODELS = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
# Fixture cases: (agents, tasks, mission seed, mode, decisions to record).
FIXTURE_CASES = [(3, 5, 11, "ia", 2), (10, 20, 12, "lf", 2), (14, 37, 13, "ia", 1)]
# Whole greedy-decoded episodes whose makespans Rust must reproduce: (agents, tasks, seed, mode).
FIXTURE_EPISODES = [(10, 20, 21, "lf"), (10, 20, 22, "ia")]
# The folder in a run where train.py writes each baseline replacement's checkpoint.
SNAPSHOTS = "baselines"
# The code the model depends on: its hash goes into the model card.
CODE_FILES = ["models/train/net.py", "models/train/train.py", "models/train/recipe.py", "models/train/episodes.py",
              "models/train/simenv/src/lib.rs",
              "crates/rules/src/sim.rs", "crates/rules/src/observe.rs", "crates/rules/src/fill.rs", "crates/rules/src/estimate.rs", "crates/rules/src/problem.rs"]


def git(*args):
    try:
        return subprocess.run(["git", *args], capture_output=True, text=True, check=True, cwd=os.path.dirname(MODELS)).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def load_exported(checkpoint):
    """(checkpoint, network, which weights): the weights export writes, the baseline's when it has one."""
    ckpt = torch.load(checkpoint, weights_only=False)
    net = Policy(**ckpt["net_config"])
    weights = "baseline" if ckpt.get("baseline") is not None else "net"
    net.load_state_dict(ckpt[weights])
    net.eval()
    return ckpt, net, weights


def export_onnx(net, path):
    tasks, agents, mask = torch.zeros(2, 7, TASK_FEATURES), torch.zeros(2, 4, AGENT_FEATURES), torch.zeros(2, 7)
    torch.onnx.export(
        net, (tasks, agents, mask), path, dynamo=False, opset_version=17,
        input_names=["tasks", "agents", "mask"], output_names=["logits"],
        dynamic_axes={"tasks": {0: "B", 1: "M1"}, "agents": {0: "B", 1: "N"}, "mask": {0: "B", 1: "M1"},
                      "logits": {0: "B", 1: "M1"}},
    )


def fixture(net):
    """Real observations from the simulator (greedy decoding of the network itself), with the
    network's logits; masked entries are stored as null (they are MASKED exactly)."""
    cases = []
    for n, m, seed, mode, count in FIXTURE_CASES:
        env = simenv.BatchEnv(1, mode)
        env.reset_missions(n, m, [seed])
        for _ in range(count):
            tasks, agents, mask, valid = env.observe()
            assert valid[0]
            with torch.inference_mode():
                logits = net(torch.from_numpy(tasks), torch.from_numpy(agents), torch.from_numpy(mask))[0]
            cases.append({
                "agents_n": n, "tasks_m": m,
                "tasks": tasks[0].flatten().tolist(), "agents": agents[0].flatten().tolist(),
                "mask": mask[0].tolist(),
                "logits": [None if mk > 0.5 else float(v) for v, mk in zip(logits.tolist(), mask[0])],
                "argmax": int(logits.argmax()),
            })
            env.step(np.array([int(logits.argmax())], dtype=np.int64))
    return cases


def fixture_episodes(net):
    episodes = []
    for n, m, seed, mode in FIXTURE_EPISODES:
        env = simenv.BatchEnv(1, mode)
        env.reset_missions(n, m, [seed])
        rollout(env, net, "greedy")
        makespan, success = env.outcomes()
        episodes.append({"agents_n": n, "tasks_m": m, "seed": seed, "mode": mode, "makespan": float(makespan[0]),
                         "success": bool(success[0]), "decisions": int(env.decisions()[0])})
    return episodes


def code_sha256():
    digest = hashlib.sha256()
    root = os.path.dirname(MODELS)
    for path in CODE_FILES:
        digest.update(path.encode())
        digest.update(open(os.path.join(root, path), "rb").read())
    return digest.hexdigest()


def check_onnxruntime(net, path):
    """The exported graph must equal PyTorch on shapes other than the tracing ones."""
    session = onnxruntime.InferenceSession(path, providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(0)
    worst = 0.0
    for b, m1, n in [(1, 21, 10), (3, 51, 20), (2, 101, 40)]:
        tasks = rng.normal(size=(b, m1, TASK_FEATURES)).astype(np.float32)
        agents = rng.normal(size=(b, n, AGENT_FEATURES)).astype(np.float32)
        mask = (rng.random((b, m1)) < 0.3).astype(np.float32)
        mask[:, 0] = 0.0
        (ort_logits,) = session.run(None, {"tasks": tasks, "agents": agents, "mask": mask})
        with torch.inference_mode():
            torch_logits = net(torch.from_numpy(tasks), torch.from_numpy(agents), torch.from_numpy(mask)).numpy()
        assert ort_logits.shape == (b, m1)
        assert np.all(ort_logits[mask > 0.5] == MASKED)
        worst = max(worst, float(np.abs(ort_logits - torch_logits)[mask < 0.5].max()))
    assert worst < 1e-4, f"onnxruntime differs from PyTorch by {worst}"
    return worst


def stage_progress(recipe, state):
    """Each stage of the recipe with the iterations the run has done of it."""
    il_done = recipe.stages[0].iterations if state["phase"] == "rl" else state["iteration"]
    rl_done = state["iteration"] if state["phase"] == "rl" else 0
    rows = []
    for index, (stage, end) in enumerate(zip(recipe.stages, recipe.stage_ends())):
        done = il_done if stage.phase == "il" else min(max(rl_done - (end - stage.iterations), 0), stage.iterations)
        row = {"name": stage.name, "phase": stage.phase, "iterations": stage.iterations, "done": done,
               "lr": stage.lr, "sizes": [{"agents": list(a), "tasks": list(t)} for a, t in stage.sizes]}
        if stage.phase == "il":
            row.update(expert=f"search planner, {stage.expert_budget_ms} ms/instance", epochs=stage.epochs)
        else:
            row.update(rollouts=stage.rollouts, from_baseline=stage.from_baseline, fresh_optimizer=stage.fresh_optimizer)
        rows.append(row)
    return rows


def export_run(checkpoint, out, note=None):
    """Writes the model files for `checkpoint` into the folder `out`."""
    ckpt, net, weights = load_exported(checkpoint)
    recipe = recipes.parse(ckpt["recipe"], ckpt["smoke"], ckpt.get("ablation", False))

    onnx_path = os.path.join(out, "dcmrta.onnx")
    export_onnx(net, onnx_path)
    worst = check_onnxruntime(net, onnx_path)
    with open(os.path.join(out, "dcmrta.fixture.json"), "w") as f:
        json.dump({"feature_version": simenv.FEATURE_VERSION, "tolerance": 1e-4, "cases": fixture(net),
                   "episodes": fixture_episodes(net)}, f)

    run_dir = os.path.dirname(os.path.abspath(checkpoint))
    if os.path.basename(run_dir) == SNAPSHOTS:  # a replacement's snapshot: the log is the run's
        run_dir = os.path.dirname(run_dir)
    for src, dst in [("log.csv", "training_log.csv"), ("curve.png", "training_curve.png")]:
        if os.path.exists(os.path.join(run_dir, src)):
            shutil.copyfile(os.path.join(run_dir, src), os.path.join(out, dst))

    state = ckpt["state"]
    stages = stage_progress(recipe, state)
    reached = [s for s in stages if s["done"] > 0]
    dirty = git("status", "--porcelain", "--", *CODE_FILES)
    card = {
        "name": "dcmrta",
        "description": "The DCMRTA paper's attention policy (Section IV-C), trained on swarm-exec's simulator.",
        "onnx": {
            "opset": 17, "exporter": "torch.onnx TorchScript (dynamo=False)",
            "inputs": {"tasks": f"[B, M+1, {TASK_FEATURES}] f32", "agents": f"[B, N, {AGENT_FEATURES}] f32", "mask": "[B, M+1] f32 (1 = not selectable)"},
            "outputs": {"logits": f"[B, M+1] f32, 10·tanh-clipped; masked entries exactly {MASKED}"},
            "decoding": "argmax over unmasked entries; node 0 = depot, k + 1 = task k",
            "max_abs_diff_onnxruntime_vs_pytorch": worst,
        },
        "features": {
            "version": simenv.FEATURE_VERSION,
            "source": "crates/rules/src/observe.rs (Observation::build)",
            "normalisation": "lengths / mission extent L (larger side of the depot+tasks bounding box), "
                             "times / (L / speed); counts raw; positions relative to the deciding agent's node",
        },
        "network": dict(ckpt["net_config"], exported_weights=weights),
        "training": {
            "command": "python train.py --recipe recipe.toml --out RUN" + (" --smoke" if recipe.smoke else "")
                       + (" --ablation" if recipe.ablation else "") + " (with --resume after an interruption)",
            "recipe": recipe.text,
            "recipe_sha256": recipe.sha256,
            "smoke": recipe.smoke,
            "ablation": recipe.ablation,
            "stages": stages,
            "stage_reached": f"{reached[-1]['name']}, {reached[-1]['done']} of {reached[-1]['iterations']} iterations"
                             if reached else None,
            "finished": bool(ckpt.get("final")),
            "generator": "swarm_rules::distribution::Generator::PAPER (unit square, c 1..5, w U[0,5], v 0.2)",
            "imitation": {"iterations": stages[0]["done"], "wall_s": state.get("il_wall_s")},
            "reinforce": {"iterations": state["iteration"] if state["phase"] == "rl" else 0,
                          "wall_s": state.get("rl_wall_s"), "baseline_updates": state["baseline_updates"]},
            "episodes": state["episodes"],
            "wall_s": state["wall_s"],
            "note": note,
            # Each start or resume: where it began, the recipe's hash, the commit and machine.
            "starts": state.get("starts"),
        },
        "code": {"git_commit": git("rev-parse", "HEAD"),
                 "uncommitted_changes_at_export": bool(dirty) if dirty is not None else None,
                 "sha256_of_files": code_sha256(), "files": CODE_FILES},
        "heldout": {
            "what": "mean makespan (failed runs count the time-out) of greedy decoding on unseen instances "
                    "of the paper's trained scenarios (the final result also on 40 agents / 100 tasks, outside the paper's training range), beside swarm-exec's greedy heuristic (successful runs)",
            "instances_per_scenario": recipe.heldout_instances,
            "untrained": state.get("init_result"),
            "after_imitation": state.get("il_result"),
            # A run's end measured its baseline; a mid-run snapshot (baselines/) is measured here.
            "final": state.get("final_result") if ckpt.get("final") else heldout(net, recipe.heldout_instances, recipe.seed, recipe.smoke),
        },
    }
    with open(os.path.join(out, "dcmrta.json"), "w") as f:
        json.dump(card, f, indent=2)
    print(f"exported {onnx_path} ({os.path.getsize(onnx_path)} bytes), onnxruntime parity {worst:.2e}")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", default="runs/main/checkpoint.pt")
    parser.add_argument("--out", default=MODELS, help="folder for the exported files")
    parser.add_argument("--note", default=None, help="anything the card should say about the run")
    args = parser.parse_args()
    export_run(args.checkpoint, args.out, args.note)


if __name__ == "__main__":
    main()
