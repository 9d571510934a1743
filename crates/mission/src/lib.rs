//! swarm-mission: the mission file, what the swarm has to do, where, and with how many vehicles.
//!
//! It owns the in-memory [`Mission`] (every position already in local metres), the errors of
//! reading one ([`MissionError`], each naming the field), and the entry points [`load`], [`parse`]
//! and [`Mission::to_json_pretty`]. The version-1 JSON file format and its validation live in
//! `file`; GeoJSON missions (a FeatureCollection read as that format) in [`self::geojson`].
//! Positions are `swarm_geo::Enu` on the ground (`up` = 0) of the mission frame, tangent to
//! WGS-84 at the mission's origin (`swarm_geo::LocalFrame`).
//!
//! It does not own the allocation problem a mission poses nor the random missions of the
//! paper's distribution (both belong to the rules); it knows nothing of planning or flying. The format is documented in `mission/schema.json`;
//! `mission/*.json` are example missions:
//!
//! - `site-a.json`: a realistic site around PX4 SITL's default home, 10 vehicles, 20 tasks.
//! - `small.json`: 3 vehicles, 4 tasks, one of them given by lat/lon.
//! - `paper-n10-m20.json`: a benchmark instance in the paper's units (a 1 m square, 0.2 m/s),
//!   drawn uniformly at random, rounded to 4 decimals: depot and task positions in [0, 1]²,
//!   requirements in 1..=5, durations in [0, 5] s. It came from this (then laid out one task
//!   per line):
//!
//!   ```text
//!   python3 -c 'import json,random as r;r.seed(0);u=lambda a,b:round(r.uniform(a,b),4);d={"x":u(0,1),"y":u(0,1)};print(json.dumps({"version":1,"name":"paper-n10-m20","fleet":{"size":10,"speed_mps":0.2},"depot":d,"tasks":[{"id":f"t{i}","x":u(0,1),"y":u(0,1),"requirement":r.randint(1,5),"duration_s":u(0,5)} for i in range(20)]}))'
//!   ```
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use swarm_geo::{Enu, Geodetic, LocalFrame};

mod file;
pub mod geojson;

/// The vehicles, all alike.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fleet {
    pub size: usize,
    pub speed_mps: f64,
    pub altitude_m: Option<f64>,
}

/// A job at one place that needs `requirement` vehicles there together for `duration_s` seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub id: String,
    pub pos: Enu,
    pub requirement: usize,
    pub duration_s: f64,
}

/// A validated mission, every position resolved to the local ENU frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub name: Option<String>,
    pub origin: Option<Geodetic>,
    pub fleet: Fleet,
    pub depot: Enu,
    pub max_wait_s: Option<f64>,
    pub tasks: Vec<Task>,
}

/// Why a mission could not be read. Every message names the field it is about (as a path
/// like `tasks[3].requirement`) or, for malformed JSON, the line and column. Text taken from
/// the file is shown with control characters escaped and long runs cut (see [`for_terminal`]).
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// The file could not be read: missing, unreadable, or not UTF-8.
    #[error("cannot read mission file {}: {err}", for_terminal(&path.display().to_string()))]
    Read { path: PathBuf, err: std::io::Error },
    /// The file is larger than any mission within the bounds needs.
    #[error("mission file {} has {bytes} bytes; at most {MAX_FILE_BYTES}", for_terminal(&path.display().to_string()))]
    TooLarge { path: PathBuf, bytes: u64 },
    /// The text is empty or only whitespace.
    #[error("the mission file is empty; expected a JSON object")]
    Empty,
    /// Not well-formed JSON, including numbers beyond f64's range. serde_json's message ends
    /// with the line and column; `path` is where in the mission the parser was, when known.
    #[error("JSON syntax error{}: {}", in_field(path), for_terminal(&err.to_string()))]
    Syntax { path: Option<String>, err: serde_json::Error },
    /// Well-formed JSON that does not fit the format: a wrong type, a missing, unknown or
    /// repeated field. `path` is `None` for the top-level object.
    #[error("{}{}", field_prefix(path), for_terminal(&err.to_string()))]
    Format { path: Option<String>, err: serde_json::Error },
    /// `version` is not one this build reads.
    #[error(
        "version: unsupported mission file version {}; this build reads version {}",
        for_terminal(&found.to_string()),
        file::VERSION
    )]
    UnsupportedVersion { found: serde_json::Value },
    /// A value of the right type that breaks a rule, e.g. a requirement above the fleet size.
    #[error("{path}: {msg}")]
    Invalid { path: String, msg: String },
    /// Two tasks share an id; `first` and `second` are their indices in `tasks`.
    #[error("tasks[{second}].id: duplicate task id `{id}`, already used by tasks[{first}]")]
    DuplicateTaskId { id: String, first: usize, second: usize },
}

fn in_field(path: &Option<String>) -> String {
    path.as_ref().map(|p| format!(" in {}", for_terminal(p))).unwrap_or_default()
}

fn field_prefix(path: &Option<String>) -> String {
    path.as_ref().map(|p| format!("{}: ", for_terminal(p))).unwrap_or_default()
}

/// Characters of file-derived text an error message shows; longer text keeps its head and
/// tail (where serde_json puts the line and column).
const MAX_MESSAGE_CHARS: usize = 240;

/// `s` safe to print: control characters (ANSI escapes included) escaped as `\u{1b}`, and
/// cut in the middle when longer than [`MAX_MESSAGE_CHARS`] (serde repeats a huge string
/// value whole).
fn for_terminal(s: &str) -> String {
    let mut escaped = Vec::with_capacity(s.len());
    for c in s.chars() {
        if c.is_control() {
            escaped.extend(c.escape_default());
        } else {
            escaped.push(c);
        }
    }
    if escaped.len() <= MAX_MESSAGE_CHARS {
        return escaped.into_iter().collect();
    }
    let (head, tail) = (MAX_MESSAGE_CHARS - 60, 60);
    let cut = escaped.len() - head - tail;
    let mut out: String = escaped[..head].iter().collect();
    out += &format!(" …({cut} characters)… ");
    out.extend(&escaped[escaped.len() - tail..]);
    out
}

/// Largest mission file read: a mission of [`file::MAX_TASKS`] tasks takes a few MB.
pub const MAX_FILE_BYTES: u64 = 16 << 20;

/// Reads, parses and validates the mission file at `path`.
pub fn load(path: &Path) -> Result<Mission, MissionError> {
    use std::io::Read;
    let read_err = |err| MissionError::Read { path: path.to_path_buf(), err };
    let file = std::fs::File::open(path).map_err(read_err)?;
    let mut text = String::new();
    // One byte more than allowed tells a file at the limit from one beyond it.
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text).map_err(read_err)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        let bytes = std::fs::metadata(path).map_or(text.len() as u64, |m| m.len());
        return Err(MissionError::TooLarge { path: path.to_path_buf(), bytes });
    }
    parse(&text)
}

/// Parses and validates a mission from version-1 JSON text, or from a GeoJSON FeatureCollection
/// ([`self::geojson`]).
pub fn parse(text: &str) -> Result<Mission, MissionError> {
    if self::geojson::is_feature_collection(text) {
        return self::geojson::parse(text);
    }
    file::validate(file::deserialize(text)?)
}

impl Mission {
    /// The geodetic anchor of the mission frame: its origin, or PX4 SITL's default home (where a
    /// dry run flies a mission that names none).
    pub fn frame_origin(&self) -> Geodetic {
        self.origin.unwrap_or(Geodetic::PX4_SITL_HOME)
    }

    /// The mission frame, tangent to WGS-84 at [`Mission::frame_origin`].
    pub fn frame(&self) -> LocalFrame {
        LocalFrame::new(self.frame_origin())
    }

    /// The mission as a version-1 file, pretty-printed. Positions are written as local x/y
    /// (points read as lat/lon come out converted); [`parse`] reads it back to an equal mission.
    pub fn to_json_pretty(&self) -> String {
        serde_json::to_string_pretty(&file::to_raw(self)).expect("plain structs with string keys always serialize")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    /// A small valid mission that each error test breaks in one place (shared with
    /// tests/hostile_missions.rs).
    fn valid() -> Value {
        serde_json::from_str(include_str!("../../../tests/fixtures/valid-mission.json")).unwrap()
    }

    /// The error message for `mission`, which must fail to parse.
    fn error(mission: &Value) -> String {
        match parse(&mission.to_string()) {
            Ok(m) => panic!("expected an error, parsed {m:?}"),
            Err(e) => e.to_string(),
        }
    }

    /// `valid()` with `change` applied must fail with a message containing every one of `want`.
    fn assert_error(change: impl FnOnce(&mut Value), want: &[&str]) {
        let mut mission = valid();
        change(&mut mission);
        let msg = error(&mission);
        for w in want {
            assert!(msg.contains(w), "message {msg:?} lacks {w:?}");
        }
    }

    fn example(name: &str) -> Mission {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../mission").join(name);
        load(&path).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    #[test]
    fn valid_mission_parses() {
        let m = parse(&valid().to_string()).unwrap();
        assert_eq!(m.name.as_deref(), Some("valid"));
        assert_eq!(m.fleet, Fleet { size: 3, speed_mps: 5.0, altitude_m: Some(15.0) });
        assert_eq!(m.max_wait_s, Some(60.0));
        assert_eq!(m.tasks.len(), 3);
        assert_eq!(m.tasks[0].pos, Enu::ground(120.0, 40.0));
        assert_eq!((m.tasks[0].requirement, m.tasks[0].duration_s), (3, 30.0));
    }

    #[test]
    fn optional_fields_can_be_left_out() {
        let m = parse(
            r#"{"version": 1, "fleet": {"size": 1, "speed_mps": 1.0},
                "depot": {"x": 0, "y": 0}, "tasks": []}"#,
        )
        .unwrap();
        assert_eq!((m.name, m.origin, m.fleet.altitude_m, m.max_wait_s), (None, None, None, None));
        assert!(m.tasks.is_empty());
    }

    #[test]
    fn lat_lon_point_is_converted_to_local_metres() {
        let m = parse(&valid().to_string()).unwrap();
        let origin = m.origin.unwrap();
        let enu = LocalFrame::new(origin).to_enu(Geodetic::new(47.398, 8.546, origin.alt_m));
        assert_eq!(m.tasks[2].pos, enu.horizontal());
        // 0.000258° north and 0.000406° east of the origin.
        assert!((m.tasks[2].pos.east() - 30.65).abs() < 0.01, "{:?}", m.tasks[2].pos);
        assert!((m.tasks[2].pos.north() - 28.69).abs() < 0.01, "{:?}", m.tasks[2].pos);
    }

    #[test]
    fn examples_load() {
        let site = example("site-a.json");
        assert_eq!((site.fleet.size, site.tasks.len()), (10, 20));
        assert_eq!(site.origin, Some(Geodetic::PX4_SITL_HOME));
        let small = example("small.json");
        assert_eq!((small.fleet.size, small.tasks.len()), (3, 4));
        let paper = example("paper-n10-m20.json");
        assert_eq!((paper.fleet.size, paper.tasks.len(), paper.fleet.speed_mps), (10, 20, 0.2));
        assert!(paper.tasks.iter().all(|t| (0.0..=1.0).contains(&t.pos.east())
            && (0.0..=1.0).contains(&t.pos.north())
            && (1..=5).contains(&t.requirement)
            && (0.0..=5.0).contains(&t.duration_s)));
    }

    #[test]
    fn to_json_pretty_round_trips() {
        let missions = [
            parse(&valid().to_string()).unwrap(),
            example("site-a.json"),
            example("small.json"),
            example("paper-n10-m20.json"),
        ];
        for m in missions {
            let text = m.to_json_pretty();
            assert_eq!(parse(&text).unwrap(), m, "{text}");
            // Points go out as local x/y: the only lat is the origin's.
            assert!(text.matches("\"lat\"").count() <= 1, "{text}");
        }
    }

    #[test]
    fn empty_task_list_is_valid() {
        let mut m = valid();
        m["tasks"] = json!([]);
        assert!(parse(&m.to_string()).unwrap().tasks.is_empty());
    }

    #[test]
    fn version_is_required_and_must_be_1() {
        assert_error(|m| drop(m.as_object_mut().unwrap().remove("version")), &["missing field `version`"]);
        for v in [json!(2), json!(0), json!("1"), json!(1.5)] {
            assert_error(|m| m["version"] = v.clone(), &["version: unsupported", "reads version 1"]);
        }
    }

    #[test]
    fn other_version_is_reported_before_fields_it_may_add() {
        assert_error(
            |m| {
                m["version"] = json!(2);
                m["tasks"][0]["priority"] = json!(7);
            },
            &["unsupported mission file version 2"],
        );
    }

    #[test]
    fn unknown_fields_are_rejected_everywhere() {
        assert_error(|m| m["colour"] = json!("red"), &["colour: unknown field `colour`"]);
        assert_error(|m| m["origin"]["height"] = json!(1), &["origin.height: unknown field"]);
        assert_error(|m| m["fleet"]["kind"] = json!("quad"), &["fleet.kind: unknown field"]);
        assert_error(|m| m["depot"]["z"] = json!(0), &["depot.z: unknown field"]);
        assert_error(|m| m["tasks"][1]["prio"] = json!(1), &["tasks[1].prio: unknown field"]);
    }

    #[test]
    fn missing_and_mistyped_fields_name_their_path() {
        assert_error(|m| drop(m.as_object_mut().unwrap().remove("fleet")), &["missing field `fleet`"]);
        assert_error(
            |m| drop(m["tasks"][1].as_object_mut().unwrap().remove("duration_s")),
            &["tasks[1]: missing field `duration_s`"],
        );
        assert_error(|m| m["fleet"]["size"] = json!("ten"), &["fleet.size: invalid type", "line 1 column"]);
        assert_error(|m| m["tasks"][0]["requirement"] = json!(-1), &["tasks[0].requirement: invalid value"]);
        assert_error(|m| m["tasks"][0]["requirement"] = json!(2.5), &["tasks[0].requirement: invalid type"]);
        assert_error(|m| m["tasks"][2]["id"] = json!(3), &["tasks[2].id: invalid type"]);
    }

    #[test]
    fn duplicate_task_ids_name_the_id_and_both_indices() {
        assert_error(|m| m["tasks"][2]["id"] = json!("crate-1"), &["tasks[2].id", "`crate-1`", "tasks[0]"]);
    }

    #[test]
    fn empty_task_id_is_rejected() {
        assert_error(|m| m["tasks"][1]["id"] = json!(""), &["tasks[1].id: task id is empty"]);
        assert_error(|m| m["tasks"][1]["id"] = json!("  "), &["tasks[1].id: task id is empty"]);
    }

    #[test]
    fn requirement_must_be_between_1_and_fleet_size() {
        assert_error(|m| m["tasks"][1]["requirement"] = json!(0), &["tasks[1].requirement", "outside 1..=3"]);
        assert_error(|m| m["tasks"][0]["requirement"] = json!(4), &["tasks[0].requirement", "requirement 4"]);
    }

    #[test]
    fn numbers_out_of_range_are_rejected() {
        assert_error(|m| m["tasks"][0]["duration_s"] = json!(-1.0), &["tasks[0].duration_s: -1 must not be negative"]);
        assert_error(|m| m["max_wait_s"] = json!(-5), &["max_wait_s"]);
        assert_error(|m| m["fleet"]["speed_mps"] = json!(0), &["fleet.speed_mps", "greater than 0"]);
        assert_error(|m| m["fleet"]["speed_mps"] = json!(-2.0), &["fleet.speed_mps"]);
        assert_error(|m| m["fleet"]["altitude_m"] = json!(0), &["fleet.altitude_m"]);
        assert_error(|m| m["fleet"]["size"] = json!(0), &["fleet.size", "at least 1"]);
        assert_error(|m| m["origin"]["lat"] = json!(91), &["origin.lat", "outside [-90, 90]"]);
        assert_error(|m| m["origin"]["lon"] = json!(-180.5), &["origin.lon", "outside [-180, 180]"]);
        assert_error(|m| m["tasks"][2]["lat"] = json!(-90.1), &["tasks[2].lat"]);
        assert_error(|m| m["tasks"][2]["lon"] = json!(181), &["tasks[2].lon"]);
    }

    #[test]
    fn values_beyond_what_can_be_flown_are_rejected() {
        let far = 50_001.0;
        assert_error(|m| m["tasks"][0]["x"] = json!(far), &["tasks[0]: 50001 m from the depot"]);
        // 1000 km north of the origin.
        assert_error(|m| m["tasks"][2]["lat"] = json!(56.4), &["tasks[2]:", "from the depot"]);
        assert_error(
            |m| m["depot"] = json!({"x": 500_000.0, "y": 500_000.0}),
            &["depot: 707107 m from the local frame's origin"],
        );
        assert_error(|m| m["fleet"]["speed_mps"] = json!(100.5), &["fleet.speed_mps: 100.5 is above 100"]);
        assert_error(|m| m["fleet"]["speed_mps"] = json!(1e308), &["fleet.speed_mps: 1e308 is above 100"]);
        assert_error(|m| m["fleet"]["altitude_m"] = json!(120.1), &["fleet.altitude_m: 120.1 is above 120"]);
        assert_error(|m| m["fleet"]["altitude_m"] = json!(1e6), &["fleet.altitude_m"]);
        assert_error(|m| m["tasks"][0]["duration_s"] = json!(86_401), &["tasks[0].duration_s: 86401 is above 86400"]);
        assert_error(|m| m["max_wait_s"] = json!(1e-9), &["max_wait_s: 1e-9 is below 0.1 s"]);
        assert_error(|m| m["max_wait_s"] = json!(90_000), &["max_wait_s: 90000 is above 86400"]);
        assert_error(|m| m["fleet"]["size"] = json!(254 * 16 + 1), &["fleet.size: 4065 vehicles; at most 4064"]);
        assert_error(|m| m["fleet"]["size"] = json!(1_000_000_000u64), &["fleet.size"]);
        assert_error(|m| m["origin"]["alt_m"] = json!(1e308), &["origin.alt_m"]);
        let tasks: Vec<Value> = (0..=file::MAX_TASKS)
            .map(|i| json!({"id": format!("t{i}"), "x": 1.0, "y": 1.0, "requirement": 1, "duration_s": 1.0}))
            .collect();
        assert_error(|m| m["tasks"] = json!(tasks), &["tasks: 10001 tasks; at most 10000"]);
        // At the bounds, all is well; 0 means no limit on waiting.
        let mut m = valid();
        m["fleet"]["speed_mps"] = json!(100);
        m["fleet"]["altitude_m"] = json!(120);
        m["tasks"][0]["x"] = json!(50_000.0);
        m["tasks"][0]["y"] = json!(0.0);
        m["tasks"][0]["duration_s"] = json!(86_400);
        m["max_wait_s"] = json!(0);
        assert_eq!(parse(&m.to_string()).unwrap().max_wait_s, None);
        m["max_wait_s"] = json!(0.1);
        assert_eq!(parse(&m.to_string()).unwrap().max_wait_s, Some(0.1));
    }

    #[test]
    fn control_characters_are_rejected_and_never_echoed_raw() {
        for id in ["\u{1b}[31mred", "two\nlines", "nul\u{0}"] {
            let msg = error(&{
                let mut m = valid();
                m["tasks"][1]["id"] = json!(id);
                m
            });
            assert!(msg.starts_with("tasks[1].id: ") && msg.contains("control characters"), "{msg}");
            assert!(!msg.chars().any(char::is_control), "{msg:?}");
        }
        assert_error(|m| m["name"] = json!("\u{7}bell"), &["name: ", "control characters"]);
        assert_error(|m| m["tasks"][0]["id"] = json!("x".repeat(129)), &["tasks[0].id: 129 characters; at most 128"]);
        // serde's own messages quote the input: an unknown field or a wrong-typed string.
        for change in [
            Box::new(|m: &mut Value| m["\u{1b}[2J"] = json!(1)) as Box<dyn Fn(&mut Value)>,
            Box::new(|m: &mut Value| m["fleet"]["speed_mps"] = json!(format!("\u{1b}[2J{}", "x".repeat(100_000)))),
            Box::new(|m: &mut Value| m["version"] = json!(format!("\u{1b}{}", "9".repeat(100_000)))),
        ] {
            let mut m = valid();
            change(&mut m);
            let msg = error(&m);
            assert!(!msg.chars().any(char::is_control), "{msg:?}");
            assert!(msg.len() < 400, "{} characters", msg.len());
        }
    }

    #[test]
    fn oversized_files_are_refused_before_parsing() {
        let path = std::env::temp_dir().join(format!("swarm-exec-huge-{}.json", std::process::id()));
        std::fs::write(&path, " ".repeat(MAX_FILE_BYTES as usize + 1)).unwrap();
        let result = load(&path);
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(result, Err(MissionError::TooLarge { .. })), "{result:?}");
    }

    #[test]
    fn infinite_numbers_are_rejected_with_their_field() {
        // serde_json refuses numbers beyond f64's range instead of reading them as infinity.
        let text = valid().to_string().replace("\"duration_s\":30.0", "\"duration_s\":1e999");
        let msg = parse(&text).unwrap_err().to_string();
        assert!(msg.contains("tasks[0].duration_s") && msg.contains("number out of range"), "{msg}");
    }

    #[test]
    fn lat_lon_needs_an_origin() {
        assert_error(
            |m| drop(m.as_object_mut().unwrap().remove("origin")),
            &["tasks[2]: lat/lon given but the mission has no `origin`"],
        );
    }

    #[test]
    fn a_point_needs_exactly_one_of_x_y_and_lat_lon() {
        assert_error(|m| m["tasks"][0]["lat"] = json!(47.4), &["tasks[0]: give either x/y or lat/lon, not both"]);
        assert_error(
            |m| m["depot"] = json!({"x": 0, "y": 0, "lat": 47.4, "lon": 8.5}),
            &["depot: give either x/y or lat/lon"],
        );
        assert_error(|m| m["depot"] = json!({}), &["depot: no position"]);
        assert_error(|m| m["depot"] = json!({"x": 1.0}), &["depot.y: missing"]);
        assert_error(|m| m["depot"] = json!({"y": 1.0}), &["depot.x: missing"]);
        assert_error(|m| drop(m["tasks"][2].as_object_mut().unwrap().remove("lon")), &["tasks[2].lon: missing"]);
        assert_error(|m| drop(m["tasks"][2].as_object_mut().unwrap().remove("lat")), &["tasks[2].lat: missing"]);
    }

    #[test]
    fn missing_file_names_the_path() {
        let path = Path::new("/nonexistent/swarm-exec/mission.json");
        let err = load(path).unwrap_err();
        assert!(matches!(err, MissionError::Read { .. }), "{err:?}");
        assert!(err.to_string().contains("/nonexistent/swarm-exec/mission.json"), "{err}");
    }

    #[test]
    fn empty_file_is_reported_as_empty() {
        let path = std::env::temp_dir().join(format!("swarm-exec-empty-{}.json", std::process::id()));
        std::fs::write(&path, "\n  \n").unwrap();
        let result = load(&path);
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(result, Err(MissionError::Empty)), "{result:?}");
        assert!(matches!(parse(""), Err(MissionError::Empty)));
    }

    #[test]
    fn json_syntax_errors_give_line_and_column() {
        // Line 3 lacks the comma after the fleet object.
        let text = "{\n  \"version\": 1,\n  \"fleet\": {\"size\": 1, \"speed_mps\": 1.0}\n  \"depot\": {}\n}";
        let err = parse(text).unwrap_err();
        let MissionError::Syntax { err: json, .. } = &err else { panic!("{err:?}") };
        assert_eq!((json.line(), json.column()), (4, 3));
        let msg = err.to_string();
        assert!(msg.starts_with("JSON syntax error") && msg.contains("line 4 column 3"), "{msg}");

        // A missing closing brace: the parser is inside tasks[0] but before any key.
        let unclosed = r#"{"version": 1, "fleet": {"size": 1, "speed_mps": 1.0}, "depot": {"x": 0, "y": 0},
            "tasks": [{"id": "a", "x": 0, "y": 0, "requirement": 1, "duration_s": 1.0, {"id": "b"}]}"#;
        let msg = parse(unclosed).unwrap_err().to_string();
        assert!(msg.starts_with("JSON syntax error in tasks[0]: key must be a string"), "{msg}");

        let truncated = parse("{\"version\": 1,").unwrap_err();
        assert!(truncated.to_string().contains("line 1 column 14"), "{truncated}");
        let trailing = parse(&format!("{} {{}}", valid())).unwrap_err();
        assert!(trailing.to_string().contains("trailing characters"), "{trailing}");
    }
}
