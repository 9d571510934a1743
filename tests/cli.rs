//! The command line, end to end: exit codes, reports, and error messages.
mod common;

use std::path::PathBuf;
use std::process::{Command, Output};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm-exec")).args(args).output().expect("runs")
}

fn example(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("mission").join(name).display().to_string()
}

fn temp(name: &str, text: &str) -> String {
    let path = std::env::temp_dir().join(format!("swarm-exec-cli-{}-{name}", std::process::id()));
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

fn json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

#[test]
fn plan_reports_every_field() {
    for policy in ["greedy", "search"] {
        let out =
            swarm(&["plan", "--mission", &example("site-a.json"), "--policy", policy, "--budget-ms", "200", "--json"]);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let r = json(&out);
        assert_eq!(r["success"], true);
        assert!(r["makespan"].as_f64().unwrap() > 0.0);
        assert_eq!(r["routes"].as_array().unwrap().len(), 10);
        assert_eq!(r["tasks"].as_array().unwrap().len(), 20);
        for key in ["average_waiting_time", "total_travel_distance", "plan_time_ms"] {
            assert!(r[key].as_f64().is_some(), "{key}");
        }
        assert_eq!(r["policy"], policy);
    }
}

#[test]
fn evaluate_reproduces_a_plan_from_its_report() {
    let plan = swarm(&["plan", "--mission", &example("site-a.json"), "--mode", "lf", "--json"]);
    let report = temp("report.json", std::str::from_utf8(&plan.stdout).unwrap());
    let out = swarm(&["evaluate", "--mission", &example("site-a.json"), "--routes", &report, "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let (a, b) = (json(&plan), json(&out));
    assert!((a["makespan"].as_f64().unwrap() - b["makespan"].as_f64().unwrap()).abs() < 1e-9);
    assert_eq!(a["tasks"], b["tasks"]);
}

#[test]
fn evaluate_reports_cyclic_waits_as_deadlock() {
    let mission = temp(
        "cycle.json",
        r#"{"version": 1, "fleet": {"size": 2, "speed_mps": 1.0}, "depot": {"x": 0, "y": 0},
            "tasks": [{"id": "a", "x": 1, "y": 0, "requirement": 2, "duration_s": 1},
                      {"id": "b", "x": 0, "y": 1, "requirement": 2, "duration_s": 1}]}"#,
    );
    let routes = temp("cycle-routes.json", r#"{"routes": [["a", "b"], ["b", "a"]]}"#);
    let out = swarm(&["evaluate", "--mission", &mission, "--routes", &routes, "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let r = json(&out);
    assert_eq!(r["success"], false);
    assert!(r["failure"].as_str().unwrap().contains("deadlock"));
    let routes = temp("bad-routes.json", r#"{"routes": [["a", "zz"]]}"#);
    let out = swarm(&["evaluate", "--mission", &mission, "--routes", &routes]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("routes[0][1]: unknown task id \"zz\""));
}

#[test]
fn bad_input_exits_2_and_names_the_problem() {
    let cases = [
        (
            r#"{"version": 1, "fleet": {"size": 2, "speed_mps": 1}, "depot": {"x": 0, "y": 0}, "tasks": [{"id": "a", "x": 1, "y": 1, "requirement": 3, "duration_s": 1}]}"#,
            "tasks[0].requirement",
        ),
        (
            r#"{"version": 1, "fleet": {"size": 2, "speed_mps": 0}, "depot": {"x": 0, "y": 0}, "tasks": []}"#,
            "fleet.speed_mps",
        ),
        (
            r#"{"version": 1, "fleet": {"size": 2, "speed_mps": 1}, "depot": {"x": 0, "y": 0}, "tasks": [], "colour": 1}"#,
            "colour",
        ),
        ("{\"version\": 1,\n \"fleet\": ", "line 2"),
        ("", "empty"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let out = swarm(&["plan", "--mission", &temp(&format!("bad{i}.json"), text)]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "case {i}: {stderr}");
        assert!(stderr.contains(needle), "case {i}: {stderr:?} lacks {needle:?}");
        assert!(!stderr.contains("panicked"));
    }
    let out = swarm(&["plan", "--mission", "/nonexistent/mission.json"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/mission.json"));
    let out = swarm(&["bench", "--scenario", "nope"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn generate_writes_a_mission_that_plans() {
    let out = swarm(&["generate", "--agents", "10", "--tasks", "20", "--seed", "4"]);
    assert_eq!(out.status.code(), Some(0));
    let mission = json(&out);
    assert_eq!(mission["fleet"]["size"], 10);
    assert_eq!(mission["fleet"]["speed_mps"], 0.2);
    assert_eq!(mission["tasks"].as_array().unwrap().len(), 20);
    let path = temp("generated.json", std::str::from_utf8(&out.stdout).unwrap());
    assert_eq!(swarm(&["plan", "--mission", &path]).status.code(), Some(0));
    // Same seed, same mission.
    assert_eq!(swarm(&["generate", "--agents", "10", "--tasks", "20", "--seed", "4"]).stdout, out.stdout);
}

#[test]
fn bench_prints_our_rows_beside_the_papers() {
    let out = swarm(&["bench", "--scenario", "n10-m20", "--instances", "3", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let rows = json(&out);
    assert_eq!(rows[0]["scenario"], "n10-m20");
    assert_eq!(rows[0]["instances"], 3);
    assert_eq!(rows[0]["success"], 1.0);
    let makespans: Vec<f64> = rows[0]["makespans"].as_array().unwrap().iter().map(|m| m.as_f64().unwrap()).collect();
    assert_eq!(makespans.len(), 3);
    let mean = makespans.iter().sum::<f64>() / 3.0;
    assert!((mean - rows[0]["makespan"].as_f64().unwrap()).abs() < 1e-9, "{makespans:?}");
    let out = swarm(&["bench", "--scenario", "n10-m20", "--instances", "3"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("paper CTAS-D 300s") && text.contains("greedy (ia)"), "{text}");
}

/// `plan --geojson` writes a FeatureCollection that reads back as its mission: planning the
/// GeoJSON gives the same plan as the JSON mission it came from.
#[test]
fn the_same_mission_as_geojson_gives_the_same_plan() {
    for mission in ["site-a.json", "small.json"] {
        let geojson = std::env::temp_dir().join(format!("swarm-exec-cli-{}-{mission}.geojson", std::process::id()));
        let path = geojson.display().to_string();
        let from_json =
            swarm(&["plan", "--mission", &example(mission), "--policy", "greedy", "--json", "--geojson", &path]);
        assert_eq!(from_json.status.code(), Some(0), "{}", String::from_utf8_lossy(&from_json.stderr));
        let collection: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&geojson).unwrap()).unwrap();
        assert_eq!(collection["type"], "FeatureCollection");
        let features = collection["features"].as_array().unwrap();
        let routes = features.iter().filter(|f| f["properties"]["role"] == "route").count();
        let (a, b) = (json(&from_json), json(&swarm(&["plan", "--mission", &path, "--policy", "greedy", "--json"])));
        let moving = a["routes"].as_array().unwrap().iter().filter(|r| !r.as_array().unwrap().is_empty()).count();
        assert_eq!(routes, moving, "one LineString per vehicle that leaves the depot");
        assert_eq!(a["routes"], b["routes"], "{mission}");
        assert_eq!(a["tasks"].as_array().unwrap().len(), b["tasks"].as_array().unwrap().len());
        let (ma, mb) = (a["makespan"].as_f64().unwrap(), b["makespan"].as_f64().unwrap());
        assert!((ma - mb).abs() < 1e-6, "{mission}: {ma} vs {mb}");
        let _ = std::fs::remove_file(&geojson);
    }
}

#[test]
fn a_bad_geojson_mission_is_exit_2_naming_the_feature_and_property() {
    let text = r#"{"type": "FeatureCollection", "properties": {"fleet": {"size": 2, "speed_mps": 5}},
        "features": [
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [8.5456, 47.3977]}, "properties": {"role": "depot"}},
            {"type": "Feature", "geometry": {"type": "Point", "coordinates": [8.546, 47.398]}, "properties": {"requirement": 3, "duration_s": 10}}
        ]}"#;
    let out = swarm(&["plan", "--mission", &temp("bad.geojson", text)]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("features[1].properties.requirement"), "{stderr}");
}

#[test]
fn a_reader_that_goes_away_early_is_no_error() {
    use std::io::Read;
    // A mission far larger than a pipe's buffer, read for a few bytes only (as `| head` does).
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .args(["generate", "--agents", "10", "--tasks", "3000"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut head = [0u8; 16];
    child.stdout.take().unwrap().read_exact(&mut head).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(head.starts_with(b"{"), "{head:?}");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}

/// `--dry-run --lockstep`: the stub and the executor on one paused clock. The same flags fly
/// the same flight (the report's times, routes, timeline and tracks), and the flag is refused
/// without a dry run or beside one of the wall-time flags.
/// Routes (the default planner's flight of site-a, in `tests/fixtures`) whose last vehicle
/// arrives home at a high level, its descent to the parking altitude still to come when the
/// landing starts: the landing waits for that descent instead of timing out the flight home
/// and sending the vehicle RTL.
#[test]
fn a_landing_that_starts_during_a_descent_to_park_is_coordinated_to_the_end() {
    let routes = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/site-a-high-last-arrival.routes.json");
    let out = swarm(&["--mission", &example("site-a.json"), "--dry-run", "--lockstep", "--routes", routes]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("mission complete: 20/20"), "{stderr}");
    assert!(!common::sent_rtl(&stderr), "{stderr}");
}

#[test]
fn a_lockstep_dry_run_flies_the_same_flight_twice() {
    let fly = |name: &str| {
        let report = std::env::temp_dir().join(format!("swarm-exec-cli-{}-{name}.json", std::process::id()));
        let out = swarm(&[
            "--mission",
            &example("site-a.json"),
            "--dry-run",
            "--lockstep",
            "--policy",
            "greedy",
            "--report",
            report.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{stderr}");
        // Warnings are shown by default; nobody leaves the coordinated landing.
        assert!(!common::sent_rtl(&stderr), "{stderr}");
        let mut r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
        r["plan_time_ms"] = 0.into(); // the planner's wall time
        r
    };
    let (a, b) = (fly("lockstep-a"), fly("lockstep-b"));
    assert_eq!(a["success"], true);
    assert_eq!(a["vehicles_landed"], 10);
    assert!(a["min_separation_m"].as_f64().unwrap() >= 2.0, "{}", a["min_separation_m"]);
    assert!(a["tracks"].as_array().unwrap().iter().all(|t| !t.as_array().unwrap().is_empty()));
    assert_eq!(a, b);
    for refused in [
        &["--lockstep"][..],
        &["--dry-run", "--lockstep", "--speedup", "10"],
        &["--dry-run", "--lockstep", "--serve", "0"],
    ] {
        let out = swarm(&[&["--mission", &example("small.json")][..], refused].concat());
        assert_eq!(out.status.code(), Some(2), "{refused:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}
