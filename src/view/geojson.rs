//! The plan as GeoJSON (`plan --geojson OUT`), for QGIS, geojson.io or any GIS.
//!
//! One FeatureCollection: the depot (a Enu, `"role": "depot"`); every task (a Enu with its
//! `id`, `requirement`, `duration_s`, and the plan's `start`, `finish` and `members`, vehicle
//! indices); one LineString per vehicle that leaves the depot (`"role": "route"`, `vehicle`,
//! depot → its tasks in order → depot). The collection's `properties` carry the mission's
//! `name`, `fleet`, `max_wait_s` and `origin`, so the file reads back as its mission
//! ([`swarm_mission::geojson`]), and the plan's `makespan`, `policy` and `mode` (`plan`, which
//! the mission reader skips). Coordinates are WGS-84 `[lon, lat]` through the mission's origin
//! (PX4 SITL's default home when it names none, as a dry run flies it).
use geojson::{Feature, FeatureCollection, Geometry, JsonObject};
use serde_json::{json, Value};
use swarm_geo::Enu;
use swarm_mission::Mission;
use swarm_rules::report::Report;

/// The plan `report` of `mission` as a GeoJSON FeatureCollection (pretty-printed text).
pub fn plan(mission: &Mission, report: &Report) -> String {
    let frame = mission.frame();
    let lon_lat = |p: Enu| {
        let g = frame.to_geodetic(p.horizontal());
        vec![g.lon_deg, g.lat_deg]
    };
    let feature = |geometry: Geometry, properties: Value| Feature {
        geometry: Some(geometry),
        properties: properties.as_object().cloned(),
        ..Feature::default()
    };
    let mut features = vec![feature(Geometry::new_point(lon_lat(mission.depot)), json!({"role": "depot"}))];
    for (task, planned) in mission.tasks.iter().zip(&report.tasks) {
        features.push(feature(
            Geometry::new_point(lon_lat(task.pos)),
            json!({
                "id": task.id, "requirement": task.requirement, "duration_s": task.duration_s,
                "start": planned.start, "finish": planned.finish, "members": planned.members,
            }),
        ));
    }
    let position = |id: &String| mission.tasks.iter().find(|t| &t.id == id).map(|t| t.pos);
    for (vehicle, route) in report.routes.iter().enumerate().filter(|(_, r)| !r.is_empty()) {
        let stops = std::iter::once(mission.depot).chain(route.iter().filter_map(position)).chain([mission.depot]);
        features.push(feature(
            Geometry::new_line_string(stops.map(lon_lat)),
            json!({"role": "route", "vehicle": vehicle, "tasks": route}),
        ));
    }
    let mut properties = JsonObject::new();
    if let Some(name) = &mission.name {
        properties.insert("name".into(), json!(name));
    }
    properties.insert("fleet".into(), serde_json::to_value(&mission.fleet).expect("plain struct"));
    properties.insert("max_wait_s".into(), json!(mission.max_wait_s.unwrap_or(0.0)));
    let origin = frame.origin();
    properties.insert("origin".into(), json!({"lat": origin.lat_deg, "lon": origin.lon_deg, "alt_m": origin.alt_m}));
    let mut collection = FeatureCollection::new(features);
    let plan = json!({"makespan": report.makespan, "policy": report.policy, "mode": report.mode});
    collection.foreign_members =
        Some(JsonObject::from_iter([("properties".into(), Value::Object(properties)), ("plan".into(), plan)]));
    serde_json::to_string_pretty(&collection).expect("GeoJSON of plain values always serializes")
}
