//! GeoJSON missions: a FeatureCollection read as a version-1 mission.
//!
//! The collection (parsed with the `geojson` crate) holds
//! - one Point feature with `"role": "depot"`;
//! - one Point feature per task, with properties `requirement`, `duration_s` and optionally
//!   `id` (else `name`, else the feature's own id, else `task-N` for feature N);
//! - in the collection's top-level `properties`: the JSON mission's other fields, `fleet` (the
//!   same object), `max_wait_s`, `name` and `origin`; without an origin the depot is the origin,
//!   at its coordinate's elevation (else 0).
//!
//! Coordinates are WGS-84 `[lon, lat]` (an elevation is ignored, except the depot's as the
//! default origin's altitude). Features with `"role": "route"` (the LineStrings of `plan
//! --geojson`) are skipped, so an exported plan reads back as its mission; other properties of
//! a feature (styling from geojson.io or QGIS) are ignored. The collection becomes the JSON
//! value of a version-1 mission and goes through the same rules ([`super::file`]); every error
//! then names the feature and the property it is about (`features[3].properties.requirement`).
use super::file;
use super::{Mission, MissionError};
use geojson::{FeatureCollection, GeometryValue, JsonObject};
use serde_json::{json, Map, Value};

/// The `type` of the text's top-level object, read leniently.
#[derive(serde::Deserialize)]
struct TypeProbe {
    #[serde(rename = "type")]
    kind: Option<Value>,
}

/// Whether `text` is a GeoJSON FeatureCollection (and not a version-1 mission).
pub(super) fn is_feature_collection(text: &str) -> bool {
    serde_json::from_str::<TypeProbe>(text)
        .is_ok_and(|p| p.kind.as_ref().and_then(Value::as_str) == Some("FeatureCollection"))
}

/// Parses and validates a mission from GeoJSON text.
pub(super) fn parse(text: &str) -> Result<Mission, MissionError> {
    let collection: FeatureCollection = text
        .parse()
        .map_err(|e: geojson::Error| invalid("(the collection)", format!("not a GeoJSON FeatureCollection: {e}")))?;
    let (value, features) = to_mission_value(&collection)?;
    let raw = file::from_value(value).map_err(|e| features.relocate(e))?;
    file::validate(raw).map_err(|e| features.relocate(e))
}

/// Which feature each part of the mission came from.
struct Features {
    depot: usize,
    /// Feature index of each task, in task order.
    tasks: Vec<usize>,
}

impl Features {
    /// The mission-format path `path` as the place in the collection it came from.
    fn locate(&self, path: &str) -> String {
        if let Some(rest) = path.strip_prefix("tasks[") {
            let (index, field) = rest.split_once(']').unwrap_or((rest, ""));
            let Some(&feature) = index.parse::<usize>().ok().and_then(|i| self.tasks.get(i)) else {
                return path.to_string();
            };
            return match field.trim_start_matches('.') {
                "" => format!("features[{feature}]"),
                "lat" | "lon" => format!("features[{feature}].geometry.coordinates"),
                property => format!("features[{feature}].properties.{property}"),
            };
        }
        if path.starts_with("depot") {
            return format!("features[{}].geometry.coordinates", self.depot);
        }
        if path == "tasks" {
            return "features".into();
        }
        format!("properties.{path}")
    }

    fn relocate(&self, e: MissionError) -> MissionError {
        match e {
            MissionError::Invalid { path, msg } => MissionError::Invalid { path: self.locate(&path), msg },
            MissionError::Format { path, err } => {
                MissionError::Format { path: Some(path.map_or("properties".into(), |p| self.locate(&p))), err }
            }
            MissionError::DuplicateTaskId { id, first, second } => invalid(
                format!("features[{}].properties.id", self.tasks[second]),
                format!("duplicate task id `{id}`, already used by features[{}]", self.tasks[first]),
            ),
            other => other,
        }
    }
}

fn invalid(path: impl Into<String>, msg: impl Into<String>) -> MissionError {
    MissionError::Invalid { path: path.into(), msg: msg.into() }
}

/// The collection as the JSON value of a version-1 mission, and where each part came from.
fn to_mission_value(collection: &FeatureCollection) -> Result<(Value, Features), MissionError> {
    let top = match collection.foreign_members.as_ref().and_then(|m| m.get("properties")) {
        Some(Value::Object(properties)) => properties.clone(),
        Some(other) => return Err(invalid("properties", format!("expected an object, got {other}"))),
        None => {
            return Err(invalid(
                "properties",
                "missing: the collection's properties hold `fleet` (and `max_wait_s`, `name`, `origin`)",
            ))
        }
    };
    let mut depot: Option<(usize, Vec<f64>)> = None;
    let mut tasks = Vec::new();
    let mut task_features = Vec::new();
    for (i, feature) in collection.features.iter().enumerate() {
        let empty = JsonObject::new();
        let properties = feature.properties.as_ref().unwrap_or(&empty);
        let role = properties.get("role");
        if role.and_then(Value::as_str) == Some("route") {
            continue;
        }
        let position = point(i, feature.geometry.as_ref().map(|g| &g.value))?;
        match role {
            None => {}
            Some(Value::String(r)) if r == "depot" => {
                if let Some((first, _)) = depot {
                    return Err(invalid(
                        format!("features[{i}].properties.role"),
                        format!("a second depot; features[{first}] is one"),
                    ));
                }
                depot = Some((i, position));
                continue;
            }
            Some(other) => {
                return Err(invalid(
                    format!("features[{i}].properties.role"),
                    format!("{other}: expected \"depot\", \"route\" or none (a task)"),
                ))
            }
        }
        let id = properties
            .get("id")
            .or_else(|| properties.get("name"))
            .cloned()
            .or_else(|| {
                feature.id.as_ref().map(|id| match id {
                    geojson::feature::Id::String(s) => Value::String(s.clone()),
                    geojson::feature::Id::Number(n) => Value::String(n.to_string()),
                })
            })
            .unwrap_or_else(|| Value::String(format!("task-{i}")));
        let mut task = Map::new();
        task.insert("id".into(), id);
        task.insert("lon".into(), json!(position[0]));
        task.insert("lat".into(), json!(position[1]));
        for property in ["requirement", "duration_s"] {
            if let Some(v) = properties.get(property) {
                task.insert(property.into(), v.clone());
            }
        }
        tasks.push(Value::Object(task));
        task_features.push(i);
    }
    let Some((depot_feature, depot_position)) = depot else {
        return Err(invalid("features", "no depot: one Point feature needs \"role\": \"depot\""));
    };
    let mut mission = top;
    mission.insert("version".into(), json!(file::VERSION));
    mission.entry("origin").or_insert_with(|| {
        json!({"lat": depot_position[1], "lon": depot_position[0], "alt_m": depot_position.get(2).copied().unwrap_or(0.0)})
    });
    mission.insert("depot".into(), json!({"lat": depot_position[1], "lon": depot_position[0]}));
    mission.insert("tasks".into(), Value::Array(tasks));
    Ok((Value::Object(mission), Features { depot: depot_feature, tasks: task_features }))
}

/// Feature `i`'s Point coordinates, `[lon, lat, (elevation)]`, finite.
fn point(i: usize, geometry: Option<&GeometryValue>) -> Result<Vec<f64>, MissionError> {
    let path = format!("features[{i}].geometry");
    let position = match geometry {
        Some(GeometryValue::Point { coordinates }) => coordinates.as_slice().to_vec(),
        Some(other) => {
            let kind =
                serde_json::to_value(other).ok().and_then(|v| v.get("type").and_then(Value::as_str).map(String::from));
            return Err(invalid(
                path,
                format!("a {}: a depot or task is a Point", kind.unwrap_or_else(|| "geometry".into())),
            ));
        }
        None => return Err(invalid(path, "missing: a depot or task is a Point")),
    };
    if !(2..=3).contains(&position.len()) || position.iter().any(|c| !c.is_finite()) {
        return Err(invalid(
            format!("{path}.coordinates"),
            format!("{position:?}: expected [lon, lat] or [lon, lat, elevation]"),
        ));
    }
    Ok(position)
}

#[cfg(test)]
mod tests {
    use super::super::parse;
    use super::*;

    fn collection(features: Value, properties: Value) -> String {
        json!({"type": "FeatureCollection", "properties": properties, "features": features}).to_string()
    }

    fn point_feature(lon: f64, lat: f64, properties: Value) -> Value {
        json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [lon, lat]}, "properties": properties})
    }

    fn fleet() -> Value {
        json!({"fleet": {"size": 3, "speed_mps": 5.0}, "name": "geo"})
    }

    #[test]
    fn a_collection_reads_as_the_same_mission_as_its_json() {
        let text = collection(
            json!([
                point_feature(8.545594, 47.397742, json!({"role": "depot"})),
                point_feature(8.546094, 47.398242, json!({"id": "crate-1", "requirement": 2, "duration_s": 20.0, "marker-color": "#f00"})),
                point_feature(8.545094, 47.397242, json!({"name": "inspect", "requirement": 1, "duration_s": 5})),
                point_feature(8.545594, 47.398742, json!({"requirement": 3, "duration_s": 1})),
                {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[8.5, 47.3], [8.6, 47.4]]}, "properties": {"role": "route"}},
            ]),
            fleet(),
        );
        assert!(is_feature_collection(&text));
        let m = parse(&text).unwrap();
        let json = json!({
            "version": 1, "name": "geo", "origin": {"lat": 47.397742, "lon": 8.545594, "alt_m": 0.0},
            "fleet": {"size": 3, "speed_mps": 5.0}, "depot": {"x": 0.0, "y": 0.0},
            "tasks": [
                {"id": "crate-1", "lat": 47.398242, "lon": 8.546094, "requirement": 2, "duration_s": 20.0},
                {"id": "inspect", "lat": 47.397242, "lon": 8.545094, "requirement": 1, "duration_s": 5.0},
                {"id": "task-3", "lat": 47.398742, "lon": 8.545594, "requirement": 3, "duration_s": 1.0},
            ]
        });
        let expected = parse(&json.to_string()).unwrap();
        assert_eq!(m.tasks.iter().map(|t| &t.id).collect::<Vec<_>>(), ["crate-1", "inspect", "task-3"]);
        assert_eq!(m.fleet, expected.fleet);
        assert!(m.depot.east().abs() < 1e-9 && m.depot.north().abs() < 1e-9, "{:?}", m.depot);
        for (a, b) in m.tasks.iter().zip(&expected.tasks) {
            assert!((a.pos.east() - b.pos.east()).abs() < 1e-9 && (a.pos.north() - b.pos.north()).abs() < 1e-9);
            assert_eq!((a.requirement, a.duration_s), (b.requirement, b.duration_s));
        }
    }

    #[test]
    fn errors_name_the_feature_and_the_property() {
        let depot = point_feature(8.545594, 47.397742, json!({"role": "depot"}));
        let task = |properties: Value| point_feature(8.546, 47.398, properties);
        let err =
            |features: Value, properties: Value| parse(&collection(features, properties)).unwrap_err().to_string();
        let cases = [
            (
                err(json!([depot, task(json!({"requirement": 9, "duration_s": 1}))]), fleet()),
                "features[1].properties.requirement",
            ),
            (
                err(json!([depot, task(json!({"requirement": "two", "duration_s": 1}))]), fleet()),
                "features[1].properties.requirement",
            ),
            (err(json!([depot, task(json!({"requirement": 1}))]), fleet()), "features[1]"),
            (
                err(
                    json!([task(json!({"requirement": 1, "duration_s": 1})), depot]),
                    json!({"fleet": {"size": 0, "speed_mps": 5.0}}),
                ),
                "properties.fleet.size",
            ),
            (err(json!([task(json!({"requirement": 1, "duration_s": 1}))]), fleet()), "no depot"),
            (err(json!([depot, depot]), fleet()), "features[1].properties.role"),
            (
                err(json!([depot, task(json!({"requirement": 1, "duration_s": 1, "role": "crate"}))]), fleet()),
                "features[1].properties.role",
            ),
            (
                err(
                    json!([depot, {"type": "Feature", "geometry": {"type": "LineString", "coordinates": [[8.5, 47.3], [8.6, 47.4]]}, "properties": {}}]),
                    fleet(),
                ),
                "features[1].geometry: a LineString",
            ),
            (
                err(json!([depot, point_feature(8.6, 95.0, json!({"requirement": 1, "duration_s": 1}))]), fleet()),
                "features[1].geometry.coordinates",
            ),
            (
                err(
                    json!([
                        depot,
                        task(json!({"id": "a", "requirement": 1, "duration_s": 1})),
                        task(json!({"id": "a", "requirement": 1, "duration_s": 1}))
                    ]),
                    fleet(),
                ),
                "features[2].properties.id: duplicate task id `a`, already used by features[1]",
            ),
            (err(json!([depot]), json!({"fleet": {"size": 1, "speed_mps": 5.0}, "colour": "red"})), "properties"),
        ];
        for (message, expected) in cases {
            assert!(message.contains(expected), "{message:?} does not name {expected:?}");
        }
        let no_properties = json!({"type": "FeatureCollection", "features": []}).to_string();
        assert!(parse(&no_properties).unwrap_err().to_string().starts_with("properties: missing"));
    }
}
