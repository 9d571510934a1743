//! Interrupts and fatal errors of the executor process, end to end: SIGTERM and SIGHUP mid-flight,
//! a double signal, and the stub (a separate `swarm-exec sim` process) killed mid-flight. Each
//! run must end with the report written and, where vehicles remain, everyone landed with
//! separation kept (the stub's own record in a dry run).
//!
//! Dry runs take turns (`one_at_a_time`, as in tests/fly.rs); the separate stub uses free ports.
#![cfg(unix)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static FLIGHTS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    FLIGHTS.lock().unwrap_or_else(|e| e.into_inner())
}

fn site_a() -> String {
    format!("{}/mission/site-a.json", env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-exec-signals-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn signal(child: &Child, name: &str) {
    let status = Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status().unwrap();
    assert!(status.success(), "kill -{name}");
}

/// Waits for `child` to exit, at most `wall_s` (then kills it and fails).
fn wait(child: &mut Child, wall_s: u64) -> ExitStatus {
    let until = Instant::now() + Duration::from_secs(wall_s);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("still running after {wall_s} s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn report(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("no report at {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A `--dry-run --speedup 10` flight of site-a writing its report to `report`.
fn dry_run(report: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .args(["--mission", &site_a(), "--dry-run", "--speedup", "10", "--policy", "greedy", "--report"])
        .arg(report)
        .spawn()
        .unwrap()
}

/// Interrupted, everyone down at home, separation kept, the landing time from telemetry.
fn assert_aborted_safely(r: &serde_json::Value) {
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["success"], false);
    assert_eq!(r["vehicles_landed"], 10, "{}", r["timeline"]);
    let separation = r["min_separation_m"].as_f64().unwrap();
    assert!(separation >= 2.0, "min separation {separation} m");
    let landed = r["all_landed_s"].as_f64().expect("every vehicle came down");
    let last_event = r["timeline"].as_array().unwrap().iter().filter_map(|e| e["t"].as_f64()).fold(0.0, f64::max);
    assert!(landed > last_event, "landed at {landed} s, before the last event at {last_event} s");
}

#[test]
fn sigterm_and_sighup_mid_flight_bring_everyone_home() {
    let _turn = one_at_a_time();
    for name in ["TERM", "HUP"] {
        let path = scratch(name).join("report.json");
        let mut child = dry_run(&path);
        std::thread::sleep(Duration::from_secs(8));
        signal(&child, name);
        let exit = wait(&mut child, 240);
        assert_eq!(exit.code(), Some(1), "SIG{name}: an interrupted mission is not a success");
        assert_aborted_safely(&report(&path));
    }
}

#[test]
fn a_second_signal_hurries_the_landing_and_everyone_still_lands() {
    let _turn = one_at_a_time();
    let path = scratch("double").join("report.json");
    let mut child = dry_run(&path);
    std::thread::sleep(Duration::from_secs(8));
    signal(&child, "TERM");
    std::thread::sleep(Duration::from_millis(500));
    signal(&child, "INT");
    let exit = wait(&mut child, 240);
    assert_eq!(exit.code(), Some(1));
    assert_aborted_safely(&report(&path));
}

/// `n` consecutive UDP ports free on loopback right now.
fn free_port_block(n: u16) -> u16 {
    let mut base = 20_000 + (std::process::id() % 2_000) as u16 * 16;
    loop {
        if (base..base + n).all(|p| std::net::UdpSocket::bind(("127.0.0.1", p)).is_ok()) {
            return base;
        }
        base = base.wrapping_add(n).max(20_000);
    }
}

#[test]
fn the_stub_killed_mid_flight_still_writes_the_report() {
    let base = free_port_block(20);
    let mut stub = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .args(["sim", "--vehicles", "10", "--speedup", "10"])
        .args(["--listen-base-port", &base.to_string(), "--remote-base-port", &(base + 10).to_string()])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let path = scratch("stub-killed").join("report.json");
    let mut executor = Command::new(env!("CARGO_BIN_EXE_swarm-exec"));
    executor.args(["--mission", &site_a(), "--speedup", "10", "--policy", "greedy", "--report"]).arg(&path);
    for i in 0..10 {
        executor.args(["--connect", &format!("127.0.0.1:{}", base + 10 + i)]);
    }
    let mut executor = executor.spawn().unwrap();
    std::thread::sleep(Duration::from_secs(10));
    assert!(executor.try_wait().unwrap().is_none(), "the executor is flying");
    stub.kill().unwrap();
    let _ = stub.wait();
    let exit = wait(&mut executor, 120);
    assert_eq!(exit.code(), Some(1));
    let r = report(&path);
    assert_eq!(r["success"], false);
    assert_eq!(r["interrupted"], false);
    let failure = r["failure"].as_str().expect("the failure is named");
    assert!(failure.contains("lost vehicles"), "{failure}");
    assert_eq!(r["lost_vehicles"].as_array().unwrap().len(), 10);
    assert!(r["all_landed_s"].is_null(), "nobody was seen landing");
}
