//! What the executor knows about one vehicle, from its telemetry. Pure: no I/O, no clock.
//!
//! Owns the decoding of PX4's HEARTBEAT `custom_mode` ([`FlightMode`]), of
//! EXTENDED_SYS_STATE ([`LandedState`]), the per-system record [`Telemetry`] that
//! [`Telemetry::apply`] updates from each received message, and the public snapshot
//! [`VehicleStatus`].

use super::frame::{horizontal_from_global, velocity_from_ned_cm, Enu};
use super::plausibility::Plausibility;
use crate::mission::GeoOrigin;
use mavlink::dialects::common::{MavAutopilot, MavLandedState, MavMessage, MavModeFlag};
use std::fmt;

/// PX4 main modes (`px4_custom_mode.h`, `PX4_CUSTOM_MAIN_MODE_*`).
pub(crate) mod main_mode {
    pub const MANUAL: u8 = 1;
    pub const ALTCTL: u8 = 2;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const ACRO: u8 = 5;
    pub const OFFBOARD: u8 = 6;
    pub const STABILIZED: u8 = 7;
}

/// PX4 AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
mod auto_sub_mode {
    pub const READY: u8 = 1;
    pub const TAKEOFF: u8 = 2;
    pub const LOITER: u8 = 3;
    pub const MISSION: u8 = 4;
    pub const RTL: u8 = 5;
    pub const LAND: u8 = 6;
    pub const FOLLOW_TARGET: u8 = 8;
    pub const PRECLAND: u8 = 9;
}

/// A PX4 flight mode as the HEARTBEAT reports it. Names follow PX4 (`AUTO.LOITER` is Hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FlightMode {
    Manual,
    Altctl,
    Posctl,
    Acro,
    Stabilized,
    Offboard,
    AutoReady,
    AutoTakeoff,
    AutoLoiter,
    AutoMission,
    AutoRtl,
    AutoLand,
    AutoFollowTarget,
    AutoPrecland,
    /// A mode this decoder does not name (newer PX4, or another autopilot's numbering).
    Other {
        main: u8,
        sub: u8,
    },
}

impl FlightMode {
    /// Decodes PX4's `custom_mode`: main mode in bits 16..24, sub mode in bits 24..32.
    pub fn from_custom_mode(custom_mode: u32) -> FlightMode {
        use FlightMode::*;
        let main = ((custom_mode >> 16) & 0xff) as u8;
        let sub = (custom_mode >> 24) as u8;
        match (main, sub) {
            (main_mode::MANUAL, _) => Manual,
            (main_mode::ALTCTL, _) => Altctl,
            (main_mode::POSCTL, _) => Posctl,
            (main_mode::ACRO, _) => Acro,
            (main_mode::STABILIZED, _) => Stabilized,
            (main_mode::OFFBOARD, _) => Offboard,
            (main_mode::AUTO, auto_sub_mode::READY) => AutoReady,
            (main_mode::AUTO, auto_sub_mode::TAKEOFF) => AutoTakeoff,
            (main_mode::AUTO, auto_sub_mode::LOITER) => AutoLoiter,
            (main_mode::AUTO, auto_sub_mode::MISSION) => AutoMission,
            (main_mode::AUTO, auto_sub_mode::RTL) => AutoRtl,
            (main_mode::AUTO, auto_sub_mode::LAND) => AutoLand,
            (main_mode::AUTO, auto_sub_mode::FOLLOW_TARGET) => AutoFollowTarget,
            (main_mode::AUTO, auto_sub_mode::PRECLAND) => AutoPrecland,
            (main, sub) => Other { main, sub },
        }
    }
}

impl fmt::Display for FlightMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FlightMode::*;
        let name = match self {
            Manual => "MANUAL",
            Altctl => "ALTCTL",
            Posctl => "POSCTL",
            Acro => "ACRO",
            Stabilized => "STABILIZED",
            Offboard => "OFFBOARD",
            AutoReady => "AUTO.READY",
            AutoTakeoff => "AUTO.TAKEOFF",
            AutoLoiter => "AUTO.LOITER",
            AutoMission => "AUTO.MISSION",
            AutoRtl => "AUTO.RTL",
            AutoLand => "AUTO.LAND",
            AutoFollowTarget => "AUTO.FOLLOW_TARGET",
            AutoPrecland => "AUTO.PRECLAND",
            Other { main, sub } => return write!(f, "mode {main}.{sub}"),
        };
        f.write_str(name)
    }
}

/// MAV_LANDED_STATE from EXTENDED_SYS_STATE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum LandedState {
    /// Not reported (yet).
    #[default]
    Undefined,
    OnGround,
    InAir,
    Takeoff,
    Landing,
}

impl From<MavLandedState> for LandedState {
    fn from(s: MavLandedState) -> Self {
        match s {
            MavLandedState::MAV_LANDED_STATE_UNDEFINED => LandedState::Undefined,
            MavLandedState::MAV_LANDED_STATE_ON_GROUND => LandedState::OnGround,
            MavLandedState::MAV_LANDED_STATE_IN_AIR => LandedState::InAir,
            MavLandedState::MAV_LANDED_STATE_TAKEOFF => LandedState::Takeoff,
            MavLandedState::MAV_LANDED_STATE_LANDING => LandedState::Landing,
        }
    }
}

/// A snapshot of one vehicle ([`super::Fleet::status`]). Times are mission seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleStatus {
    /// Index in the fleet (0-based); the system id is `vehicle + 1`.
    pub vehicle: usize,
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
    /// Silent for longer than [`super::FleetConfig::lost_after_s`].
    pub lost: bool,
    /// HOME_POSITION in the mission frame (`up` is 0 by the frame's definition).
    pub home: Option<Enu>,
}

/// Everything received from one system id, as last reported.
#[derive(Debug, Clone, Default)]
pub(crate) struct Telemetry {
    /// `custom_mode` of the last HEARTBEAT; `None` before the first.
    pub custom_mode: Option<u32>,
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
    pub fn apply(&mut self, msg: &MavMessage, now_s: f64, origin: &GeoOrigin, plausible: &Plausibility) {
        self.last_heard_s = Some(now_s);
        match msg {
            MavMessage::HEARTBEAT(hb) => {
                self.custom_mode = Some(hb.custom_mode);
                self.is_px4 = hb.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4;
                self.armed = hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
            }
            MavMessage::GLOBAL_POSITION_INT(p) => {
                let position = on_globe(p.lat, p.lon).then(|| {
                    let (x, y) = horizontal_from_global(origin, p.lat, p.lon, p.alt);
                    Enu::new(x, y, f64::from(p.relative_alt) * 1e-3)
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
                let home = on_globe(h.latitude, h.longitude).then(|| {
                    let (x, y) = horizontal_from_global(origin, h.latitude, h.longitude, h.altitude);
                    Enu::new(x, y, 0.0)
                });
                match home.filter(|&q| plausible.home(self.home, q)) {
                    Some(q) => self.home = Some(q),
                    None => self.implausible += 1,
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

    /// The public snapshot. Before the first HEARTBEAT and position, which only happens before
    /// [`super::Fleet::connect`] returns, the mode reads `Other { main: 0, sub: 0 }` and the
    /// position the origin.
    pub fn status(&self, vehicle: usize, now_s: f64, lost_after_s: f64) -> VehicleStatus {
        VehicleStatus {
            vehicle,
            system_id: system_id(vehicle),
            position: self.position.unwrap_or_default(),
            velocity: self.velocity,
            armed: self.armed,
            mode: self.mode().unwrap_or(FlightMode::Other { main: 0, sub: 0 }),
            landed_state: self.landed_state,
            landed: self.landed_state == LandedState::OnGround,
            battery_pct: self.battery_pct,
            last_heard_s: self.last_heard_s.unwrap_or(f64::NEG_INFINITY),
            lost: self.is_lost(now_s, lost_after_s),
            home: self.home,
        }
    }
}

/// A latitude and longitude (degE7) that exist.
fn on_globe(lat_e7: i32, lon_e7: i32) -> bool {
    lat_e7.unsigned_abs() <= 900_000_000 && lon_e7.unsigned_abs() <= 1_800_000_000
}

/// PX4's multi-vehicle convention: vehicle `i` has system id `i + 1`. The fleet holds at
/// most 254 vehicles (255 is the executor itself), checked when it is configured.
pub(crate) fn system_id(vehicle: usize) -> u8 {
    u8::try_from(vehicle + 1).unwrap_or(u8::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::*;

    const ORIGIN: GeoOrigin = GeoOrigin::PX4_SITL_HOME;
    const P: Plausibility = Plausibility::for_fleet_speed(5.0);

    #[test]
    fn custom_mode_decodes_px4_modes() {
        let px4 = |main: u32, sub: u32| (main << 16) | (sub << 24);
        assert_eq!(FlightMode::from_custom_mode(px4(6, 0)), FlightMode::Offboard);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 3)), FlightMode::AutoLoiter);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 5)), FlightMode::AutoRtl);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 6)), FlightMode::AutoLand);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 2)), FlightMode::AutoTakeoff);
        assert_eq!(FlightMode::from_custom_mode(px4(3, 0)), FlightMode::Posctl);
        // The sub mode only matters for AUTO.
        assert_eq!(FlightMode::from_custom_mode(px4(6, 9)), FlightMode::Offboard);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 7)), FlightMode::Other { main: 4, sub: 7 });
        assert_eq!(FlightMode::from_custom_mode(0), FlightMode::Other { main: 0, sub: 0 });
        assert_eq!(FlightMode::AutoLand.to_string(), "AUTO.LAND");
        assert_eq!(FlightMode::Other { main: 4, sub: 7 }.to_string(), "mode 4.7");
    }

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
        assert!(p.x.abs() < 1e-3 && (p.y - 111.187).abs() < 0.01 && p.up == 10.0, "{p:?}");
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
        assert!(home.x.abs() < 1e-6 && home.y.abs() < 1e-6 && home.up == 0.0);
        let s = t.status(2, 4.0, 2.0);
        assert_eq!((s.vehicle, s.system_id, s.last_heard_s, s.lost), (2, 3, 3.5, false));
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
        assert!(t.position.unwrap().y.abs() < 1e-6, "the jump was taken");
        t.apply(&at(i32::MAX), 1.2, &ORIGIN, &P);
        assert_eq!(t.implausible, 2, "off the globe too");
        // The same place after 10 s is a 11 m/s flight: taken.
        t.apply(&at(473_987_420), 11.0, &ORIGIN, &P);
        assert!((t.position.unwrap().y - 111.19).abs() < 0.1, "{:?}", t.position);
        let home = |latitude| {
            MavMessage::HOME_POSITION(HOME_POSITION_DATA { latitude, longitude: 85_455_940, ..Default::default() })
        };
        t.apply(&home(473_977_420), 12.0, &ORIGIN, &P);
        t.apply(&home(473_987_420), 13.0, &ORIGIN, &P);
        assert!(t.home.unwrap().y.abs() < 1e-6, "a home 111 m away was taken");
        assert_eq!(t.implausible, 3);
    }

    #[test]
    fn lost_only_after_having_been_heard() {
        let mut t = Telemetry::default();
        assert!(!t.is_lost(100.0, 2.0), "never heard is not lost (connect reports that)");
        t.apply(&heartbeat(0, false), 10.0, &ORIGIN, &P);
        assert!(!t.is_lost(12.0, 2.0));
        assert!(t.is_lost(12.01, 2.0));
        assert!(t.status(0, 12.5, 2.0).lost);
    }
}
