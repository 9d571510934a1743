"""Trains the paper's attention policy on swarm-exec's own simulator (through `simenv`), stage
after stage as a recipe (`recipe.toml`, parsed by `recipe.py`) says, then exports the result.

Two phases, both on leader-follower decisions (the paper's training mode; only leaders decide):
1. Imitation warm-start: batches of instances are planned by our search planner (the stage's
   `expert_budget_ms` per instance), the plan is replayed decision by decision and the network
   learns the planner's choices (cross-entropy).
2. REINFORCE stages with a greedy-rollout baseline (paper Section IV-D): for each batch the
   policy samples a schedule and a frozen copy (the baseline) decodes the same instances
   greedily; the advantage is the makespan difference, relative to the baseline's mean so that
   one learning rate suits every instance size. `rollouts = K` > 1 samples each instance K times
   and measures each sample against the mean of the other K − 1 instead (see `reinforce_step`).
   Every `test.every` iterations the policy and the baseline are decoded greedily on a fresh
   test set and the baseline is replaced when a one-sided paired t-test says the policy is
   better (p < `test.eta`).

Failed runs (deadlock, time-out, tasks left) cost the instance's time-out. Everything is seeded
from the recipe's seed, and a run interrupted anywhere goes on with `--resume` from its latest
checkpoint, at the stage and iteration it had reached (deterministically: the same iterations
as without the interruption). Outputs in `--out`: `log.csv` (one row per iteration), `curve.png`,
`checkpoint.pt` (every `--checkpoint-minutes` and at each stage's end), `baselines/update-NNN.pt`
(a checkpoint at each baseline replacement, for `export.py --checkpoint` and `choose.py`), and,
once the last stage is done, the exported model in `--export` (default `OUT/export`; see
export.py). `--smoke` runs the same stages on tiny instances, a few iterations each;
`--ablation` runs the recipe with its `[ablation]` network settings (both: the ablation's smoke).
"""
import argparse
import copy
import csv
import json
import os
import sys
import time

import numpy as np
import torch
from scipy import stats
from tqdm import tqdm

import export
import recipe as recipes
import simenv
from episodes import TEST_SEED_BASE, heldout, policy_costs, rollout
from net import Policy

LOG_FIELDS = [
    "phase", "iteration", "episodes", "wall_s", "loss", "accuracy",
    "cost_policy", "cost_baseline", "cost_greedy", "baseline_updates", "p_value",
]


def batch_seed(seed: int, phase: str, iteration: int) -> int:
    return (seed * 1_000_003 + (0 if phase == "il" else 500_000_000) + iteration) % (1 << 40)


def log_probs(net, tasks, agents, mask, actions, chunk: int):
    """log π(action) of recorded decisions, with gradients, in chunks (one backward each)."""
    for start in range(0, len(actions), chunk):
        sl = slice(start, start + chunk)
        logits = net(torch.from_numpy(tasks[sl]), torch.from_numpy(agents[sl]), torch.from_numpy(mask[sl]))
        yield sl, torch.log_softmax(logits, dim=-1).gather(1, torch.from_numpy(actions[sl])[:, None]).squeeze(1)


def imitation_step(net, optimizer, recipe, stage, iteration):
    env = simenv.BatchEnv(recipe.batch, "lf", *stage.sizes_at(iteration))
    env.reset(batch_seed(recipe.seed, "il", iteration))
    env.plan_search(stage.expert_budget_ms, recipe.seed + iteration)
    tasks, agents, mask, actions, _ = rollout(env, None, "expert", record=True)
    expert_cost = float(np.mean(env.costs()))
    if net.home_only_when_idle:
        # The expert's "not needed, go home" choices are masked for the network: not imitated.
        keep = ~((actions == 0) & (mask[:, 1:] < 0.5).any(axis=1))
        tasks, agents, mask, actions = tasks[keep], agents[keep], mask[keep], actions[keep]
    order = np.random.default_rng(recipe.seed + iteration).permutation(len(actions))
    tasks, agents, mask, actions = tasks[order], agents[order], mask[order], actions[order]
    losses, correct = [], 0
    for _ in range(stage.epochs):
        for sl in (slice(s, s + recipe.chunk) for s in range(0, len(actions), recipe.chunk)):
            logits = net(torch.from_numpy(tasks[sl]), torch.from_numpy(agents[sl]), torch.from_numpy(mask[sl]))
            target = torch.from_numpy(actions[sl])
            loss = torch.nn.functional.cross_entropy(logits, target)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), recipe.clip)
            optimizer.step()
            losses.append(loss.item())
            correct += int((logits.argmax(-1) == target).sum())
    return {
        "loss": float(np.mean(losses)),
        "accuracy": correct / (stage.epochs * len(actions)),
        "cost_baseline": expert_cost,
        "episodes": recipe.batch,
    }


def reinforce_step(net, baseline, optimizer, recipe, stage, iteration):
    """One REINFORCE update. With `rollouts = 1` (the paper) each instance is sampled once and its
    advantage is measured against the baseline network's greedy decoding; with K > 1 the batch
    holds batch / K instances sampled K times each, and each sample is measured against the mean
    of the instance's other K − 1 samples (a shared, leave-one-out baseline: centred, lower
    variance). The baseline network is decoded on the instances either way, for the log."""
    seed = batch_seed(recipe.seed, "rl", iteration)
    k = stage.rollouts
    agents, tasks = stage.sizes_at(iteration)
    env = simenv.BatchEnv(recipe.batch, "lf", agents, tasks)
    base_env = simenv.BatchEnv(recipe.batch, "lf", agents, tasks)
    if k == 1:
        env.reset(seed)
        base_env.reset(seed)
    else:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(agents[0], agents[1] + 1))
        m = int(rng.integers(tasks[0], tasks[1] + 1))
        seeds = [int(s) for s in rng.integers(0, 1 << 62, size=recipe.batch // k)]
        env.reset_missions(n, m, [s for s in seeds for _ in range(k)])
        base_env.reset_missions(n, m, seeds)
    tasks, agents, mask, actions, rows = rollout(env, net, "sample", record=True)
    costs = env.costs()
    rollout(base_env, baseline, "greedy")
    base_costs = base_env.costs()
    if k == 1:
        reference = base_costs
    else:
        per_instance = costs.reshape(-1, k)
        reference = ((per_instance.sum(axis=1, keepdims=True) - per_instance) / (k - 1)).reshape(-1)
    # Positive advantage = worse than the reference: its log-probabilities are pushed down.
    advantage = torch.from_numpy(((costs - reference) / reference.mean()).astype(np.float32))
    optimizer.zero_grad()
    total = 0.0
    for sl, logp in log_probs(net, tasks, agents, mask, actions, recipe.chunk):
        loss = (advantage[torch.from_numpy(rows[sl])] * logp).sum() / len(costs)
        loss.backward()
        total += loss.item()
    torch.nn.utils.clip_grad_norm_(net.parameters(), recipe.clip)
    optimizer.step()
    greedy_makespan, _ = base_env.greedy_outcomes("lf")
    return {
        "loss": total,
        "cost_policy": float(costs.mean()),
        "cost_baseline": float(base_costs.mean()),
        "cost_greedy": float(np.mean(greedy_makespan)),
        "episodes": len(costs),
    }


def baseline_test(net, baseline, recipe, stage, test_round):
    """One-sided paired t-test of policy vs baseline (greedy decoding, leader-follower) on a
    fresh test set of the stage's sizes; returns (replace?, p)."""
    rng = np.random.default_rng(recipe.seed * 7919 + test_round)
    policy, base = [], []
    for group in range(recipe.test_groups):
        agents, tasks = stage.sizes_at(group)
        n = int(rng.integers(agents[0], agents[1] + 1))
        m = int(rng.integers(tasks[0], tasks[1] + 1))
        seeds = [TEST_SEED_BASE + (test_round * recipe.test_groups + group) * recipe.batch + i for i in range(recipe.batch)]
        policy.append(policy_costs(net, n, m, seeds, "lf")[0])
        base.append(policy_costs(baseline, n, m, seeds, "lf")[0])
    policy, base = np.concatenate(policy), np.concatenate(base)
    if np.allclose(policy, base):
        return False, 1.0
    t, p = stats.ttest_rel(policy, base)
    p_one_sided = p / 2 if t < 0 else 1 - p / 2
    return bool(p_one_sided < recipe.eta), float(p_one_sided)


def plot_curve(log_path, png_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = list(csv.DictReader(open(log_path)))
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    il = [r for r in rows if r["phase"] == "il"]
    rl = [r for r in rows if r["phase"] == "rl"]
    if il:
        ax1.plot([int(r["episodes"]) for r in il], [float(r["accuracy"]) for r in il], label="imitation accuracy")
        ax1.set_xlabel("training episodes")
        ax1.set_ylabel("agreement with the search planner")
        ax1.set_title("Imitation warm-start (leader-follower)")
        ax1.legend()
    if rl:
        ep = np.array([int(r["episodes"]) for r in rl])
        ratio = np.array([float(r["cost_policy"]) / float(r["cost_greedy"]) for r in rl])
        base = np.array([float(r["cost_baseline"]) / float(r["cost_greedy"]) for r in rl])
        k = max(1, len(rl) // 25)
        smooth = lambda v: np.convolve(v, np.ones(k) / k, mode="valid")
        ax2.plot(ep[k - 1:], smooth(ratio), label="sampled policy")
        ax2.plot(ep[k - 1:], smooth(base), label="greedy-decoded baseline net")
        ax2.axhline(1.0, color="grey", linestyle="--", label="Rust greedy heuristic")
        ax2.set_xlabel("training episodes")
        ax2.set_ylabel("makespan / greedy heuristic's")
        ax2.set_title(f"REINFORCE (moving mean over {k} batches)")
        ax2.legend()
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)


def trim_log(log_path, wall_s):
    """Drops the log rows written after the checkpoint a resumed run continues from: the resumed
    run does those iterations again."""
    if not os.path.exists(log_path):
        return
    rows = list(csv.DictReader(open(log_path)))
    with open(log_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=LOG_FIELDS)
        writer.writeheader()
        # Rows carry wall_s rounded to 0.1 s: allow the rounding.
        writer.writerows(r for r in rows if float(r["wall_s"]) <= wall_s + 0.05)


def save(path, state):
    tmp = path + ".tmp"
    torch.save(state, tmp)
    os.replace(tmp, path)


def set_lr(optimizer, lr):
    for group in optimizer.param_groups:
        group["lr"] = lr


def train(recipe, out, resume: bool, checkpoint_minutes: float, threads: int = 1):
    """Runs `recipe` in `out` to its end (from where a checkpoint left it, with `resume`);
    returns the final checkpoint's path."""
    torch.set_num_threads(threads)
    torch.manual_seed(recipe.seed)
    os.makedirs(out, exist_ok=True)
    ckpt_path = os.path.join(out, "checkpoint.pt")
    log_path = os.path.join(out, "log.csv")
    il = recipe.stages[0]

    net = Policy(**recipe.network)
    state = {"phase": "il", "iteration": 0, "episodes": 0, "wall_s": 0.0, "baseline_updates": 0, "test_round": 0}
    baseline = None
    optimizer = torch.optim.Adam(net.parameters(), lr=il.lr)
    if os.path.exists(ckpt_path) and not resume:
        raise SystemExit(f"{ckpt_path} exists: --resume to go on with that run, or another --out")
    if resume and os.path.exists(ckpt_path):
        ckpt = torch.load(ckpt_path, weights_only=False)
        state = ckpt["state"]
        index = 0 if state["phase"] == "il" else recipe.locate_rl(state["iteration"])
        ran = recipes.parse(ckpt["recipe"], ckpt["smoke"], ckpt.get("ablation", False))
        if not recipes.same_up_to(ran, recipe, min(index, len(ran.stages) - 1)):
            raise SystemExit(f"the recipe differs from the one {ckpt_path} ran with, in its settings or in a stage "
                             "already begun: only the stages after the current one may change")
        net = Policy(**ckpt["net_config"])
        net.load_state_dict(ckpt["net"])
        if state["phase"] == "rl":
            baseline = Policy(**ckpt["net_config"])
            baseline.load_state_dict(ckpt["baseline"])
        optimizer = torch.optim.Adam(net.parameters(), lr=il.lr)
        optimizer.load_state_dict(ckpt["optimizer"])
        torch.set_rng_state(ckpt["torch_rng"])
        print(f"resumed {ckpt_path}: phase {state['phase']}, iteration {state['iteration']}")
        trim_log(log_path, state["wall_s"])
    elif os.path.exists(log_path):
        os.remove(log_path)
    new_log = not os.path.exists(log_path)
    log_file = open(log_path, "a", newline="")
    log = csv.DictWriter(log_file, fieldnames=LOG_FIELDS)
    if new_log:
        log.writeheader()

    # Each start (or resume): the model card's training history.
    state.setdefault("starts", []).append({
        "phase": state["phase"], "iteration": state["iteration"], "recipe_sha256": recipe.sha256,
        "smoke": recipe.smoke, "ablation": recipe.ablation, "git_commit": export.git("rev-parse", "HEAD"),
        "uncommitted_changes": bool(export.git("status", "--porcelain", "--", *export.CODE_FILES)),
        "machine": {"cpus": os.cpu_count(), "torch_threads": threads, "torch": torch.__version__, "device": "cpu"},
    })
    started = time.time() - state["wall_s"]
    last_ckpt = time.time()

    def checkpoint(final=False, path=ckpt_path):
        state["wall_s"] = time.time() - started
        save(path, {
            "net": net.state_dict(),
            "net_config": net.config,
            "baseline": baseline.state_dict() if baseline is not None else None,
            "optimizer": optimizer.state_dict(),
            "state": dict(state),
            "torch_rng": torch.get_rng_state(),
            "recipe": recipe.text,
            "smoke": recipe.smoke,
            "ablation": recipe.ablation,
            "final": final,
        })
        log_file.flush()
        plot_curve(log_path, os.path.join(out, "curve.png"))

    def periodic_checkpoint():
        nonlocal last_ckpt
        if time.time() - last_ckpt > 60 * checkpoint_minutes:
            checkpoint()
            last_ckpt = time.time()

    def write(row):
        state["episodes"] += row.pop("episodes")
        row.update(phase=state["phase"], iteration=state["iteration"], episodes=state["episodes"],
                   wall_s=round(time.time() - started, 1), baseline_updates=state["baseline_updates"])
        log.writerow(row)
        log_file.flush()

    if state["phase"] == "il":
        if state["iteration"] == 0:
            # What imitation starts from, to measure what it adds.
            state["init_result"] = heldout(net, recipe.heldout_instances, recipe.seed, recipe.smoke)
        set_lr(optimizer, il.lr)
        bar = tqdm(range(state["iteration"], il.iterations), desc="imitation", initial=state["iteration"],
                   total=il.iterations)
        for it in bar:
            row = imitation_step(net, optimizer, recipe, il, it)
            bar.set_postfix(loss=f"{row['loss']:.3f}", acc=f"{row['accuracy']:.3f}")
            write(row)
            state["iteration"] = it + 1
            periodic_checkpoint()
        state["il_result"] = heldout(net, recipe.heldout_instances, recipe.seed, recipe.smoke)
        state["il_wall_s"] = time.time() - started
        print("held-out after imitation:", json.dumps(state["il_result"], indent=1))
        state.update(phase="rl", iteration=0)
        baseline = copy.deepcopy(net)
        optimizer = torch.optim.Adam(net.parameters(), lr=recipe.stages[1].lr)
        checkpoint()
        last_ckpt = time.time()

    rl_started = time.time() - state.get("rl_wall_s", 0.0)
    while (index := recipe.locate_rl(state["iteration"])) < len(recipe.stages):
        stage, start, end = recipe.stages[index], recipe.stage_start(index), recipe.stage_ends()[index]
        # A checkpoint at a stage's first iteration is always the previous stage's last: the
        # stage's start has not been applied yet.
        if state["iteration"] == start:
            if stage.from_baseline:
                net.load_state_dict(baseline.state_dict())
            if stage.fresh_optimizer:
                optimizer = torch.optim.Adam(net.parameters(), lr=stage.lr)
        set_lr(optimizer, stage.lr)
        print(f"stage {index}/{len(recipe.stages) - 1} {stage.name}: REINFORCE iterations {start + 1}–{end}, "
              f"lr {stage.lr:g}, rollouts {stage.rollouts}, sizes "
              + " ".join(f"{a[0]}-{a[1]}:{t[0]}-{t[1]}" for a, t in stage.sizes), flush=True)
        bar = tqdm(range(state["iteration"], end), desc=stage.name, initial=state["iteration"] - start,
                   total=stage.iterations)
        for it in bar:
            row = reinforce_step(net, baseline, optimizer, recipe, stage, it)
            state["iteration"] = it + 1
            replaced = False
            if state["iteration"] % recipe.test_every == 0:
                replace, p = baseline_test(net, baseline, recipe, stage, state["test_round"])
                state["test_round"] += 1
                row["p_value"] = round(p, 5)
                if replace:
                    baseline.load_state_dict(net.state_dict())
                    state["baseline_updates"] += 1
                    replaced = True
            bar.set_postfix(policy=f"{row['cost_policy']:.2f}", base=f"{row['cost_baseline']:.2f}",
                            greedy=f"{row['cost_greedy']:.2f}", updates=state["baseline_updates"])
            write(row)
            state["rl_wall_s"] = time.time() - rl_started
            if replaced:  # after write: the snapshot's counts include this iteration
                # Not final: export.py measures its held-out result.
                os.makedirs(os.path.join(out, export.SNAPSHOTS), exist_ok=True)
                checkpoint(path=os.path.join(out, export.SNAPSHOTS, f"update-{state['baseline_updates']:03d}.pt"))
            periodic_checkpoint()
        bar.close()
        checkpoint()
        last_ckpt = time.time()
    state["rl_wall_s"] = time.time() - rl_started
    # The exported network is the baseline: the last policy that passed the t-test (or the
    # imitation result when none did), not the latest sampled-policy update.
    state["final_result"] = heldout(baseline, recipe.heldout_instances, recipe.seed, recipe.smoke)
    print("held-out, final (baseline network):", json.dumps(state["final_result"], indent=1))
    checkpoint(final=True)
    log_file.close()
    return ckpt_path


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--recipe", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "recipe.toml"))
    parser.add_argument("--out", required=True, help="the run folder, e.g. runs/main")
    parser.add_argument("--resume", action="store_true", help="go on from OUT/checkpoint.pt")
    parser.add_argument("--smoke", action="store_true", help="the recipe's [smoke] version: tiny, about a minute")
    parser.add_argument("--ablation", action="store_true",
                        help="the recipe's [ablation] version: the same run with its network settings")
    parser.add_argument("--export", default=None, help="folder for the exported model (default OUT/export; "
                        "../ writes models/ itself)")
    parser.add_argument("--checkpoint-minutes", type=float, default=5.0,
                        help="time between checkpoints (they do not change what is trained)")
    # On the shared 2-core machine, 2 threads made a REINFORCE iteration 3-8x slower than 1
    # (torch's workers spin while other processes hold the cores); more pay only on idle cores.
    parser.add_argument("--threads", type=int, default=1, help="torch's CPU threads")
    args = parser.parse_args()
    try:
        recipe = recipes.load(args.recipe, args.smoke, args.ablation)
    except (OSError, ValueError) as e:
        parser.error(str(e))
    for stage in recipe.stages[1:]:
        if recipe.test_groups % len(stage.sizes):
            # t-test groups take the entries in turn: a remainder tests some sizes more than
            # others, and the baselines that pass drift towards them.
            print(f"warning: stage {stage.name}: test.groups {recipe.test_groups} is not a multiple of its "
                  f"{len(stage.sizes)} sizes entries; the t-test weighs some sizes more than others", file=sys.stderr)
    final = train(recipe, args.out, args.resume, args.checkpoint_minutes, args.threads)
    destination = args.export or os.path.join(args.out, "export")
    os.makedirs(destination, exist_ok=True)
    export.export_run(final, destination)


if __name__ == "__main__":
    main()
