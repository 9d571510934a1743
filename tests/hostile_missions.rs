//! Hostile input, as processes: mission files that cannot be flown (or are not missions at
//! all) are refused by `plan` and by the flight entry point (`--dry-run`) with exit 2, within
//! about a second, the message naming the field; `sim` flags out of range likewise. Prints a
//! table of every run.
use serde_json::{json, Value};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A small valid mission that each case breaks in one place (shared with the parser's tests).
fn valid() -> Value {
    serde_json::from_str(include_str!("fixtures/valid-mission.json")).unwrap()
}

fn changed(change: impl FnOnce(&mut Value)) -> Vec<u8> {
    let mut m = valid();
    change(&mut m);
    m.to_string().into_bytes()
}

/// `valid()` as text with one value replaced verbatim (for what JSON values cannot hold).
fn replaced(from: &str, to: &str) -> Vec<u8> {
    let text = valid().to_string();
    assert!(text.contains(from), "{from} not in {text}");
    text.replacen(from, to, 1).into_bytes()
}

fn tasks(n: usize) -> Value {
    (0..n).map(|i| json!({"id": format!("t{i}"), "x": 1.0, "y": 2.0, "requirement": 1, "duration_s": 1.0})).collect()
}

/// (file name, contents, text stderr must contain: the field, or what is wrong).
/// A GeoJSON mission: a depot and `tasks` (features) around PX4 SITL's default home.
fn geojson(tasks: Vec<Value>) -> Vec<u8> {
    let depot = json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [8.545594, 47.397742]}, "properties": {"role": "depot"}});
    let features: Vec<Value> = std::iter::once(depot).chain(tasks).collect();
    let properties = json!({"fleet": {"size": 3, "speed_mps": 5.0}});
    json!({"type": "FeatureCollection", "properties": properties, "features": features}).to_string().into_bytes()
}

fn geo_task(geometry: Value, properties: Value) -> Value {
    json!({"type": "Feature", "geometry": geometry, "properties": properties})
}

fn point() -> Value {
    json!({"type": "Point", "coordinates": [8.546, 47.398]})
}

fn cases() -> Vec<(&'static str, Vec<u8>, &'static str)> {
    let task = json!({"requirement": 1, "duration_s": 5});
    vec![
        (
            "geojson-ansi-id",
            geojson(vec![geo_task(point(), json!({"id": "\u{1b}[2J", "requirement": 1, "duration_s": 5}))]),
            "features[1].properties.id",
        ),
        (
            "geojson-requirement",
            geojson(vec![geo_task(point(), json!({"requirement": 4, "duration_s": 5}))]),
            "features[1].properties.requirement",
        ),
        (
            "geojson-polygon",
            geojson(vec![geo_task(
                json!({"type": "Polygon", "coordinates": [[[8.5, 47.3], [8.6, 47.3], [8.5, 47.4], [8.5, 47.3]]]}),
                task.clone(),
            )]),
            "features[1].geometry: a Polygon",
        ),
        (
            "geojson-huge-point",
            geojson(vec![geo_task(json!({"type": "Point", "coordinates": vec![8.5; 1 << 20]}), task.clone())]),
            "features[1].geometry.coordinates",
        ),
        (
            "geojson-far",
            geojson(vec![geo_task(json!({"type": "Point", "coordinates": [9.9, 47.4]}), task.clone())]),
            "features[1]: ",
        ),
        ("geojson-100000", geojson(vec![geo_task(point(), task.clone()); 100_000]), "features: 100000 tasks"),
        (
            "geojson-deep",
            format!(
                "{{\"type\": \"FeatureCollection\", \"features\": {}{}}}",
                "[".repeat(100_000),
                "]".repeat(100_000)
            )
            .into_bytes(),
            "not a GeoJSON FeatureCollection",
        ),
        ("far-task", changed(|m| m["tasks"][0]["x"] = json!(1_000_000.0)), "tasks[0]: 1000000 m from the depot"),
        ("far-lat-lon", changed(|m| m["tasks"][2]["lat"] = json!(56.4)), "tasks[2]: "),
        ("far-depot", changed(|m| m["depot"] = json!({"x": 500_000.0, "y": 500_000.0})), "depot: 707107 m"),
        ("speed-zero", changed(|m| m["fleet"]["speed_mps"] = json!(0)), "fleet.speed_mps"),
        ("speed-negative", changed(|m| m["fleet"]["speed_mps"] = json!(-3.0)), "fleet.speed_mps"),
        ("speed-1e308", changed(|m| m["fleet"]["speed_mps"] = json!(1e308)), "fleet.speed_mps: 1e308 is above 100"),
        ("speed-101", changed(|m| m["fleet"]["speed_mps"] = json!(101)), "fleet.speed_mps"),
        ("speed-nan", replaced("\"speed_mps\":5.0", "\"speed_mps\":NaN"), "fleet.speed_mps"),
        ("duration-25h", changed(|m| m["tasks"][1]["duration_s"] = json!(90_000)), "tasks[1].duration_s"),
        ("duration-negative", changed(|m| m["tasks"][1]["duration_s"] = json!(-1)), "tasks[1].duration_s"),
        ("duration-1e308", changed(|m| m["tasks"][0]["duration_s"] = json!(1e308)), "tasks[0].duration_s"),
        ("duration-1e999", replaced("\"duration_s\":30.0", "\"duration_s\":1e999"), "tasks[0].duration_s"),
        ("max-wait-1e-9", changed(|m| m["max_wait_s"] = json!(1e-9)), "max_wait_s: 1e-9 is below 0.1"),
        ("max-wait-negative", changed(|m| m["max_wait_s"] = json!(-5)), "max_wait_s"),
        ("max-wait-1e308", changed(|m| m["max_wait_s"] = json!(1e308)), "max_wait_s"),
        (
            "id-ansi",
            changed(|m| m["tasks"][1]["id"] = json!("\u{1b}[31mred\u{1b}[0m")),
            "tasks[1].id: \"\\u{1b}[31mred",
        ),
        ("id-newline-nul", changed(|m| m["tasks"][1]["id"] = json!("a\nb\u{0}")), "tasks[1].id"),
        ("name-ansi", changed(|m| m["name"] = json!("\u{1b}]0;pwned\u{7}")), "name: "),
        ("field-ansi", changed(|m| m["\u{1b}[2J"] = json!(1)), "unknown field"),
        ("tasks-10001", changed(|m| m["tasks"] = tasks(10_001)), "tasks: 10001 tasks; at most 10000"),
        ("tasks-100000", changed(|m| m["tasks"] = tasks(100_000)), "tasks: 100000 tasks"),
        ("fleet-zero", changed(|m| m["fleet"]["size"] = json!(0)), "fleet.size"),
        ("fleet-4065", changed(|m| m["fleet"]["size"] = json!(254 * 16 + 1)), "fleet.size: 4065 vehicles"),
        ("fleet-1e9", changed(|m| m["fleet"]["size"] = json!(1_000_000_000u64)), "fleet.size"),
        ("fleet-float", changed(|m| m["fleet"]["size"] = json!(1e30)), "fleet.size"),
        ("altitude-zero", changed(|m| m["fleet"]["altitude_m"] = json!(0)), "fleet.altitude_m"),
        ("altitude-121", changed(|m| m["fleet"]["altitude_m"] = json!(121)), "fleet.altitude_m"),
        ("altitude-1e6", changed(|m| m["fleet"]["altitude_m"] = json!(1e6)), "fleet.altitude_m"),
        ("requirement-zero", changed(|m| m["tasks"][1]["requirement"] = json!(0)), "tasks[1].requirement"),
        ("requirement-above-fleet", changed(|m| m["tasks"][0]["requirement"] = json!(4)), "tasks[0].requirement"),
        ("huge-id", changed(|m| m["tasks"][0]["id"] = json!("x".repeat(1 << 20))), "tasks[0].id: 1048576 characters"),
        ("huge-string-in-number", changed(|m| m["fleet"]["speed_mps"] = json!("9".repeat(1 << 20))), "fleet.speed_mps"),
        // `version` is read as any JSON value, so the parser descends into it.
        (
            "deep-nesting",
            format!("{{\"version\": {}{}}}", "[".repeat(100_000), "]".repeat(100_000)).into_bytes(),
            "recursion limit",
        ),
        ("wrong-type", changed(|m| m["fleet"]["speed_mps"] = json!("fast")), "fleet.speed_mps: invalid type"),
        ("tasks-not-array", changed(|m| m["tasks"] = json!({"id": "a"})), "tasks: invalid type"),
        ("top-level-array", b"[1, 2, 3]".to_vec(), "invalid type"),
        ("duplicate-id", changed(|m| m["tasks"][2]["id"] = json!("crate-1")), "tasks[2].id: duplicate"),
        (
            "duplicate-key",
            replaced("\"depot\":", "\"fleet\":{\"size\":1,\"speed_mps\":1},\"depot\":"),
            "duplicate field `fleet`",
        ),
        ("unknown-field", changed(|m| m["fleet"]["kind"] = json!("quad")), "fleet.kind: unknown field"),
        ("empty", Vec::new(), "empty"),
        ("whitespace", b" \n\t\n".to_vec(), "empty"),
        ("binary", (0..4096u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8 | 0x80).collect(), "valid UTF-8"),
        ("nul-bytes", vec![0u8; 64], "JSON syntax error"),
        ("lat-91", changed(|m| m["tasks"][2]["lat"] = json!(91)), "tasks[2].lat"),
        ("lon-181", changed(|m| m["tasks"][2]["lon"] = json!(-181)), "tasks[2].lon"),
        ("origin-lat-nan", replaced("\"lat\":47.397742", "\"lat\":NaN"), "origin.lat"),
        ("origin-alt-1e308", changed(|m| m["origin"]["alt_m"] = json!(1e308)), "origin.alt_m"),
        (
            "lat-lon-without-origin",
            changed(|m| drop(m.as_object_mut().unwrap().remove("origin"))),
            "tasks[2]: lat/lon given but",
        ),
        ("version-2", changed(|m| m["version"] = json!(2)), "version: unsupported"),
        ("oversized-file", vec![b' '; (16 << 20) + 1], "at most 16777216"),
    ]
}

/// Runs the binary with `args`, killing it after `limit`: (exit code, wall time, stderr).
fn run(args: &[&std::ffi::OsStr], limit: Duration) -> (Option<i32>, Duration, String) {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read stderr on its own thread so a talkative child never blocks on a full pipe.
    let mut pipe = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        pipe.read_to_string(&mut s).map(|_| s).unwrap_or_else(|e| format!("<stderr not UTF-8: {e}>"))
    });
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if started.elapsed() > limit {
            child.kill().unwrap();
            child.wait().unwrap();
            break None;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let elapsed = started.elapsed();
    (status.and_then(|s| s.code()), elapsed, reader.join().unwrap())
}

fn first_line(s: &str) -> String {
    let line = s.lines().next().unwrap_or("");
    if line.chars().count() > 110 {
        format!("{}…", line.chars().take(110).collect::<String>())
    } else {
        line.to_string()
    }
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        let dir = std::env::temp_dir().join(format!("swarm-exec-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Dir(dir)
    }
    fn file(&self, name: &str, contents: &[u8]) -> PathBuf {
        let path = self.0.join(format!("{name}.json"));
        std::fs::write(&path, contents).unwrap();
        path
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// On a loaded 2-core machine a start-up can take longer than the 1 s aimed at.
const LIMIT: Duration = Duration::from_secs(3);

#[test]
fn hostile_mission_files_are_refused_with_exit_2_naming_the_field() {
    let dir = Dir::new("hostile");
    let cases = cases();
    assert!(cases.len() >= 30);
    let mut failures = Vec::new();
    println!("{:<26} {:<8} {:>4} {:>8}  first line of stderr", "file", "command", "exit", "time");
    for (name, contents, want) in &cases {
        let path = dir.file(name, contents);
        let path: &Path = &path;
        for (command, args) in [
            ("plan", vec!["plan".as_ref(), "--mission".as_ref(), path.as_os_str()]),
            ("dry-run", vec!["--mission".as_ref(), path.as_os_str(), "--dry-run".as_ref()]),
        ] {
            let (code, time, stderr) = run(&args, Duration::from_secs(30));
            println!(
                "{name:<26} {command:<8} {:>4} {:>6.0}ms  {}",
                code.map_or("kill".into(), |c| c.to_string()),
                time.as_secs_f64() * 1e3,
                first_line(&stderr)
            );
            let mut wrong = Vec::new();
            if code != Some(2) {
                wrong.push(format!("exit {code:?}"));
            }
            if time > LIMIT {
                wrong.push(format!("took {time:?}"));
            }
            if !stderr.contains(want) {
                wrong.push(format!("stderr lacks {want:?}"));
            }
            if stderr.chars().any(|c| c.is_control() && c != '\n') {
                wrong.push("stderr holds control characters".into());
            }
            if !wrong.is_empty() {
                failures.push(format!("{name} ({command}): {}; stderr: {stderr:?}", wrong.join(", ")));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Valid but absurd: a crawling fleet that gives up waiting at once would loop in the
/// simulator without its event bound; `plan` ends (as a time-out failure, exit 1) quickly.
#[test]
fn plan_of_a_crawling_impatient_fleet_ends() {
    let dir = Dir::new("crawl");
    let path = dir.file(
        "crawl",
        &changed(|m| {
            m["fleet"]["speed_mps"] = json!(1e-300);
            m["max_wait_s"] = json!(0.1);
        }),
    );
    for policy in ["greedy", "search"] {
        let args: Vec<&std::ffi::OsStr> = vec![
            "plan".as_ref(),
            "--mission".as_ref(),
            path.as_os_str(),
            "--policy".as_ref(),
            policy.as_ref(),
            "--budget-ms".as_ref(),
            "200".as_ref(),
        ];
        let (code, time, stderr) = run(&args, Duration::from_secs(60));
        println!("crawl plan --policy {policy}: exit {code:?} in {time:?}; {}", first_line(&stderr));
        assert!(matches!(code, Some(0 | 1)), "exit {code:?}: {stderr}");
        assert!(time < Duration::from_secs(10), "{time:?}");
    }
}

#[test]
fn sim_flags_out_of_range_are_exit_2_naming_the_flag() {
    for (args, flag) in [
        (&["--vehicles", "0"][..], "--vehicles"),
        (&["--vehicles", "1000"], "--vehicles"),
        (&["--speedup", "0"], "--speedup"),
        (&["--loss", "1.5"], "--loss"),
        (&["--latency-ms", "nan"], "--latency-ms"),
        (&["--vehicles", "2", "--silent", "9@1"], "--silent"),
        (&["--battery-fail", "0@inf"], "--battery-fail"),
        (&["--vehicles", "2", "--return", "2@10"], "--return"),
        (&["--rate", "bogus=1"], "--rate"),
        (&["--duration-s", "0"], "--duration-s"),
    ] {
        let args: Vec<&std::ffi::OsStr> =
            std::iter::once("sim").chain(args.iter().copied()).map(|a| a.as_ref()).collect();
        // A bad flag accepted would bind PX4's ports and run until killed: the limit ends it.
        let (code, time, stderr) = run(&args, Duration::from_secs(10));
        println!("sim {args:?}: exit {code:?} in {time:?}; {}", first_line(&stderr));
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(flag), "{args:?}: {stderr}");
    }
}
