//! The committed ONNX model on ONNX Runtime (`--onnx-backend onnxruntime`): the same parity checks
//! as on tract (`parity/`). Needs ONNX Runtime's library in `ORT_DYLIB_PATH`, so it is ignored by
//! a plain `cargo test`; `tests/onnxruntime.sh` installs PyPI's `onnxruntime` wheel and runs it.
//! One backend per process: this file is its own test binary.
mod parity;

use std::process::Command;
use swarm_learned::onnx::{Backend, Runtime};

fn onnxruntime() -> &'static Runtime {
    let path = std::env::var_os("ORT_DYLIB_PATH")
        .expect("ORT_DYLIB_PATH: the libonnxruntime.so to test (tests/onnxruntime.sh sets it)");
    parity::runtime(Backend::OnnxRuntime(path.into()))
}

#[test]
#[ignore = "needs ONNX Runtime in ORT_DYLIB_PATH: run tests/onnxruntime.sh"]
fn logits_match_pytorch_on_recorded_observations() {
    parity::logits_match_pytorch_on_recorded_observations(onnxruntime());
}

#[test]
#[ignore = "needs ONNX Runtime in ORT_DYLIB_PATH: run tests/onnxruntime.sh"]
fn extreme_observations_give_finite_logits() {
    parity::extreme_observations_give_finite_logits(onnxruntime());
}

#[test]
#[ignore = "needs ONNX Runtime in ORT_DYLIB_PATH: run tests/onnxruntime.sh"]
fn a_batch_gives_each_observation_its_own_logits() {
    parity::a_batch_gives_each_observation_its_own_logits(onnxruntime());
}

#[test]
#[ignore = "needs ONNX Runtime in ORT_DYLIB_PATH: run tests/onnxruntime.sh"]
fn greedy_episodes_reproduce_pytorch_makespans() {
    parity::greedy_episodes_reproduce_pytorch_makespans(onnxruntime());
}

#[test]
#[ignore = "needs ONNX Runtime in ORT_DYLIB_PATH: run tests/onnxruntime.sh"]
fn the_cli_runs_on_onnxruntime_and_names_a_bad_library() {
    let run = |backend: &str| {
        Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["plan", "--mission", "mission/small.json", "--policy", "onnx", "--onnx-backend", backend, "--json"])
            .output()
            .unwrap()
    };
    let out = run("onnxruntime");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["decisions"].as_u64().unwrap() > 0);
    let out = run("onnxruntime:/nonexistent/libonnxruntime.so");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("/nonexistent/libonnxruntime.so"), "{stderr}");
}
