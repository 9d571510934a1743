//! The learned policy: the DCMRTA paper's attention network, trained by `models/train/` on this
//! crate's simulator and exported to ONNX (`models/dcmrta.onnx`, model card `models/dcmrta.json`).
//!
//! [`OnnxPolicy`] builds the deciding agent's [`Observation`], runs the network through `ort` and
//! takes the best unmasked node (greedy decoding, as the paper does at inference);
//! [`OnnxPolicy::logits_batch`] runs many observations in one inference (the sampler,
//! [`super::sample`], uses it).
//!
//! The [`Backend`] is chosen once per process, before the first model loads:
//! - tract (default): pure Rust, built in. `ort::set_api(ort_tract::api())` comes before any other
//!   `ort` call, and sessions always get an optimisation level (unoptimised tract graphs run
//!   several times slower).
//! - ONNX Runtime: its C library (`libonnxruntime.so`, e.g. from PyPI's `onnxruntime` wheel) is
//!   opened at run time and its API handed to `ort`; nothing native is linked or downloaded at
//!   build time, so the same binary runs either way.
//!
//! [`sessions`] keeps loaded copies of each model (one per planning thread) for the whole
//! process, so `plan`/`bench` load a model once and their plan times exclude loading.
use super::Policy;
use crate::alloc::observe::{Observation, AGENT_FEATURES, FEATURE_VERSION, TASK_FEATURES};
use crate::alloc::{AgentId, Choice, Sim, TaskId};
use anyhow::{anyhow, bail, Context};
use ort::environment::Environment;
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::TensorRef;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Where `--policy onnx` looks for the model (relative to the working directory).
pub const DEFAULT_MODEL: &str = "models/dcmrta.onnx";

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
    /// Loads a model on the process's backend. When its model card (`PATH` with extension
    /// `.json`) is there, its feature layout version must be this crate's [`FEATURE_VERSION`].
    pub fn load(path: &Path) -> anyhow::Result<OnnxPolicy> {
        check_card(path)?;
        let onnxruntime = matches!(backend(), Backend::OnnxRuntime(_));
        let mut builder = Session::builder(&runtime(None)?)
            .map_err(|e| anyhow!("{e}"))?
            .with_optimization_level(if onnxruntime {
                GraphOptimizationLevel::All
            } else {
                GraphOptimizationLevel::Level3
            })
            .map_err(|e| anyhow!("{e}"))?;
        if onnxruntime {
            // One thread per session: planners run one session per thread themselves, and this
            // network is too small to gain from splitting an inference.
            builder = builder.with_intra_threads(1).map_err(|e| anyhow!("{e}"))?;
        }
        let session = builder
            .commit_from_file(path)
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("loading ONNX model {}", path.display()))?;
        Ok(OnnxPolicy { session, obs: Observation::default() })
    }

    /// The network's logits for one observation: `tasks` (m + 1) × 5, `agents` n × 6 and `mask`
    /// m + 1 values, laid out as [`Observation`] does.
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

impl Policy for OnnxPolicy {
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
        let mut obs = std::mem::take(&mut self.obs);
        obs.build(sim, agent);
        let logits = self
            .logits(&obs.tasks, &obs.agents, &obs.mask)
            .expect("a loaded model runs on observations of its own feature layout");
        let node = best_node(&logits, &obs.mask);
        self.obs = obs;
        node_choice(node)
    }
}

/// The process's backend and its one `ort` environment (ort allows no second, and its API is
/// set once).
static RUNTIME: Mutex<Option<(Backend, Environment)>> = Mutex::new(None);

/// Selects the backend for the rest of the process; an error if another one is already in use.
pub fn use_backend(backend: &Backend) -> anyhow::Result<()> {
    runtime(Some(backend)).map(|_| ())
}

/// The backend in use (tract until [`use_backend`] says otherwise).
pub fn backend() -> Backend {
    RUNTIME.lock().expect("ort runtime lock").as_ref().map_or(Backend::Tract, |(b, _)| b.clone())
}

fn runtime(requested: Option<&Backend>) -> anyhow::Result<Environment> {
    let mut runtime = RUNTIME.lock().expect("ort runtime lock");
    match (runtime.as_ref(), requested) {
        (Some((_, env)), None) => return Ok(env.clone()),
        (Some((current, env)), Some(wanted)) if current == wanted => return Ok(env.clone()),
        (Some((current, _)), Some(wanted)) => {
            bail!("the ONNX backend is already {current}; cannot switch to {wanted} in one process")
        }
        (None, _) => {}
    }
    let backend = requested.cloned().unwrap_or(Backend::Tract);
    let api = match &backend {
        Backend::Tract => ort_tract::api(),
        Backend::OnnxRuntime(path) => onnxruntime_api(path)?,
    };
    if !ort::set_api(api) {
        bail!("ort's API was already set outside swarm-exec's ONNX module");
    }
    let env = ort::init().with_name("swarm-exec").build().map_err(|e| anyhow!("{e}"))?;
    *runtime = Some((backend, env.clone()));
    Ok(env)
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

/// The model card's feature version must match ours; a model without a card is accepted.
fn check_card(model: &Path) -> anyhow::Result<()> {
    let card = model.with_extension("json");
    let Ok(text) = std::fs::read_to_string(&card) else { return Ok(()) };
    let json: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("model card {}", card.display()))?;
    match json.pointer("/features/version").and_then(|v| v.as_u64()) {
        Some(v) if v == FEATURE_VERSION as u64 => Ok(()),
        Some(v) => bail!("model card {} is for feature layout {v}, this build has {FEATURE_VERSION}", card.display()),
        None => bail!("model card {} has no features.version", card.display()),
    }
}

/// `count` (at least one) loaded copies of the model at `path`, one per planning thread; loaded on
/// first use and kept for the process.
pub fn sessions(path: &Path, count: usize) -> anyhow::Result<Vec<Arc<Mutex<OnnxPolicy>>>> {
    static MODELS: OnceLock<Mutex<HashMap<PathBuf, Vec<Arc<Mutex<OnnxPolicy>>>>>> = OnceLock::new();
    let mut models = MODELS.get_or_init(Default::default).lock().expect("model cache lock");
    let loaded = models.entry(path.to_path_buf()).or_default();
    while loaded.len() < count.max(1) {
        loaded.push(Arc::new(Mutex::new(OnnxPolicy::load(path)?)));
    }
    Ok(loaded[..count.max(1)].to_vec())
}

/// The process-wide policy for `path` (the first of its [`sessions`]).
pub fn shared(path: &Path) -> anyhow::Result<Arc<Mutex<OnnxPolicy>>> {
    Ok(sessions(path, 1)?.remove(0))
}

/// `path` with a `'static` lifetime, so that [`super::Planner`] stays `Copy`: each distinct path
/// is leaked once.
pub fn intern(path: &Path) -> &'static Path {
    static PATHS: OnceLock<Mutex<Vec<&'static Path>>> = OnceLock::new();
    let mut paths = PATHS.get_or_init(Default::default).lock().expect("path interner lock");
    if let Some(p) = paths.iter().find(|p| **p == path) {
        return p;
    }
    let p: &'static Path = Box::leak(path.to_path_buf().into_boxed_path());
    paths.push(p);
    p
}
