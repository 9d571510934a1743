//! Parity of the committed ONNX model, run from Rust through `ort`, with what PyTorch recorded at
//! export (`models/dcmrta.fixture.json`, written by `models/train/export.py`); shared by the
//! backends' test files (`onnx_parity.rs`: tract, `onnx_parity_onnxruntime.rs`: ONNX Runtime):
//! - logits on recorded observations agree within the fixture's tolerance, masked entries are
//!   masked, and the greedy choice is the same, in sessions of both [`Shapes`];
//! - a batch of observations gives each one's own logits;
//! - whole greedy-decoded episodes give PyTorch's makespan exactly (same decisions all the way);
//! - wild observations (features of ±10⁴) still give finite, clipped logits.
#![allow(dead_code)] // each test binary uses its own subset
use serde_json::Value;
use std::path::{Path, PathBuf};
use swarm_learned::onnx::{Backend, Model, Runtime, Shapes, Source};
use swarm_rules::distribution::Generator;
use swarm_rules::observe::Observation;
use swarm_rules::{Mode, Problem, Sim};

pub fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// The test binary's one ort runtime (ort allows one per process), on `backend`; each test
/// binary uses one backend.
pub fn runtime(backend: Backend) -> &'static Runtime {
    static RUNTIME: std::sync::OnceLock<Runtime> = std::sync::OnceLock::new();
    let runtime = RUNTIME.get_or_init(|| Runtime::new(&backend).unwrap());
    assert_eq!(runtime.backend(), &backend, "one backend per test binary");
    runtime
}

/// The committed model (`models/dcmrta.onnx`) loaded from its file.
pub fn committed(runtime: &Runtime) -> Model {
    runtime.load(&Source::File(models().join("dcmrta.onnx"))).unwrap()
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(models().join("dcmrta.fixture.json")).expect("models/dcmrta.fixture.json");
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number") as f32).collect()
}

pub fn logits_match_pytorch_on_recorded_observations(runtime: &Runtime) {
    let fixture = fixture();
    let tolerance = fixture["tolerance"].as_f64().unwrap() as f32;
    // The model built into the binary is the committed file as it was at build time.
    let model = runtime.load(&Source::BuiltIn).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert!(!cases.is_empty());
    for ((c, case), shapes) in cases.iter().enumerate().flat_map(|c| [(c, Shapes::Varying), (c, Shapes::Fixed)]) {
        let mut sessions = model.sessions(1, shapes).unwrap();
        let policy = &mut sessions[0];
        let mask = floats(&case["mask"]);
        let logits = policy.logits(&floats(&case["tasks"]), &floats(&case["agents"]), &mask).unwrap();
        let expected = case["logits"].as_array().unwrap();
        assert_eq!(logits.len(), expected.len(), "case {c} ({shapes:?})");
        for (i, (got, want)) in logits.iter().zip(expected).enumerate() {
            match want.as_f64() {
                None => {
                    assert!(mask[i] > 0.5 && *got <= -1e8, "case {c} ({shapes:?}) node {i}: masked entry gave {got}")
                }
                Some(w) => {
                    assert!((got - w as f32).abs() <= tolerance, "case {c} ({shapes:?}) node {i}: {got} vs PyTorch {w}")
                }
            }
        }
        let argmax = (0..logits.len()).fold(0, |b, i| if logits[i] > logits[b] { i } else { b });
        assert_eq!(argmax as u64, case["argmax"].as_u64().unwrap(), "case {c} ({shapes:?})");
    }
}

pub fn greedy_episodes_reproduce_pytorch_makespans(runtime: &Runtime) {
    let fixture = fixture();
    let generator = Generator::PAPER;
    let model = committed(runtime);
    // Greedy decoding as `plan` runs it: one observation at a time, a plan per mission size.
    let mut sessions = model.sessions(1, Shapes::Fixed).unwrap();
    let episodes = fixture["episodes"].as_array().unwrap();
    assert!(!episodes.is_empty());
    for episode in episodes {
        let n = episode["agents_n"].as_u64().unwrap() as usize;
        let m = episode["tasks_m"].as_u64().unwrap() as usize;
        let mission = generator.mission(n, m, episode["seed"].as_u64().unwrap());
        let problem = Problem::from_mission(&mission);
        let mode = if episode["mode"] == "lf" { Mode::LeaderFollower } else { Mode::Independent };
        let out = sessions[0].decode(&Sim::new(&problem, mode)).unwrap();
        assert_eq!(out.success(), episode["success"].as_bool().unwrap(), "{episode}");
        assert_eq!(out.decisions as u64, episode["decisions"].as_u64().unwrap(), "{episode}");
        let want = episode["makespan"].as_f64().unwrap();
        assert!((out.makespan - want).abs() < 1e-9, "makespan {} vs PyTorch {want} ({episode})", out.makespan);
    }
}

pub fn a_batch_gives_each_observation_its_own_logits(runtime: &Runtime) {
    let generator = Generator::PAPER;
    let problem = Problem::from_mission(&generator.mission(6, 12, 5));
    let model = committed(runtime);
    let mut sessions = model.sessions(1, Shapes::Varying).unwrap();
    let policy = &mut sessions[0];
    // Observations of successive decisions of one run: same shapes, different states.
    let mut sim = Sim::new(&problem, Mode::Independent);
    let (mut tasks, mut agents, mut mask, mut singles) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut obs = Observation::default();
    for _ in 0..5 {
        let agent = sim.next_decision().expect("a 12-task run has 5 decisions");
        obs.build(&sim, agent);
        singles.push(policy.logits(&obs.tasks, &obs.agents, &obs.mask).unwrap());
        tasks.extend_from_slice(&obs.tasks);
        agents.extend_from_slice(&obs.agents);
        mask.extend_from_slice(&obs.mask);
        let node = swarm_learned::onnx::best_node(singles.last().unwrap(), &obs.mask);
        sim.apply(agent, swarm_learned::onnx::node_choice(node)).unwrap();
    }
    let batched = policy.logits_batch(singles.len(), &tasks, &agents, &mask).unwrap();
    assert_ne!(singles[0], singles[4], "the states differ");
    for (b, single) in singles.iter().enumerate() {
        let row = &batched[b * single.len()..(b + 1) * single.len()];
        for (got, want) in row.iter().zip(single) {
            assert!((got - want).abs() <= 1e-5, "row {b}: {got} vs {want} alone");
        }
    }
    assert!(policy.logits_batch(2, &tasks[..tasks.len() - 1], &agents, &mask).is_err());
}

/// Observations far outside anything the simulator makes (features of ±10⁴): the exported
/// attention is exp of clamped scores instead of a softmax (models/README.md, "Network"), and
/// without the clamp these overflow to NaN on ONNX Runtime (checked with an unclamped export;
/// tract's exp saturates instead). The logits must stay finite and inside the 10·tanh clip,
/// so greedy decoding still picks a real node.
pub fn extreme_observations_give_finite_logits(runtime: &Runtime) {
    use swarm_rules::observe::{AGENT_FEATURES, TASK_FEATURES};
    let model = committed(runtime);
    let mut sessions = model.sessions(1, Shapes::Varying).unwrap();
    let policy = &mut sessions[0];
    let (nodes, n) = (21, 10);
    // Deterministic values of both signs up to 10⁴.
    let wild = |len: usize, salt: usize| (0..len).map(|i| 1e4 * ((i * 7919 + salt) as f32).sin()).collect::<Vec<f32>>();
    let mask: Vec<f32> = (0..nodes).map(|i| if i % 3 == 2 { 1.0 } else { 0.0 }).collect();
    let logits = policy.logits(&wild(nodes * TASK_FEATURES, 1), &wild(n * AGENT_FEATURES, 2), &mask).unwrap();
    let clipped = |l: f32| l.is_finite() && l.abs() <= 10.0 + 1e-4;
    // The network masks the depot itself while a task is open: that entry is exactly -1e9.
    for (i, &l) in logits.iter().enumerate() {
        assert!(l == -1e9 || clipped(l), "node {i}: logit {l}");
    }
    let node = swarm_learned::onnx::best_node(&logits, &mask);
    assert!(mask[node] < 0.5 && clipped(logits[node]), "greedy picks node {node}, logit {}", logits[node]);
}
