//! What the executor knows about one vehicle, from its telemetry. Pure: no I/O, no clock.
//!
//! Owns the per-system record [`Telemetry`] that [`Telemetry::apply`] updates from each
//! received message, and the public snapshot [`VehicleStatus`]. The decoding of the mode and
//! landed state is PX4's protocol ([`swarm_px4::mode`]).

use super::frame::{horizontal_from_global, velocity_from_ned_cm};
use super::plausibility::Plausibility;
use mavlink::dialects::common::{MavAutopilot, MavMessage, MavModeFlag};
use swarm_geo::{Enu, Geodetic};
use swarm_px4::{FlightMode, LandedState, NetworkId, VehicleAddr};

/// A snapshot of one vehicle ([`super::Fleet::status`]). Times are mission seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleStatus {
    /// Index in the fleet (0-based, the mission's agent id).
    pub vehicle: usize,
    /// Its network and its system id there ([`swarm_px4::Layout::addr`]).
    pub network: NetworkId,
    pub system_id: u8,
    /// From GLOBAL_POSITION_INT: mission x, y; `up` = relative altitude above home.
    pub position: Enu,
    /// m/s in the mission frame.
    pub velocity: Enu,
    pub armed: bool,
    pub mode: FlightMode,
    pub landed_state: LandedState,
    /// EXTENDED_SYS_STATE says ON_GROUND.
    pub landed: bool,
    /// Remaining battery (0..=100) from SYS_STATUS or BATTERY_STATUS, if reported.
    pub battery_pct: Option<f64>,
    pub last_heard_s: f64,
    /// Silent for longer than [`super::QUIET_AFTER_S`]: PX4's offboard-loss failsafe may be
    /// about to take it, if its link is lost both ways. Still in the executor's hands.
    pub quiet: bool,
    /// Silent for longer than [`super::FleetConfig::lost_after_s`] (and quiet).
    pub lost: bool,
    /// The executor's setpoints to it lapsed, now or a moment ago ([`super::STARVED_GAP_S`],
    /// [`super::STARVED_RECENT_S`]): a drop out of OFFBOARD now is its offboard-loss failsafe.
    pub starved: bool,
    /// HOME_POSITION in the mission frame (`up` is 0 by the frame's definition).
    pub home: Option<Enu>,
}

impl VehicleStatus {
    /// In the Hold (AUTO.LOITER) of its offboard-loss failsafe because the executor's
    /// setpoints lapsed, and heard: the executor's doing, not a pilot's, so the executor
    /// takes it back.
    pub fn held_after_lapse(&self) -> bool {
        !self.lost && self.starved && self.mode == FlightMode::AutoLoiter
    }

    /// Where it comes to rest if it brakes now at PX4's MPC_ACC_HOR ([`crate::carrot::ACCEL_MPS2`]).
    pub fn stopping_point(&self) -> Enu {
        self.stop_after(0.0).at
    }

    /// Where and when it comes to rest if, from when it was last heard, it flies on as it was
    /// for `coast_s`, then brakes.
    pub fn stop_after(&self, coast_s: f64) -> StoppingPoint {
        let v = self.velocity.horizontal();
        let braking_s = v.norm() / crate::carrot::ACCEL_MPS2;
        StoppingPoint {
            at: self.position + v * (coast_s + braking_s / 2.0),
            by_s: self.last_heard_s + coast_s + braking_s,
        }
    }
}

/// Where a vehicle comes to rest, and by when ([`VehicleStatus::stop_after`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StoppingPoint {
    pub at: Enu,
    /// Mission time.
    pub by_s: f64,
}

/// Everything received from one system id, as last reported.
#[derive(Debug, Clone, Default)]
pub(crate) struct Telemetry {
    /// `custom_mode` of the last HEARTBEAT, or of a CURRENT_MODE since while airborne; `None`
    /// before the first HEARTBEAT.
    pub custom_mode: Option<u32>,
    /// When the last CURRENT_MODE came (`None`: never).
    pub current_mode_s: Option<f64>,
    /// The HEARTBEAT said MAV_AUTOPILOT_PX4 (the `custom_mode` decoding assumes PX4).
    pub is_px4: bool,
    pub armed: bool,
    pub position: Option<Enu>,
    pub velocity: Enu,
    pub landed_state: LandedState,
    pub battery_pct: Option<f64>,
    pub home: Option<Enu>,
    pub last_heard_s: Option<f64>,
    /// Mission time of the accepted `position`.
    pub position_s: Option<f64>,
    /// Positions and homes rejected as implausible ([`Plausibility`]).
    pub implausible: u64,
}

impl Telemetry {
    pub fn mode(&self) -> Option<FlightMode> {
        self.custom_mode.map(FlightMode::from_custom_mode)
    }

    pub fn has_heartbeat(&self) -> bool {
        self.custom_mode.is_some()
    }

    /// On the ground and disarmed: the end of every flight.
    pub fn landed_and_disarmed(&self) -> bool {
        self.landed_state == LandedState::OnGround && !self.armed
    }

    /// Heard before, but not for more than `after_s`.
    pub fn is_lost(&self, now_s: f64, after_s: f64) -> bool {
        self.last_heard_s.is_some_and(|t| now_s - t > after_s)
    }

    /// Takes in one message from the vehicle's autopilot, received at `now_s`; positions and
    /// homes only if `plausible` says they can be.
    pub fn apply(&mut self, msg: &MavMessage, now_s: f64, origin: &Geodetic, plausible: &Plausibility) {
        self.last_heard_s = Some(now_s);
        match msg {
            MavMessage::HEARTBEAT(hb) => {
                self.custom_mode = Some(hb.custom_mode);
                self.is_px4 = hb.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4;
                self.armed = hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            MavMessage::GLOBAL_POSITION_INT(p) => {
                let position = on_globe(p.lat, p.lon).then(|| {
                    horizontal_from_global(origin, p.lat, p.lon, p.alt).with_up(f64::from(p.relative_alt) * 1e-3)
                });
                let last = self.position.zip(self.position_s);
                match position.filter(|&q| plausible.position(last, q, now_s)) {
                    Some(q) => {
                        self.position = Some(q);
                        self.position_s = Some(now_s);
                        self.velocity = velocity_from_ned_cm(p.vx, p.vy, p.vz);
                    }
                    None => self.implausible += 1,
                }
            }
            MavMessage::HOME_POSITION(h) => {
                let home = on_globe(h.latitude, h.longitude)
                    .then(|| horizontal_from_global(origin, h.latitude, h.longitude, h.altitude));
                match home.filter(|&q| plausible.home(self.home, q)) {
                    Some(q) => self.home = Some(q),
                    None => self.implausible += 1,
                }
            }
            // The mode between HEARTBEATs, once there was one (which says whether it is PX4's),
            // and only in the air: on the ground, where arming and the switch to OFFBOARD go
            // together (take-off) and PX4 may disarm, the mode and the armed flag then come from
            // the same HEARTBEAT and never disagree.
            MavMessage::CURRENT_MODE(m) => {
                self.current_mode_s = Some(now_s);
                if self.custom_mode.is_some() && self.landed_state.is_airborne() {
                    self.custom_mode = Some(m.custom_mode);
                }
            }
            MavMessage::EXTENDED_SYS_STATE(s) => self.landed_state = s.landed_state.into(),
            // -1: unknown.
            MavMessage::SYS_STATUS(s) if s.battery_remaining >= 0 => {
                self.battery_pct = Some(f64::from(s.battery_remaining));
            }
            MavMessage::BATTERY_STATUS(b) if b.battery_remaining >= 0 => {
                self.battery_pct = Some(f64::from(b.battery_remaining));
            }
            _ => {}
        }
    }

    /// The public snapshot, quiet and lost after the silences `after_s`, `starved` from its
    /// setpoint stream. Before the first HEARTBEAT and
    /// position, which only happens before [`super::Fleet::connect`] returns, the mode reads
    /// `Other { main: 0, sub: 0 }` and the position the origin.
    pub fn status(
        &self,
        vehicle: usize,
        addr: VehicleAddr,
        now_s: f64,
        (quiet_after_s, lost_after_s): (f64, f64),
        starved: bool,
    ) -> VehicleStatus {
        VehicleStatus {
            vehicle,
            network: addr.network,
            system_id: addr.system_id,
            position: self.position.unwrap_or_default(),
            velocity: self.velocity,
            armed: self.armed,
            mode: self.mode().unwrap_or(FlightMode::Other { main: 0, sub: 0 }),
            landed_state: self.landed_state,
            landed: self.landed_state == LandedState::OnGround,
            battery_pct: self.battery_pct,
            last_heard_s: self.last_heard_s.unwrap_or(f64::NEG_INFINITY),
            quiet: self.is_lost(now_s, quiet_after_s),
            lost: self.is_lost(now_s, lost_after_s),
            starved,
            home: self.home,
        }
    }
}

/// A latitude and longitude (degE7) that exist.
fn on_globe(lat_e7: i32, lon_e7: i32) -> bool {
    lat_e7.unsigned_abs() <= 900_000_000 && lon_e7.unsigned_abs() <= 1_800_000_000
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;

    const ORIGIN: Geodetic = Geodetic::PX4_SITL_HOME;
    const P: Plausibility = Plausibility::for_fleet_speed(5.0);

    fn heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
        let mut base_mode = MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            base_mode |= MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    #[test]
    fn heartbeat_sets_mode_and_armed() {
        let mut t = Telemetry::default();
        assert!(!t.has_heartbeat() && t.mode().is_none());
        t.apply(&heartbeat(6 << 16, true), 1.0, &ORIGIN, &P);
        assert_eq!(t.mode(), Some(FlightMode::Offboard));
        assert!(t.armed && t.is_px4);
        t.apply(&heartbeat(4 << 16 | 6 << 24, false), 2.0, &ORIGIN, &P);
        assert_eq!(t.mode(), Some(FlightMode::AutoLand));
        assert!(!t.armed);
    }

    #[test]
    fn current_mode_changes_the_mode_between_heartbeats_in_the_air_once_there_was_one() {
        let mut t = Telemetry::default();
        let current = |custom_mode| MavMessage::CURRENT_MODE(CURRENT_MODE_DATA { custom_mode, ..Default::default() });
        let landed = |s| {
            MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
                landed_state: s,
            })
        };
        let (rtl, hold) = (4 << 16 | 5 << 24, 4 << 16 | 3 << 24);
        t.apply(&current(rtl), 0.5, &ORIGIN, &P);
        assert!(!t.has_heartbeat() && t.current_mode_s == Some(0.5), "not before a HEARTBEAT");
        t.apply(&heartbeat(6 << 16, true), 1.0, &ORIGIN, &P);
        t.apply(&landed(MavLandedState::MAV_LANDED_STATE_ON_GROUND), 1.0, &ORIGIN, &P);
        t.apply(&current(hold), 1.05, &ORIGIN, &P);
        assert_eq!(t.mode(), Some(FlightMode::Offboard), "on the ground the mode goes with the HEARTBEAT's armed flag");
        t.apply(&landed(MavLandedState::MAV_LANDED_STATE_IN_AIR), 1.1, &ORIGIN, &P);
        t.apply(&current(rtl), 1.15, &ORIGIN, &P);
        assert_eq!(t.mode(), Some(FlightMode::AutoRtl));
        assert!(t.armed, "the rest is the HEARTBEAT's");
    }

    #[test]
    fn landed_state_and_battery() {
        let mut t = Telemetry::default();
        let ext = |s| {
            MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_MC,
                landed_state: s,
            })
        };
        t.apply(&ext(MavLandedState::MAV_LANDED_STATE_IN_AIR), 0.0, &ORIGIN, &P);
        assert_eq!(t.landed_state, LandedState::InAir);
        t.apply(&ext(MavLandedState::MAV_LANDED_STATE_ON_GROUND), 0.0, &ORIGIN, &P);
        assert!(t.landed_and_disarmed());
        t.apply(
            &MavMessage::SYS_STATUS(SYS_STATUS_DATA { battery_remaining: -1, ..Default::default() }),
            0.0,
            &ORIGIN,
            &P,
        );
        assert_eq!(t.battery_pct, None, "-1 is unknown");
        t.apply(
            &MavMessage::SYS_STATUS(SYS_STATUS_DATA { battery_remaining: 87, ..Default::default() }),
            0.0,
            &ORIGIN,
            &P,
        );
        assert_eq!(t.battery_pct, Some(87.0));
    }

    #[test]
    fn global_position_becomes_mission_enu() {
        let mut t = Telemetry::default();
        // 0.001° north of the origin, 10 m above home, flying north-east and climbing.
        t.apply(
            &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                lat: 473_987_420,
                lon: 85_455_940,
                alt: 498_000,
                relative_alt: 10_000,
                vx: 300,
                vy: 400,
                vz: -100,
                ..Default::default()
            }),
            3.0,
            &ORIGIN,
            &P,
        );
        let p = t.position.unwrap();
        assert!(p.east().abs() < 1e-3 && (p.north() - 111.187).abs() < 0.01 && p.up() == 10.0, "{p:?}");
        assert_eq!(t.velocity, Enu::new(4.0, 3.0, 1.0));
        t.apply(
            &MavMessage::HOME_POSITION(HOME_POSITION_DATA {
                latitude: 473_977_420,
                longitude: 85_455_940,
                altitude: 488_000,
                ..Default::default()
            }),
            3.5,
            &ORIGIN,
            &P,
        );
        let home = t.home.unwrap();
        assert!(home.east().abs() < 1e-6 && home.north().abs() < 1e-6 && home.up() == 0.0);
        let s = t.status(2, VehicleAddr { network: NetworkId(1), system_id: 3 }, 4.0, (0.5, 2.0), false);
        assert_eq!((s.vehicle, s.network, s.system_id, s.last_heard_s, s.lost), (2, NetworkId(1), 3, 3.5, false));
    }

    #[test]
    fn jumps_of_position_and_home_are_rejected_and_counted() {
        let mut t = Telemetry::default();
        let at = |lat| {
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { lat, lon: 85_455_940, ..Default::default() })
        };
        t.apply(&at(473_977_420), 1.0, &ORIGIN, &P);
        // 111 m north 0.1 s later: 1100 m/s.
        t.apply(&at(473_987_420), 1.1, &ORIGIN, &P);
        assert!(t.position.unwrap().north().abs() < 1e-6, "the jump was taken");
        t.apply(&at(i32::MAX), 1.2, &ORIGIN, &P);
        assert_eq!(t.implausible, 2, "off the globe too");
        // The same place after 10 s is a 11 m/s flight: taken.
        t.apply(&at(473_987_420), 11.0, &ORIGIN, &P);
        assert!((t.position.unwrap().north() - 111.19).abs() < 0.1, "{:?}", t.position);
        let home = |latitude| {
            MavMessage::HOME_POSITION(HOME_POSITION_DATA { latitude, longitude: 85_455_940, ..Default::default() })
        };
        t.apply(&home(473_977_420), 12.0, &ORIGIN, &P);
        t.apply(&home(473_987_420), 13.0, &ORIGIN, &P);
        assert!(t.home.unwrap().north().abs() < 1e-6, "a home 111 m away was taken");
        assert_eq!(t.implausible, 3);
    }

    #[test]
    fn quiet_then_lost_only_after_having_been_heard() {
        let mut t = Telemetry::default();
        assert!(!t.is_lost(100.0, 2.0), "never heard is not lost (connect reports that)");
        t.apply(&heartbeat(0, false), 10.0, &ORIGIN, &P);
        assert!(!t.is_lost(12.0, 2.0));
        assert!(t.is_lost(12.01, 2.0));
        let at = |now| {
            let s = t.status(0, VehicleAddr { network: NetworkId(0), system_id: 1 }, now, (0.5, 2.0), false);
            (s.quiet, s.lost)
        };
        assert_eq!([at(10.4), at(10.6), at(12.5)], [(false, false), (true, false), (true, true)]);
    }
}
