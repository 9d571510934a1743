//! The learned policy: the DCMRTA paper's attention network, trained by `models/train/` on this
//! crate's simulator and exported to ONNX (`models/dcmrta.onnx`, model card `models/dcmrta.json`).
//!
//! [`OnnxPolicy`] builds the deciding agent's [`Observation`], runs the network through `ort` and
//! takes the best unmasked node (greedy decoding, as the paper does at inference). The backend is
//! tract (pure Rust, no native library): `ort::set_api(ort_tract::api())` comes before any other
//! `ort` call, and sessions always get an optimisation level (unoptimised tract graphs run several
//! times slower).
//!
//! [`shared`] keeps one loaded policy per model path for the whole process, so `plan`/`bench`
//! load a model once and their plan times exclude loading.
use super::Policy;
use crate::alloc::observe::{Observation, AGENT_FEATURES, FEATURE_VERSION, TASK_FEATURES};
use crate::alloc::{AgentId, Choice, Sim, TaskId};
use anyhow::{anyhow, bail, Context};
use ort::session::builder::GraphOptimizationLevel;
use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

/// Where `--policy onnx` looks for the model (relative to the working directory).
pub const DEFAULT_MODEL: &str = "models/dcmrta.onnx";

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
    /// Loads a model. When its model card (`PATH` with extension `.json`) is there, its feature
    /// layout version must be this crate's [`FEATURE_VERSION`].
    pub fn load(path: &Path) -> anyhow::Result<OnnxPolicy> {
        check_card(path)?;
        let session = Session::builder(&environment()?)
            .map_err(|e| anyhow!("{e}"))?
            .with_optimization_level(GraphOptimizationLevel::Level3)
            .map_err(|e| anyhow!("{e}"))?
            .commit_from_file(path)
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("loading ONNX model {}", path.display()))?;
        Ok(OnnxPolicy { session, obs: Observation::default() })
    }

    /// The network's logits for one observation: `tasks` (m + 1) × 5, `agents` n × 6 and `mask`
    /// m + 1 values, laid out as [`Observation`] does.
    pub fn logits(&mut self, tasks: &[f32], agents: &[f32], mask: &[f32]) -> anyhow::Result<Vec<f32>> {
        let nodes = mask.len();
        if tasks.len() != nodes * TASK_FEATURES || agents.len() % AGENT_FEATURES != 0 {
            bail!("observation arrays do not match the feature layout");
        }
        let n = agents.len() / AGENT_FEATURES;
        let inputs = ort::inputs![
            "tasks" => TensorRef::from_array_view(([1, nodes, TASK_FEATURES], tasks)).map_err(|e| anyhow!("{e}"))?,
            "agents" => TensorRef::from_array_view(([1, n, AGENT_FEATURES], agents)).map_err(|e| anyhow!("{e}"))?,
            "mask" => TensorRef::from_array_view(([1, nodes], mask)).map_err(|e| anyhow!("{e}"))?,
        ];
        let outputs = self.session.run(inputs).map_err(|e| anyhow!("{e}"))?;
        let (shape, logits) = outputs["logits"].try_extract_tensor::<f32>().map_err(|e| anyhow!("{e}"))?;
        if shape.iter().product::<i64>() as usize != nodes {
            bail!("the model returned logits of shape {shape:?} for {nodes} nodes");
        }
        Ok(logits.to_vec())
    }
}

impl Policy for OnnxPolicy {
    fn decide(&mut self, sim: &Sim<'_>, agent: AgentId) -> Choice {
        let mut obs = std::mem::take(&mut self.obs);
        obs.build(sim, agent);
        let logits = self
            .logits(&obs.tasks, &obs.agents, &obs.mask)
            .expect("a loaded model runs on observations of its own feature layout");
        // The depot is never masked, so there is always a choice; ties go to the lower node.
        let node = (0..logits.len())
            .filter(|&i| obs.mask[i] < 0.5)
            .fold(0, |best, i| if logits[i] > logits[best] { i } else { best });
        self.obs = obs;
        match node {
            0 => Choice::Depot,
            k => Choice::Task(TaskId(k - 1)),
        }
    }
}

/// The process's one `ort` environment (ort allows no second), on the tract backend.
fn environment() -> anyhow::Result<Environment> {
    static ENVIRONMENT: Mutex<Option<Environment>> = Mutex::new(None);
    let mut environment = ENVIRONMENT.lock().expect("ort environment lock");
    if let Some(env) = environment.as_ref() {
        return Ok(env.clone());
    }
    ort::set_api(ort_tract::api());
    let env = ort::init().with_name("swarm-exec").build().map_err(|e| anyhow!("{e}"))?;
    *environment = Some(env.clone());
    Ok(env)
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

/// The process-wide policy for `path`, loaded on first use.
pub fn shared(path: &Path) -> anyhow::Result<Arc<Mutex<OnnxPolicy>>> {
    static MODELS: OnceLock<Mutex<HashMap<PathBuf, Arc<Mutex<OnnxPolicy>>>>> = OnceLock::new();
    let mut models = MODELS.get_or_init(Default::default).lock().expect("model cache lock");
    if let Some(policy) = models.get(path) {
        return Ok(Arc::clone(policy));
    }
    let policy = Arc::new(Mutex::new(OnnxPolicy::load(path)?));
    models.insert(path.to_path_buf(), Arc::clone(&policy));
    Ok(policy)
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
