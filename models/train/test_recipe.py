"""Tests of the training recipe (smoke.sh runs them after `train.py --smoke`):

  .venv/bin/python test_recipe.py WORK

WORK: an empty folder for their runs. Checks: the recipe ends where the committed model's run
did; recipe errors are caught; the ablation switch hides the estimated-start feature and
`--ablation` changes only it (and is not resumed as the full run); and a
smoke run interrupted at a stage boundary (a shorter recipe, then the full one resumed) or
killed mid-stage (SIGKILL while it checkpoints every iteration) and resumed trains exactly what
an uninterrupted one does: the same log and weights.
All three go on from one run's first REINFORCE stage: imitation's expert, the search planner,
has a time budget, so two imitation phases differ with the machine's speed.
"""
import csv
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import torch

import recipe as recipes
import train
from export import MODELS
from net import AGENT_FEATURES, ESTIMATED_START, TASK_FEATURES, Policy

HERE = os.path.dirname(os.path.abspath(__file__))
RECIPE = os.path.join(HERE, "recipe.toml")


def committed_lengths():
    """The committed model's run ends where the recipe does."""
    full = recipes.load(RECIPE)
    card = json.load(open(os.path.join(MODELS, "dcmrta.json")))["training"]
    assert full.stage_ends()[0] == card["imitation"]["iterations"], (full.stage_ends()[0], card["imitation"])
    assert full.stage_ends()[-1] == card["reinforce"]["iterations"], (full.stage_ends()[-1], card["reinforce"])
    smoke = recipes.load(RECIPE, smoke=True)
    assert [s.name for s in smoke.stages] == [s.name for s in full.stages]
    assert smoke.network["d"] < full.network["d"] and all(s.iterations <= 3 for s in smoke.stages)


def errors_caught():
    text = open(RECIPE).read()
    for broken, what in [(text.replace("rollouts = 4", "rollouts = 5", 1), "divide batch"),
                         (text.replace("rollouts = 1\n", "rollouts = 1\nrolouts = 1\n", 1), "unknown keys"),
                         (text.replace('sizes = ["10-40:20-100"]', 'sizes = ["40-10:20-100"]'), "LO ≤ HI"),
                         (text + "seed = 2\n", "[ablation] has unknown keys")]:
        try:
            recipes.parse(broken)
        except ValueError as e:
            assert what in str(e), e
        else:
            raise AssertionError(f"not rejected: {what}")
    full = recipes.parse(text)
    longer = recipes.parse(text + '\n[[reinforce]]\nname = "more"\niterations = 5\nlr = 1e-5\nrollouts = 4\nsizes = ["10-20:20-50"]\n')
    changed = recipes.parse(text.replace("iterations = 151", "iterations = 150"))
    last = len(full.stages) - 1
    assert recipes.same_up_to(full, longer, last) and not recipes.same_up_to(full, longer, last + 1)
    index = [s.name for s in full.stages].index("larger-fleets")
    assert recipes.same_up_to(full, changed, index - 1) and not recipes.same_up_to(full, changed, index)


def ablation_ignores_estimate():
    """`estimated_start = false`: the sixth task feature changes nothing; with it, it does."""
    torch.manual_seed(0)
    tasks, agents, mask = torch.randn(3, 8, TASK_FEATURES), torch.randn(3, 5, AGENT_FEATURES), torch.zeros(3, 8)
    other = tasks.clone()
    other[..., ESTIMATED_START] += torch.randn(3, 8)
    for estimated_start, same in ((False, True), (True, False)):
        net = Policy(d=32, heads=4, hidden=64, estimated_start=estimated_start)
        with torch.no_grad():
            assert torch.equal(net(tasks, agents, mask), net(other, agents, mask)) == same, estimated_start
    full, ablated = recipes.load(RECIPE), recipes.load(RECIPE, ablation=True)
    assert full.network["estimated_start"] is True and ablated.network["estimated_start"] is False
    same = lambda r: dataclasses.replace(r, network={k: v for k, v in r.network.items() if k != "estimated_start"},
                                         ablation=False)
    assert same(full) == same(ablated), "the ablation changes only the estimated-start switch"
    assert recipes.load(RECIPE, smoke=True, ablation=True).network["estimated_start"] is False


def ablation_not_resumed_as_the_full_run(reference):
    """A run is resumed only as what it began: the full recipe's run refuses `--ablation`."""
    try:
        train.train(recipes.load(RECIPE, smoke=True, ablation=True), reference, resume=True, checkpoint_minutes=5.0)
    except SystemExit as e:
        assert "recipe differs" in str(e), e
    else:
        raise AssertionError("the full run was resumed as its ablation")


def rows(run):
    with open(os.path.join(run, "log.csv")) as f:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]


def same_run(run, reference):
    got, want = (torch.load(os.path.join(r, "checkpoint.pt"), weights_only=False) for r in (run, reference))
    assert got["final"] and want["final"]
    assert rows(run) == rows(reference), f"{run}: log differs from {reference}'s"
    for weights in ("net", "baseline"):
        for name, value in want[weights].items():
            assert torch.equal(got[weights][name], value), f"{run}: {weights}.{name} differs"
    assert got["state"]["baseline_updates"] == want["state"]["baseline_updates"]


def cut_after(name):
    """The smoke recipe without the stages after `name`."""
    text = open(RECIPE).read()
    cut = text.index("[[reinforce]]", text.index(f'name = "{name}"'))
    return recipes.parse(text[:cut] + text[text.index("[smoke]"):], smoke=True)


def start(work):
    """A run to the end of its first REINFORCE stage, then copies of it: the uninterrupted
    rest of the recipe (the reference) and the others' starting points."""
    first = os.path.join(work, "first")
    train.train(cut_after("paper-baseline"), first, resume=False, checkpoint_minutes=5.0)
    for name in ("reference", "boundary", "killed"):
        shutil.copytree(first, os.path.join(work, name))
    reference = os.path.join(work, "reference")
    train.train(recipes.load(RECIPE, smoke=True), reference, resume=True, checkpoint_minutes=5.0)
    return reference


def resumed_at_stage_boundary(reference, work):
    """The stages to larger-fleets, then the full recipe resumed in the same folder."""
    run = os.path.join(work, "boundary")
    train.train(cut_after("larger-fleets"), run, resume=True, checkpoint_minutes=5.0)
    train.train(recipes.load(RECIPE, smoke=True), run, resume=True, checkpoint_minutes=5.0)
    same_run(run, reference)


def resumed_after_kill(reference, work):
    run = os.path.join(work, "killed")
    command = [sys.executable, os.path.join(HERE, "train.py"), "--recipe", RECIPE, "--smoke", "--out", run,
               "--resume", "--checkpoint-minutes", "0", "--export", os.path.join(work, "killed-export")]
    log = os.path.join(run, "log.csv")
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # Kill it in the middle of a stage (smoke stages are 2 iterations long): at iteration 5.
    while child.poll() is None and not any(r["phase"] == "rl" and int(r["iteration"]) >= 5
                                           for r in csv.DictReader(open(log))):
        time.sleep(0.02)
    assert child.poll() is None, "the run ended before it could be killed"
    child.send_signal(signal.SIGKILL)
    child.wait()
    ckpt = torch.load(os.path.join(run, "checkpoint.pt"), weights_only=False)
    assert not ckpt["final"] and ckpt["state"]["phase"] == "rl"
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    same_run(run, reference)


def main():
    work = sys.argv[1]
    os.makedirs(work, exist_ok=True)
    reference = start(work)
    tests = [committed_lengths, errors_caught, ablation_ignores_estimate,
             lambda: ablation_not_resumed_as_the_full_run(reference),
             lambda: resumed_at_stage_boundary(reference, work), lambda: resumed_after_kill(reference, work)]
    names = ["committed_lengths", "errors_caught", "ablation_ignores_estimate", "ablation_not_resumed_as_the_full_run",
             "resumed_at_stage_boundary", "resumed_after_kill"]
    failed = 0
    for name, test in zip(names, tests):
        try:
            test()
            print(f"test {name} ... ok", flush=True)
        except Exception as e:  # report every test, then fail
            failed += 1
            print(f"test {name} ... FAILED: {type(e).__name__}: {e}", flush=True)
    print(f"{len(tests) - failed} passed, {failed} failed")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
