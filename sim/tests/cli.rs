//! The standalone binary: flags, the per-vehicle port lines, `--duration-s` and `--record`.

mod common;

use std::process::Command;
use swarm_sitl::SitlRecord;

#[test]
fn binary_runs_for_a_duration_and_writes_the_record() {
    let base = common::free_port_block(2);
    let record = std::env::temp_dir().join(format!("swarm-sitl-cli-{base}.json"));
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl"))
        .args([
            "--vehicles",
            "2",
            "--speedup",
            "20",
            "--duration-s",
            "10",
            "--battery-fail",
            "1@5",
        ])
        .args([
            "--listen-base-port",
            &base.to_string(),
            "--remote-base-port",
            &(base + 2).to_string(),
        ])
        .arg("--record")
        .arg(&record)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for i in 0..2u16 {
        let line = format!(
            "vehicle {i} sysid {}: listening 127.0.0.1:{} sending to 127.0.0.1:{}",
            i + 1,
            base + i,
            base + 2 + i
        );
        assert!(stdout.contains(&line), "missing {line:?} in:\n{stdout}");
    }
    assert!(stdout.contains("never two vehicles airborne"), "{stdout}");
    let parsed: SitlRecord =
        serde_json::from_str(&std::fs::read_to_string(&record).unwrap()).unwrap();
    std::fs::remove_file(&record).unwrap();
    assert_eq!(parsed.vehicles, 2);
    assert!(
        (10.0..10.5).contains(&parsed.sim_duration_s),
        "{}",
        parsed.sim_duration_s
    );
    assert!(parsed.final_states[1].battery_failed && !parsed.final_states[0].battery_failed);
}

#[test]
fn binary_rejects_bad_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_swarm-sitl"))
        .args(["--vehicles", "2", "--silent", "7@1"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("vehicle 7"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
