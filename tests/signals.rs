//! Interrupts, stalls and fatal errors of the executor process, end to end: SIGINT, SIGTERM
//! and SIGHUP mid-flight, a double signal, the executor stopped (SIGSTOP) long enough for every
//! vehicle's offboard-loss failsafe to fire (in the take-off, mid-mission, in the landing), and
//! the stub (a separate `swarm-exec sim` process) killed mid-flight. Each run must end with the
//! report written and, where vehicles remain, everyone landed with separation kept (the stub's
//! own record).
//!
//! Dry runs at 10× wall time take turns (`one_at_a_time`): PX4's 1 s offboard-loss failsafe is
//! then 0.1 s of wall time, which several concurrent 10-vehicle flights on a 2-core machine can
//! starve. The separate stub binds an ephemeral port.
#![cfg(unix)]

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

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

/// Waits until a line of the executor's stderr (in `log`) passes `moment`.
fn wait_for(executor: &mut Child, log: &Path, moment: impl Fn(&str) -> bool) {
    let until = Instant::now() + Duration::from_secs(150);
    loop {
        let text = std::fs::read_to_string(log).unwrap_or_default();
        if text.lines().any(&moment) {
            return;
        }
        assert!(executor.try_wait().unwrap().is_none(), "the executor ended before the moment: {text}");
        assert!(Instant::now() < until, "not there after 150 s: {text}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Site-a against a stub whose vehicles hold on offboard loss (COM_OBL_RC_ACT = 5), the
/// executor stopped (SIGSTOP) for 1.5 s of wall time, 15 mission seconds without a setpoint,
/// at `moment` (a line of its stderr, fleet logs at info). The flight must succeed with every
/// task done, everyone landed, separation kept, the stall in the report, and nobody sent RTL:
/// whoever the stall put in Hold was taken back. Returns the report and the stderr.
fn stopped_at(name: &str, moment: impl Fn(&str) -> bool) -> (serde_json::Value, String) {
    let _turn = one_at_a_time();
    let dir = scratch(name);
    let record = dir.join("stub.json");
    let sim = common::Sim::holding(&record, &[]);
    let (report, log) = (dir.join("report.json"), dir.join("stderr.log"));
    let mut executor = sim
        .flight("site-a.json", &report)
        .env("RUST_LOG", "swarm_fleet=info")
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    wait_for(&mut executor, &log, moment);
    signal(&executor, "STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(&executor, "CONT");
    let exit = common::wait(&mut executor, 300);
    sim.stop();
    let stderr = std::fs::read_to_string(&log).unwrap();
    assert_eq!(exit.code(), Some(0), "{stderr}");
    let r = common::read_json(&report);
    assert_eq!(r["success"], true, "{}", r["failure"]);
    let gap_ms = r["max_setpoint_gap_ms"].as_f64().unwrap();
    assert!(gap_ms >= 10_000.0, "the stall is in the report: {gap_ms} ms");
    assert!(!common::sent_rtl(&stderr), "a held vehicle was sent RTL, uncoordinated: {stderr}");
    assert_eq!(r["lost_vehicles"], serde_json::json!([]));
    assert_eq!(r["vehicles_landed"], 10);
    for t in r["tasks"].as_array().unwrap() {
        assert!(!t["finish"].is_null(), "{t}");
    }
    let closest = common::read_json(&record)["closest_approach"]["distance_m"].as_f64().unwrap();
    assert!(closest >= 2.0, "closest approach {closest} m");
    (r, stderr)
}

#[test]
fn an_executor_stopped_mid_mission_takes_back_the_fleet_its_stall_put_in_hold() {
    // Past the take-off: the progress line shows a task done.
    let a_task_done = |line: &str| {
        let done = line.split("tasks ").nth(1).and_then(|t| t.split('/').next()?.parse::<u32>().ok());
        done.is_some_and(|n| n >= 1)
    };
    let (r, _) = stopped_at("stall-mission", a_task_done);
    let timeline = r["timeline"].as_array().unwrap();
    let events = |v: u64| -> Vec<&str> {
        timeline.iter().filter(|e| e["vehicle"] == v).map(|e| e["event"].as_str().unwrap()).collect()
    };
    let held: Vec<u64> = (0..10)
        .filter(|&v| events(v).iter().any(|e| e.starts_with("lost: held by its offboard-loss failsafe")))
        .collect();
    assert!(!held.is_empty(), "nobody held: {timeline:?}");
    for v in held {
        let after_loss: Vec<&str> = events(v).into_iter().skip_while(|e| !e.starts_with("lost")).collect();
        assert!(after_loss.contains(&"rejoined") && after_loss.contains(&"home"), "vehicle {v}: {after_loss:?}");
    }
}

#[test]
fn an_executor_stopped_in_the_take_off_takes_back_the_vehicles_its_stall_put_in_hold() {
    // The first vehicle climbs: the others climb too or are about to.
    let (_, stderr) = stopped_at("stall-take-off", |line| line.contains("OFFBOARD: climbing to"));
    assert!(stderr.contains("in Hold after its setpoints lapsed: taking it back into OFFBOARD"), "{stderr}");
}

#[test]
fn an_executor_stopped_in_the_landing_takes_back_the_vehicles_its_stall_put_in_hold() {
    // The first vehicle descends: the others fly home or wait for their turn.
    let (_, stderr) = stopped_at("stall-landing", |line| line.contains("-> AUTO.LAND"));
    assert!(stderr.contains("in Hold after its setpoints lapsed: taking it back into OFFBOARD"), "{stderr}");
}
