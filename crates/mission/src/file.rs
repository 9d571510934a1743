//! The version-1 mission file format: serde structs that mirror the JSON exactly, the
//! validation that turns them into a [`Mission`], and the way back for writing.
//!
//! Deserializing only checks shapes and types (with `deny_unknown_fields` everywhere); every
//! rule about values lives in [`validate`], so each error can name the field it is about.
use super::{Fleet, Mission, MissionError, Task};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use swarm_geo::{Enu, Geodetic, LocalFrame};

/// The only file format version this build reads and writes.
pub const VERSION: u64 = 1;

// Bounds on what can be flown (and planned in bounded time). Each is checked in `validate`.

/// Farthest a task may be from the depot, and the depot from the frame's origin, m.
pub const MAX_RANGE_M: f64 = 50_000.0;
/// Fastest cruise speed, m/s.
pub const MAX_SPEED_MPS: f64 = 100.0;
/// Highest flight altitude above the origin, m: the usual 120 m ceiling for drones (EU open
/// category, US Part 107 ~400 ft).
pub const MAX_ALTITUDE_M: f64 = 120.0;
/// Longest task duration and `max_wait_s`: 24 h.
pub const MAX_DURATION_S: f64 = 86_400.0;
/// Shortest `max_wait_s` other than 0 (no limit): shorter waits only make vehicles leave and
/// come back in a loop.
pub const MIN_MAX_WAIT_S: f64 = 0.1;
/// Most tasks in one mission.
pub const MAX_TASKS: usize = 10_000;
/// Most vehicles: 254 usable MAVLink system ids per network (1..=254; 255 is conventionally
/// the ground station's), on at most 16 networks.
pub const MAX_FLEET: usize = 254 * 16;
/// Longest task id and mission name, in characters.
pub const MAX_NAME_CHARS: usize = 128;
/// Lowest and highest origin altitude above the ellipsoid, m (the Dead Sea shore and Everest,
/// with a margin).
pub const ORIGIN_ALT_RANGE_M: (f64, f64) = (-1_000.0, 10_000.0);

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMission {
    // Kept as any JSON value so that every wrong version, `2` or `"1"` alike, gets the same
    // "unsupported version" message.
    version: serde_json::Value,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    origin: Option<RawOrigin>,
    fleet: RawFleet,
    depot: RawPoint,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    max_wait_s: Option<f64>,
    tasks: Vec<RawTask>,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOrigin {
    lat: f64,
    lon: f64,
    alt_m: f64,
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFleet {
    size: usize,
    speed_mps: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    altitude_m: Option<f64>,
}

/// A position as written: local `x`/`y` or geodetic `lat`/`lon`; validation demands exactly one pair.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lat: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lon: Option<f64>,
}

// The position fields are spelled out rather than a flattened `RawPoint`, because serde's
// `flatten` does not work together with `deny_unknown_fields`.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTask {
    id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lat: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    lon: Option<f64>,
    requirement: usize,
    duration_s: f64,
}

/// Only the version, read leniently, so that a file of another version is reported as such
/// rather than by whichever of its fields this version does not know.
#[derive(Deserialize)]
struct VersionProbe {
    version: Option<serde_json::Value>,
}

/// JSON text → raw structs. Serde errors keep the path of the offending value.
pub(super) fn deserialize(text: &str) -> Result<RawMission, MissionError> {
    if text.trim().is_empty() {
        return Err(MissionError::Empty);
    }
    let de = &mut serde_json::Deserializer::from_str(text);
    let raw = serde_path_to_error::deserialize(&mut *de)
        .map_err(|e| located(e, || serde_json::from_str::<VersionProbe>(text).ok()))?;
    // Anything after the mission object, e.g. a second object pasted below the first.
    de.end().map_err(|err| MissionError::Syntax { path: None, err })?;
    Ok(raw)
}

/// A version-1 mission built as a JSON value (from a GeoJSON collection) → raw structs.
pub(super) fn from_value(value: serde_json::Value) -> Result<RawMission, MissionError> {
    let probe = serde_json::from_value::<VersionProbe>(value.clone()).ok();
    serde_path_to_error::deserialize(value).map_err(|e| located(e, || probe))
}

/// A serde error with the path where it happened; a data error in a file of another version is
/// reported as the version.
fn located(
    e: serde_path_to_error::Error<serde_json::Error>,
    probe: impl FnOnce() -> Option<VersionProbe>,
) -> MissionError {
    // serde_path_to_error writes the root as "." and a not-yet-known key as "?".
    let path = e.path().to_string();
    let path = path.trim_end_matches(".?");
    let path = (path != "." && path != "?").then(|| path.to_string());
    let err = e.into_inner();
    match err.classify() {
        serde_json::error::Category::Data => match probe() {
            Some(VersionProbe { version: Some(v) }) if v != VERSION => MissionError::UnsupportedVersion { found: v },
            _ => MissionError::Format { path, err },
        },
        _ => MissionError::Syntax { path, err },
    }
}

/// Raw structs → a [`Mission`]: checks every rule of the format and resolves lat/lon points.
pub(super) fn validate(raw: RawMission) -> Result<Mission, MissionError> {
    if raw.version != VERSION {
        return Err(MissionError::UnsupportedVersion { found: raw.version });
    }
    if let Some(name) = &raw.name {
        text("name", name)?;
    }
    let origin = raw.origin.map(|o| validate_origin(&o)).transpose()?;
    let fleet = validate_fleet(&raw.fleet)?;
    let depot = resolve_point("depot", &raw.depot, origin.as_ref())?;
    within_range("depot", depot, Enu::ground(0.0, 0.0), "the local frame's origin")?;
    let max_wait_s = match raw.max_wait_s {
        Some(0.0) => None,
        Some(w) => {
            positive("max_wait_s", w)?;
            at_most("max_wait_s", w, MAX_DURATION_S, "s (24 h)")?;
            if w < MIN_MAX_WAIT_S {
                return Err(invalid(
                    "max_wait_s",
                    format!("{} is below {MIN_MAX_WAIT_S} s; give 0 or leave it out for no limit", num(w)),
                ));
            }
            Some(w)
        }
        None => None,
    };
    if raw.tasks.len() > MAX_TASKS {
        return Err(invalid("tasks", format!("{} tasks; at most {MAX_TASKS}", raw.tasks.len())));
    }

    let mut first_index: HashMap<&str, usize> = HashMap::new();
    let mut tasks = Vec::with_capacity(raw.tasks.len());
    for (i, t) in raw.tasks.iter().enumerate() {
        let path = format!("tasks[{i}]");
        if t.id.trim().is_empty() {
            return Err(invalid(format!("{path}.id"), "task id is empty"));
        }
        text(&format!("{path}.id"), &t.id)?;
        if let Some(&first) = first_index.get(t.id.as_str()) {
            return Err(MissionError::DuplicateTaskId { id: t.id.clone(), first, second: i });
        }
        first_index.insert(&t.id, i);
        if t.requirement == 0 || t.requirement > fleet.size {
            return Err(invalid(
                format!("{path}.requirement"),
                format!("requirement {} is outside 1..={} (fleet.size)", t.requirement, fleet.size),
            ));
        }
        non_negative(&format!("{path}.duration_s"), t.duration_s)?;
        at_most(&format!("{path}.duration_s"), t.duration_s, MAX_DURATION_S, "s (24 h)")?;
        let point = RawPoint { x: t.x, y: t.y, lat: t.lat, lon: t.lon };
        let pos = resolve_point(&path, &point, origin.as_ref())?;
        within_range(&path, pos, depot, "the depot")?;
        tasks.push(Task { id: t.id.clone(), pos, requirement: t.requirement, duration_s: t.duration_s });
    }

    Ok(Mission { name: raw.name, origin, fleet, depot, max_wait_s, tasks })
}

/// A [`Mission`] → raw structs, positions always as local x/y.
pub(super) fn to_raw(m: &Mission) -> RawMission {
    RawMission {
        version: VERSION.into(),
        name: m.name.clone(),
        origin: m.origin.map(|o| RawOrigin { lat: o.lat_deg, lon: o.lon_deg, alt_m: o.alt_m }),
        fleet: RawFleet { size: m.fleet.size, speed_mps: m.fleet.speed_mps, altitude_m: m.fleet.altitude_m },
        depot: RawPoint { x: Some(m.depot.east()), y: Some(m.depot.north()), lat: None, lon: None },
        max_wait_s: m.max_wait_s,
        tasks: m
            .tasks
            .iter()
            .map(|t| RawTask {
                id: t.id.clone(),
                x: Some(t.pos.east()),
                y: Some(t.pos.north()),
                lat: None,
                lon: None,
                requirement: t.requirement,
                duration_s: t.duration_s,
            })
            .collect(),
    }
}

fn validate_origin(o: &RawOrigin) -> Result<Geodetic, MissionError> {
    latitude("origin.lat", o.lat)?;
    longitude("origin.lon", o.lon)?;
    finite("origin.alt_m", o.alt_m)?;
    let (low, high) = ORIGIN_ALT_RANGE_M;
    if !(low..=high).contains(&o.alt_m) {
        return Err(invalid("origin.alt_m", format!("{} m is outside [{low}, {high}] m", num(o.alt_m))));
    }
    Ok(Geodetic::new(o.lat, o.lon, o.alt_m))
}

fn validate_fleet(f: &RawFleet) -> Result<Fleet, MissionError> {
    if f.size == 0 {
        return Err(invalid("fleet.size", "the fleet needs at least 1 vehicle"));
    }
    if f.size > MAX_FLEET {
        return Err(invalid(
            "fleet.size",
            format!("{} vehicles; at most {MAX_FLEET} (254 MAVLink system ids on each of 16 networks)", f.size),
        ));
    }
    positive("fleet.speed_mps", f.speed_mps)?;
    at_most("fleet.speed_mps", f.speed_mps, MAX_SPEED_MPS, "m/s")?;
    if let Some(alt) = f.altitude_m {
        positive("fleet.altitude_m", alt)?;
        at_most("fleet.altitude_m", alt, MAX_ALTITUDE_M, "m (the ceiling)")?;
    }
    Ok(Fleet { size: f.size, speed_mps: f.speed_mps, altitude_m: f.altitude_m })
}

/// Exactly one of (x, y) or (lat, lon); lat/lon go through the origin's tangent plane, at the
/// origin's altitude, and keep only east and north.
fn resolve_point(path: &str, p: &RawPoint, origin: Option<&Geodetic>) -> Result<Enu, MissionError> {
    match (p.x, p.y, p.lat, p.lon) {
        (Some(x), Some(y), None, None) => {
            finite(&format!("{path}.x"), x)?;
            finite(&format!("{path}.y"), y)?;
            Ok(Enu::ground(x, y))
        }
        (None, None, Some(lat), Some(lon)) => {
            latitude(&format!("{path}.lat"), lat)?;
            longitude(&format!("{path}.lon"), lon)?;
            let origin = origin
                .ok_or_else(|| invalid(path, "lat/lon given but the mission has no `origin` to convert them from"))?;
            Ok(LocalFrame::new(*origin).to_enu(Geodetic::new(lat, lon, origin.alt_m)).horizontal())
        }
        (None, None, None, None) => {
            Err(invalid(path, "no position: give x and y (local metres) or lat and lon (degrees)"))
        }
        (Some(_), None, None, None) => Err(invalid(format!("{path}.y"), "missing; x and y go together")),
        (None, Some(_), None, None) => Err(invalid(format!("{path}.x"), "missing; x and y go together")),
        (None, None, Some(_), None) => Err(invalid(format!("{path}.lon"), "missing; lat and lon go together")),
        (None, None, None, Some(_)) => Err(invalid(format!("{path}.lat"), "missing; lat and lon go together")),
        _ => Err(invalid(path, "give either x/y or lat/lon, not both")),
    }
}

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> MissionError {
    MissionError::Invalid { path: path.into(), msg: msg.into() }
}

// serde_json rejects numbers beyond f64's range itself, but the finite checks keep each
// rule complete on its own terms.
fn finite(path: &str, v: f64) -> Result<(), MissionError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(path, format!("{} is not a finite number", num(v))))
    }
}

fn positive(path: &str, v: f64) -> Result<(), MissionError> {
    finite(path, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(invalid(path, format!("{} must be greater than 0", num(v))))
    }
}

fn non_negative(path: &str, v: f64) -> Result<(), MissionError> {
    finite(path, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(path, format!("{} must not be negative", num(v))))
    }
}

/// A number for a message: plain, or in exponent form when plain would be very long (1e308).
fn num(v: f64) -> String {
    if v == 0.0 || (1e-6..1e15).contains(&v.abs()) {
        v.to_string()
    } else {
        format!("{v:e}")
    }
}

fn at_most(path: &str, v: f64, max: f64, unit: &str) -> Result<(), MissionError> {
    if v <= max {
        Ok(())
    } else {
        Err(invalid(path, format!("{} is above {max} {unit}", num(v))))
    }
}

/// `p` (at `path`) lies within [`MAX_RANGE_M`] of `from`.
fn within_range(path: &str, p: Enu, from: Enu, what: &str) -> Result<(), MissionError> {
    let d = p.horizontal_distance(from);
    if d <= MAX_RANGE_M {
        Ok(())
    } else {
        Err(invalid(path, format!("{} m from {what}; at most {MAX_RANGE_M} m", num(d.round()))))
    }
}

/// A name that is printed to terminals and logs: bounded, and no control characters (which
/// include ANSI escapes). The message shows the text escaped, never raw.
fn text(path: &str, s: &str) -> Result<(), MissionError> {
    let chars = s.chars().count();
    if chars > MAX_NAME_CHARS {
        return Err(invalid(path, format!("{chars} characters; at most {MAX_NAME_CHARS}")));
    }
    if s.chars().any(char::is_control) {
        return Err(invalid(path, format!("{s:?} contains control characters")));
    }
    Ok(())
}

fn latitude(path: &str, v: f64) -> Result<(), MissionError> {
    if (-90.0..=90.0).contains(&v) {
        Ok(())
    } else {
        Err(invalid(path, format!("latitude {} is outside [-90, 90] degrees", num(v))))
    }
}

fn longitude(path: &str, v: f64) -> Result<(), MissionError> {
    if (-180.0..=180.0).contains(&v) {
        Ok(())
    } else {
        Err(invalid(path, format!("longitude {} is outside [-180, 180] degrees", num(v))))
    }
}
