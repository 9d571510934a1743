"""Trains the paper's attention policy on swarm-exec's own simulator (through `simenv`).

Two phases, both on leader-follower decisions (the paper's training mode; only leaders decide):
1. Imitation warm-start: batches of instances are planned by our search planner (`--il-budget-ms`
   per instance), the plan is replayed decision by decision and the network learns the
   planner's choices (cross-entropy).
2. REINFORCE with a greedy-rollout baseline (paper Section IV-D): for each batch the policy
   samples a schedule and a frozen copy (the baseline) decodes the same instances greedily; the
   advantage is the makespan difference, relative to the baseline's mean so that one learning
   rate suits every instance size. `--rollouts K` samples each instance K times and measures
   each sample against the mean of the other K − 1 instead (see `reinforce_step`). Every `--test-every` iterations the policy and the baseline are
   decoded greedily on a fresh test set and the baseline is replaced when a one-sided paired
   t-test says the policy is better (p < η = 0.05).

Failed runs (deadlock, time-out, tasks left) cost the instance's time-out. Everything is seeded
from `--seed`; a run resumes from its latest checkpoint with `--resume`. Outputs in `--out`:
`log.csv` (one row per iteration), `curve.png`, `checkpoint.pt` (every `--checkpoint-minutes`
and at the end), and `baselines/update-NNN.pt`, a checkpoint at each baseline replacement, so
that any baseline the run passed can be exported (`export.py --checkpoint`) and compared
(`choose.py`). `--smoke` runs the whole pipeline on tiny instances in well under 2 minutes.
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

import simenv
from net import TASK_FEATURES, Policy

# The paper's training distribution; the held-out scenarios: its trained rows, and one outside them.
TRAIN_SIZES = "10-20:20-50"
HELDOUT = [(10, 20), (10, 50), (20, 50), (40, 100)]
# Seed spaces: training batches, t-test sets and held-out instances never share a seed.
TEST_SEED_BASE = 1 << 40
HELDOUT_SEED_BASE = 1 << 41
# The folder in --out where each baseline replacement's checkpoint goes.
SNAPSHOTS = "baselines"

LOG_FIELDS = [
    "phase", "iteration", "episodes", "wall_s", "loss", "accuracy",
    "cost_policy", "cost_baseline", "cost_greedy", "baseline_updates", "p_value",
]


def size_ranges(text: str) -> tuple[tuple[int, int], tuple[int, int]]:
    """`A-A:T-T` for --sizes: inclusive ranges of fleet size and task count, each LO ≥ 1."""
    try:
        agents, tasks = ((int(lo), int(hi)) for lo, hi in (part.split("-") for part in text.split(":")))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected AGENTS_LO-AGENTS_HI:TASKS_LO-TASKS_HI, e.g. 10-20:20-50, got {text!r}")
    if not (1 <= agents[0] <= agents[1] and 1 <= tasks[0] <= tasks[1]):
        raise argparse.ArgumentTypeError(f"expected 1 ≤ LO ≤ HI in both ranges, got {text!r}")
    return agents, tasks


def sizes(args, index: int):
    """The (agents, tasks) ranges of batch `index`: --sizes entries in turn."""
    return args.sizes[index % len(args.sizes)]


def batch_seed(seed: int, phase: str, iteration: int) -> int:
    return (seed * 1_000_003 + (0 if phase == "il" else 500_000_000) + iteration) % (1 << 40)


def to_torch(tasks, agents, mask, rows):
    return (torch.from_numpy(tasks[rows]), torch.from_numpy(agents[rows]), torch.from_numpy(mask[rows]))


@torch.inference_mode()
def rollout(env, net, how: str, record: bool = False):
    """Runs every instance of `env` to the end. `how`: 'greedy' (argmax), 'sample' (the
    policy's distribution) or 'expert' (env.expert()). With `record`, returns the decisions
    (tasks, agents, mask, action, instance) of every valid turn, stacked."""
    steps = []
    while not env.done():
        tasks, agents, mask, valid = env.observe()
        rows = np.flatnonzero(valid)
        actions = np.zeros(env.batch, dtype=np.int64)
        if how == "expert":
            actions = env.expert()
        else:
            logits = net(*to_torch(tasks, agents, mask, rows))
            if how == "sample":
                chosen = torch.distributions.Categorical(logits=logits).sample()
            else:
                chosen = logits.argmax(dim=-1)
            actions[rows] = chosen.numpy()
        if record:
            steps.append((tasks[rows], agents[rows], mask[rows], actions[rows], rows))
        env.step(actions)
    if not record:
        return None
    return tuple(np.concatenate(parts) for parts in zip(*steps))


def policy_costs(net, n, m, seeds, mode):
    env = simenv.BatchEnv(len(seeds), mode)
    env.reset_missions(n, m, list(seeds))
    rollout(env, net, "greedy")
    return env.costs(), env


def heldout(net, instances: int, seed: int, smoke: bool):
    """Greedy decoding on the held-out scenarios (`--smoke`: the two smallest, to stay fast), in
    both modes, beside the Rust greedy planner:
    {scenario/mode: {"policy", "greedy", "policy_success", "greedy_success"}}."""
    results = {}
    for n, m in HELDOUT[:2] if smoke else HELDOUT:
        seeds = [HELDOUT_SEED_BASE + seed * 10_000 + i for i in range(instances)]
        for mode in ("lf", "ia"):
            costs, env = policy_costs(net, n, m, seeds, mode)
            _, success = env.outcomes()
            greedy_makespan, greedy_success = env.greedy_outcomes(mode)
            results[f"n{n}-m{m}/{mode}"] = {
                "policy": float(np.mean(costs)),
                "greedy": float(np.mean(np.where(greedy_success, greedy_makespan, np.nan))),
                "policy_success": float(np.mean(success)),
                "greedy_success": float(np.mean(greedy_success)),
            }
    return results


def log_probs(net, tasks, agents, mask, actions, chunk: int):
    """log π(action) of recorded decisions, with gradients, in chunks (one backward each)."""
    for start in range(0, len(actions), chunk):
        sl = slice(start, start + chunk)
        logits = net(torch.from_numpy(tasks[sl]), torch.from_numpy(agents[sl]), torch.from_numpy(mask[sl]))
        yield sl, torch.log_softmax(logits, dim=-1).gather(1, torch.from_numpy(actions[sl])[:, None]).squeeze(1)


def imitation_step(net, optimizer, args, iteration):
    env = simenv.BatchEnv(args.batch, "lf", *sizes(args, iteration))
    env.reset(batch_seed(args.seed, "il", iteration))
    env.plan_search(args.il_budget_ms, args.seed + iteration)
    tasks, agents, mask, actions, _ = rollout(env, None, "expert", record=True)
    expert_cost = float(np.mean(env.costs()))
    if net.home_only_when_idle:
        # The expert's "not needed, go home" choices are masked for the network: not imitated.
        keep = ~((actions == 0) & (mask[:, 1:] < 0.5).any(axis=1))
        tasks, agents, mask, actions = tasks[keep], agents[keep], mask[keep], actions[keep]
    order = np.random.default_rng(args.seed + iteration).permutation(len(actions))
    tasks, agents, mask, actions = tasks[order], agents[order], mask[order], actions[order]
    losses, correct = [], 0
    for _ in range(args.il_epochs):
        for sl in (slice(s, s + args.chunk) for s in range(0, len(actions), args.chunk)):
            logits = net(torch.from_numpy(tasks[sl]), torch.from_numpy(agents[sl]), torch.from_numpy(mask[sl]))
            target = torch.from_numpy(actions[sl])
            loss = torch.nn.functional.cross_entropy(logits, target)
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), args.clip)
            optimizer.step()
            losses.append(loss.item())
            correct += int((logits.argmax(-1) == target).sum())
    return {
        "loss": float(np.mean(losses)),
        "accuracy": correct / (args.il_epochs * len(actions)),
        "cost_baseline": expert_cost,
        "episodes": args.batch,
    }


def reinforce_step(net, baseline, optimizer, args, iteration):
    """One REINFORCE update. With `--rollouts 1` (the paper) each instance is sampled once and its
    advantage is measured against the baseline network's greedy decoding; with K > 1 the batch
    holds batch / K instances sampled K times each, and each sample is measured against the mean
    of the instance's other K − 1 samples (a shared, leave-one-out baseline: centred, lower
    variance). The baseline network is decoded on the instances either way, for the log."""
    seed = batch_seed(args.seed, "rl", iteration)
    k = args.rollouts
    agents, tasks = sizes(args, iteration)
    env = simenv.BatchEnv(args.batch, "lf", agents, tasks)
    base_env = simenv.BatchEnv(args.batch, "lf", agents, tasks)
    if k == 1:
        env.reset(seed)
        base_env.reset(seed)
    else:
        rng = np.random.default_rng(seed)
        n = int(rng.integers(agents[0], agents[1] + 1))
        m = int(rng.integers(tasks[0], tasks[1] + 1))
        seeds = [int(s) for s in rng.integers(0, 1 << 62, size=args.batch // k)]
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
    for sl, logp in log_probs(net, tasks, agents, mask, actions, args.chunk):
        loss = (advantage[torch.from_numpy(rows[sl])] * logp).sum() / len(costs)
        loss.backward()
        total += loss.item()
    torch.nn.utils.clip_grad_norm_(net.parameters(), args.clip)
    optimizer.step()
    greedy_makespan, _ = base_env.greedy_outcomes("lf")
    return {
        "loss": total,
        "cost_policy": float(costs.mean()),
        "cost_baseline": float(base_costs.mean()),
        "cost_greedy": float(np.mean(greedy_makespan)),
        "episodes": len(costs),
    }


def baseline_test(net, baseline, args, test_round):
    """One-sided paired t-test of policy vs baseline (greedy decoding, leader-follower) on a
    fresh test set; returns (replace?, p)."""
    rng = np.random.default_rng(args.seed * 7919 + test_round)
    policy, base = [], []
    for group in range(args.test_groups):
        agents, tasks = sizes(args, group)
        n = int(rng.integers(agents[0], agents[1] + 1))
        m = int(rng.integers(tasks[0], tasks[1] + 1))
        seeds = [TEST_SEED_BASE + (test_round * args.test_groups + group) * args.batch + i for i in range(args.batch)]
        policy.append(policy_costs(net, n, m, seeds, "lf")[0])
        base.append(policy_costs(baseline, n, m, seeds, "lf")[0])
    policy, base = np.concatenate(policy), np.concatenate(base)
    if np.allclose(policy, base):
        return False, 1.0
    t, p = stats.ttest_rel(policy, base)
    p_one_sided = p / 2 if t < 0 else 1 - p / 2
    return bool(p_one_sided < args.eta), float(p_one_sided)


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


def widen(ckpt):
    """A checkpoint of an older feature layout, with fewer task features than the network has now,
    made to fit in place: the new input columns of the task embedding (and their Adam moments)
    start at zero, so the network computes what it did and training can learn to use them."""
    name = "embed_tasks.weight"

    def pad(t):
        short = TASK_FEATURES - t.shape[1] if t.dim() == 2 else 0
        return torch.cat([t, t.new_zeros(t.shape[0], short)], dim=1) if short > 0 else t

    for weights in ("net", "baseline"):
        if ckpt[weights] is not None:  # no baseline before REINFORCE
            ckpt[weights][name] = pad(ckpt[weights][name])
    # Adam's state is keyed by the parameter's position in net.parameters().
    index = [n for n, _ in Policy(**ckpt["net_config"]).named_parameters()].index(name)
    moments = ckpt["optimizer"]["state"].get(index, {})
    for moment, value in moments.items():
        moments[moment] = pad(value)


def save(path, state):
    tmp = path + ".tmp"
    torch.save(state, tmp)
    os.replace(tmp, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="runs/main")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--d", type=int, default=64, help="embedding width (the paper: 128; see models/README.md)")
    parser.add_argument("--heads", type=int, default=8)
    parser.add_argument("--hidden", type=int, default=128, help="GLU feed-forward width")
    parser.add_argument("--batch", type=int, default=64, help="instances per batch")
    parser.add_argument("--chunk", type=int, default=512, help="decisions per forward/backward pass")
    parser.add_argument("--il-iterations", type=int, default=40)
    parser.add_argument("--il-budget-ms", type=int, default=100, help="search budget per instance for the expert")
    parser.add_argument("--il-epochs", type=int, default=1)
    parser.add_argument("--il-lr", type=float, default=5e-4)
    parser.add_argument("--rl-minutes", type=float, default=25.0, help="wall-clock length of the REINFORCE phase")
    parser.add_argument("--rl-lr", type=float, default=1e-4)
    parser.add_argument("--rollouts", type=int, default=1,
                        help="samples per instance in REINFORCE: 1 = the paper's greedy-rollout baseline; "
                             "K > 1 = a shared leave-one-out baseline over K samples (batch / K instances)")
    parser.add_argument("--clip", type=float, default=1.0, help="gradient norm clip")
    parser.add_argument("--test-every", type=int, default=16, help="REINFORCE iterations between t-tests (16 × 64 = the paper's 1024 episodes)")
    parser.add_argument("--test-groups", type=int, default=4, help="batches in a t-test set")
    parser.add_argument("--eta", type=float, default=0.05)
    parser.add_argument("--heldout-instances", type=int, default=32)
    parser.add_argument("--checkpoint-minutes", type=float, default=5.0)
    parser.add_argument("--resume", action="store_true")
    parser.add_argument("--sizes", type=size_ranges, nargs="+", default=[size_ranges(TRAIN_SIZES)],
                        metavar="A-A:T-T",
                        help="instance sizes, fleet and task-count ranges (default: the paper's 10-20:20-50); with "
                             "several, batches and t-test groups take them in turn (a curriculum beyond the paper's range)")
    parser.add_argument("--smoke", action="store_true", help="tiny instances and model: the pipeline in < 2 min")
    args = parser.parse_args()
    if args.rollouts < 1 or args.batch % args.rollouts:
        parser.error("--rollouts must be ≥ 1 and divide --batch")
    if args.smoke:
        args.d, args.heads, args.hidden, args.batch = 32, 4, 64, 8
        args.sizes = [size_ranges("3-5:5-10")]
        args.il_iterations, args.il_budget_ms, args.rl_minutes = 4, 5, 0.3
        args.test_every, args.test_groups, args.heldout_instances = 3, 2, 4
        args.checkpoint_minutes = 0.2
    if args.test_groups % len(args.sizes):
        # t-test groups take the entries in turn: a remainder tests some sizes more than others,
        # and the baselines that pass drift towards them.
        print(f"warning: --test-groups {args.test_groups} is not a multiple of the {len(args.sizes)} --sizes "
              "entries; the t-test weighs some sizes more than others", file=sys.stderr)

    torch.set_num_threads(os.cpu_count() or 1)
    torch.manual_seed(args.seed)
    os.makedirs(args.out, exist_ok=True)
    ckpt_path = os.path.join(args.out, "checkpoint.pt")
    log_path = os.path.join(args.out, "log.csv")

    net = Policy(args.d, args.heads, args.hidden)
    state = {"phase": "il", "iteration": 0, "episodes": 0, "wall_s": 0.0, "baseline_updates": 0, "test_round": 0}
    baseline = None
    optimizer = torch.optim.Adam(net.parameters(), lr=args.il_lr)
    if args.resume and os.path.exists(ckpt_path):
        ckpt = torch.load(ckpt_path, weights_only=False)
        widen(ckpt)
        net = Policy(**ckpt["net_config"])
        net.load_state_dict(ckpt["net"])
        state = ckpt["state"]
        if state["phase"] == "rl":
            baseline = Policy(**ckpt["net_config"])
            baseline.load_state_dict(ckpt["baseline"])
            optimizer = torch.optim.Adam(net.parameters(), lr=args.rl_lr)
        else:
            optimizer = torch.optim.Adam(net.parameters(), lr=args.il_lr)
        optimizer.load_state_dict(ckpt["optimizer"])
        # The saved state holds the learning rate it ran with; the flags given now win.
        for group in optimizer.param_groups:
            group["lr"] = args.rl_lr if state["phase"] == "rl" else args.il_lr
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

    config = {k: v for k, v in vars(args).items() if k not in ("resume", "out")}
    # Each start (or resume) with the flags it ran with: the model card's training history.
    state.setdefault("starts", []).append({"phase": state["phase"], "iteration": state["iteration"], "config": config})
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
            "config": config,
            "final": final,
        })
        log_file.flush()
        plot_curve(log_path, os.path.join(args.out, "curve.png"))

    def write_snapshot():
        # Not final: export.py measures its held-out result (the one in `state` is from a run's end).
        os.makedirs(os.path.join(args.out, SNAPSHOTS), exist_ok=True)
        checkpoint(path=os.path.join(args.out, SNAPSHOTS, f"update-{state['baseline_updates']:03d}.pt"))

    def write(row):
        state["episodes"] += row.pop("episodes")
        row.update(phase=state["phase"], iteration=state["iteration"], episodes=state["episodes"],
                   wall_s=round(time.time() - started, 1), baseline_updates=state["baseline_updates"])
        log.writerow(row)
        log_file.flush()

    if state["phase"] == "il" and state["iteration"] == 0:
        # What imitation starts from, to measure what it adds.
        state["init_result"] = heldout(net, args.heldout_instances, args.seed, args.smoke)
    if state["phase"] == "il":
        bar = tqdm(range(state["iteration"], args.il_iterations), desc="imitation", initial=state["iteration"], total=args.il_iterations)
        for it in bar:
            row = imitation_step(net, optimizer, args, it)
            bar.set_postfix(loss=f"{row['loss']:.3f}", acc=f"{row['accuracy']:.3f}")
            write(row)
            state["iteration"] = it + 1
            if time.time() - last_ckpt > 60 * args.checkpoint_minutes:
                checkpoint()
                last_ckpt = time.time()
        state["il_result"] = heldout(net, args.heldout_instances, args.seed, args.smoke)
        state["il_wall_s"] = time.time() - started
        print("held-out after imitation:", json.dumps(state["il_result"], indent=1))
        state.update(phase="rl", iteration=0)
        baseline = copy.deepcopy(net)
        optimizer = torch.optim.Adam(net.parameters(), lr=args.rl_lr)
        checkpoint()
        last_ckpt = time.time()

    rl_started = time.time() - state.get("rl_wall_s", 0.0)
    bar = tqdm(desc="reinforce", initial=state["iteration"])
    while time.time() - rl_started < 60 * args.rl_minutes:
        it = state["iteration"]
        row = reinforce_step(net, baseline, optimizer, args, it)
        state["iteration"] = it + 1
        replaced = False
        if state["iteration"] % args.test_every == 0:
            replace, p = baseline_test(net, baseline, args, state["test_round"])
            state["test_round"] += 1
            row["p_value"] = round(p, 5)
            if replace:
                baseline.load_state_dict(net.state_dict())
                state["baseline_updates"] += 1
                replaced = True
        bar.update(1)
        bar.set_postfix(policy=f"{row['cost_policy']:.2f}", base=f"{row['cost_baseline']:.2f}",
                        greedy=f"{row['cost_greedy']:.2f}", updates=state["baseline_updates"])
        write(row)
        state["rl_wall_s"] = time.time() - rl_started
        if replaced:  # after write: the snapshot's counts include this iteration
            write_snapshot()
        if time.time() - last_ckpt > 60 * args.checkpoint_minutes:
            checkpoint()
            last_ckpt = time.time()
    bar.close()
    state["rl_wall_s"] = time.time() - rl_started
    # The exported network is the baseline: the last policy that passed the t-test (or the
    # imitation result when none did), not the latest sampled-policy update.
    state["final_result"] = heldout(baseline, args.heldout_instances, args.seed, args.smoke)
    print("held-out, final (baseline network):", json.dumps(state["final_result"], indent=1))
    checkpoint(final=True)


if __name__ == "__main__":
    main()
