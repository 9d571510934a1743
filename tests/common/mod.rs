//! What the process-level tests share: the binary, mission paths, scratch directories, a
//! `swarm-exec sim` process on an ephemeral port, and headless chromium.
#![allow(dead_code)] // each test binary uses its own part

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

pub fn swarm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
}

pub fn mission_path(name: &str) -> String {
    format!("{}/mission/{name}", env!("CARGO_MANIFEST_DIR"))
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Whether the executor's log says a vehicle was sent RTL (the names of PX4's RTL_*
/// parameters, which preflight reads and may warn about, aside).
pub fn sent_rtl(stderr: &str) -> bool {
    stderr.replace("RTL_", "").contains("RTL")
}

/// A fresh directory for one test's files.
pub fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("swarm-exec-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

pub fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("nothing at {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Waits for `child` to exit, at most `wall_s` (then kills it and fails).
pub fn wait(child: &mut Child, wall_s: u64) -> ExitStatus {
    let until = Instant::now() + Duration::from_secs(wall_s);
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if Instant::now() > until {
            let _ = child.kill();
            panic!("still running after {wall_s} s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// A `swarm-exec sim` process and the ports it bound; killed on drop.
pub struct Sim {
    pub child: Child,
    /// The first vehicle's port (its network's shared socket, by default).
    pub port: u16,
    /// Each network's first vehicle's (its `sysid 1` line's) port, in network order.
    pub networks: Vec<u16>,
}

impl Sim {
    /// Starts the stub and reads its port lines, up to its ready line.
    pub fn start(args: &[&str]) -> Sim {
        let mut child = swarm().arg("sim").args(args).stdout(Stdio::piped()).spawn().expect("sim starts");
        let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
        let (mut ports, mut networks) = (Vec::new(), Vec::new());
        for line in lines.by_ref() {
            let line = line.unwrap();
            if line.starts_with("swarm-sitl ready") {
                break;
            }
            let Some(rest) = line.split("listening ").nth(1) else { continue };
            let addr: std::net::SocketAddr =
                rest.split(' ').next().and_then(|a| a.parse().ok()).unwrap_or_else(|| panic!("no address in {line:?}"));
            assert_ne!(addr.port(), 0, "the bound ephemeral port is printed");
            ports.push(addr.port());
            if line.contains(" sysid 1: listening ") {
                networks.push(addr.port());
            }
        }
        assert!(!ports.is_empty(), "sim prints its ports");
        // Keep draining stdout so the stub never blocks on a full pipe.
        std::thread::spawn(move || lines.for_each(drop));
        Sim { child, port: ports[0], networks }
    }

    /// Site-a's 10 vehicles at 10×, holding where they are on offboard loss (PX4 with
    /// COM_OBL_RC_ACT = 5), the run recorded to `record`; `extra` flags besides.
    pub fn holding(record: &std::path::Path, extra: &[&str]) -> Sim {
        let record = record.to_str().expect("a UTF-8 scratch path");
        let flags = ["--vehicles", "10", "--speedup", "10", "--offboard-loss-action", "hold", "--record", record];
        Sim::start(&[&flags[..], extra].concat())
    }

    /// The executor's `--connect` flags for every network of this stub, `NET=udpout://…`.
    pub fn connect_networks(&self) -> Vec<String> {
        (self.networks.iter().enumerate())
            .flat_map(|(k, port)| ["--connect".to_string(), format!("{k}=udpout://127.0.0.1:{port}")])
            .collect()
    }

    /// The executor's `--connect` for this stub.
    pub fn connect(&self) -> String {
        format!("udpout://127.0.0.1:{}", self.port)
    }

    /// The executor flying the example `mission` against this stub with the greedy policy at
    /// 10× (the speedup every test starts its stub with), its report to `report`.
    pub fn flight(&self, mission: &str, report: &std::path::Path) -> Command {
        let mut command = swarm();
        command
            .args(["--mission", &mission_path(mission), "--speedup", "10", "--policy", "greedy"])
            .args(["--connect", &self.connect(), "--report"])
            .arg(report);
        command
    }

    /// Stops the stub as Ctrl-C does, so that it writes its `--record`.
    pub fn stop(mut self) {
        let _ = Command::new("kill").args(["-INT", &self.child.id().to_string()]).status();
        let _ = self.child.wait();
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The browser on PATH, if any: Debian's `chromium`, or `chromium-browser` elsewhere.
pub fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| ["chromium", "chromium-browser"].map(|name| dir.join(name)))
        .find(|p| p.is_file())
}

/// Runs the browser headless on `url`, killed after two minutes (coreutils' `timeout`) so a
/// browser that hangs fails the test instead of stalling CI.
pub fn headless(browser: &std::path::Path, profile: &std::path::Path, args: &[&str], url: &str) -> Output {
    Command::new("timeout")
        .arg("120")
        .arg(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--window-size=1400,1000"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .output()
        .expect("chromium runs")
}

/// The 1400 × 1000 screenshot at `shot` shows a page: many colours and at least `min_ink` of the
/// pixels not near white, where a blank or error page has a handful of colours and hardly any ink.
pub fn assert_not_blank(shot: &std::path::Path, min_ink: f64) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(shot).expect("a screenshot")));
    let mut reader = decoder.read_info().unwrap();
    let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut pixels).unwrap();
    assert_eq!((info.width, info.height), (1400, 1000));
    let channels = info.color_type.samples();
    let pixels = &pixels[..info.buffer_size()];
    let colours: std::collections::HashSet<&[u8]> = pixels.chunks(channels).map(|p| &p[..3]).collect();
    let inked = pixels.chunks(channels).filter(|p| p[..3].iter().any(|&c| c < 235)).count();
    let share = inked as f64 / (info.width * info.height) as f64;
    assert!(colours.len() > 200, "only {} distinct colours", colours.len());
    assert!(share > min_ink, "only {:.1} % of the pixels are not near white", share * 100.0);
}
