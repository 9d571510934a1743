//! Interrupts and fatal errors of the executor process, end to end: SIGINT, SIGTERM and SIGHUP
//! mid-flight,
//! a double signal, and the stub (a separate `swarm-exec sim` process) killed mid-flight. Each
//! run must end with the report written and, where vehicles remain, everyone landed with
//! separation kept (the stub's own record in a dry run).
//!
//! Dry runs at 10× wall time take turns (`one_at_a_time`): PX4's 1 s offboard-loss failsafe is
//! then 0.1 s of wall time, which several concurrent 10-vehicle flights on a 2-core machine can
//! starve. The separate stub binds an ephemeral port.
#![cfg(unix)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static FLIGHTS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    FLIGHTS.lock().unwrap_or_else(|e| e.into_inner())
}

fn site_a() -> String {
    common::mission_path("site-a.json")
}

fn scratch(name: &str) -> PathBuf {
    common::scratch(&format!("signals-{name}"))
}

fn signal(child: &Child, name: &str) {
    let status = Command::new("kill").args([&format!("-{name}"), &child.id().to_string()]).status().unwrap();
    assert!(status.success(), "kill -{name}");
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
fn sigint_sigterm_and_sighup_mid_flight_bring_everyone_home() {
    let _turn = one_at_a_time();
    for name in ["INT", "TERM", "HUP"] {
        let path = scratch(name).join("report.json");
        let mut child = dry_run(&path);
        std::thread::sleep(Duration::from_secs(8));
        signal(&child, name);
        let exit = common::wait(&mut child, 240);
        assert_eq!(exit.code(), Some(1), "SIG{name}: an interrupted mission is not a success");
        assert_aborted_safely(&common::read_json(&path));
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
    let exit = common::wait(&mut child, 240);
    assert_eq!(exit.code(), Some(1));
    assert_aborted_safely(&common::read_json(&path));
}

#[test]
fn the_stub_killed_mid_flight_still_writes_the_report() {
    let mut sim = common::Sim::start(&["--vehicles", "10", "--speedup", "10"]);
    let path = scratch("stub-killed").join("report.json");
    let mut executor = sim.flight("site-a.json", &path).spawn().unwrap();
    std::thread::sleep(Duration::from_secs(10));
    assert!(executor.try_wait().unwrap().is_none(), "the executor is flying");
    sim.child.kill().unwrap();
    let _ = sim.child.wait();
    let exit = common::wait(&mut executor, 120);
    assert_eq!(exit.code(), Some(1));
    let r = common::read_json(&path);
    assert_eq!(r["success"], false);
    assert_eq!(r["interrupted"], false);
    let failure = r["failure"].as_str().expect("the failure is named");
    assert!(failure.contains("lost vehicles"), "{failure}");
    assert_eq!(r["lost_vehicles"].as_array().unwrap().len(), 10);
    assert!(r["all_landed_s"].is_null(), "nobody was seen landing");
}
