//! PX4 flight modes and landed states, and their MAVLink encoding.
//!
//! Owns [`FlightMode`] and the `custom_mode` bit layout PX4 uses in HEARTBEAT and
//! MAV_CMD_DO_SET_MODE (`src/modules/commander/px4_custom_mode.h`): the main mode in bits
//! 16..24, the sub mode (only meaningful for AUTO) in bits 24..32; and [`LandedState`], the
//! MAV_LANDED_STATE of EXTENDED_SYS_STATE.

use mavlink::dialects::common::MavLandedState;
use serde::{Deserialize, Serialize};
use std::fmt;

/// PX4 main modes (`PX4_CUSTOM_MAIN_MODE_*`).
pub mod main_mode {
    pub const MANUAL: u8 = 1;
    pub const ALTCTL: u8 = 2;
    pub const POSCTL: u8 = 3;
    pub const AUTO: u8 = 4;
    pub const ACRO: u8 = 5;
    pub const OFFBOARD: u8 = 6;
    pub const STABILIZED: u8 = 7;
}

/// PX4 AUTO sub modes (`PX4_CUSTOM_SUB_MODE_AUTO_*`).
pub mod auto_sub_mode {
    pub const READY: u8 = 1;
    pub const TAKEOFF: u8 = 2;
    pub const LOITER: u8 = 3;
    pub const MISSION: u8 = 4;
    pub const RTL: u8 = 5;
    pub const LAND: u8 = 6;
    pub const FOLLOW_TARGET: u8 = 8;
    pub const PRECLAND: u8 = 9;
}

/// A PX4 flight mode. Names follow PX4 (`AUTO.LOITER` is Hold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
    /// A mode without a name here (newer PX4, or another autopilot's numbering).
    Other {
        main: u8,
        sub: u8,
    },
}

/// The named modes with their `(main, sub)` numbers; the sub mode is 0 outside AUTO.
const NUMBERED: [(FlightMode, u8, u8); 14] = {
    use auto_sub_mode as sub;
    use main_mode as main;
    use FlightMode::*;
    [
        (Manual, main::MANUAL, 0),
        (Altctl, main::ALTCTL, 0),
        (Posctl, main::POSCTL, 0),
        (Acro, main::ACRO, 0),
        (Stabilized, main::STABILIZED, 0),
        (Offboard, main::OFFBOARD, 0),
        (AutoReady, main::AUTO, sub::READY),
        (AutoTakeoff, main::AUTO, sub::TAKEOFF),
        (AutoLoiter, main::AUTO, sub::LOITER),
        (AutoMission, main::AUTO, sub::MISSION),
        (AutoRtl, main::AUTO, sub::RTL),
        (AutoLand, main::AUTO, sub::LAND),
        (AutoFollowTarget, main::AUTO, sub::FOLLOW_TARGET),
        (AutoPrecland, main::AUTO, sub::PRECLAND),
    ]
};

impl FlightMode {
    /// `(main, sub)` as PX4 numbers them.
    pub fn main_sub(self) -> (u8, u8) {
        match self {
            FlightMode::Other { main, sub } => (main, sub),
            named => NUMBERED
                .iter()
                .find(|(m, ..)| *m == named)
                .map(|&(_, main, sub)| (main, sub))
                .expect("every named mode is in NUMBERED"),
        }
    }

    /// The mode of PX4's `(main, sub)`: the sub mode counts only for AUTO.
    pub fn from_main_sub(main: u8, sub: u8) -> FlightMode {
        let sub_counts = main == main_mode::AUTO;
        NUMBERED
            .iter()
            .find(|&&(_, m, s)| m == main && (!sub_counts || s == sub))
            .map_or(FlightMode::Other { main, sub }, |&(mode, ..)| mode)
    }

    /// HEARTBEAT `custom_mode`: `main << 16 | sub << 24`.
    pub fn custom_mode(self) -> u32 {
        let (main, sub) = self.main_sub();
        (u32::from(main) << 16) | (u32::from(sub) << 24)
    }

    /// Decodes a HEARTBEAT `custom_mode`.
    pub fn from_custom_mode(custom_mode: u32) -> FlightMode {
        Self::from_main_sub(((custom_mode >> 16) & 0xff) as u8, (custom_mode >> 24) as u8)
    }

    /// AUTO.* and OFFBOARD: PX4 controls the vehicle by itself, and its HEARTBEAT says so in
    /// `base_mode` (AUTO, GUIDED and STABILIZE enabled).
    pub fn is_autonomous(self) -> bool {
        matches!(self.main_sub().0, main_mode::AUTO | main_mode::OFFBOARD)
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

/// MAV_LANDED_STATE, as EXTENDED_SYS_STATE reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum LandedState {
    /// Not reported (yet).
    #[default]
    Undefined,
    OnGround,
    InAir,
    Takeoff,
    Landing,
}

impl LandedState {
    /// Taking off, in the air or landing.
    pub fn is_airborne(self) -> bool {
        matches!(self, LandedState::Takeoff | LandedState::InAir | LandedState::Landing)
    }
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

impl From<LandedState> for MavLandedState {
    fn from(s: LandedState) -> Self {
        match s {
            LandedState::Undefined => MavLandedState::MAV_LANDED_STATE_UNDEFINED,
            LandedState::OnGround => MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            LandedState::InAir => MavLandedState::MAV_LANDED_STATE_IN_AIR,
            LandedState::Takeoff => MavLandedState::MAV_LANDED_STATE_TAKEOFF,
            LandedState::Landing => MavLandedState::MAV_LANDED_STATE_LANDING,
        }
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
        assert_eq!(FlightMode::Other { main: 4, sub: 7 }.custom_mode(), 0x0704_0000);
    }

    #[test]
    fn custom_mode_decodes_px4_modes() {
        let px4 = |main: u32, sub: u32| (main << 16) | (sub << 24);
        assert_eq!(FlightMode::from_custom_mode(px4(6, 0)), FlightMode::Offboard);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 3)), FlightMode::AutoLoiter);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 5)), FlightMode::AutoRtl);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 6)), FlightMode::AutoLand);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 2)), FlightMode::AutoTakeoff);
        assert_eq!(FlightMode::from_custom_mode(px4(3, 0)), FlightMode::Posctl);
        assert_eq!(FlightMode::from_custom_mode(px4(2, 0)), FlightMode::Altctl);
        // The sub mode only matters for AUTO.
        assert_eq!(FlightMode::from_custom_mode(px4(6, 9)), FlightMode::Offboard);
        assert_eq!(FlightMode::from_custom_mode(px4(4, 7)), FlightMode::Other { main: 4, sub: 7 });
        assert_eq!(FlightMode::from_custom_mode(0), FlightMode::Other { main: 0, sub: 0 });
        assert_eq!(FlightMode::AutoLand.to_string(), "AUTO.LAND");
        assert_eq!(FlightMode::Other { main: 4, sub: 7 }.to_string(), "mode 4.7");
    }

    #[test]
    fn every_mode_round_trips() {
        for (mode, ..) in NUMBERED.into_iter().chain([(FlightMode::Other { main: 9, sub: 1 }, 0, 0)]) {
            assert_eq!(FlightMode::from_custom_mode(mode.custom_mode()), mode);
            let (main, sub) = mode.main_sub();
            assert_eq!(FlightMode::from_main_sub(main, sub), mode);
        }
    }

    #[test]
    fn autonomous_modes_are_auto_and_offboard() {
        assert!(FlightMode::Offboard.is_autonomous() && FlightMode::AutoLoiter.is_autonomous());
        assert!(FlightMode::Other { main: main_mode::AUTO, sub: 7 }.is_autonomous());
        assert!(!FlightMode::Posctl.is_autonomous() && !FlightMode::Manual.is_autonomous());
        assert!(!FlightMode::Altctl.is_autonomous());
    }

    #[test]
    fn landed_state_both_ways() {
        for s in [
            LandedState::Undefined,
            LandedState::OnGround,
            LandedState::InAir,
            LandedState::Takeoff,
            LandedState::Landing,
        ] {
            assert_eq!(LandedState::from(MavLandedState::from(s)), s);
        }
        assert!(!LandedState::OnGround.is_airborne() && !LandedState::Undefined.is_airborne());
        assert!(LandedState::Takeoff.is_airborne() && LandedState::Landing.is_airborne());
    }
}
