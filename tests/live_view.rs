//! The live view (`--serve`) of a dry run, over real HTTP: the current frame, the event stream
//! at ≥ 2 Hz, and the page in headless chromium (when installed) with every task and vehicle,
//! the vehicles moving between two loads. Then an interrupt: the view shows the landing, and
//! the flight ends as every abort does.
mod common;

use common::{mission_path, scratch, swarm, wait};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Reads `path` from the server for at most `for_wall`: the response body (everything after
/// the headers) as far as it came.
fn get(addr: SocketAddr, path: &str, for_wall: Duration) -> String {
    let mut stream = TcpStream::connect(addr).expect("the live view accepts");
    stream.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    write!(stream, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let (mut response, mut buf, until) = (Vec::new(), [0u8; 65_536], Instant::now() + for_wall);
    while Instant::now() < until {
        match stream.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => response.extend_from_slice(&buf[..n]),
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => panic!("{e}"),
        }
    }
    let text = String::from_utf8_lossy(&response).into_owned();
    assert!(text.starts_with("HTTP/1.1 200"), "{path}: {}", text.lines().next().unwrap_or(""));
    text.split_once("\r\n\r\n").map(|(_, body)| body.to_string()).unwrap_or_default()
}

fn frame(addr: SocketAddr) -> serde_json::Value {
    serde_json::from_str(&get(addr, "/frame", Duration::from_secs(5))).expect("a JSON frame")
}

/// Every vehicle's position in `frame`.
fn positions(frame: &serde_json::Value) -> Vec<(f64, f64)> {
    let vehicles = frame["vehicles"].as_array().unwrap();
    vehicles.iter().map(|v| (v["x"].as_f64().unwrap(), v["y"].as_f64().unwrap())).collect()
}

#[test]
fn the_live_view_follows_a_dry_run_in_a_browser() {
    let dir = scratch("live-view");
    let report = dir.join("report.json");
    let mut child = swarm()
        .args(["--mission", &mission_path("site-a.json"), "--dry-run", "--speedup", "5", "--policy", "greedy"])
        .args(["--serve", "127.0.0.1:0", "--report"])
        .arg(&report)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the executor starts");
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let url = lines
        .by_ref()
        .map_while(Result::ok)
        .find_map(|line| line.strip_prefix("live view: ").map(str::to_string))
        .expect("the executor says where the live view is");
    // Keep draining stderr so the executor never blocks on a full pipe.
    std::thread::spawn(move || lines.for_each(drop));
    let addr: SocketAddr = url.trim_start_matches("http://").trim_end_matches('/').parse().unwrap();

    // Flying: wait until the mission clock runs (take-off done), then two frames 1 s apart.
    let until = Instant::now() + Duration::from_secs(60);
    while frame(addr)["t"].as_f64().unwrap() < 5.0 {
        assert!(Instant::now() < until, "the mission never started");
        std::thread::sleep(Duration::from_millis(200));
    }
    let first = frame(addr);
    std::thread::sleep(Duration::from_secs(1));
    let second = frame(addr);
    assert_eq!((first["tasks"].as_array().unwrap().len(), first["vehicles"].as_array().unwrap().len()), (20, 10));
    assert!(second["t"].as_f64() > first["t"].as_f64());
    assert_ne!(positions(&first), positions(&second), "the vehicles move");

    let events = get(addr, "/events", Duration::from_millis(1600));
    let frames = events.lines().filter(|l| l.starts_with("data: {")).count();
    assert!(frames >= 4, "{frames} frames in 1.6 s (at least 2 Hz wanted)");

    if let Some(browser) = common::chromium() {
        let profile = dir.join("profile");
        let dom = |_: u8| {
            let out = common::headless(&browser, &profile, &["--dump-dom"], &url);
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            String::from_utf8_lossy(&out.stdout).into_owned()
        };
        let (a, b) = (dom(1), {
            std::thread::sleep(Duration::from_secs(2));
            dom(2)
        });
        for page in [&a, &b] {
            for k in 0..20 {
                assert!(page.contains(&format!("id=\"task-{k}\"")) && page.contains(&format!("id=\"task-row-{k}\"")));
            }
            for v in 0..10 {
                assert!(
                    page.contains(&format!("id=\"vehicle-{v}\"")) && page.contains(&format!("id=\"vehicle-row-{v}\""))
                );
            }
        }
        // The script drew each load's frame into the vehicle table: the positions changed.
        let table =
            |page: &str| page.split("id=\"vehicle-row-0\"").nth(1).map(|s| s[..s.find("</tr>").unwrap()].to_string());
        assert_ne!(table(&a), table(&b), "vehicle 0's row did not change between two loads 2 s apart");
        assert!(!a.contains("waiting for the first frame"), "the script did not run");
        let shot = dir.join("live.png");
        let out = common::headless(&browser, &profile, &[&format!("--screenshot={}", shot.display())], &url);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        // A sparser page than the report (a map and two tables): less ink.
        common::assert_not_blank(&shot, 0.015);
        if let Some(out) = std::env::var_os("SWARM_EXEC_LIVE_SCREENSHOT") {
            std::fs::copy(&shot, out).unwrap();
        }
    } else {
        let _ = writeln!(std::io::stderr(), "SKIPPED the browser part: no chromium on PATH (.ci/run installs it)");
    }

    // An interrupt: the view says the fleet is landing, and the flight ends as an abort.
    Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    let until = Instant::now() + Duration::from_secs(30);
    while frame(addr)["over"] != true {
        assert!(Instant::now() < until, "the live view never showed the landing");
        std::thread::sleep(Duration::from_millis(200));
    }
    let status = wait(&mut child, 180);
    assert_eq!(status.code(), Some(1), "an interrupted flight exits 1");
    let r = common::read_json(&report);
    assert_eq!(r["interrupted"], true);
    assert_eq!(r["vehicles_landed"], 10);
}
