//! Vehicles on several MAVLink networks, end to end with real processes: `swarm-exec sim
//! --vehicles-per-network` in a process of its own (each network on an ephemeral port it
//! prints), the executor connecting to each network with `--connect NET=udpout://…`; the same
//! split in a dry run; and the layouts refused with exit 2 before anything connects. No test
//! binds a fixed port.
mod common;

use common::{mission_path, read_json, scratch, stderr, swarm, Sim};
use std::time::{Duration, Instant};

/// A copy of `mission` with another fleet size, in `dir`.
fn with_fleet(mission: &str, size: usize, dir: &std::path::Path) -> String {
    let mut m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(mission_path(mission)).unwrap()).unwrap();
    m["fleet"]["size"] = size.into();
    let path = dir.join(format!("{mission}-{size}.json"));
    std::fs::write(&path, m.to_string()).unwrap();
    path.to_string_lossy().into_owned()
}

/// Every task done, every vehicle down.
fn assert_complete(report: &serde_json::Value, vehicles: usize) {
    assert_eq!(report["success"], true, "{report}");
    assert_eq!(report["vehicles_landed"], vehicles, "{report}");
    assert!(report["tasks"].as_array().unwrap().iter().all(|t| !t["finish"].is_null()), "{report}");
}

/// Flies small.json with 4 vehicles, 2 a network, at 10× with `extra` (where the vehicles
/// are); asserts exit 0 and every task done and vehicle down; returns the executor's log.
fn fly_four_on_two_networks<S: AsRef<std::ffi::OsStr>>(
    dir: &std::path::Path,
    extra: impl IntoIterator<Item = S>,
) -> String {
    let report = dir.join("report.json");
    let out = swarm()
        .args(["--mission", &with_fleet("small.json", 4, dir), "--speedup", "10", "--policy", "greedy"])
        .args(extra)
        .args(["--vehicles-per-network", "2", "--report"])
        .arg(&report)
        .env("RUST_LOG", "swarm_exec=info,swarm_fleet=info")
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{}\n{err}", String::from_utf8_lossy(&out.stdout));
    assert_complete(&read_json(&report), 4);
    err
}

#[test]
fn a_mission_flies_over_two_networks_each_with_system_ids_from_1() {
    let dir = scratch("networks-two");
    let record = dir.join("record.json");
    let sim = Sim::start(
        &["--vehicles", "4", "--vehicles-per-network", "2", "--speedup", "10", "--record"]
            .into_iter()
            .chain([record.to_str().unwrap()])
            .collect::<Vec<_>>(),
    );
    assert_eq!(sim.networks.len(), 2, "one port line per network's sysid 1");
    assert_ne!(sim.networks[0], sim.networks[1], "each network on its own socket");
    let err = fly_four_on_two_networks(&dir, sim.connect_networks());
    // The executor found vehicles 2 and 3 as sysids 1 and 2 of network 1.
    for (vehicle, addr) in
        [(0, "network 0 sysid 1"), (1, "network 0 sysid 2"), (2, "network 1 sysid 1"), (3, "network 1 sysid 2")]
    {
        let line = format!("vehicle={vehicle} addr={addr}");
        assert!(err.lines().any(|l| l.contains("connected") && l.contains(&line)), "no {line:?} in:\n{err}");
    }
    sim.stop();
    let record = read_json(&record);
    let states = record["final_states"].as_array().unwrap();
    let ids: Vec<(u64, u64)> =
        states.iter().map(|s| (s["network"].as_u64().unwrap(), s["system_id"].as_u64().unwrap())).collect();
    assert_eq!(ids, [(0, 1), (0, 2), (1, 1), (1, 2)]);
    assert!(states.iter().all(|s| s["armed"] == false && s["landed_state"] == "OnGround"), "{states:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_signed_dry_run_splits_its_fleet_over_networks() {
    let dir = scratch("networks-dry");
    let key = dir.join("key");
    assert!(swarm().arg("keygen").arg(&key).status().unwrap().success());
    let err =
        fly_four_on_two_networks(&dir, [std::ffi::OsStr::new("--dry-run"), "--signing-key".as_ref(), key.as_os_str()]);
    assert!(err.lines().any(|l| l.contains("connected") && l.contains("vehicle=3 addr=network 1 sysid 2")), "{err}");
    assert!(!err.contains("not authenticated"), "signed on every network: {err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_layouts_are_exit_2_naming_the_flag_before_anything_connects() {
    let dir = scratch("networks-bad");
    let (four, three_hundred) = (with_fleet("small.json", 4, &dir), with_fleet("site-a.json", 300, &dir));
    for (mission, args, expected) in [
        (
            &four,
            &["--connect", "0=udpout://127.0.0.1:9", "--connect", "1=udpout://127.0.0.1:9"][..],
            "--connect: udpout://127.0.0.1:9 is given twice",
        ),
        (&three_hundred, &["--connect", "udpout://127.0.0.1:9"], "--vehicles-per-network"),
        (
            &three_hundred,
            &[
                "--connect",
                "0=udpout://127.0.0.1:9",
                "--connect",
                "1=udpout://127.0.0.1:10",
                "--vehicles-per-network",
                "255",
            ],
            "--vehicles-per-network 255: 255 vehicles on one network",
        ),
        (
            &four,
            &[
                "--connect",
                "0=udpout://127.0.0.1:9",
                "--connect",
                "1=udpout://127.0.0.1:10",
                "--vehicles-per-network",
                "1",
            ],
            "--connect: 2 network(s) given, but 4 vehicles at 1 per network are 4",
        ),
        (&four, &["--connect", "1=udpout://127.0.0.1:9"], "--connect: network 0 has no endpoint"),
        (&four, &["--vehicles-per-network", "2"], "--vehicles-per-network 2 splits fleet.size 4 over 2 networks"),
        (
            &four,
            &["--connect", "udpout://127.0.0.1:9", "--vehicle-address", "1:1=127.0.0.1:5"],
            "--vehicle-address \"1:1=127.0.0.1:5\"",
        ),
        (
            &three_hundred,
            &["--dry-run", "--vehicles-per-network", "255"],
            "--vehicles-per-network: 255 vehicles on one network",
        ),
    ] {
        let started = Instant::now();
        let out = swarm().args(["--mission", mission]).args(args).output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: no {expected:?} in {err}");
        // Connecting would wait up to the 30 s connect time-out.
        assert!(started.elapsed() < Duration::from_secs(15), "{args:?}: refused before connecting");
    }
    for (args, flag) in [
        (&["--vehicles", "300"][..], "--vehicles"),
        (&["--vehicles", "300", "--vehicles-per-network", "255"], "--vehicles-per-network"),
    ] {
        let out = swarm().arg("sim").args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(flag), "{args:?}: {}", stderr(&out));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
