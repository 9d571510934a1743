"""The training recipe (`recipe.toml`): parsed and checked into the stages `train.py` runs.

A recipe names the seed, the network, the batch and t-test settings, and the stages in order:
one imitation stage, then REINFORCE stages, each with its length in iterations, learning rate,
rollouts per instance and instance sizes. `smoke=True` applies the file's `[smoke]` section:
the same stages on tiny instances, each cut to a few iterations. `ablation=True` applies its
`[ablation]` section: the same run with other network settings (the estimated-start ablation).
The text and its SHA-256 go into every checkpoint and the model card, so a model names the
recipe that made it.
"""
import dataclasses
import hashlib
import tomllib

Range = tuple[int, int]
Sizes = tuple[tuple[Range, Range], ...]


def parse_sizes(text: str) -> tuple[Range, Range]:
    """`A-A:T-T`: inclusive ranges of fleet size and task count, each LO ≥ 1."""
    try:
        agents, tasks = ((int(lo), int(hi)) for lo, hi in (part.split("-") for part in text.split(":")))
    except ValueError:
        raise ValueError(f"expected AGENTS_LO-AGENTS_HI:TASKS_LO-TASKS_HI, e.g. 10-20:20-50, got {text!r}")
    if not (1 <= agents[0] <= agents[1] and 1 <= tasks[0] <= tasks[1]):
        raise ValueError(f"expected 1 ≤ LO ≤ HI in both ranges, got {text!r}")
    return agents, tasks


@dataclasses.dataclass(frozen=True)
class Stage:
    name: str
    phase: str  # "il" (imitation) or "rl" (REINFORCE)
    iterations: int
    lr: float
    sizes: Sizes
    # imitation only
    expert_budget_ms: int = 0
    epochs: int = 1
    # REINFORCE only
    rollouts: int = 1
    from_baseline: bool = False  # the policy starts the stage from the baseline network's weights
    fresh_optimizer: bool = False  # and a new Adam (what the original run's restores did)

    def sizes_at(self, index: int) -> tuple[Range, Range]:
        """The (agents, tasks) ranges of batch or t-test group `index`: the entries in turn."""
        return self.sizes[index % len(self.sizes)]


@dataclasses.dataclass(frozen=True)
class Recipe:
    seed: int
    network: dict  # net.Policy's keyword arguments
    batch: int
    chunk: int
    clip: float
    test_every: int
    test_groups: int
    eta: float
    heldout_instances: int
    stages: tuple[Stage, ...]  # imitation first
    smoke: bool
    ablation: bool
    text: str  # the file as read
    sha256: str

    def stage_ends(self) -> list[int]:
        """Cumulative iteration count of the phase at the end of each stage."""
        ends, done = [], {"il": 0, "rl": 0}
        for stage in self.stages:
            done[stage.phase] += stage.iterations
            ends.append(done[stage.phase])
        return ends

    def locate_rl(self, iteration: int) -> int:
        """Index of the stage that runs REINFORCE iteration `iteration` + 1 (`iteration` done so
        far); len(stages) when the recipe is done."""
        for index, (stage, end) in enumerate(zip(self.stages, self.stage_ends())):
            if stage.phase == "rl" and iteration < end:
                return index
        return len(self.stages)

    def stage_start(self, index: int) -> int:
        stage = self.stages[index]
        return self.stage_ends()[index] - stage.iterations


def _take(table: dict, key: str, where: str):
    if key not in table:
        raise ValueError(f"recipe: [{where}] needs `{key}`")
    return table.pop(key)


def _no_rest(table: dict, where: str):
    if table:
        raise ValueError(f"recipe: [{where}] has unknown keys {sorted(table)}")


def _merge(base: dict, override: dict) -> dict:
    return {**base, **override}


def parse(text: str, smoke: bool = False, ablation: bool = False) -> Recipe:
    doc = tomllib.loads(text)
    smoke_table = doc.pop("smoke", {})
    if smoke and not smoke_table:
        raise ValueError("recipe: --smoke needs a [smoke] section")
    ablation_table = dict(doc.pop("ablation", {}))
    if ablation and not ablation_table:
        raise ValueError("recipe: --ablation needs an [ablation] section")
    ablated_network = ablation_table.pop("network", {})
    _no_rest(ablation_table, "ablation")
    over = dict(smoke_table) if smoke else {}
    stage_iterations = over.pop("stage_iterations", None)
    smoke_sizes = over.pop("sizes", None)

    network = _merge(_take(doc, "network", "top level"), over.pop("network", {}))
    if ablation:
        network = _merge(network, ablated_network)
    batches = _merge(_take(doc, "batches", "top level"), over.pop("batches", {}))
    test = _merge(_take(doc, "test", "top level"), over.pop("test", {}))
    imitation = _merge(_take(doc, "imitation", "top level"), over.pop("imitation", {}))
    reinforce = _take(doc, "reinforce", "top level")
    seed = _take(doc, "seed", "top level")
    _no_rest(doc, "top level")
    _no_rest(over, "smoke")

    def sizes(table, where):
        return tuple(parse_sizes(s) for s in (smoke_sizes or _take(table, "sizes", where)))

    stages = [Stage(name="imitation", phase="il", iterations=_take(imitation, "iterations", "imitation"),
                    lr=_take(imitation, "lr", "imitation"), sizes=sizes(imitation, "imitation"),
                    expert_budget_ms=_take(imitation, "expert_budget_ms", "imitation"),
                    epochs=imitation.pop("epochs", 1))]
    imitation.pop("sizes", None)
    _no_rest(imitation, "imitation")
    for table in reinforce:
        table = dict(table)
        where = f"reinforce {table.get('name', len(stages))}"
        stage = Stage(name=_take(table, "name", where), phase="rl", iterations=_take(table, "iterations", where),
                      lr=_take(table, "lr", where), sizes=sizes(table, where), rollouts=_take(table, "rollouts", where),
                      from_baseline=table.pop("from_baseline", False), fresh_optimizer=table.pop("fresh_optimizer", False))
        table.pop("sizes", None)
        _no_rest(table, where)
        stages.append(stage)
    if stage_iterations is not None:
        stages = [dataclasses.replace(s, iterations=min(s.iterations, stage_iterations)) for s in stages]

    recipe = Recipe(
        seed=seed, network=network,
        batch=_take(batches, "batch", "batches"), chunk=_take(batches, "chunk", "batches"),
        clip=_take(batches, "clip", "batches"),
        test_every=_take(test, "every", "test"), test_groups=_take(test, "groups", "test"),
        eta=_take(test, "eta", "test"), heldout_instances=_take(test, "heldout_instances", "test"),
        stages=tuple(stages), smoke=smoke, ablation=ablation, text=text, sha256=hashlib.sha256(text.encode()).hexdigest(),
    )
    _no_rest(batches, "batches")
    _no_rest(test, "test")
    if len(recipe.stages) < 2:
        raise ValueError("recipe: needs at least one [[reinforce]] stage")
    for stage in recipe.stages:
        if stage.iterations < 1:
            raise ValueError(f"recipe: stage {stage.name} needs iterations ≥ 1")
        if stage.rollouts < 1 or recipe.batch % stage.rollouts:
            raise ValueError(f"recipe: stage {stage.name}: rollouts must be ≥ 1 and divide batch {recipe.batch}")
    return recipe


def load(path: str, smoke: bool = False, ablation: bool = False) -> Recipe:
    with open(path, encoding="utf-8") as f:
        return parse(f.read(), smoke, ablation)


def same_up_to(old: "Recipe", new: "Recipe", index: int) -> bool:
    """Whether `new` runs what `old` ran: the same settings and the same stages up to and
    including stage `index` (later stages may differ, e.g. one more appended)."""
    settings = lambda r: (dataclasses.replace(r, stages=(), text="", sha256=""), r.stages[: index + 1])
    return settings(old) == settings(new)
