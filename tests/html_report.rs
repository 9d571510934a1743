//! The HTML report (`--html`, `swarm-exec report`): what the file holds, that it needs nothing
//! from the network, and that a real browser (headless chromium, when installed) renders it.
mod common;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn swarm(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarm-exec")).args(args).output().expect("runs")
}

fn example(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("mission").join(name).display().to_string()
}

/// A fresh directory for one test's files.
fn scratch(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-exec-html-{}-{test}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn ok(out: &Output) {
    let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    assert_eq!(out.status.code(), Some(0), "stdout: {}\nstderr: {}", text(&out.stdout), text(&out.stderr));
}

/// Plans site-a with `--html` and `--json`; the page and the report.
fn plan_site_a(dir: &Path) -> (PathBuf, serde_json::Value) {
    let html = dir.join("site-a.html");
    let out = swarm(&["plan", "--mission", &example("site-a.json"), "--json", "--html", html.to_str().unwrap()]);
    ok(&out);
    (html, serde_json::from_slice(&out.stdout).unwrap())
}

/// Every task and vehicle has its elements, by id.
fn assert_every_task_and_vehicle(page: &str, tasks: usize, vehicles: usize, gantts: &[&str]) {
    for k in 0..tasks {
        for id in [format!("task-{k}"), format!("task-row-{k}")] {
            assert!(page.contains(&format!("id=\"{id}\"")), "no element {id}");
        }
    }
    for v in 0..vehicles {
        assert!(page.contains(&format!("id=\"vehicle-{v}\"")), "no vehicle row {v}");
        for g in gantts {
            assert!(page.contains(&format!("id=\"{g}-vehicle-{v}\"")), "no {g} Gantt row for vehicle {v}");
        }
    }
}

/// Nothing is fetched: no URL, no external script, stylesheet, image or font.
fn assert_self_contained(page: &str) {
    for needle in ["http://", "https://", "src=", "<link", "@import", "url("] {
        assert!(!page.contains(needle), "the page refers to something outside it: {needle}");
    }
}

#[test]
fn plan_html_shows_every_task_and_vehicle_and_the_planned_times() {
    let dir = scratch("plan");
    let (html, report) = plan_site_a(&dir);
    let page = std::fs::read_to_string(&html).unwrap();
    assert!(page.starts_with("<!DOCTYPE html>"));
    assert_every_task_and_vehicle(&page, 20, 10, &["plan"]);
    assert_self_contained(&page);
    let mission: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(example("site-a.json")).unwrap()).unwrap();
    // Each member of each coalition has a work bar from the task's start to its finish, as the
    // planner's report gives them: the chart's schedule is the plan's.
    for (t, spec) in report["tasks"].as_array().unwrap().iter().zip(mission["tasks"].as_array().unwrap()) {
        let (id, start, finish) =
            (t["id"].as_str().unwrap(), t["start"].as_f64().unwrap(), t["finish"].as_f64().unwrap());
        let needle = format!(": work at {id}, {start:.1}–{finish:.1} s</title>");
        let members = t["members"].as_array().unwrap();
        assert_eq!(members.len() as u64, spec["requirement"].as_u64().unwrap());
        assert_eq!(page.matches(&needle).count(), members.len(), "work bars of {id}");
        for m in members {
            assert!(page.contains(&format!("vehicle {m}: work at {id}, {start:.1}–{finish:.1} s")), "{id} member {m}");
        }
    }
    let makespan = report["makespan"].as_f64().unwrap();
    assert!(page.contains(&format!("makespan {makespan:.1} s")));
    // site-a has an origin: the table gives lat/lon (the depot is the origin).
    assert!(page.contains("<th>lat</th>") && page.contains("47.397742"));
    // The text summary still goes to standard output without --json.
    let text =
        swarm(&["plan", "--mission", &example("site-a.json"), "--html", dir.join("again.html").to_str().unwrap()]);
    ok(&text);
    assert!(String::from_utf8_lossy(&text.stdout).contains("makespan"));
}

#[test]
fn report_command_draws_a_saved_report_and_names_what_does_not_fit() {
    let dir = scratch("report");
    let (_, report) = plan_site_a(&dir);
    let saved = dir.join("plan.json");
    std::fs::write(&saved, report.to_string()).unwrap();
    let html = dir.join("again.html");
    let draw_for = |mission: &str| {
        swarm(&["report", saved.to_str().unwrap(), "--mission", &example(mission), "--html", html.to_str().unwrap()])
    };
    ok(&draw_for("site-a.json"));
    assert_every_task_and_vehicle(&std::fs::read_to_string(&html).unwrap(), 20, 10, &["plan"]);

    // The report of another mission: exit 2, naming the field.
    let out = draw_for("small.json");
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("20 tasks but the mission has 4"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut wrong = report.clone();
    wrong["tasks"][3]["members"][0] = serde_json::json!(10);
    std::fs::write(&saved, wrong.to_string()).unwrap();
    let out = swarm(&[
        "report",
        saved.to_str().unwrap(),
        "--mission",
        &example("site-a.json"),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("tasks[3].members[0]"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut wrong = report;
    wrong["makespan"] = serde_json::json!("soon");
    std::fs::write(&saved, wrong.to_string()).unwrap();
    let out = swarm(&[
        "report",
        saved.to_str().unwrap(),
        "--mission",
        &example("site-a.json"),
        "--html",
        html.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("makespan"), "{}", String::from_utf8_lossy(&out.stderr));
}

/// A flight report of small.json written by hand: vehicle 2 is lost on its way to brace-2,
/// which is left unstaffed; vehicles 0 and 1 do crate-1 together, vehicle 0 then inspect-3.
const FLIGHT: &str = r#"{
 "success": false, "failure": "every agent went home leaving task indices [1] unfinished",
 "makespan": null, "average_waiting_time": 1.0, "total_travel_distance": 250.0,
 "routes": [["crate-1", "inspect-3", "inspect-4"], ["crate-1"], []],
 "tasks": [
  {"id": "crate-1", "start": 11.0, "finish": 31.0, "members": [1, 0]},
  {"id": "brace-2", "start": null, "finish": null, "members": []},
  {"id": "inspect-3", "start": 40.0, "finish": 50.0, "members": [0]},
  {"id": "inspect-4", "start": 70.0, "finish": 85.0, "members": [0]}],
 "plan_time_ms": 3.5, "policy": "greedy", "mode": "lf", "seed": 0, "decisions": 6, "abandonments": 0,
 "predicted_makespan": 95.0, "replayed_makespan": null,
 "timeline": [
  {"t": 0.0, "vehicle": 0, "event": "commit", "task": "crate-1"},
  {"t": 0.0, "vehicle": 1, "event": "commit", "task": "crate-1"},
  {"t": 0.0, "vehicle": 2, "event": "commit", "task": "brace-2"},
  {"t": 9.6, "vehicle": 1, "event": "arrived", "task": "crate-1"},
  {"t": 11.0, "vehicle": 0, "event": "arrived", "task": "crate-1"},
  {"t": 11.0, "vehicle": null, "event": "start", "task": "crate-1"},
  {"t": 12.5, "vehicle": 2, "event": "lost", "task": null},
  {"t": 31.0, "vehicle": null, "event": "finish", "task": "crate-1"},
  {"t": 31.0, "vehicle": 0, "event": "commit", "task": "inspect-3"},
  {"t": 31.0, "vehicle": 1, "event": "go home", "task": null},
  {"t": 38.5, "vehicle": 1, "event": "home", "task": null},
  {"t": 40.0, "vehicle": 0, "event": "arrived", "task": "inspect-3"},
  {"t": 40.0, "vehicle": null, "event": "start", "task": "inspect-3"},
  {"t": 50.0, "vehicle": null, "event": "finish", "task": "inspect-3"},
  {"t": 50.0, "vehicle": 0, "event": "commit", "task": "inspect-4"},
  {"t": 68.0, "vehicle": 0, "event": "arrived", "task": "inspect-4"},
  {"t": 70.0, "vehicle": null, "event": "start", "task": "inspect-4"},
  {"t": 85.0, "vehicle": null, "event": "finish", "task": "inspect-4"},
  {"t": 85.0, "vehicle": 0, "event": "go home", "task": null},
  {"t": 92.0, "vehicle": 0, "event": "home", "task": null}],
 "min_separation_m": 2.4, "lost_vehicles": [2], "unstaffed_tasks": ["brace-2"],
 "all_landed_s": 101.0, "vehicles_landed": 2, "setpoint_rate_hz": [20.0, 20.0, null], "interrupted": false}"#;

#[test]
fn flight_report_shows_executed_above_simulated_with_faults_and_timeline() {
    let dir = scratch("flight");
    let saved = dir.join("flight.json");
    std::fs::write(&saved, FLIGHT).unwrap();
    let html = dir.join("flight.html");
    let out = swarm(&[
        "report",
        saved.to_str().unwrap(),
        "--mission",
        &example("small.json"),
        "--html",
        html.to_str().unwrap(),
    ]);
    ok(&out);
    let page = std::fs::read_to_string(&html).unwrap();
    assert_every_task_and_vehicle(&page, 4, 3, &["flight", "plan"]);
    assert_self_contained(&page);
    // Executed above simulated.
    assert!(page.find("id=\"flight-gantt\"").unwrap() < page.find("id=\"plan-gantt\"").unwrap());
    // The executed intervals, from the timeline: vehicle 1 waited for vehicle 0 at crate-1.
    for bar in [
        "vehicle 1: travel to crate-1, 0.0–9.6 s",
        "vehicle 1: wait at crate-1, 9.6–11.0 s",
        "vehicle 1: work at crate-1, 11.0–31.0 s",
        "vehicle 1: travel home, 31.0–38.5 s",
        "vehicle 0: wait at inspect-4, 68.0–70.0 s",
        "vehicle 0: work at inspect-4, 70.0–85.0 s",
        "vehicle 2: travel to brace-2, 0.0–12.5 s",
    ] {
        assert!(page.contains(bar), "no bar {bar:?}");
    }
    assert!(page.contains("vehicle 2 lost at 12.5 s"));
    assert!(page.contains("vehicle 2 (lost)"));
    assert!(page.contains("Unstaffed tasks: brace-2"));
    assert!(page.contains("20 events"));
    // The simulated chart replays the flown routes (vehicle 2 has none, so brace-2 waits for
    // nobody and is never done there either): vehicle 0 does inspect-4 after inspect-3.
    let simulated = &page[page.find("id=\"plan-gantt\"").unwrap()..];
    assert!(simulated.contains("vehicle 0: work at inspect-4"));
    assert!(!simulated.contains("work at brace-2"));
}

/// A real flight of small.json on the stub, with `--html`. The stub binds PX4 SITL's ports:
/// run inside a private network namespace where tests run in parallel. The browser test may
/// run beside it on two cores: a long `--lost-after-s` keeps a starved stub from being lost.
#[test]
fn dry_run_writes_the_html_after_the_report() {
    let dir = scratch("dry-run");
    let (report, html) = (dir.join("report.json"), dir.join("flight.html"));
    let out = swarm(&[
        "--mission",
        &example("small.json"),
        "--dry-run",
        "--speedup",
        "5",
        "--lost-after-s",
        "30",
        "--policy",
        "greedy",
        "--report",
        report.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
    ]);
    ok(&out);
    let page = std::fs::read_to_string(&html).unwrap();
    assert_every_task_and_vehicle(&page, 4, 3, &["flight", "plan"]);
    assert_self_contained(&page);
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let events = r["timeline"].as_array().unwrap().len();
    assert!(page.contains(&format!("{events} events")));
    assert!(page.matches("class=\"bar work\"").count() >= 2 * (2 + 3 + 1 + 1), "a work bar per member, in both charts");
    // The flown tracks from telemetry, and where two vehicles came closest.
    let tracks = r["tracks"].as_array().unwrap();
    assert_eq!(tracks.len(), 3);
    for (v, track) in tracks.iter().enumerate() {
        assert!(track.as_array().unwrap().len() > 10, "vehicle {v}: {track}");
        assert!(page.contains(&format!("id=\"track-{v}\"")), "no track for vehicle {v}");
    }
    let closest = &r["closest_approach"];
    assert!(closest["distance_m"].as_f64().unwrap() >= 2.0, "{closest}");
    assert!(page.contains("id=\"closest-approach\"") && page.contains("closest approach: vehicles"));
}

#[test]
fn chromium_renders_the_page() {
    let Some(browser) = common::chromium() else {
        // Straight to stderr, past the test harness's capture, so the skip shows in the log.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED chromium_renders_the_page: no chromium or chromium-browser on PATH (.ci/run installs Debian's chromium)"
        );
        return;
    };
    let dir = scratch("browser");
    let (html, _) = plan_site_a(&dir);
    let profile = dir.join("profile");
    let dom = common::headless(&browser, &profile, &["--dump-dom"], &format!("file://{}", html.display()));
    ok(&dom);
    // The DOM as the browser parsed it (inline SVG included) holds every task and vehicle.
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert_every_task_and_vehicle(&dom, 20, 10, &["plan"]);
    assert!(dom.contains("<svg") && dom.contains("</html>"));

    let shot = dir.join("shot.png");
    let out = common::headless(
        &browser,
        &profile,
        &[&format!("--screenshot={}", shot.display())],
        &format!("file://{}", html.display()),
    );
    ok(&out);
    common::assert_not_blank(&shot, 0.03);
    if let Some(out) = std::env::var_os("SWARM_EXEC_SCREENSHOT") {
        std::fs::copy(&shot, out).unwrap();
    }
}
