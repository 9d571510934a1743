//! Python bindings of swarm-exec's simulator (`swarm-rules`), for training the learned policy.
//!
//! [`BatchEnv`] owns a batch of instances from the paper's distribution and steps them in
//! lockstep: `observe()` gives, for every instance, the observation of the agent whose turn it is
//! (exactly [`Observation::build`]'s features, so training sees what `OnnxPolicy` sees in Rust),
//! `step(actions)` applies one choice per instance and advances each to its next decision. The
//! rules live in `swarm_rules::sim` only; nothing here re-implements them.
//!
//! Every instance of one batch has the same fleet size n and task count m (drawn per `reset`),
//! so the arrays need no padding: instances whose run is over have `valid = False`, zero
//! features and a mask that leaves only the depot selectable.
//!
//! Actions are node indices: 0 = the depot, k + 1 = task k (the rows of `tasks`).
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use self_cell::self_cell;
use swarm_rules::observe::{Observation, AGENT_FEATURES, FEATURE_VERSION, TASK_FEATURES};
use swarm_rules::{AgentId, Choice, Mode, Problem, Sim, TaskId};
use swarm_rules::distribution::{instance_seed, Generator};
use swarm_rules::greedy::Greedy;
use swarm_rules::search::{rollout, search, SearchConfig};
use swarm_rules::Policy;

type SimOf<'a> = Sim<'a>;

// `Sim` borrows its `Problem`; a Python object must own both, so the pair is one self-referential
// cell (safe: self_cell pins the owner on the heap and never hands out the dependent mutably
// together with the owner).
self_cell!(
    struct Episode {
        owner: Problem,
        #[covariant]
        dependent: SimOf,
    }
);

/// One instance of the batch: its run, whose turn it is, and its expert.
struct Slot {
    episode: Episode,
    /// The agent that decides next; `None` once the run is over.
    turn: Option<AgentId>,
    /// Greedy, or (after `plan_search`) greedy with the search plan's bias, which replays it.
    expert: Greedy,
}

impl Slot {
    fn new(problem: Problem, mode: Mode) -> Slot {
        let episode = Episode::new(problem, |p| Sim::new(p, mode));
        let mut slot = Slot { episode, turn: None, expert: Greedy::new() };
        slot.advance();
        slot
    }

    fn advance(&mut self) {
        self.turn = self.episode.with_dependent_mut(|_, sim| sim.next_decision());
    }

    fn problem(&self) -> &Problem {
        self.episode.borrow_owner()
    }
}

fn parse_mode(mode: &str) -> PyResult<Mode> {
    match mode {
        "ia" => Ok(Mode::Independent),
        "lf" => Ok(Mode::LeaderFollower),
        other => Err(PyValueError::new_err(format!("mode must be 'ia' or 'lf', got {other:?}"))),
    }
}

fn choice_of(action: i64, m: usize) -> PyResult<Choice> {
    match action {
        0 => Ok(Choice::Depot),
        a if a >= 1 && (a as usize) <= m => Ok(Choice::Task(TaskId(a as usize - 1))),
        a => Err(PyValueError::new_err(format!("action {a} is not a node index in 0..={m}"))),
    }
}

fn action_of(choice: Choice) -> i64 {
    choice.node() as i64
}

/// A batch of paper instances stepped in lockstep (see the module docs).
#[pyclass(module = "simenv")]
struct BatchEnv {
    batch: usize,
    mode: Mode,
    agents: (usize, usize),
    tasks: (usize, usize),
    n: usize,
    m: usize,
    slots: Vec<Slot>,
}

#[pymethods]
impl BatchEnv {
    /// `batch` instances per reset; `agents` and `tasks` are inclusive ranges that `reset` draws
    /// n and m from (the paper trains on 10–20 agents and 20–50 tasks).
    #[new]
    #[pyo3(signature = (batch, mode = "lf", agents = (10, 20), tasks = (20, 50)))]
    fn new(batch: usize, mode: &str, agents: (usize, usize), tasks: (usize, usize)) -> PyResult<BatchEnv> {
        if batch == 0 || agents.0 == 0 || agents.0 > agents.1 || tasks.0 > tasks.1 {
            return Err(PyValueError::new_err("need batch ≥ 1, 1 ≤ agents.0 ≤ agents.1, tasks.0 ≤ tasks.1"));
        }
        Ok(BatchEnv { batch, mode: parse_mode(mode)?, agents, tasks, n: 0, m: 0, slots: Vec::new() })
    }

    /// New instances: n and m drawn from the ranges with `seed`, then `batch` missions from the
    /// paper's generator with seeds derived from `seed` (the same seed gives the same batch).
    fn reset(&mut self, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = rng.gen_range(self.agents.0..=self.agents.1);
        let m = rng.gen_range(self.tasks.0..=self.tasks.1);
        let seeds: Vec<u64> = (0..self.batch).map(|_| rng.gen()).collect();
        self.reset_missions(n, m, seeds);
    }

    /// Instances with n agents and m tasks from the paper's generator, one per mission seed.
    fn reset_missions(&mut self, n: usize, m: usize, seeds: Vec<u64>) {
        let generator = Generator::PAPER;
        self.n = n;
        self.m = m;
        self.batch = seeds.len();
        self.slots = seeds
            .iter()
            .map(|&s| Slot::new(Problem::from_mission(&generator.mission(n, m, s)), self.mode))
            .collect();
    }

    #[getter]
    fn batch(&self) -> usize {
        self.batch
    }
    #[getter]
    fn n(&self) -> usize {
        self.n
    }
    #[getter]
    fn m(&self) -> usize {
        self.m
    }
    #[getter]
    fn mode(&self) -> &'static str {
        match self.mode {
            Mode::Independent => "ia",
            Mode::LeaderFollower => "lf",
        }
    }

    /// `(tasks [B, m+1, 5], agents [B, n, 6], mask [B, m+1], valid [B])` for the agents whose
    /// turn it is (float32; mask 1 = not selectable).
    #[allow(clippy::type_complexity)]
    fn observe<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray3<f32>>, Bound<'py, PyArray3<f32>>, Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<bool>>) {
        let (b, n, m1) = (self.slots.len(), self.n, self.m + 1);
        let mut tasks = Array3::<f32>::zeros((b, m1, TASK_FEATURES));
        let mut agents = Array3::<f32>::zeros((b, n, AGENT_FEATURES));
        let mut mask = Array2::<f32>::ones((b, m1));
        let mut valid = Array1::<bool>::from_elem(b, false);
        let mut obs = Observation::default();
        for (i, slot) in self.slots.iter().enumerate() {
            mask[[i, 0]] = 0.0;
            let Some(agent) = slot.turn else { continue };
            obs.build(slot.episode.borrow_dependent(), agent);
            valid[i] = true;
            for (dst, src) in tasks.index_axis_mut(numpy::ndarray::Axis(0), i).iter_mut().zip(&obs.tasks) {
                *dst = *src;
            }
            for (dst, src) in agents.index_axis_mut(numpy::ndarray::Axis(0), i).iter_mut().zip(&obs.agents) {
                *dst = *src;
            }
            for (dst, src) in mask.index_axis_mut(numpy::ndarray::Axis(0), i).iter_mut().zip(&obs.mask) {
                *dst = *src;
            }
        }
        (tasks.into_pyarray(py), agents.into_pyarray(py), mask.into_pyarray(py), valid.into_pyarray(py))
    }

    /// Applies one action per instance (ignored where the run is over) and advances every
    /// instance to its next decision. An action the rules forbid raises ValueError.
    fn step(&mut self, actions: PyReadonlyArray1<'_, i64>) -> PyResult<()> {
        let actions = actions.as_slice()?;
        if actions.len() != self.slots.len() {
            return Err(PyValueError::new_err(format!("{} actions for a batch of {}", actions.len(), self.slots.len())));
        }
        let m = self.m;
        for (i, (slot, &action)) in self.slots.iter_mut().zip(actions).enumerate() {
            let Some(agent) = slot.turn else { continue };
            let choice = choice_of(action, m)?;
            slot.episode
                .with_dependent_mut(|_, sim| sim.apply(agent, choice))
                .map_err(|e| PyValueError::new_err(format!("instance {i}: {e}")))?;
            slot.advance();
        }
        Ok(())
    }

    /// The expert's action for each instance's current turn (0 where the run is over).
    fn expert<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        let actions: Vec<i64> = self
            .slots
            .iter_mut()
            .map(|slot| match slot.turn {
                Some(agent) => action_of(slot.expert.decide(slot.episode.borrow_dependent(), agent)),
                None => 0,
            })
            .collect();
        actions.into_pyarray(py)
    }

    /// Runs the search planner (`budget_ms` per instance) on every instance and makes its plan
    /// the expert: following `expert()` from the reset replays the search plan exactly. Call it
    /// right after a reset. Returns the plans' costs (makespan, inf on failure).
    fn plan_search<'py>(&mut self, py: Python<'py>, budget_ms: u64, seed: u64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if self.slots.iter().any(|s| s.episode.borrow_dependent().decisions() > 0) {
            return Err(PyValueError::new_err("plan_search must come right after a reset"));
        }
        let mode = self.mode;
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let slots = &mut self.slots;
        let costs = py.detach(|| {
            slots
                .iter_mut()
                .map(|slot| {
                    let config = SearchConfig { budget: std::time::Duration::from_millis(budget_ms), seed, threads };
                    let result = search(&Sim::new(slot.problem(), mode), &config);
                    slot.expert = Greedy::with_bias(result.bias);
                    result.outcome.cost()
                })
                .collect::<Vec<f64>>()
        });
        Ok(costs.into_pyarray(py))
    }

    /// True once every instance's run is over.
    fn done(&self) -> bool {
        self.slots.iter().all(|s| s.turn.is_none())
    }

    /// `(makespan [B], success [B])` of the runs so far (final once `done()`).
    fn outcomes<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>) {
        let outcomes: Vec<_> = self.slots.iter().map(|s| s.episode.borrow_dependent().outcome()).collect();
        let makespans: Vec<f64> = outcomes.iter().map(|o| o.makespan).collect();
        let success: Vec<bool> = outcomes.iter().map(|o| o.success()).collect();
        (makespans.into_pyarray(py), success.into_pyarray(py))
    }

    /// Training cost per instance: the makespan, or the instance's time-out on failure (a
    /// failed run is at least that bad, and a finite cost keeps the policy gradient finite).
    fn costs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let costs: Vec<f64> = self
            .slots
            .iter()
            .map(|s| {
                let outcome = s.episode.borrow_dependent().outcome();
                if outcome.success() {
                    outcome.makespan
                } else {
                    s.problem().timeout
                }
            })
            .collect();
        costs.into_pyarray(py)
    }

    /// Decisions taken so far, per instance.
    fn decisions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u64>> {
        let d: Vec<u64> = self.slots.iter().map(|s| s.episode.borrow_dependent().decisions() as u64).collect();
        d.into_pyarray(py)
    }

    /// The greedy planner's `(makespan [B], success [B])` on each instance from t = 0, in
    /// `mode` ('ia' or 'lf'; default the env's), independent of this env's own runs.
    #[pyo3(signature = (mode = None))]
    fn greedy_outcomes<'py>(
        &self,
        py: Python<'py>,
        mode: Option<&str>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
        let mode = mode.map_or(Ok(self.mode), parse_mode)?;
        let outcomes: Vec<_> =
            self.slots.iter().map(|s| rollout(&Sim::new(s.problem(), mode), &mut Greedy::new())).collect();
        let makespans: Vec<f64> = outcomes.iter().map(|o| o.makespan).collect();
        let success: Vec<bool> = outcomes.iter().map(|o| o.success()).collect();
        Ok((makespans.into_pyarray(py), success.into_pyarray(py)))
    }
}

/// The mission seeds of `swarm-exec bench`'s instances of the scenario with n agents and m tasks
/// (so Python can evaluate on exactly the benchmark's instances).
#[pyfunction]
fn bench_seeds(n: usize, m: usize, instances: usize, seed: u64) -> Vec<u64> {
    (0..instances).map(|i| instance_seed(seed, n, m, i)).collect()
}

#[pymodule]
fn simenv(module: &Bound<'_, PyModule>) -> PyResult<()> {
    module.add_class::<BatchEnv>()?;
    module.add_function(wrap_pyfunction!(bench_seeds, module)?)?;
    module.add("FEATURE_VERSION", FEATURE_VERSION)?;
    module.add("TASK_FEATURES", TASK_FEATURES)?;
    module.add("AGENT_FEATURES", AGENT_FEATURES)?;
    Ok(())
}
