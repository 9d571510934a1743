//! The executor killed with `kill -9` and the flight resumed from its journal, end to end:
//! `swarm-exec sim` in a process of its own (ephemeral port), one executor process killed at a
//! moment read from its journal, a second one started with `--resume`. Against vehicles that
//! hold on offboard loss (PX4's COM_OBL_RC_ACT = 5), the resumed flight finishes the mission:
//! every task exactly once by its full coalition, every vehicle landed, separation kept.
//! Against PX4's default (Return), the vehicles are down before the resume: nothing is armed
//! again or credited, unless `--relaunch` launches them again to finish the mission.
#![cfg(unix)]

mod common;

use common::{mission_path, read_json, scratch, stderr, swarm, Sim};
use serde_json::Value;
use std::path::Path;
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// One flight at a time: each is two processes streaming at 20 Hz, on a 2-core machine.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static FLIGHTS: std::sync::Mutex<()> = std::sync::Mutex::new(());
    FLIGHTS.lock().unwrap_or_else(|e| e.into_inner())
}

fn executor(sim: &Sim, dir: &Path, extra: &[&str]) -> Child {
    sim.flight("site-a.json", &dir.join("report.json"))
        .args(extra)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.join(format!("executor-{}.log", extra.len()))).unwrap())
        .spawn()
        .unwrap()
}

fn journal(dir: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join("report.journal.jsonl")).unwrap_or_default();
    // A line cut short by the kill is not an entry.
    text.lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
}

fn count(entries: &[Value], event: &str) -> usize {
    entries.iter().filter(|e| e["event"] == event).count()
}

/// Waits until the journal shows `moment`, then kills the executor with SIGKILL.
fn kill_when(child: &mut Child, dir: &Path, moment: impl Fn(&[Value]) -> bool) {
    let until = Instant::now() + Duration::from_secs(180);
    while !moment(&journal(dir)) {
        assert!(child.try_wait().unwrap().is_none(), "the executor ended before the moment to kill it");
        assert!(Instant::now() < until, "the moment never came");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

/// What a crash and its resume left.
struct Resumed {
    exit: Option<i32>,
    /// The resumed executor's log.
    log: String,
    report: Value,
    /// The journal before the resume, and after it.
    before: Vec<Value>,
    entries: Vec<Value>,
    /// The stub's record.
    stub: Value,
}

/// Against a stub started with `sim_args`: kills the executor at `moment`, waits `pause`,
/// and resumes the flight to its end.
fn crash_and_resume(
    name: &str,
    sim_args: &[&str],
    resume_args: &[&str],
    moment: impl Fn(&[Value]) -> bool,
    pause: Duration,
) -> Resumed {
    let dir = scratch(&format!("resume-{name}"));
    let record = dir.join("stub.json");
    let sim = Sim::start(
        &[&["--vehicles", "10", "--speedup", "10", "--record", record.to_str().unwrap()], sim_args].concat(),
    );
    let mut first = executor(&sim, &dir, &[]);
    kill_when(&mut first, &dir, moment);
    let before = journal(&dir);
    std::thread::sleep(pause);
    let journal_path = dir.join("report.journal.jsonl");
    let mut second = executor(&sim, &dir, &[&["--resume", journal_path.to_str().unwrap()], resume_args].concat());
    let exit = common::wait(&mut second, 300).code();
    sim.stop();
    Resumed {
        exit,
        log: std::fs::read_to_string(dir.join(format!("executor-{}.log", 2 + resume_args.len()))).unwrap(),
        report: read_json(&dir.join("report.json")),
        before,
        entries: journal(&dir),
        stub: read_json(&record),
    }
}

/// Kills the executor at `moment`, resumes at once, and checks the whole flight.
fn kill_and_resume(name: &str, moment: impl Fn(&[Value]) -> bool) {
    let _turn = one_at_a_time();
    let Resumed { exit, log, report, before, entries, stub } =
        crash_and_resume(name, &["--offboard-loss-action", "hold"], &[], moment, Duration::ZERO);
    assert_eq!(exit, Some(0), "the resumed flight succeeds:\n{log}");
    assert!(entries.len() > before.len() && count(&entries, "resumed") == 1, "the journal goes on");
    each_task_once_by_its_full_coalition(&entries, &report);
    assert_eq!(report["success"], true);
    assert_eq!(report["lost_vehicles"], serde_json::json!([]), "{log}");
    assert_eq!(report["vehicles_landed"], 10);
    let closest = stub["closest_approach"]["distance_m"].as_f64().unwrap();
    assert!(closest >= 2.0, "closest approach {closest} m: {}", stub["closest_approach"]);
    down_and_launched_once(&stub);
}

#[test]
fn killed_early_in_the_mission_and_resumed() {
    kill_and_resume("early", |j| count(j, "finish") >= 2);
}

#[test]
fn killed_mid_mission_and_resumed() {
    kill_and_resume("mid", |j| count(j, "finish") >= 12);
}

#[test]
fn killed_while_the_fleet_goes_home_and_resumed() {
    kill_and_resume("home", |j| count(j, "home") >= 3);
}

#[test]
fn a_vehicle_that_rejoined_before_the_crash_is_flown_after_the_resume() {
    let _turn = one_at_a_time();
    // Vehicle 4 is silent for 5 s from 40 s: lost, heard again, rejoined; then the crash.
    let sim_args = ["--offboard-loss-action", "hold", "--dropout", "4@40+5"];
    let Resumed { exit, log, report, before, entries, stub } =
        crash_and_resume("rejoined", &sim_args, &[], |j| count(j, "rejoined") >= 1, Duration::ZERO);
    assert_eq!(count(&before, "lost"), 1, "only vehicle 4 was lost before the crash");
    assert_eq!(exit, Some(0), "the resumed flight succeeds:\n{log}");
    each_task_once_by_its_full_coalition(&entries, &report);
    assert_eq!(report["lost_vehicles"], serde_json::json!([]), "{log}");
    let after: Vec<&Value> = entries.iter().skip_while(|e| e["event"] != "resumed").collect();
    assert!(after.iter().any(|e| e["vehicle"] == 4 && e["event"] == "arrival"), "vehicle 4 flew on after the resume");
    assert_eq!(report["vehicles_landed"], 10);
    let closest = stub["closest_approach"]["distance_m"].as_f64().unwrap();
    assert!(closest >= 2.0, "closest approach {closest} m: {}", stub["closest_approach"]);
    down_and_launched_once(&stub);
}

#[test]
fn vehicles_down_before_the_resume_are_not_armed_again_nor_credited() {
    let _turn = one_at_a_time();
    // PX4's default offboard-loss action: Return, so every vehicle flies home and lands; 8 s
    // (80 s at 10x) later everyone is down.
    let Resumed { exit, log, report, entries, stub, .. } =
        crash_and_resume("down", &[], &[], |j| count(j, "finish") >= 4, Duration::from_secs(8));
    assert_eq!(exit, Some(1), "a mission nobody can finish is not a success:\n{log}");
    assert_eq!(report["success"], false);
    // Found on the ground and disarmed: done, not lost.
    assert_eq!(report["landed_early"].as_array().unwrap().len(), 10, "{log}");
    assert_eq!(report["lost_vehicles"], serde_json::json!([]), "{log}");
    assert!(report["all_landed_s"].is_number(), "{log}");
    let after: Vec<&Value> = entries.iter().skip_while(|e| e["event"] != "resumed").collect();
    assert!(
        after.iter().all(|e| e["event"] != "finish" && e["event"] != "start"),
        "nothing is credited after the resume"
    );
    down_and_launched_once(&stub);
}

/// Every task of site-a finished exactly once, by its full coalition: the members of its last
/// start, which the report names.
fn each_task_once_by_its_full_coalition(entries: &[Value], report: &Value) {
    let mission = read_json(Path::new(&mission_path("site-a.json")));
    // Every task exactly once, by its full coalition: the members of its last start.
    for task in mission["tasks"].as_array().unwrap() {
        let id = &task["id"];
        let finishes = entries.iter().filter(|e| e["event"] == "finish" && &e["task"] == id).count();
        assert_eq!(finishes, 1, "task {id} finished {finishes} times");
        let start = entries.iter().rfind(|e| e["event"] == "start" && &e["task"] == id).unwrap();
        assert_eq!(
            start["members"].as_array().unwrap().len() as u64,
            task["requirement"].as_u64().unwrap(),
            "{id}: {start}"
        );
        let done = report["tasks"].as_array().unwrap().iter().find(|t| &t["id"] == id).unwrap();
        assert_eq!(done["members"], start["members"], "{id}");
    }
}

/// Every vehicle of the stub's record is on the ground and disarmed.
fn all_down(stub: &Value) {
    for v in stub["final_states"].as_array().unwrap() {
        assert_eq!(v["landed_state"], "OnGround", "{v}");
        assert_eq!(v["armed"], false, "{v}");
    }
}

/// [`all_down`], and every vehicle left the ground exactly once: nothing was armed and
/// launched again.
fn down_and_launched_once(stub: &Value) {
    all_down(stub);
    for track in stub["tracks"].as_array().unwrap() {
        let airborne: Vec<bool> = track["samples"].as_array().unwrap().iter().map(|s| s["airborne"] == true).collect();
        let take_offs = airborne.windows(2).filter(|w| !w[0] && w[1]).count();
        assert_eq!(take_offs, 1, "vehicle {} took off {take_offs} times", track["vehicle"]);
    }
}

#[test]
fn with_relaunch_vehicles_down_before_the_resume_fly_again_and_finish_the_mission() {
    let _turn = one_at_a_time();
    let Resumed { exit, log, report, entries, stub, .. } =
        crash_and_resume("relaunch", &[], &["--relaunch"], |j| count(j, "finish") >= 4, Duration::from_secs(8));
    assert_eq!(exit, Some(0), "the relaunched flight succeeds:\n{log}");
    each_task_once_by_its_full_coalition(&entries, &report);
    let relaunched = entries.iter().filter(|e| e["event"] == "rejoined" && e["from_home"] == true).count();
    assert!(relaunched > 0, "nobody was relaunched");
    assert_eq!(report["vehicles_landed"], 10);
    all_down(&stub);
}

#[test]
fn a_journal_of_another_mission_or_other_flags_is_exit_2() {
    let dir = scratch("resume-refused");
    let journal = dir.join("j.jsonl");
    let header = |hash: &str, policy: &str| {
        format!("{{\"journal_version\":1,\"mission_hash\":\"{hash}\",\"mission_name\":null,\"policy\":\"{policy}\",\"mode\":\"lf\",\"seed\":0,\"speedup\":10.0}}\n")
    };
    let resume = |journal: &Path| {
        swarm()
            .args([
                "--mission",
                &mission_path("site-a.json"),
                "--speedup",
                "10",
                "--policy",
                "greedy",
                "--connect",
                "udpout://127.0.0.1:9",
            ])
            .arg("--resume")
            .arg(journal)
            .output()
            .unwrap()
    };
    std::fs::write(&journal, header("0000", "greedy")).unwrap();
    let out = resume(&journal);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("another mission"), "{}", stderr(&out));
    // The right mission (its hash is in the refusal), but another policy.
    let hash = stderr(&out).split("this mission's is ").nth(1).unwrap().chars().take(64).collect::<String>();
    std::fs::write(&journal, header(&hash, "search")).unwrap();
    let out = resume(&journal);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(stderr(&out).contains("--policy search, not greedy"), "{}", stderr(&out));
    let out = swarm()
        .args(["--mission", &mission_path("site-a.json"), "--resume"])
        .arg(dir.join("none.jsonl"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}
