//! PX4 flight modes and their MAVLink encoding.
//!
//! Owns [`FlightMode`], [`LandedState`] and the `custom_mode` bit layout PX4 uses in HEARTBEAT
//! and MAV_CMD_DO_SET_MODE (`px4_custom_mode.h`): the main mode in bits 16..24 and the sub
//! mode (only meaningful for AUTO) in bits 24..32.

use serde::{Deserialize, Serialize};

/// PX4 main modes (`PX4_CUSTOM_MAIN_MODE_*`).
mod main_mode {
    pub const MANUAL: u8 = 1;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const OFFBOARD: u8 = 6;
}

/// PX4 AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
mod auto_sub_mode {
    pub const TAKEOFF: u8 = 2;
    pub const LOITER: u8 = 3;
    pub const MISSION: u8 = 4;
    pub const RTL: u8 = 5;
    pub const LAND: u8 = 6;
}

/// The PX4 flight modes the stub knows. Names follow PX4's (`AUTO.LOITER` is "Hold").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FlightMode {
    Manual,
    Posctl,
    Offboard,
    AutoTakeoff,
    AutoLoiter,
    AutoMission,
    AutoRtl,
    AutoLand,
}

impl FlightMode {
    /// `(main_mode, sub_mode)` as PX4 numbers them.
    pub fn px4_main_sub(self) -> (u8, u8) {
        use FlightMode::*;
        match self {
            Manual => (main_mode::MANUAL, 0),
            Posctl => (main_mode::POSCTL, 0),
            Offboard => (main_mode::OFFBOARD, 0),
            AutoTakeoff => (main_mode::AUTO, auto_sub_mode::TAKEOFF),
            AutoLoiter => (main_mode::AUTO, auto_sub_mode::LOITER),
            AutoMission => (main_mode::AUTO, auto_sub_mode::MISSION),
            AutoRtl => (main_mode::AUTO, auto_sub_mode::RTL),
            AutoLand => (main_mode::AUTO, auto_sub_mode::LAND),
        }
    }

    /// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.px4_main_sub();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// Decodes the main/sub pair of MAV_CMD_DO_SET_MODE (param2, param3). `None` for modes
    /// the stub does not model (ALTCTL, ACRO, STABILIZED, ...).
    pub fn from_px4(main: u8, sub: u8) -> Option<FlightMode> {
        use FlightMode::*;
        match (main, sub) {
            (main_mode::MANUAL, _) => Some(Manual),
            (main_mode::POSCTL, _) => Some(Posctl),
            (main_mode::OFFBOARD, _) => Some(Offboard),
            (main_mode::AUTO, auto_sub_mode::TAKEOFF) => Some(AutoTakeoff),
            (main_mode::AUTO, auto_sub_mode::LOITER) => Some(AutoLoiter),
            (main_mode::AUTO, auto_sub_mode::MISSION) => Some(AutoMission),
            (main_mode::AUTO, auto_sub_mode::RTL) => Some(AutoRtl),
            (main_mode::AUTO, auto_sub_mode::LAND) => Some(AutoLand),
            _ => None,
        }
    }

    /// Decodes a HEARTBEAT `custom_mode`.
    pub fn from_custom_mode(custom_mode: u32) -> Option<FlightMode> {
        Self::from_px4(((custom_mode >> 16) & 0xff) as u8, (custom_mode >> 24) as u8)
    }

    /// True for modes in which PX4 controls the vehicle autonomously (AUTO.* and OFFBOARD);
    /// used for the HEARTBEAT base_mode flags PX4 adds.
    pub fn is_autonomous(self) -> bool {
        !matches!(self, FlightMode::Manual | FlightMode::Posctl)
    }
}

/// MAV_LANDED_STATE as the stub reports it in EXTENDED_SYS_STATE.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LandedState {
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

impl LandedState {
    pub fn is_airborne(self) -> bool {
        self != LandedState::OnGround
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn custom_mode_encoding_matches_px4() {
        assert_eq!(FlightMode::Manual.custom_mode(), 0x0001_0000);
        assert_eq!(FlightMode::Posctl.custom_mode(), 0x0003_0000);
        assert_eq!(FlightMode::Offboard.custom_mode(), 0x0006_0000);
        assert_eq!(FlightMode::AutoTakeoff.custom_mode(), 0x0204_0000);
        assert_eq!(FlightMode::AutoLoiter.custom_mode(), 0x0304_0000);
        assert_eq!(FlightMode::AutoMission.custom_mode(), 0x0404_0000);
        assert_eq!(FlightMode::AutoRtl.custom_mode(), 0x0504_0000);
        assert_eq!(FlightMode::AutoLand.custom_mode(), 0x0604_0000);
    }

    #[test]
    fn custom_mode_round_trips() {
        use FlightMode::*;
        for m in [Manual, Posctl, Offboard, AutoTakeoff, AutoLoiter, AutoMission, AutoRtl, AutoLand] {
            assert_eq!(FlightMode::from_custom_mode(m.custom_mode()), Some(m));
        }
        assert_eq!(FlightMode::from_px4(2, 0), None, "ALTCTL is not modelled");
        assert_eq!(FlightMode::from_px4(4, 9), None, "unknown AUTO sub mode");
    }
}
