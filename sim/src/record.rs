//! What a run leaves behind: vehicle tracks and the closest approach between airborne vehicles.
//!
//! Owns `Recorder` (fed by the world at every physics step), the public record types and the
//! JSON file written by `--record`. Positions are in the common ENU frame centred on the depot,
//! times in sim seconds.

use crate::error::SitlError;
use crate::world::VehicleState;
use serde::{Deserialize, Serialize};
use std::path::Path;
use swarm_geo::{Enu, Geodetic};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackSample {
    pub t_s: f64,
    pub position_enu_m: Enu,
    /// Not on the ground (MAV_LANDED_STATE other than ON_GROUND).
    pub airborne: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Track {
    pub vehicle: usize,
    pub system_id: u8,
    pub samples: Vec<TrackSample>,
}

/// The smallest 3-D distance seen between two airborne vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ClosestApproach {
    pub distance_m: f64,
    pub t_s: f64,
    /// Vehicle indices, lower first.
    pub vehicles: [usize; 2],
}

/// The whole run, as returned by [`crate::SitlHandle::shutdown`] and written by `--record`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SitlRecord {
    pub vehicles: usize,
    pub speedup: f64,
    pub origin: Geodetic,
    pub sim_duration_s: f64,
    /// `None` when no two vehicles were airborne at the same time.
    pub closest_approach: Option<ClosestApproach>,
    pub tracks: Vec<Track>,
    pub final_states: Vec<VehicleState>,
}

impl SitlRecord {
    pub fn min_separation_m(&self) -> Option<f64> {
        self.closest_approach.map(|c| c.distance_m)
    }

    pub fn write_json(&self, path: &Path) -> Result<(), SitlError> {
        let record_err = |source| SitlError::Record { path: path.to_owned(), source };
        let file = std::fs::File::create(path).map_err(record_err)?;
        serde_json::to_writer_pretty(std::io::BufWriter::new(file), self).map_err(|e| record_err(e.into()))
    }
}

/// Accumulates tracks (sampled) and the closest approach (exact at the physics rate).
#[derive(Debug, Clone)]
pub(crate) struct Recorder {
    tracks: Vec<Track>,
    sample_every_s: f64,
    next_sample_s: f64,
    closest: Option<ClosestApproach>,
}

impl Recorder {
    pub fn new(system_ids: impl IntoIterator<Item = u8>, sample_rate_hz: f64) -> Self {
        Self {
            tracks: system_ids
                .into_iter()
                .enumerate()
                .map(|(vehicle, system_id)| Track { vehicle, system_id, samples: Vec::new() })
                .collect(),
            sample_every_s: 1.0 / sample_rate_hz,
            next_sample_s: 0.0,
            closest: None,
        }
    }

    /// `vehicles[i]` = (position, airborne) of vehicle `i` at sim time `t_s`.
    pub fn observe(&mut self, t_s: f64, vehicles: &[(Enu, bool)]) {
        for (i, &(a, a_airborne)) in vehicles.iter().enumerate() {
            if !a_airborne {
                continue;
            }
            for (j, &(b, b_airborne)) in vehicles.iter().enumerate().skip(i + 1) {
                let d = a.distance(b);
                if b_airborne && self.closest.is_none_or(|c| d < c.distance_m) {
                    self.closest = Some(ClosestApproach { distance_m: d, t_s, vehicles: [i, j] });
                }
            }
        }
        if t_s + 1e-9 >= self.next_sample_s {
            self.next_sample_s += self.sample_every_s;
            for (track, &(position_enu_m, airborne)) in self.tracks.iter_mut().zip(vehicles) {
                track.samples.push(TrackSample { t_s, position_enu_m, airborne });
            }
        }
    }

    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    pub fn closest_approach(&self) -> Option<ClosestApproach> {
        self.closest
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_approach_counts_only_airborne_pairs() {
        let mut r = Recorder::new([1, 2, 3], 1.0);
        r.observe(
            0.0,
            &[(Enu::new(0.0, 0.0, 0.0), false), (Enu::new(0.5, 0.0, 0.0), true), (Enu::new(9.0, 0.0, 5.0), true)],
        );
        let c = r.closest_approach().unwrap();
        assert_eq!(c.vehicles, [1, 2]);
        r.observe(0.5, &[(Enu::ZERO, true), (Enu::new(0.0, 3.0, 4.0), true), (Enu::new(50.0, 0.0, 0.0), false)]);
        let c = r.closest_approach().unwrap();
        assert_eq!((c.distance_m, c.t_s, c.vehicles), (5.0, 0.5, [0, 1]));
        assert_eq!(r.tracks()[0].samples.len(), 1, "sampled at 1 Hz");
        r.observe(1.0, &[(Enu::ZERO, true), (Enu::ZERO, false), (Enu::ZERO, false)]);
        assert_eq!(r.tracks()[2].samples.len(), 2);
    }
}
