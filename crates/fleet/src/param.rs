//! The executor's side of the MAVLink parameter protocol, and the speedup check it serves.
//!
//! Owns reading one parameter of every vehicle (PARAM_REQUEST_READ by name, retried; the
//! answer is the PARAM_VALUE from that vehicle's autopilot with that `param_id`) and
//! [`Fleet::check_speedup`]: mission time runs `--speedup` times faster than the wall clock, so
//! flying at K ≠ 1 is only sound against vehicles simulated at K. The SITL stub reports its
//! time acceleration as the read-only parameter `SIM_SPEEDUP` (PX4 SITL exposes its
//! simulator's settings as SIM_* parameters); a real PX4 has no such parameter and never
//! answers, which is refused like a different value.

use super::Fleet;
use mavlink::dialects::common::{MavMessage, PARAM_REQUEST_READ_DATA, PARAM_VALUE_DATA};
use std::time::Duration;
use swarm_px4::sitl::SIM_SPEEDUP;
use swarm_px4::{VehicleAddr, AUTOPILOT_COMPONENT_ID};
use tokio::sync::broadcast::{self, error::RecvError};
use tokio::task::JoinSet;

/// Every PARAM_VALUE a vehicle sent, with its vehicle index.
pub(crate) type ParamValues = broadcast::Sender<(usize, PARAM_VALUE_DATA)>;

/// Requests per vehicle, and how long (wall time: a real vehicle answers in real time,
/// whatever the speedup) each waits for the answer.
const ATTEMPTS: usize = 5;
const ATTEMPT_TIMEOUT: Duration = Duration::from_secs(1);
/// Values within this relative difference are the same speedup (REAL32 on the wire).
const SPEEDUP_TOLERANCE: f64 = 1e-3;

/// A vehicle whose SIM_SPEEDUP is not the executor's speedup.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedupMismatch {
    pub addr: VehicleAddr,
    /// `None`: it never answered (a real vehicle, or no such parameter).
    pub reported: Option<f32>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "--speedup {speedup} needs vehicles simulated at that speed (SIM_SPEEDUP = {speedup}; use --dry-run, or `swarm-exec sim --speedup {speedup}`), and these are not: {}",
    list(mismatched)
)]
pub struct SpeedupError {
    pub speedup: f64,
    pub mismatched: Vec<SpeedupMismatch>,
}

fn list(mismatched: &[SpeedupMismatch]) -> String {
    let one = |m: &SpeedupMismatch| match m.reported {
        Some(v) => format!("{} reports SIM_SPEEDUP = {v}", m.addr),
        None => format!("{} has no SIM_SPEEDUP (a real vehicle?)", m.addr),
    };
    mismatched.iter().map(one).collect::<Vec<_>>().join(", ")
}

impl Fleet {
    /// Reads parameter `name` of `vehicle`: PARAM_REQUEST_READ, retried [`ATTEMPTS`] times.
    /// `None` when no answer came.
    pub async fn read_param(&self, vehicle: usize, name: &str) -> Option<f32> {
        let mut values = self.shared.params.subscribe();
        let request = MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: self.shared.addr(vehicle).system_id,
            target_component: AUTOPILOT_COMPONENT_ID,
            param_id: name.into(),
        });
        for _ in 0..ATTEMPTS {
            self.shared.link.send(vehicle, &request);
            let answer = tokio::time::timeout(ATTEMPT_TIMEOUT, async {
                loop {
                    match values.recv().await {
                        Ok((v, p)) if v == vehicle && p.param_id.to_str().is_ok_and(|id| id == name) => {
                            return Some(p.param_value)
                        }
                        Ok(_) | Err(RecvError::Lagged(_)) => {}
                        Err(RecvError::Closed) => return None,
                    }
                }
            })
            .await;
            if let Ok(value) = answer {
                return value;
            }
        }
        None
    }

    /// Checks, before anything is armed, that every vehicle is simulated at `speedup`
    /// (see the module docs). Speedup 1 is real time: nothing to check.
    pub async fn check_speedup(&self, speedup: f64) -> Result<(), SpeedupError> {
        if speedup == 1.0 {
            return Ok(());
        }
        let mut reads = JoinSet::new();
        for v in 0..self.vehicles() {
            let fleet = self.clone();
            reads.spawn(async move { (v, fleet.read_param(v, SIM_SPEEDUP).await) });
        }
        let mut mismatched = Vec::new();
        while let Some(read) = reads.join_next().await {
            let (v, reported) = read.expect("a parameter read does not panic");
            let same = reported.is_some_and(|k| (f64::from(k) - speedup).abs() <= SPEEDUP_TOLERANCE * speedup);
            if !same {
                mismatched.push(SpeedupMismatch { addr: self.shared.addr(v), reported });
            }
        }
        mismatched.sort_by_key(|m| m.addr);
        if mismatched.is_empty() {
            Ok(())
        } else {
            Err(SpeedupError { speedup, mismatched })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_error_names_the_flag_and_every_vehicle() {
        let e = SpeedupError {
            speedup: 20.0,
            mismatched: vec![
                SpeedupMismatch {
                    addr: VehicleAddr { network: Default::default(), system_id: 1 },
                    reported: Some(10.0),
                },
                SpeedupMismatch { addr: VehicleAddr { network: Default::default(), system_id: 3 }, reported: None },
            ],
        };
        let text = e.to_string();
        assert!(text.starts_with("--speedup 20"), "{text}");
        assert!(text.contains("sysid 1 reports SIM_SPEEDUP = 10"), "{text}");
        assert!(text.contains("sysid 3 has no SIM_SPEEDUP"), "{text}");
    }
}
