//! The version-1 mission file format: serde structs that mirror the JSON exactly, the
//! validation that turns them into a [`Mission`], and the way back for writing.
//!
//! Deserializing only checks shapes and types (with `deny_unknown_fields` everywhere); every
//! rule about values lives in [`validate`], so each error can name the field it is about.
use super::{geodesy, Fleet, GeoOrigin, Mission, MissionError, Point, Task};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The only file format version this build reads and writes.
pub const VERSION: u64 = 1;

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
    let raw = serde_path_to_error::deserialize(&mut *de).map_err(|e| {
        // serde_path_to_error writes the root as "." and a not-yet-known key as "?".
        let path = e.path().to_string();
        let path = path.trim_end_matches(".?");
        let path = (path != "." && path != "?").then(|| path.to_string());
        let err = e.into_inner();
        match err.classify() {
            serde_json::error::Category::Data => match serde_json::from_str::<VersionProbe>(text) {
                Ok(VersionProbe { version: Some(v) }) if v != VERSION => {
                    MissionError::UnsupportedVersion { found: v }
                }
                _ => MissionError::Format { path, err },
            },
            _ => MissionError::Syntax { path, err },
        }
    })?;
    // Anything after the mission object, e.g. a second object pasted below the first.
    de.end()
        .map_err(|err| MissionError::Syntax { path: None, err })?;
    Ok(raw)
}

/// Raw structs → a [`Mission`]: checks every rule of the format and resolves lat/lon points.
pub(super) fn validate(raw: RawMission) -> Result<Mission, MissionError> {
    if raw.version != VERSION {
        return Err(MissionError::UnsupportedVersion { found: raw.version });
    }
    let origin = raw.origin.map(|o| validate_origin(&o)).transpose()?;
    let fleet = validate_fleet(&raw.fleet)?;
    let depot = resolve_point("depot", &raw.depot, origin.as_ref())?;
    if let Some(w) = raw.max_wait_s {
        positive("max_wait_s", w)?;
    }

    let mut first_index: HashMap<&str, usize> = HashMap::new();
    let mut tasks = Vec::with_capacity(raw.tasks.len());
    for (i, t) in raw.tasks.iter().enumerate() {
        let path = format!("tasks[{i}]");
        if t.id.trim().is_empty() {
            return Err(invalid(format!("{path}.id"), "task id is empty"));
        }
        if let Some(&first) = first_index.get(t.id.as_str()) {
            return Err(MissionError::DuplicateTaskId {
                id: t.id.clone(),
                first,
                second: i,
            });
        }
        first_index.insert(&t.id, i);
        if t.requirement == 0 || t.requirement > fleet.size {
            return Err(invalid(
                format!("{path}.requirement"),
                format!(
                    "requirement {} is outside 1..={} (fleet.size)",
                    t.requirement, fleet.size
                ),
            ));
        }
        non_negative(&format!("{path}.duration_s"), t.duration_s)?;
        let point = RawPoint {
            x: t.x,
            y: t.y,
            lat: t.lat,
            lon: t.lon,
        };
        tasks.push(Task {
            id: t.id.clone(),
            pos: resolve_point(&path, &point, origin.as_ref())?,
            requirement: t.requirement,
            duration_s: t.duration_s,
        });
    }

    Ok(Mission {
        name: raw.name,
        origin,
        fleet,
        depot,
        max_wait_s: raw.max_wait_s,
        tasks,
    })
}

/// A [`Mission`] → raw structs, positions always as local x/y.
pub(super) fn to_raw(m: &Mission) -> RawMission {
    RawMission {
        version: VERSION.into(),
        name: m.name.clone(),
        origin: m.origin.map(|o| RawOrigin {
            lat: o.lat,
            lon: o.lon,
            alt_m: o.alt_m,
        }),
        fleet: RawFleet {
            size: m.fleet.size,
            speed_mps: m.fleet.speed_mps,
            altitude_m: m.fleet.altitude_m,
        },
        depot: RawPoint {
            x: Some(m.depot.x),
            y: Some(m.depot.y),
            lat: None,
            lon: None,
        },
        max_wait_s: m.max_wait_s,
        tasks: m
            .tasks
            .iter()
            .map(|t| RawTask {
                id: t.id.clone(),
                x: Some(t.pos.x),
                y: Some(t.pos.y),
                lat: None,
                lon: None,
                requirement: t.requirement,
                duration_s: t.duration_s,
            })
            .collect(),
    }
}

fn validate_origin(o: &RawOrigin) -> Result<GeoOrigin, MissionError> {
    latitude("origin.lat", o.lat)?;
    longitude("origin.lon", o.lon)?;
    finite("origin.alt_m", o.alt_m)?;
    Ok(GeoOrigin {
        lat: o.lat,
        lon: o.lon,
        alt_m: o.alt_m,
    })
}

fn validate_fleet(f: &RawFleet) -> Result<Fleet, MissionError> {
    if f.size == 0 {
        return Err(invalid("fleet.size", "the fleet needs at least 1 vehicle"));
    }
    positive("fleet.speed_mps", f.speed_mps)?;
    if let Some(alt) = f.altitude_m {
        positive("fleet.altitude_m", alt)?;
    }
    Ok(Fleet {
        size: f.size,
        speed_mps: f.speed_mps,
        altitude_m: f.altitude_m,
    })
}

/// Exactly one of (x, y) or (lat, lon); lat/lon go through the origin's tangent plane, at the
/// origin's altitude, and keep only east and north.
fn resolve_point(
    path: &str,
    p: &RawPoint,
    origin: Option<&GeoOrigin>,
) -> Result<Point, MissionError> {
    match (p.x, p.y, p.lat, p.lon) {
        (Some(x), Some(y), None, None) => {
            finite(&format!("{path}.x"), x)?;
            finite(&format!("{path}.y"), y)?;
            Ok(Point { x, y })
        }
        (None, None, Some(lat), Some(lon)) => {
            latitude(&format!("{path}.lat"), lat)?;
            longitude(&format!("{path}.lon"), lon)?;
            let origin = origin.ok_or_else(|| {
                invalid(
                    path,
                    "lat/lon given but the mission has no `origin` to convert them from",
                )
            })?;
            let enu = geodesy::geodetic_to_enu(origin, lat, lon, origin.alt_m);
            Ok(Point { x: enu.x, y: enu.y })
        }
        (None, None, None, None) => Err(invalid(
            path,
            "no position: give x and y (local metres) or lat and lon (degrees)",
        )),
        (Some(_), None, None, None) => {
            Err(invalid(format!("{path}.y"), "missing; x and y go together"))
        }
        (None, Some(_), None, None) => {
            Err(invalid(format!("{path}.x"), "missing; x and y go together"))
        }
        (None, None, Some(_), None) => Err(invalid(
            format!("{path}.lon"),
            "missing; lat and lon go together",
        )),
        (None, None, None, Some(_)) => Err(invalid(
            format!("{path}.lat"),
            "missing; lat and lon go together",
        )),
        _ => Err(invalid(path, "give either x/y or lat/lon, not both")),
    }
}

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> MissionError {
    MissionError::Invalid {
        path: path.into(),
        msg: msg.into(),
    }
}

// serde_json rejects numbers beyond f64's range itself, but the finite checks keep each
// rule complete on its own terms.
fn finite(path: &str, v: f64) -> Result<(), MissionError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(invalid(path, format!("{v} is not a finite number")))
    }
}

fn positive(path: &str, v: f64) -> Result<(), MissionError> {
    finite(path, v)?;
    if v > 0.0 {
        Ok(())
    } else {
        Err(invalid(path, format!("{v} must be greater than 0")))
    }
}

fn non_negative(path: &str, v: f64) -> Result<(), MissionError> {
    finite(path, v)?;
    if v >= 0.0 {
        Ok(())
    } else {
        Err(invalid(path, format!("{v} must not be negative")))
    }
}

fn latitude(path: &str, v: f64) -> Result<(), MissionError> {
    if (-90.0..=90.0).contains(&v) {
        Ok(())
    } else {
        Err(invalid(
            path,
            format!("latitude {v} is outside [-90, 90] degrees"),
        ))
    }
}

fn longitude(path: &str, v: f64) -> Result<(), MissionError> {
    if (-180.0..=180.0).contains(&v) {
        Ok(())
    } else {
        Err(invalid(
            path,
            format!("longitude {v} is outside [-180, 180] degrees"),
        ))
    }
}
