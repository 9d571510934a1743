//! The standalone binary: flags, the per-vehicle port lines, `--duration-s` and `--record`.

use std::process::Command;
use swarm_sitl::SitlRecord;

/// The bound address of each `vehicle I network N sysid S: listening ADDR sending to …` line.
fn listening(stdout: &str) -> Vec<std::net::SocketAddr> {
    stdout.lines().filter_map(|l| l.split("listening ").nth(1)?.split(' ').next()?.parse().ok()).collect()
}

#[test]
fn binary_runs_for_a_duration_and_writes_the_record() {
    let record = std::env::temp_dir().join(format!("swarm-sitl-cli-{}.json", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl"))
        .args(["--vehicles", "2", "--speedup", "20", "--duration-s", "10", "--battery-fail", "1@5"])
        .arg("--record")
        .arg(&record)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    // By default one shared ephemeral port, silent until a client speaks.
    let ports = listening(&stdout);
    assert_eq!(ports.len(), 2, "{stdout}");
    assert!(ports[0].port() != 0 && ports[0] == ports[1], "{stdout}");
    for i in 0..2 {
        let line =
            format!("vehicle {i} network 0 sysid {}: listening {} sending to the first client heard", i + 1, ports[0]);
        assert!(stdout.contains(&line), "missing {line:?} in:\n{stdout}");
    }
    assert!(stdout.contains("never two vehicles airborne"), "{stdout}");
    let parsed: SitlRecord = serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    std::fs::remove_file(&record).unwrap();
    assert_eq!(parsed.vehicles, 2);
    assert!((10.0..10.5).contains(&parsed.sim_duration_s), "{}", parsed.sim_duration_s);
    assert!(parsed.final_states[1].battery_failed && !parsed.final_states[0].battery_failed);
}

#[test]
fn per_vehicle_ephemeral_ports_are_printed() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl"))
        .args(["--vehicles", "3", "--speedup", "20", "--duration-s", "1"])
        .args(["--listen-base-port", "0"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let mut ports: Vec<u16> = listening(&stdout).iter().map(|a| a.port()).collect();
    ports.sort();
    ports.dedup();
    assert_eq!(ports.len(), 3, "three distinct ports: {stdout}");
    assert!(!ports.contains(&0));
}

#[test]
fn each_network_prints_its_own_port_and_counts_its_system_ids_from_1() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl"))
        .args(["--vehicles", "300", "--vehicles-per-network", "150", "--speedup", "20", "--duration-s", "1"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}");
    let ports = listening(&stdout);
    assert_eq!(ports.len(), 300, "{stdout}");
    assert!(ports[0] == ports[149] && ports[150] == ports[299] && ports[0] != ports[150], "{stdout}");
    for (i, network, sysid, port) in
        [(0, 0, 1, ports[0]), (149, 0, 150, ports[0]), (150, 1, 1, ports[150]), (299, 1, 150, ports[150])]
    {
        let line = format!("vehicle {i} network {network} sysid {sysid}: listening {port} ");
        assert!(stdout.contains(&line), "missing {line:?} in:\n{stdout}");
    }
}

#[test]
fn binary_rejects_bad_flags_with_exit_2_naming_the_flag() {
    for (args, flag) in [
        (&["--vehicles", "2", "--silent", "7@1"][..], "--silent"),
        (&["--vehicles", "0"][..], "--vehicles"),
        (&["--speedup=-1"][..], "--speedup"),
        (&["--loss", "2"][..], "--loss"),
        (&["--vehicles", "300"][..], "--vehicles"),
        (&["--vehicles", "300", "--vehicles-per-network", "255"][..], "--vehicles-per-network"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl")).args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(flag), "{args:?}: {stderr}");
    }
}
