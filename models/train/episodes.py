"""Episodes through `simenv`: a policy (or the search planner, as the expert) run over a batch of
instances, and the held-out measurement that training and export report."""
import numpy as np
import torch

import simenv

# The held-out scenarios: the paper's trained rows, and one outside them.
HELDOUT = [(10, 20), (10, 50), (20, 50), (40, 100)]
# Seed spaces: training batches, t-test sets and held-out instances never share a seed.
TEST_SEED_BASE = 1 << 40
HELDOUT_SEED_BASE = 1 << 41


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
    """Greedy decoding on the held-out scenarios (`smoke`: the two smallest, to stay fast), in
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
