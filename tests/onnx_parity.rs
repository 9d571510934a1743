//! The committed ONNX model, run from Rust through `ort` (tract backend), against what PyTorch
//! recorded at export (`models/dcmrta.fixture.json`, written by `models/train/export.py`):
//! - logits on recorded observations agree within the fixture's tolerance, masked entries are
//!   masked, and the greedy choice is the same;
//! - whole greedy-decoded episodes give PyTorch's makespan exactly (same decisions all the way);
//! - `swarm-exec plan --policy onnx` uses the model, and a model whose card names another
//!   feature layout is refused.
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;
use swarm_exec::alloc::{Mode, Problem, Sim};
use swarm_exec::bench::paper_table;
use swarm_exec::policy::onnx::OnnxPolicy;

fn models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("models")
}

fn fixture() -> Value {
    let text = std::fs::read_to_string(models().join("dcmrta.fixture.json")).expect("models/dcmrta.fixture.json");
    serde_json::from_str(&text).expect("fixture is JSON")
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number") as f32).collect()
}

#[test]
fn logits_match_pytorch_on_recorded_observations() {
    let fixture = fixture();
    let tolerance = fixture["tolerance"].as_f64().unwrap() as f32;
    let mut policy = OnnxPolicy::load(&models().join("dcmrta.onnx")).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert!(!cases.is_empty());
    for (c, case) in cases.iter().enumerate() {
        let mask = floats(&case["mask"]);
        let logits = policy.logits(&floats(&case["tasks"]), &floats(&case["agents"]), &mask).unwrap();
        let expected = case["logits"].as_array().unwrap();
        assert_eq!(logits.len(), expected.len(), "case {c}");
        for (i, (got, want)) in logits.iter().zip(expected).enumerate() {
            match want.as_f64() {
                None => assert!(mask[i] > 0.5 && *got <= -1e8, "case {c} node {i}: masked entry gave {got}"),
                Some(w) => assert!((got - w as f32).abs() <= tolerance, "case {c} node {i}: {got} vs PyTorch {w}"),
            }
        }
        let argmax = (0..logits.len()).fold(0, |b, i| if logits[i] > logits[b] { i } else { b });
        assert_eq!(argmax as u64, case["argmax"].as_u64().unwrap(), "case {c}");
    }
}

#[test]
fn greedy_episodes_reproduce_pytorch_makespans() {
    let fixture = fixture();
    let generator = paper_table().generator;
    let mut policy = OnnxPolicy::load(&models().join("dcmrta.onnx")).unwrap();
    let episodes = fixture["episodes"].as_array().unwrap();
    assert!(!episodes.is_empty());
    for episode in episodes {
        let n = episode["agents_n"].as_u64().unwrap() as usize;
        let m = episode["tasks_m"].as_u64().unwrap() as usize;
        let mission = generator.mission(n, m, episode["seed"].as_u64().unwrap());
        let problem = Problem::from_mission(&mission);
        let mode = if episode["mode"] == "lf" { Mode::LeaderFollower } else { Mode::Independent };
        let out = Sim::new(&problem, mode).run(&mut policy).unwrap();
        assert_eq!(out.success(), episode["success"].as_bool().unwrap(), "{episode}");
        assert_eq!(out.decisions as u64, episode["decisions"].as_u64().unwrap(), "{episode}");
        let want = episode["makespan"].as_f64().unwrap();
        assert!((out.makespan - want).abs() < 1e-9, "makespan {} vs PyTorch {want} ({episode})", out.makespan);
    }
}

#[test]
fn plan_command_uses_the_model() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(root)
        .args(["plan", "--mission", "mission/small.json", "--policy", "onnx", "--json"])
        .output()
        .unwrap();
    let report: Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
    });
    assert_eq!(report["policy"], "onnx");
    assert!(report["decisions"].as_u64().unwrap() > 0);
    assert!(report["plan_time_ms"].as_f64().unwrap() >= 0.0);
}

#[test]
fn models_of_another_feature_layout_or_missing_are_refused() {
    let dir = std::env::temp_dir().join(format!("swarm-exec-onnx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.onnx");
    std::fs::copy(models().join("dcmrta.onnx"), &model).unwrap();
    std::fs::write(dir.join("m.json"), r#"{"features": {"version": 999}}"#).unwrap();
    let err = OnnxPolicy::load(&model).unwrap_err().to_string();
    assert!(err.contains("feature layout 999"), "{err}");
    assert!(OnnxPolicy::load(&dir.join("missing.onnx")).is_err());
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["plan", "--mission", "mission/small.json", "--policy", &format!("onnx:{}", model.display())])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}
