//! The flight journal: an append-only record of one flight, from the plan before take-off to
//! the last landing, that survives the executor's own crash.
//!
//! The file is JSON lines. Line 1 is the [`Header`]: the format version, the hash of the mission
//! flown ([`mission_hash`]) and the options that decide the flight. Every later line is an
//! [`Entry`]: the mission time and one [`Record`] (a decision, an arrival, a task starting or
//! finishing, a loss, a landing …). [`read`] gives both back; a last line cut short by a crash
//! mid-write is dropped, anything else malformed is an error naming the line.
//!
//! [`JournalWriter`] writes on a thread of its own and fsyncs after every entry: a disk can take
//! milliseconds to sync, and the flight loop must never wait for one. What a `kill -9` can lose
//! is the entry being handed over at that instant, never one already on disk.
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use swarm_mission::Mission;
use swarm_rules::Seconds;

/// The journal format this code writes and reads.
pub const FORMAT_VERSION: u32 = 1;

/// Line 1 of a journal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub journal_version: u32,
    /// [`mission_hash`] of the mission flown: a journal resumes only the same mission.
    pub mission_hash: String,
    pub mission_name: Option<String>,
    pub policy: String,
    pub mode: String,
    pub seed: u64,
    /// Mission seconds per wall second (1 for real vehicles).
    pub speedup: f64,
}

impl Header {
    /// Whether a flight with header `now` may go on with this journal's flight: the same
    /// mission, policy, mode and time scale (the replay depends on all four). The error names
    /// the flag that differs.
    pub fn resumable_by(&self, now: &Header) -> Result<(), String> {
        let differs = |flag: &str, journal: &dyn std::fmt::Display, now: &dyn std::fmt::Display| {
            Err(format!("the journal's flight was flown with {flag} {journal}, not {now}"))
        };
        if self.mission_hash != now.mission_hash {
            return Err(format!(
                "the journal is of another mission (hash {}, this mission's is {})",
                self.mission_hash, now.mission_hash
            ));
        }
        if self.policy != now.policy {
            return differs("--policy", &self.policy, &now.policy);
        }
        if self.mode != now.mode {
            return differs("--mode", &self.mode, &now.mode);
        }
        if self.speedup != now.speedup {
            return differs("--speedup", &self.speedup, &now.speedup);
        }
        Ok(())
    }
}

/// One line of the journal. Vehicles are fleet indices (system id − 1), tasks are the
/// mission's task ids.
///
/// Three kinds: the *inputs* of the live simulator, in the order the flight made them (a
/// resume replays exactly these, see `crate::exec::live`); its *outputs*, the events those
/// inputs caused (a replay must reproduce them); and what happened to the flight around it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Record {
    // The flight.
    /// The plan made before take-off.
    Plan {
        predicted_makespan: Option<Seconds>,
        plan_time_ms: f64,
    },
    /// Every vehicle hovers at its layer: mission time 0, at this wall-clock time.
    Airborne {
        unix_ms: u64,
    },
    /// An executor took the flight over from this journal (`--resume`) at this wall-clock time.
    Resumed {
        unix_ms: u64,
    },
    /// The flight is being aborted (a signal or a fatal error); every vehicle returns.
    Abort {
        why: String,
    },
    /// On the ground and disarmed (seen in telemetry), at the end of the flight.
    Landed {
        vehicle: usize,
    },
    /// The executor is done with this flight.
    End {
        success: bool,
    },

    // Inputs of the live simulator.
    /// The simulator's clock moved to `t` (written only where it mattered: it fired events,
    /// or another input followed).
    Advance,
    /// The vehicle whose turn it was chose its next task, or home (`task: null`).
    Decision {
        vehicle: usize,
        task: Option<String>,
    },
    /// Free vehicles were sent home: no task was open for them.
    NothingOpen,
    /// A vehicle reached its task's slot, or home (`task: null`).
    Arrival {
        vehicle: usize,
        task: Option<String>,
    },
    /// A vehicle is out of the mission (silent, out of OFFBOARD, down while the executor was).
    Lost {
        vehicle: usize,
        why: String,
    },
    /// A lost vehicle is back: heard again, flying, taken back into OFFBOARD; or, with
    /// `from_home`, launched again from the ground (`--relaunch`).
    Rejoined {
        vehicle: usize,
        from_home: bool,
    },

    // Outputs of the live simulator.
    /// A vehicle set off for `task` (or home): its decision, or a leader's.
    Dispatched {
        vehicle: usize,
        task: Option<String>,
    },
    Waiting {
        vehicle: usize,
        task: String,
    },
    Start {
        task: String,
        members: Vec<usize>,
    },
    Finish {
        task: String,
    },
    /// A member was lost while working: the task is not done and waits for a full coalition.
    Interrupted {
        task: String,
        vehicle: usize,
    },
    /// A vehicle waited the longest wait and left the task.
    Abandoned {
        vehicle: usize,
        task: String,
    },
    /// The task can take a commitment again.
    Reopened {
        task: String,
    },
    /// A vehicle is over its home: done.
    Home {
        vehicle: usize,
    },
}

impl Record {
    /// An input of the live simulator (replayed on resume).
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            Record::Advance
                | Record::Decision { .. }
                | Record::NothingOpen
                | Record::Arrival { .. }
                | Record::Lost { .. }
                | Record::Rejoined { .. }
        )
    }

    /// An output of the live simulator (reproduced by a replay).
    pub fn is_output(&self) -> bool {
        matches!(
            self,
            Record::Dispatched { .. }
                | Record::Waiting { .. }
                | Record::Start { .. }
                | Record::Finish { .. }
                | Record::Interrupted { .. }
                | Record::Abandoned { .. }
                | Record::Reopened { .. }
                | Record::Home { .. }
        )
    }
}

/// A journal line after the header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Entry {
    /// Mission time: seconds since every vehicle hovered (0 for what precedes that).
    pub t: Seconds,
    #[serde(flatten)]
    pub record: Record,
}

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("journal {}: {err}", path.display())]
    Io { path: PathBuf, err: std::io::Error },
    #[error("journal {}, line {line}: {err}", path.display())]
    Malformed { path: PathBuf, line: usize, err: String },
    #[error("journal {} is of another mission (hash {found}, this mission's is {expected})", path.display())]
    OtherMission { path: PathBuf, found: String, expected: String },
    #[error("journal {} has format version {found}; this executor reads version {FORMAT_VERSION}", path.display())]
    Version { path: PathBuf, found: u32 },
}

/// SHA-256 of the mission as resolved (every position in local metres, the canonical JSON of
/// [`Mission::to_json_pretty`]): the same mission hashes the same however its file was laid out.
pub fn mission_hash(mission: &Mission) -> String {
    Sha256::digest(mission.to_json_pretty().as_bytes()).iter().map(|b| format!("{b:02x}")).collect()
}

/// Reads a journal: its header and entries. A last line without its newline (a crash
/// mid-write) is dropped with a warning.
pub fn read(path: &Path) -> Result<(Header, Vec<Entry>), JournalError> {
    let io = |err| JournalError::Io { path: path.to_owned(), err };
    let file = File::open(path).map_err(io)?;
    let mut lines = Vec::new();
    let mut reader = BufReader::new(file);
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).map_err(io)? == 0 {
            break;
        }
        lines.push(line);
    }
    if lines.last().is_some_and(|l| !l.ends_with('\n')) {
        tracing::warn!("journal {}: dropping its last line, cut short", path.display());
        lines.pop();
    }
    let malformed = |line: usize, err: String| JournalError::Malformed { path: path.to_owned(), line, err };
    let Some(first) = lines.first() else { return Err(malformed(1, "empty: no header".into())) };
    let header: Header = serde_json::from_str(first).map_err(|e| malformed(1, e.to_string()))?;
    if header.journal_version != FORMAT_VERSION {
        return Err(JournalError::Version { path: path.to_owned(), found: header.journal_version });
    }
    let entries = lines[1..]
        .iter()
        .enumerate()
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| malformed(i + 2, e.to_string())))
        .collect::<Result<_, _>>()?;
    Ok((header, entries))
}

/// Reads a journal to resume `mission` from: refused if it was written for another mission.
pub fn read_for(path: &Path, mission: &Mission) -> Result<(Header, Vec<Entry>), JournalError> {
    let (header, entries) = read(path)?;
    let expected = mission_hash(mission);
    if header.mission_hash != expected {
        return Err(JournalError::OtherMission { path: path.to_owned(), found: header.mission_hash, expected });
    }
    Ok((header, entries))
}

/// Appends entries to a journal file from a thread of its own, each one fsynced.
pub struct JournalWriter {
    path: PathBuf,
    tx: Option<mpsc::Sender<Entry>>,
    thread: Option<JoinHandle<Result<(), std::io::Error>>>,
}

impl JournalWriter {
    /// Starts a new journal at `path` (replacing any file there) with `header` as its first line.
    pub fn create(path: &Path, header: &Header) -> Result<JournalWriter, JournalError> {
        let io = |err| JournalError::Io { path: path.to_owned(), err };
        let mut file = File::create(path).map_err(io)?;
        let line = serde_json::to_string(header).expect("the header serialises");
        writeln!(file, "{line}").and_then(|()| file.sync_all()).map_err(io)?;
        Ok(Self::spawn(path, file))
    }

    /// Goes on appending to an existing journal (after [`read_for`] checked it).
    pub fn append(path: &Path) -> Result<JournalWriter, JournalError> {
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|err| JournalError::Io { path: path.to_owned(), err })?;
        Ok(Self::spawn(path, file))
    }

    fn spawn(path: &Path, mut file: File) -> JournalWriter {
        let (tx, rx) = mpsc::channel::<Entry>();
        let thread = std::thread::Builder::new()
            .name("journal".into())
            .spawn(move || {
                for entry in rx {
                    let line = serde_json::to_string(&entry).expect("entries serialise");
                    writeln!(file, "{line}")?;
                    file.sync_data()?;
                }
                Ok(())
            })
            .expect("the journal thread starts");
        JournalWriter { path: path.to_owned(), tx: Some(tx), thread: Some(thread) }
    }

    /// Queues one entry; never blocks. A failed disk is reported by [`JournalWriter::close`].
    pub fn record(&self, t: Seconds, record: Record) {
        if let Some(tx) = &self.tx {
            // The thread only stops on a write error, which `close` reports.
            let _ = tx.send(Entry { t, record });
        }
    }

    /// Writes what is queued and closes the file.
    pub fn close(mut self) -> Result<(), JournalError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<(), JournalError> {
        self.tx.take();
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(Err(err))) => Err(JournalError::Io { path: self.path.clone(), err }),
            Some(Err(_)) => {
                Err(JournalError::Io { path: self.path.clone(), err: std::io::Error::other("journal thread panicked") })
            }
            _ => Ok(()),
        }
    }
}

impl Drop for JournalWriter {
    fn drop(&mut self) {
        if let Err(e) = self.finish() {
            tracing::error!("{e}");
        }
    }
}

/// The journal's default path: beside the report (`R.journal.jsonl` for `R.json`), else
/// `swarm-exec-journal.jsonl` in the working directory.
pub fn default_path(report: Option<&Path>) -> PathBuf {
    match report {
        Some(r) => r.with_extension("journal.jsonl"),
        None => PathBuf::from("swarm-exec-journal.jsonl"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(hash: &str) -> Header {
        Header {
            journal_version: FORMAT_VERSION,
            mission_hash: hash.into(),
            mission_name: Some("m".into()),
            policy: "greedy".into(),
            mode: "ia".into(),
            seed: 0,
            speedup: 10.0,
        }
    }

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("swarm-exec-journal-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join("j.jsonl")
    }

    #[test]
    fn what_is_recorded_is_read_back_in_order() {
        let path = temp("roundtrip");
        let w = JournalWriter::create(&path, &header("abc")).unwrap();
        w.record(-3.0, Record::Plan { predicted_makespan: Some(120.0), plan_time_ms: 4.5 });
        w.record(0.0, Record::Decision { vehicle: 2, task: Some("crate-1".into()) });
        w.record(12.5, Record::Start { task: "crate-1".into(), members: vec![2, 0] });
        w.record(13.0, Record::Decision { vehicle: 1, task: None });
        w.close().unwrap();
        let w = JournalWriter::append(&path).unwrap();
        w.record(20.0, Record::Interrupted { task: "crate-1".into(), vehicle: 0 });
        drop(w);
        let (h, entries) = read(&path).unwrap();
        assert_eq!(h, header("abc"));
        let events: Vec<&Record> = entries.iter().map(|e| &e.record).collect();
        assert_eq!(entries.len(), 5);
        assert_eq!(events[1], &Record::Decision { vehicle: 2, task: Some("crate-1".into()) });
        assert_eq!(events[3], &Record::Decision { vehicle: 1, task: None });
        assert_eq!(entries[4].t, 20.0);
        assert_eq!(events[4], &Record::Interrupted { task: "crate-1".into(), vehicle: 0 });
    }

    #[test]
    fn a_line_cut_short_by_a_crash_is_dropped_but_other_damage_is_an_error() {
        let path = temp("cut");
        let w = JournalWriter::create(&path, &header("abc")).unwrap();
        w.record(1.0, Record::Landed { vehicle: 0 });
        w.close().unwrap();
        let mut f = OpenOptions::new().append(true).open(&path).unwrap();
        write!(f, "{{\"t\":2.0,\"event\":\"lan").unwrap();
        let (_, entries) = read(&path).unwrap();
        assert_eq!(entries.len(), 1);
        writeln!(f).unwrap();
        let err = read(&path).unwrap_err().to_string();
        assert!(err.contains("line 3"), "{err}");
    }

    #[test]
    fn a_journal_of_another_mission_is_refused() {
        let mission = swarm_mission::parse(
            r#"{"version":1,"fleet":{"size":2,"speed_mps":1},"depot":{"x":0,"y":0},"tasks":[{"id":"a","x":1,"y":0,"requirement":1,"duration_s":1}]}"#
        )
        .unwrap();
        let path = temp("other");
        JournalWriter::create(&path, &header("not-this-one")).unwrap().close().unwrap();
        let err = read_for(&path, &mission).unwrap_err();
        assert!(matches!(err, JournalError::OtherMission { .. }), "{err}");
        JournalWriter::create(&path, &header(&mission_hash(&mission))).unwrap().close().unwrap();
        assert!(read_for(&path, &mission).is_ok());
    }

    #[test]
    fn the_hash_ignores_layout_but_not_content() {
        let parse = |s: &str| swarm_mission::parse(s).unwrap();
        let a = parse(r#"{"version":1,"fleet":{"size":2,"speed_mps":1},"depot":{"x":0,"y":0},"tasks":[]}"#);
        let b = parse("{\n  \"version\": 1, \"depot\": {\"y\": 0, \"x\": 0},\n \"fleet\": {\"speed_mps\": 1, \"size\": 2}, \"tasks\": []}");
        let c = parse(r#"{"version":1,"fleet":{"size":3,"speed_mps":1},"depot":{"x":0,"y":0},"tasks":[]}"#);
        assert_eq!(mission_hash(&a), mission_hash(&b));
        assert_ne!(mission_hash(&a), mission_hash(&c));
        assert_eq!(mission_hash(&a).len(), 64);
    }

    #[test]
    fn the_default_path_sits_beside_the_report() {
        assert_eq!(default_path(Some(Path::new("out/r.json"))), PathBuf::from("out/r.journal.jsonl"));
        assert_eq!(default_path(None), PathBuf::from("swarm-exec-journal.jsonl"));
    }
}
