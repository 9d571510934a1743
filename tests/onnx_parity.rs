//! The committed ONNX model on the default backend, tract (pure Rust): parity with PyTorch
//! (`parity/`), the CLI's use of the model, sampling, and refused models.
mod parity;

use parity::models;
use serde_json::Value;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;
use swarm_learned::onnx::{Backend, Runtime, Source};
use swarm_learned::{plan, PlanOptions, Planner};
use swarm_rules::distribution::Generator;
use swarm_rules::{Mode, Problem};

fn tract() -> &'static Runtime {
    parity::runtime(Backend::Tract)
}

#[test]
fn logits_match_pytorch_on_recorded_observations() {
    parity::logits_match_pytorch_on_recorded_observations(tract());
}

#[test]
fn extreme_observations_give_finite_logits() {
    parity::extreme_observations_give_finite_logits(tract());
}

#[test]
fn a_batch_gives_each_observation_its_own_logits() {
    parity::a_batch_gives_each_observation_its_own_logits(tract());
}

#[test]
fn greedy_episodes_reproduce_pytorch_makespans() {
    parity::greedy_episodes_reproduce_pytorch_makespans(tract());
}

#[test]
fn sampling_is_never_worse_than_greedy_decoding_and_is_seeded() {
    let model = Arc::new(parity::committed(tract()));
    let generator = Generator::PAPER;
    let options = |samples| PlanOptions {
        planner: Planner::Onnx(model.clone()),
        mode: Mode::LeaderFollower,
        // Generous: the sample count, not the clock, ends these runs.
        budget: Duration::from_secs(600),
        seed: 3,
        threads: 2,
        samples,
        with_search: false,
    };
    let mut improved = 0;
    for seed in 0..4 {
        let problem = Problem::from_mission(&generator.mission(10, 20, seed));
        let greedy = plan(&problem, &options(0)).unwrap().outcome;
        let sampled = plan(&problem, &options(40)).unwrap().outcome;
        assert!(sampled.success());
        assert!(sampled.makespan <= greedy.cost() + 1e-9, "{} vs greedy {}", sampled.makespan, greedy.cost());
        improved += usize::from(sampled.makespan < greedy.cost() - 1e-9);
        let again = plan(&problem, &options(40)).unwrap().outcome;
        assert_eq!(sampled.makespan, again.makespan, "same seed, same samples");
        assert_eq!(sampled.routes, again.routes);
    }
    assert!(improved > 0, "40 samples never beat greedy decoding on 4 instances");
}

#[test]
fn search_on_top_is_never_worse_than_greedy_decoding_or_the_greedy_heuristic() {
    let model = Planner::Onnx(Arc::new(parity::committed(tract())));
    let generator = Generator::PAPER;
    let options = |planner: &Planner, samples, with_search| PlanOptions {
        planner: planner.clone(),
        mode: Mode::LeaderFollower,
        budget: Duration::from_millis(300),
        seed: 3,
        threads: 2,
        samples,
        with_search,
    };
    for seed in 0..2 {
        let problem = Problem::from_mission(&generator.mission(10, 20, seed));
        let decoded = plan(&problem, &options(&model, 0, false)).unwrap().outcome;
        let heuristic = plan(&problem, &options(&Planner::Greedy, 0, false)).unwrap().outcome;
        let hybrid = plan(&problem, &options(&model, 100_000, true)).unwrap();
        assert!(hybrid.outcome.success());
        assert!(
            hybrid.outcome.makespan <= decoded.cost() + 1e-9,
            "{} vs greedy decoding {}",
            hybrid.outcome.makespan,
            decoded.cost()
        );
        assert!(
            hybrid.outcome.makespan <= heuristic.cost() + 1e-9,
            "{} vs greedy {}",
            hybrid.outcome.makespan,
            heuristic.cost()
        );
        assert!(hybrid.plan_time < Duration::from_secs(2), "the budget bounds it: {:?}", hybrid.plan_time);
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

    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(root)
        .args(["plan", "--mission", "mission/small.json", "--policy", "onnx", "--samples", "8", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let sampled: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(sampled["success"].as_bool().unwrap());
    assert!(sampled["makespan"].as_f64().unwrap() <= report["makespan"].as_f64().unwrap() + 1e-9);

    // The default model is built into the binary: planning works from any directory.
    let elsewhere = std::env::temp_dir();
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(&elsewhere)
        .args(["plan", "--mission", &format!("{}/mission/small.json", root.display()), "--policy", "onnx", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let there: Value = serde_json::from_slice(&out.stdout).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(root)
        .args(["plan", "--mission", "mission/small.json", "--policy", "onnx:models/dcmrta.onnx", "--json"])
        .output()
        .unwrap();
    let file: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(file["policy"], "onnx:models/dcmrta.onnx");
    assert_eq!(there["routes"], file["routes"], "the built-in model is the committed file");

    // Search on top without samples is bad input.
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(root)
        .args(["plan", "--mission", "mission/small.json", "--policy", "onnx", "--with-search"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--samples"), "{}", String::from_utf8_lossy(&out.stderr));

    // A missing ONNX Runtime library is bad input that names the path.
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(root)
        .args([
            "plan",
            "--mission",
            "mission/small.json",
            "--policy",
            "onnx",
            "--onnx-backend",
            "onnxruntime:/nonexistent/libonnxruntime.so",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/libonnxruntime.so"));
}

#[test]
fn models_of_another_feature_layout_or_missing_are_refused() {
    let dir = std::env::temp_dir().join(format!("swarm-exec-onnx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.onnx");
    std::fs::copy(models().join("dcmrta.onnx"), &model).unwrap();
    std::fs::write(dir.join("m.json"), r#"{"features": {"version": 999}}"#).unwrap();
    let err = tract().load(&Source::File(model.clone())).unwrap_err().to_string();
    assert!(err.contains("feature layout 999"), "{err}");
    let err = format!("{:#}", tract().load(&Source::File(dir.join("missing.onnx"))).unwrap_err());
    assert!(err.contains("missing.onnx"), "{err}");
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["plan", "--mission", "mission/small.json", "--policy", &format!("onnx:{}", model.display())])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}
