//! Ports for any fleet size and `--speedup` only against vehicles that are simulated at that
//! speed, end to end with real processes: `swarm-exec sim` in a process of its own on an
//! ephemeral port (it prints the port), the executor connecting with `udpout://`. No test binds
//! a fixed port, so these run beside any other flight on the machine.
mod common;

use common::{mission_path, stderr, swarm, Sim};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A copy of `site-a.json` with another fleet size, in a temp file.
fn site_a_with(size: usize) -> String {
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(mission_path("site-a.json")).unwrap()).unwrap();
    m["fleet"]["size"] = size.into();
    let path = std::env::temp_dir().join(format!("swarm-exec-ports-{size}-{}.json", std::process::id()));
    std::fs::write(&path, m.to_string()).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn more_than_40_vehicles_on_px4_ports_is_exit_2_pointing_to_a_shared_port() {
    let out = swarm().args(["--mission", &site_a_with(41)]).output().unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(err.contains("fleet.size 41") && err.contains("--connect 0.0.0.0:14550"), "{err}");
}

#[test]
fn no_level_under_the_ceiling_or_slots_inside_the_separation_are_exit_2_before_anything_flies() {
    let started = Instant::now();
    let out = swarm().args(["--mission", &site_a_with(44), "--dry-run", "--ceiling-m", "10"]).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("fleet.altitude_m 15") && err.contains("--ceiling-m 10"), "{err}");
    let out = swarm().args(["--mission", &site_a_with(44), "--dry-run", "--slot-spacing-m", "2"]).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--slot-spacing-m must be at least 2.8 m"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(5));
}

#[test]
fn sim_flag_errors_are_exit_2_naming_the_flag() {
    for (args, flag) in
        [(&["--vehicles=0"][..], "--vehicles"), (&["--speedup=-1"][..], "--speedup"), (&["--loss", "2"][..], "--loss")]
    {
        let out = swarm().arg("sim").args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(flag), "{args:?}: {}", stderr(&out));
    }
}

#[test]
fn speedup_20_against_a_sim_at_10_is_exit_2_before_arming() {
    let sim = Sim::start(&["--vehicles", "3", "--speedup", "10"]);
    let started = Instant::now();
    let out = swarm()
        .args(["--mission", &mission_path("small.json"), "--speedup", "20", "--connect", &sim.connect()])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--speedup 20"), "{err}");
    for sysid in 1..=3 {
        assert!(err.contains(&format!("sysid {sysid} reports SIM_SPEEDUP = 10")), "{err}");
    }
    assert!(started.elapsed() < Duration::from_secs(60));
}

#[test]
fn a_sim_at_10x_in_its_own_process_is_flown_at_10x() {
    let sim = Sim::start(&["--vehicles", "3", "--speedup", "10"]);
    let report = std::env::temp_dir().join(format!("swarm-exec-ports-10x-{}.json", std::process::id()));
    let out = sim.flight("small.json", &report).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}\n{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    std::fs::remove_file(&report).unwrap();
    assert_eq!(r["success"], true, "{r}");
    assert_eq!(r["vehicles_landed"], 3);
    assert!(r["tasks"].as_array().unwrap().iter().all(|t| !t["finish"].is_null()), "{r}");
}

#[test]
fn two_dry_runs_fly_side_by_side() {
    let dry_run = || {
        swarm()
            .args(["--mission", &mission_path("small.json"), "--dry-run", "--speedup", "10", "--policy", "greedy"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (dry_run(), dry_run());
    for child in [a, b] {
        let out = child.wait_with_output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{}\n{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    }
}
