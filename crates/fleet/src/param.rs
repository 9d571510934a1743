//! The executor's side of the MAVLink parameter protocol, and the preflight checks it serves.
//!
//! Owns reading one parameter of every vehicle (PARAM_REQUEST_READ by name, retried; the
//! answer is the PARAM_VALUE from that vehicle's autopilot with that `param_id`; INT32 values
//! decoded as [`swarm_px4::param`] says), [`Fleet::not_holding_on_offboard_loss`],
//! [`Fleet::return_altitudes`] (where PX4's Return will fly each vehicle home),
//! [`Fleet::link_losses`] (where PX4 may fly each vehicle once its link is lost), and
//! [`Fleet::check_speedup`]: mission time runs `--speedup` times faster than the wall clock, so
//! flying at K ≠ 1 is only sound against vehicles simulated at K. The SITL stub reports its
//! time acceleration as the read-only parameter `SIM_SPEEDUP` (PX4 SITL exposes its
//! simulator's settings as SIM_* parameters); a real PX4 has no such parameter and never
//! answers, which is refused like a different value.

use super::Fleet;
use mavlink::dialects::common::{MavMessage, MavParamType, PARAM_REQUEST_READ_DATA, PARAM_VALUE_DATA};
use std::time::Duration;
use swarm_px4::param::{com_obl_rc_act_name, int32_from_wire, ReturnAltitude, COM_OBL_RC_ACT, COM_OBL_RC_ACT_HOLD};
use swarm_px4::param::{LinkLoss, COM_OF_LOSS_T, NAV_DLL_ACT, RTL_CONE_ANG, RTL_RETURN_ALT};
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
    /// `None` when no answer came. The value as the wire carries it: an INT32's bytes
    /// ([`Fleet::read_int_param`] decodes them).
    pub async fn read_param(&self, vehicle: usize, name: &str) -> Option<f32> {
        self.read_param_value(vehicle, name).await.map(|p| p.param_value)
    }

    /// Reads integer parameter `name` of `vehicle`; `None` when no answer came or the answer
    /// is not an integer.
    pub async fn read_int_param(&self, vehicle: usize, name: &str) -> Option<i32> {
        self.read_param_value(vehicle, name).await.as_ref().and_then(int_value)
    }

    /// Every vehicle whose offboard-loss failsafe is not Hold (COM_OBL_RC_ACT = 5), with the
    /// value it reported (`None`: no answer). Such a vehicle left by the executor's setpoints
    /// (a stall, a crash) goes its own way, Return or Land, uncoordinated with the others;
    /// one in Hold waits where it is to be taken back.
    pub async fn not_holding_on_offboard_loss(&self) -> NotHolding {
        let values = self.read_param_everywhere(COM_OBL_RC_ACT).await;
        let reported = values.iter().map(|p| p.as_ref().and_then(int_value));
        let vehicles = (reported.enumerate())
            .filter(|(_, value)| *value != Some(COM_OBL_RC_ACT_HOLD))
            .map(|(v, value)| (self.shared.addr(v), value))
            .collect();
        NotHolding { vehicles, of: self.vehicles() }
    }

    /// The altitude PX4's Return flies each vehicle home at, from its RTL_RETURN_ALT and
    /// RTL_CONE_ANG, in vehicle order. `None`: no RTL_RETURN_ALT came (it may return at any
    /// altitude); a cone not known is taken as one (the wider range).
    pub async fn return_altitudes(&self) -> Vec<Option<ReturnAltitude>> {
        let (alts, cones) =
            tokio::join!(self.read_param_everywhere(RTL_RETURN_ALT), self.read_param_everywhere(RTL_CONE_ANG));
        (alts.iter().zip(&cones))
            .map(|(alt, cone)| {
                let above_home_m = alt.as_ref().and_then(real_value)?;
                Some(ReturnAltitude { above_home_m, cone: cone.as_ref().and_then(int_value) != Some(0) })
            })
            .collect()
    }

    /// What PX4 does with each vehicle whose link to the executor is lost in the air
    /// ([`LinkLoss`]: from COM_OBL_RC_ACT, NAV_DLL_ACT and COM_OF_LOSS_T), in vehicle order.
    pub async fn link_losses(&self) -> Vec<LinkLoss> {
        let (offboard, link, timeouts) = tokio::join!(
            self.read_param_everywhere(COM_OBL_RC_ACT),
            self.read_param_everywhere(NAV_DLL_ACT),
            self.read_param_everywhere(COM_OF_LOSS_T)
        );
        let int = |p: &Option<PARAM_VALUE_DATA>| p.as_ref().and_then(int_value);
        let real = |p: &Option<PARAM_VALUE_DATA>| p.as_ref().and_then(real_value);
        (0..self.vehicles())
            .map(|v| LinkLoss::from_params(int(&offboard[v]), int(&link[v]), real(&timeouts[v])))
            .collect()
    }

    /// [`Fleet::read_param`] of every vehicle at once, in vehicle order.
    async fn read_param_everywhere(&self, name: &'static str) -> Vec<Option<PARAM_VALUE_DATA>> {
        let mut reads = JoinSet::new();
        for v in 0..self.vehicles() {
            let fleet = self.clone();
            reads.spawn(async move { (v, fleet.read_param_value(v, name).await) });
        }
        let mut values = vec![None; self.vehicles()];
        while let Some(read) = reads.join_next().await {
            let (v, value) = read.expect("a parameter read does not panic");
            values[v] = value;
        }
        values
    }

    async fn read_param_value(&self, vehicle: usize, name: &str) -> Option<PARAM_VALUE_DATA> {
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
                        Ok((v, p)) if v == vehicle && p.param_id.to_str().is_ok_and(|id| id == name) => return Some(p),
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
        let values = self.read_param_everywhere(SIM_SPEEDUP).await;
        let mismatched: Vec<SpeedupMismatch> = (values.iter().enumerate())
            .map(|(v, p)| SpeedupMismatch { addr: self.shared.addr(v), reported: p.as_ref().map(|p| p.param_value) })
            .filter(|m| !m.reported.is_some_and(|k| (f64::from(k) - speedup).abs() <= SPEEDUP_TOLERANCE * speedup))
            .collect();
        if mismatched.is_empty() {
            Ok(())
        } else {
            Err(SpeedupError { speedup, mismatched })
        }
    }
}

/// The vehicles whose offboard-loss failsafe is not Hold ([`Fleet::not_holding_on_offboard_loss`]);
/// its text is the operator's warning.
#[derive(Debug, Clone, PartialEq)]
pub struct NotHolding {
    /// Each with the COM_OBL_RC_ACT it reported (`None`: no answer), in fleet order.
    pub vehicles: Vec<(VehicleAddr, Option<i32>)>,
    /// Vehicles asked.
    pub of: usize,
}

/// Vehicles named in a warning; the rest are counted.
const NAMED: usize = 5;

/// The first few of `vehicles` (what a warning says of each), then how many more: a warning
/// about a large fleet stays one line.
pub fn some_of(vehicles: &[String]) -> String {
    let named = vehicles[..vehicles.len().min(NAMED)].join("; ");
    match vehicles.len().saturating_sub(NAMED) {
        0 => named,
        more => format!("{named}, {more} more"),
    }
}

impl std::fmt::Display for NotHolding {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let one = |(addr, value): &(VehicleAddr, Option<i32>)| match value {
            Some(v) => format!("{addr}: {v}, {}", com_obl_rc_act_name(*v)),
            None => format!("{addr}: no answer"),
        };
        let each: Vec<String> = self.vehicles.iter().map(one).collect();
        write!(
            f,
            "COM_OBL_RC_ACT is not {COM_OBL_RC_ACT_HOLD} (Hold mode) on {} of {} vehicles ({}): if the executor's setpoints stop (a stall, a crash), those leave the mission on their own, uncoordinated with the others, where in Hold they would wait to be taken back",
            self.vehicles.len(),
            self.of,
            some_of(&each)
        )
    }
}

/// The number a REAL32 PARAM_VALUE carries.
fn real_value(p: &PARAM_VALUE_DATA) -> Option<f64> {
    (p.param_type == MavParamType::MAV_PARAM_TYPE_REAL32).then_some(f64::from(p.param_value))
}

/// The integer a PARAM_VALUE carries: an INT32's bytes, or a REAL32 holding a whole number.
fn int_value(p: &PARAM_VALUE_DATA) -> Option<i32> {
    match p.param_type {
        MavParamType::MAV_PARAM_TYPE_INT32 => Some(int32_from_wire(p.param_value)),
        MavParamType::MAV_PARAM_TYPE_REAL32 if p.param_value.fract() == 0.0 => Some(p.param_value as i32),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_warning_names_the_values_of_the_first_vehicles_and_counts_the_rest() {
        let addr = |system_id| VehicleAddr { network: Default::default(), system_id };
        let mut vehicles: Vec<_> = (1..=7).map(|id| (addr(id), Some(0))).collect();
        vehicles[1].1 = None;
        let text = NotHolding { vehicles, of: 10 }.to_string();
        assert!(text.starts_with("COM_OBL_RC_ACT is not 5 (Hold mode) on 7 of 10 vehicles"), "{text}");
        assert!(text.contains("sysid 1: 0, Position mode; network 0 sysid 2: no answer;"), "{text}");
        assert!(text.contains("sysid 5: 0, Position mode, 2 more)"), "{text}");
    }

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
