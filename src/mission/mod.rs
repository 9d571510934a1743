//! Mission file: format, validation, geodesy. (being written)
use serde::{Deserialize, Serialize};

/// A point in the mission's local frame: metres, `x` east and `y` north of the origin (ENU).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
}

/// Geodetic origin of the local frame (WGS-84).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeoOrigin {
    pub lat: f64,
    pub lon: f64,
    pub alt_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fleet {
    pub size: usize,
    pub speed_mps: f64,
    pub altitude_m: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub id: String,
    pub pos: Point,
    pub requirement: usize,
    pub duration_s: f64,
}

/// A validated mission, every position resolved to the local ENU frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub name: Option<String>,
    pub origin: Option<GeoOrigin>,
    pub fleet: Fleet,
    pub depot: Point,
    pub max_wait_s: Option<f64>,
    pub tasks: Vec<Task>,
}
