//! The learned policy: the DCMRTA paper's attention network, trained by `models/train/` on
//! `swarm-rules`' simulator and exported to ONNX (`models/dcmrta.onnx`, model card `models/dcmrta.json`).
//!
//! - [`Runtime`]: ort on one [`Backend`]. ort holds one API table and one environment per
//!   process (`ort::set_api`, `EnvironmentBuilder::build`), so a program makes one runtime at
//!   start and loads every model through it.
//!   - tract (default): pure Rust, built in. Sessions always get an optimisation level
//!     (unoptimised tract graphs run several times slower).
//!   - ONNX Runtime: its C library (`libonnxruntime.so`, e.g. from PyPI's `onnxruntime` wheel) is
//!     opened at run time and its API handed to `ort`; nothing native is linked or downloaded at
//!     build time, so the same binary runs either way.
//! - [`Model`]: a loaded model, from a file or the one built into the binary ([`Source`]), owned
//!   by the planner that uses it (`Planner::Onnx`). It keeps
//!   its sessions, one per planning thread, loaded as first needed, so `plan`/`bench` load a
//!   model once and their plan times exclude loading. Sessions are of two [`Shapes`]: greedy
//!   decoding runs one observation at a time, always of the mission's size, and on tract gets a
//!   plan specialised to that size (13–50 % less time per inference than one plan for every
//!   size, `benches/learned-speed.sh`); sampling runs batches of every size through one plan.
//! - [`OnnxPolicy`]: one session. It builds the deciding agent's [`Observation`], runs the
//!   network and takes the best unmasked node (greedy decoding, as the paper does at inference);
//!   [`OnnxPolicy::logits_batch`] runs many observations in one inference (the sampler,
//!   [`crate::sample`], uses it).
use anyhow::{anyhow, bail, Context};
use ort::environment::Environment;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;
use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use swarm_rules::observe::{Observation, AGENT_FEATURES, FEATURE_VERSION, TASK_FEATURES};
use swarm_rules::{AgentId, Choice, Outcome, Sim, TaskId};

/// The model built into this binary (`--policy onnx`): `models/dcmrta.onnx` and its card as they
/// were at build time, so the default needs no file beside the binary.
const BUILT_IN: &[u8] = include_bytes!("../../../models/dcmrta.onnx");
const BUILT_IN_CARD: &str = include_str!("../../../models/dcmrta.json");

/// Which model to load.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// The model built into this binary (`--policy onnx`).
    BuiltIn,
    /// An ONNX file (`--policy onnx:PATH`).
    File(PathBuf),
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::BuiltIn => f.write_str("the built-in model (models/dcmrta.onnx)"),
            Source::File(path) => write!(f, "{}", path.display()),
        }
    }
}

/// What runs the ONNX graph (`--onnx-backend`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Backend {
    /// tract, pure Rust, built in.
    Tract,
    /// ONNX Runtime's shared library at this path (version ≥ 1.24).
    OnnxRuntime(PathBuf),
}

impl std::str::FromStr for Backend {
    type Err = String;
    /// `tract`, `onnxruntime:PATH`, or `onnxruntime` with the library in `ORT_DYLIB_PATH` (ort's
    /// variable for the same purpose).
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "tract" => Ok(Backend::Tract),
            "onnxruntime" => match std::env::var_os("ORT_DYLIB_PATH") {
                Some(path) if !path.is_empty() => Ok(Backend::OnnxRuntime(path.into())),
                _ => Err(
                    "onnxruntime needs its library: give onnxruntime:PATH/TO/libonnxruntime.so or set ORT_DYLIB_PATH"
                        .into(),
                ),
            },
            other => match other.strip_prefix("onnxruntime:") {
                Some(path) if !path.is_empty() => Ok(Backend::OnnxRuntime(path.into())),
                _ => Err(format!("unknown ONNX backend {other:?} (expected tract, onnxruntime or onnxruntime:PATH)")),
            },
        }
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Backend::Tract => f.write_str("tract"),
            Backend::OnnxRuntime(path) => write!(f, "onnxruntime:{}", path.display()),
        }
    }
}

/// The shapes a session's inferences have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shapes {
    /// One observation at a time of one mission (greedy decoding, a flight's decisions): on
    /// tract a plan per input shape, optimised for it at the first inference of that shape
    /// (≈ 50 ms; ort-tract patched for it, `vendor/ort-tract`), and kept.
    Fixed,
    /// Batches of any size (sampling): one plan over symbolic sizes.
    Varying,
}

/// One session of a [`Model`]: the network, ready to run, and the observation buffers it reuses.
pub struct OnnxPolicy {
    session: Session,
    obs: Observation,
}

impl std::fmt::Debug for OnnxPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OnnxPolicy").finish_non_exhaustive()
    }
}

impl OnnxPolicy {
    /// One session of the model in `bytes` (an ONNX file's contents).
    fn open(runtime: &Runtime, bytes: &[u8], shapes: Shapes) -> anyhow::Result<OnnxPolicy> {
        let onnxruntime = matches!(runtime.backend, Backend::OnnxRuntime(_));
        // ONNX Runtime handles every shape in one session. ort-tract (patched) reads `All` as
        // "a plan per input shape" and `Level3` as one optimised plan over symbolic sizes.
        let level = if onnxruntime || shapes == Shapes::Fixed {
            GraphOptimizationLevel::All
        } else {
            GraphOptimizationLevel::Level3
        };
        let mut builder = Session::builder(&runtime.env)
            .map_err(|e| anyhow!("{e}"))?
            .with_optimization_level(level)
            .map_err(|e| anyhow!("{e}"))?;
        if onnxruntime {
            // One thread per session: planners run one session per thread themselves, and this
            // network is too small to gain from splitting an inference.
            builder = builder.with_intra_threads(1).map_err(|e| anyhow!("{e}"))?;
        }
        let session = builder.commit_from_memory(bytes).map_err(|e| anyhow!("{e}"))?;
        Ok(OnnxPolicy { session, obs: Observation::default() })
    }

    /// The network's logits for one observation: `tasks` (m + 1) × [`TASK_FEATURES`], `agents`
    /// n × [`AGENT_FEATURES`] and `mask` m + 1 values, laid out as [`Observation`] does.
    pub fn logits(&mut self, tasks: &[f32], agents: &[f32], mask: &[f32]) -> anyhow::Result<Vec<f32>> {
        self.logits_batch(1, tasks, agents, mask)
    }

    /// Logits of `batch` observations of the same shape in one inference: the arrays are the
    /// observations' arrays one after the other; the result is `batch` rows of m + 1.
    pub fn logits_batch(
        &mut self,
        batch: usize,
        tasks: &[f32],
        agents: &[f32],
        mask: &[f32],
    ) -> anyhow::Result<Vec<f32>> {
        if batch == 0 || !mask.len().is_multiple_of(batch) || !agents.len().is_multiple_of(batch * AGENT_FEATURES) {
            bail!("observation arrays do not match the feature layout for a batch of {batch}");
        }
        let nodes = mask.len() / batch;
        let n = agents.len() / (batch * AGENT_FEATURES);
        if tasks.len() != batch * nodes * TASK_FEATURES {
            bail!("observation arrays do not match the feature layout for a batch of {batch}");
        }
        let inputs = ort::inputs![
            "tasks" => TensorRef::from_array_view(([batch, nodes, TASK_FEATURES], tasks)).map_err(|e| anyhow!("{e}"))?,
            "agents" => TensorRef::from_array_view(([batch, n, AGENT_FEATURES], agents)).map_err(|e| anyhow!("{e}"))?,
            "mask" => TensorRef::from_array_view(([batch, nodes], mask)).map_err(|e| anyhow!("{e}"))?,
        ];
        let outputs = self.session.run(inputs).map_err(|e| anyhow!("{e}"))?;
        let (shape, logits) = outputs["logits"].try_extract_tensor::<f32>().map_err(|e| anyhow!("{e}"))?;
        if shape.iter().product::<i64>() as usize != batch * nodes {
            bail!("the model returned logits of shape {shape:?} for {batch} × {nodes} nodes");
        }
        Ok(logits.to_vec())
    }
}

/// The best unmasked node of one row of logits; ties go to the lower node. The depot (0) is never
/// masked, so there is always one.
pub fn best_node(logits: &[f32], mask: &[f32]) -> usize {
    (0..logits.len()).filter(|&i| mask[i] < 0.5).fold(0, |best, i| if logits[i] > logits[best] { i } else { best })
}

/// Node 0 is the depot, node k + 1 task k.
pub fn node_choice(node: usize) -> Choice {
    match node {
        0 => Choice::Depot,
        k => Choice::Task(TaskId(k - 1)),
    }
}

impl OnnxPolicy {
    /// `agent`'s choice in `sim` by greedy decoding: the best unmasked node.
    pub fn choose(&mut self, sim: &Sim<'_>, agent: AgentId) -> anyhow::Result<Choice> {
        let mut obs = std::mem::take(&mut self.obs);
        obs.build(sim, agent);
        let logits = self.logits(&obs.tasks, &obs.agents, &obs.mask);
        let node = logits.map(|logits| best_node(&logits, &obs.mask));
        self.obs = obs;
        Ok(node_choice(node?))
    }

    /// Runs the first decision's inference from `start` and discards it: a [`Shapes::Fixed`]
    /// session then has its plan for the mission's size before a timed plan starts.
    pub fn prepare(&mut self, start: &Sim<'_>) -> anyhow::Result<()> {
        let mut sim = start.clone();
        match sim.next_decision() {
            Some(agent) => self.choose(&sim, agent).map(drop),
            None => Ok(()),
        }
    }

    /// The plan from `start` by greedy decoding, every decision this policy's.
    pub fn decode(&mut self, start: &Sim<'_>) -> anyhow::Result<Outcome> {
        let mut sim = start.clone();
        while let Some(agent) = sim.next_decision() {
            let choice = self.choose(&sim, agent)?;
            sim.apply(agent, choice)?;
        }
        Ok(sim.outcome())
    }
}

/// ort on one backend, for the whole process: make one at start and load every model with it.
#[derive(Clone)]
pub struct Runtime {
    backend: Backend,
    env: Environment,
}

impl std::fmt::Debug for Runtime {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runtime").field("backend", &self.backend).finish_non_exhaustive()
    }
}

impl Runtime {
    /// ort on `backend`. ort takes one API table and one environment per process, so this is
    /// an error if anything in the process set up ort before.
    pub fn new(backend: &Backend) -> anyhow::Result<Runtime> {
        let api = match backend {
            Backend::Tract => ort_tract::api(),
            Backend::OnnxRuntime(path) => onnxruntime_api(path)?,
        };
        if !ort::set_api(api) {
            bail!("ort already runs a backend in this process: make one Runtime and load every model with it");
        }
        let env = ort::init().with_name("swarm-exec").build().map_err(|e| anyhow!("{e}"))?;
        Ok(Runtime { backend: backend.clone(), env })
    }

    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    /// Loads a model, with one session so that a bad file is an error now (a [`Shapes::Fixed`]
    /// one: on tract it parses the model and leaves optimising to the first inference). Its
    /// model card (for a file, the file with extension `.json`, if there) must be for the
    /// feature layout that `swarm-rules` builds, [`FEATURE_VERSION`].
    pub fn load(&self, source: &Source) -> anyhow::Result<Model> {
        let bytes = match source {
            Source::BuiltIn => {
                check_card(BUILT_IN_CARD, "the built-in model's card")?;
                Cow::Borrowed(BUILT_IN)
            }
            Source::File(path) => {
                let card = path.with_extension("json");
                if let Ok(text) = std::fs::read_to_string(&card) {
                    check_card(&text, &format!("model card {}", card.display()))?;
                }
                Cow::Owned(std::fs::read(path).with_context(|| format!("loading ONNX model {}", path.display()))?)
            }
        };
        let first =
            OnnxPolicy::open(self, &bytes, Shapes::Fixed).with_context(|| format!("loading ONNX model {source}"))?;
        Ok(Model {
            source: source.clone(),
            bytes,
            runtime: self.clone(),
            idle_varying: Mutex::new(Vec::new()),
            idle_fixed: Mutex::new(vec![first]),
        })
    }
}

/// A loaded model and its sessions, owned by the planner that runs it.
pub struct Model {
    source: Source,
    bytes: Cow<'static, [u8]>,
    runtime: Runtime,
    /// Sessions not in use by a planning thread, one pool per [`Shapes`].
    idle_varying: Mutex<Vec<OnnxPolicy>>,
    idle_fixed: Mutex<Vec<OnnxPolicy>>,
}

impl std::fmt::Debug for Model {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Model").field("source", &self.source).field("backend", &self.runtime.backend).finish()
    }
}

impl Model {
    pub fn source(&self) -> &Source {
        &self.source
    }

    pub fn backend(&self) -> &Backend {
        &self.runtime.backend
    }

    fn idle(&self, shapes: Shapes) -> std::sync::MutexGuard<'_, Vec<OnnxPolicy>> {
        let idle = match shapes {
            Shapes::Varying => &self.idle_varying,
            Shapes::Fixed => &self.idle_fixed,
        };
        idle.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// `count` (at least one) sessions for `shapes`, one per planning thread, for as long as
    /// the returned value lives; sessions are loaded as first needed and kept for the next
    /// caller (with the plans they made).
    pub fn sessions(&self, count: usize, shapes: Shapes) -> anyhow::Result<Sessions<'_>> {
        let mut taken = {
            let mut idle = self.idle(shapes);
            let keep = idle.len().saturating_sub(count.max(1));
            idle.split_off(keep)
        };
        while taken.len() < count.max(1) {
            taken.push(OnnxPolicy::open(&self.runtime, &self.bytes, shapes)?);
        }
        Ok(Sessions { model: self, shapes, taken })
    }
}

/// Sessions taken from a [`Model`]; they go back to it when this is dropped.
pub struct Sessions<'m> {
    model: &'m Model,
    shapes: Shapes,
    taken: Vec<OnnxPolicy>,
}

impl std::ops::Deref for Sessions<'_> {
    type Target = [OnnxPolicy];
    fn deref(&self) -> &[OnnxPolicy] {
        &self.taken
    }
}

impl std::ops::DerefMut for Sessions<'_> {
    fn deref_mut(&mut self) -> &mut [OnnxPolicy] {
        &mut self.taken
    }
}

impl Drop for Sessions<'_> {
    fn drop(&mut self) {
        self.model.idle(self.shapes).append(&mut self.taken);
    }
}

/// Opens ONNX Runtime's C library and returns its API table at the version ort was built for.
fn onnxruntime_api(path: &Path) -> anyhow::Result<ort::sys::OrtApi> {
    use std::ffi::CStr;
    type GetApiBase = unsafe extern "C" fn() -> *const ort::sys::OrtApiBase;
    let wanted = ort::sys::ORT_API_VERSION;
    // SAFETY: loading runs the library's initialisers; the caller named ONNX Runtime's library, and
    // `OrtGetApiBase` has this signature in every ONNX Runtime release.
    let library = unsafe { libloading::Library::new(path) }
        .with_context(|| format!("opening the ONNX Runtime library {}", path.display()))?;
    let base = unsafe {
        let get: libloading::Symbol<GetApiBase> = library
            .get(b"OrtGetApiBase\0")
            .with_context(|| format!("{} is not ONNX Runtime (no OrtGetApiBase)", path.display()))?;
        get()
    };
    if base.is_null() {
        bail!("{}: OrtGetApiBase returned nothing", path.display());
    }
    // SAFETY: `base` is the library's static API base; its functions return static data.
    let (version, api) = unsafe {
        let version = CStr::from_ptr(((*base).GetVersionString)()).to_string_lossy().into_owned();
        (version, ((*base).GetApi)(wanted))
    };
    if api.is_null() {
        bail!(
            "{}: ONNX Runtime {version} lacks API version {wanted} (ONNX Runtime >= 1.{wanted} is needed)",
            path.display()
        );
    }
    tracing::info!("ONNX Runtime {version} from {}", path.display());
    // The API's functions live in the library: it stays loaded for the rest of the process.
    std::mem::forget(library);
    // SAFETY: non-null and pointing at the library's static API table.
    Ok(unsafe { (*api).clone() })
}

/// The model card's feature version must be ours.
fn check_card(text: &str, what: &str) -> anyhow::Result<()> {
    let json: serde_json::Value = serde_json::from_str(text).with_context(|| what.to_string())?;
    match json.pointer("/features/version").and_then(|v| v.as_u64()) {
        Some(v) if v == FEATURE_VERSION as u64 => Ok(()),
        Some(v) => bail!("{what} is for feature layout {v}, this build has {FEATURE_VERSION}"),
        None => bail!("{what} has no features.version"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // The only test in this binary that sets up ort: one runtime per process.
    #[test]
    fn a_model_keeps_its_sessions_and_a_process_has_one_runtime() {
        let runtime = Runtime::new(&Backend::Tract).unwrap();
        let err = Runtime::new(&Backend::Tract).unwrap_err().to_string();
        assert!(err.contains("one Runtime"), "{err}");
        let model = runtime.load(&Source::BuiltIn).unwrap();
        let idle = |shapes| model.idle(shapes).len();
        assert_eq!((idle(Shapes::Varying), idle(Shapes::Fixed)), (0, 1), "loading opens one session");
        {
            let three = model.sessions(3, Shapes::Varying).unwrap();
            assert_eq!(three.len(), 3);
            assert_eq!(idle(Shapes::Varying), 0, "all taken");
        }
        assert_eq!(idle(Shapes::Varying), 3, "back when dropped");
        let two = model.sessions(2, Shapes::Varying).unwrap();
        assert_eq!((two.len(), idle(Shapes::Varying)), (2, 1), "reused, none opened");
        drop(two);
        drop(model.sessions(1, Shapes::Fixed).unwrap());
        assert_eq!((idle(Shapes::Varying), idle(Shapes::Fixed)), (3, 1), "each kind to its own pool, none opened");
        let bad = runtime.load(&Source::File("Cargo.toml".into())).unwrap_err();
        assert!(format!("{bad:#}").contains("Cargo.toml"), "{bad:#}");
    }
}
