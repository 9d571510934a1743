//! The simulated world: all vehicles, the fixed-step sim clock, scheduled faults, the recorder.
//!
//! Owns spawning (a grid around the depot), stepping every vehicle at the physics rate up to a
//! requested sim time, the time-triggered faults (silent link, battery failure) and routing of
//! messages into and out of the vehicles. Synchronous: the async runtime in `lib.rs` calls
//! `World::advance_to` with the sim clock and `World::deliver` for received messages.

use crate::autopilot::Autopilot;
use crate::config::{Fault, SitlConfig};
use crate::record::Recorder;
use crate::telemetry::StreamScheduler;
use crate::vehicle::Vehicle;
use mavlink::dialects::common::MavMessage;
use mavlink::MavHeader;
use serde::{Deserialize, Serialize};
use swarm_geo::{Enu, Geodetic, MapProjection};
use swarm_px4::{FlightMode, LandedState, Layout, NetworkId};

/// A vehicle as seen from outside, at one instant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleState {
    pub index: usize,
    /// Its network (0 when there is one) and its system id there.
    #[serde(default)]
    pub network: NetworkId,
    pub system_id: u8,
    pub t_s: f64,
    pub position_enu_m: Enu,
    pub velocity_enu_mps: Enu,
    pub position_geo: Geodetic,
    /// Compass heading, 0 = north, clockwise, 0..360.
    pub heading_deg: f64,
    pub home_enu_m: Enu,
    pub armed: bool,
    pub mode: FlightMode,
    pub landed_state: LandedState,
    pub battery_remaining_pct: f64,
    pub battery_failed: bool,
    pub in_failsafe: bool,
    /// A [`Fault::Silent`] or [`Fault::Dropout`] holds now: nothing goes in or out.
    pub link_silent: bool,
}

/// Spawn points: a grid centred on the depot with `spacing` metres between neighbours,
/// filled row by row (west to east, south to north).
pub fn spawn_points(vehicles: usize, spacing: f64) -> Vec<Enu> {
    let cols = (vehicles as f64).sqrt().ceil().max(1.0) as usize;
    let rows = vehicles.div_ceil(cols);
    let centre = |i: usize, n: usize| (i as f64 - (n as f64 - 1.0) / 2.0) * spacing;
    (0..vehicles).map(|i| Enu::new(centre(i % cols, cols), centre(i / cols, rows), 0.0)).collect()
}

pub(crate) struct World {
    autopilots: Vec<Autopilot>,
    plane: MapProjection,
    /// Physics steps taken; sim time is `steps * step_s` (a count does not drift like a sum).
    steps: u64,
    step_s: f64,
    /// Per vehicle: when its link is silent, [from, until) in sim seconds.
    silent_s: Vec<Vec<(f64, f64)>>,
    /// Injected events still to come: (sim time, vehicle, what), latest first.
    events: Vec<(f64, usize, Injected)>,
    recorder: Recorder,
}

/// What a [`Fault`] does to a vehicle at its time.
#[derive(Debug, Clone, Copy)]
enum Injected {
    BatteryFailure,
    Return,
}

impl World {
    /// The vehicles of `config`, each with its system id from `layout` (`config`'s own).
    pub fn new(config: &SitlConfig, layout: Layout) -> Self {
        let plane = MapProjection::new(config.origin);
        let n = config.vehicles;
        // Golden-ratio phases spread the vehicles' telemetry evenly over each interval.
        let phase = |i: usize| (i as f64 * 0.618_033_988_75).fract();
        let autopilots: Vec<Autopilot> = spawn_points(n, config.spawn_spacing_m)
            .into_iter()
            .enumerate()
            .map(|(i, home)| {
                Autopilot::new(
                    layout.addr(i),
                    Vehicle::new(config.vehicle.clone(), home),
                    plane,
                    StreamScheduler::new(&config.telemetry, phase(i)),
                    config.speedup,
                )
            })
            .collect();
        let mut silent_s = vec![Vec::new(); n];
        let mut events = Vec::new();
        for fault in &config.faults {
            match *fault {
                Fault::Silent { vehicle, at_s } => silent_s[vehicle].push((at_s, f64::INFINITY)),
                Fault::Dropout { vehicle, at_s, for_s } => silent_s[vehicle].push((at_s, at_s + for_s)),
                Fault::BatteryFailure { vehicle, at_s } => events.push((at_s, vehicle, Injected::BatteryFailure)),
                Fault::Return { vehicle, at_s } => events.push((at_s, vehicle, Injected::Return)),
                Fault::PacketLoss { .. } | Fault::Latency { .. } => {} // applied by the link
            }
        }
        events.sort_by(|a, b| b.0.total_cmp(&a.0));
        let recorder = Recorder::new(autopilots.iter().map(|ap| ap.addr().system_id), config.track_rate_hz);
        Self { autopilots, plane, steps: 0, step_s: 1.0 / config.physics_rate_hz, silent_s, events, recorder }
    }

    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.step_s
    }

    pub fn is_silent(&self, vehicle: usize) -> bool {
        let now = self.time_s();
        self.silent_s[vehicle].iter().any(|&(from, until)| (from..until).contains(&now))
    }

    /// Steps the physics up to sim time `t_s` (whole steps only) and hands every telemetry
    /// message due on the way to `emit(vehicle, message)`.
    pub fn advance_to(&mut self, t_s: f64, emit: &mut dyn FnMut(usize, &MavMessage)) {
        while (self.steps + 1) as f64 * self.step_s <= t_s + 1e-9 {
            self.steps += 1;
            let now = self.time_s();
            while let Some(&(_, i, event)) = self.events.last().filter(|(at_s, ..)| now >= *at_s) {
                self.events.pop();
                let ap = &mut self.autopilots[i];
                tracing::warn!(vehicle = i, addr = %ap.addr(), "injected {event:?}");
                match event {
                    Injected::BatteryFailure => ap.vehicle_mut().fail_battery(),
                    Injected::Return => {
                        let result = ap.vehicle_mut().return_to_launch();
                        tracing::info!(vehicle = i, "RTL: {result:?}");
                    }
                }
            }
            for ap in &mut self.autopilots {
                ap.vehicle_mut().step(self.step_s);
            }
            let observed: Vec<(Enu, bool)> = self
                .autopilots
                .iter()
                .map(|ap| (ap.vehicle().position(), ap.vehicle().landed_state().is_airborne()))
                .collect();
            self.recorder.observe(now, &observed);
            for i in 0..self.autopilots.len() {
                if self.is_silent(i) {
                    continue;
                }
                for msg in self.autopilots[i].due_telemetry() {
                    emit(i, &msg);
                }
            }
        }
    }

    /// A message that arrived for `vehicle` at sim time `at_s`, handled there: the world first
    /// steps up to it if it is behind (telemetry due on the way to `emit`). Returns the replies.
    pub fn deliver_at(
        &mut self,
        at_s: f64,
        vehicle: usize,
        from: MavHeader,
        msg: &MavMessage,
        emit: &mut dyn FnMut(usize, &MavMessage),
    ) -> Vec<MavMessage> {
        self.advance_to(at_s, emit);
        // None once the link is silent.
        if self.is_silent(vehicle) {
            return Vec::new();
        }
        self.autopilots[vehicle].handle(from, msg)
    }

    pub fn snapshot(&self) -> Vec<VehicleState> {
        self.autopilots
            .iter()
            .enumerate()
            .map(|(index, ap)| {
                let v = ap.vehicle();
                VehicleState {
                    index,
                    network: ap.addr().network,
                    system_id: ap.addr().system_id,
                    t_s: self.time_s(),
                    position_enu_m: v.position(),
                    velocity_enu_mps: v.velocity(),
                    position_geo: self.plane.to_geodetic(v.position()),
                    heading_deg: v.heading().to_degrees(),
                    home_enu_m: v.home(),
                    armed: v.armed(),
                    mode: v.mode(),
                    landed_state: v.landed_state(),
                    battery_remaining_pct: v.battery_remaining_pct(),
                    battery_failed: v.battery_failed(),
                    in_failsafe: v.in_failsafe(),
                    link_silent: self.is_silent(index),
                }
            })
            .collect()
    }

    pub fn recorder(&self) -> &Recorder {
        &self.recorder
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spawn_grid_keeps_spacing_and_is_centred() {
        for n in 1..=30 {
            let pts = spawn_points(n, 3.0);
            assert_eq!(pts.len(), n);
            for (i, a) in pts.iter().enumerate() {
                for b in &pts[i + 1..] {
                    assert!(a.distance(*b) >= 3.0 - 1e-9);
                }
            }
        }
        assert_eq!(spawn_points(1, 3.0), vec![Enu::ZERO]);
        assert_eq!(spawn_points(2, 3.0), vec![Enu::new(-1.5, 0.0, 0.0), Enu::new(1.5, 0.0, 0.0)]);
    }

    #[test]
    fn silent_vehicle_stops_talking_and_listening_at_its_time() {
        let config =
            SitlConfig { vehicles: 2, faults: vec![Fault::Silent { vehicle: 1, at_s: 2.0 }], ..Default::default() };
        let mut world = World::new(&config, config.layout().unwrap());
        let mut heartbeats = [0usize; 2];
        let mut count = |v: usize, m: &MavMessage| {
            if matches!(m, MavMessage::HEARTBEAT(_)) {
                heartbeats[v] += 1;
            }
        };
        world.advance_to(10.0, &mut count);
        assert_eq!(heartbeats[0], 11, "t = 0.02 (first step), 1, 2, ..., 10");
        assert_eq!(heartbeats[1], 2, "only before t = 2 s");
        assert!(world.is_silent(1) && !world.is_silent(0));
        assert!(world.snapshot()[1].link_silent);
    }

    /// A vehicle in OFFBOARD, hovering at 5 m at sim time 10 s, and its setpoint at time `t`.
    fn offboard_at_ten_seconds(faults: Vec<Fault>) -> (World, impl Fn(f64) -> (f64, MavMessage)) {
        use mavlink::dialects::common::{MavCmd, MavFrame, COMMAND_LONG_DATA, SET_POSITION_TARGET_LOCAL_NED_DATA};
        let config = SitlConfig { vehicles: 1, faults, ..Default::default() };
        let mut world = World::new(&config, config.layout().unwrap());
        let command = |command, [param1, param2, param7]: [f32; 3]| {
            MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                command,
                param1,
                param2,
                param7,
                target_system: 1,
                target_component: 1,
                ..Default::default()
            })
        };
        let setpoint = |t: f64| {
            let sp = SET_POSITION_TARGET_LOCAL_NED_DATA {
                z: -5.0,
                target_system: 1,
                target_component: 1,
                coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                ..Default::default()
            };
            (t, MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp))
        };
        let gcs = MavHeader { system_id: 254, component_id: 190, sequence: 0 };
        let mut quiet = |_: usize, _: &MavMessage| {};
        world.deliver_at(0.0, 0, gcs, &command(MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, [1.0, 0.0, 0.0]), &mut quiet);
        world.deliver_at(0.0, 0, gcs, &command(MavCmd::MAV_CMD_NAV_TAKEOFF, [f32::NAN; 3]), &mut quiet);
        world.deliver_at(5.0, 0, gcs, &setpoint(5.0).1, &mut quiet);
        world.deliver_at(5.0, 0, gcs, &command(MavCmd::MAV_CMD_DO_SET_MODE, [1.0, 6.0, 0.0]), &mut quiet);
        for i in 1..=100 {
            let (t, sp) = setpoint(5.0 + f64::from(i) * 0.05);
            world.deliver_at(t, 0, gcs, &sp, &mut quiet);
        }
        let s = &world.snapshot()[0];
        assert_eq!((s.mode, s.armed, s.landed_state), (FlightMode::Offboard, true, LandedState::InAir));
        (world, move |t| (t, setpoint(t).1))
    }

    #[test]
    fn an_injected_return_switches_to_rtl_at_its_time_and_flies_home() {
        let gcs = MavHeader { system_id: 254, component_id: 190, sequence: 0 };
        let mut quiet = |_: usize, _: &MavMessage| {};
        let (mut world, setpoint) = offboard_at_ten_seconds(vec![Fault::Return { vehicle: 0, at_s: 12.0 }]);
        for i in 1..=60 {
            let (t, sp) = setpoint(10.0 + f64::from(i) * 0.05);
            world.deliver_at(t, 0, gcs, &sp, &mut quiet);
            let expected = if t < 12.0 { FlightMode::Offboard } else { FlightMode::AutoRtl };
            assert_eq!(world.snapshot()[0].mode, expected, "at {t} s");
        }
        world.advance_to(200.0, &mut quiet);
        let s = &world.snapshot()[0];
        assert!(!s.armed && s.landed_state == LandedState::OnGround, "{s:?}");
        assert!(s.position_enu_m.horizontal_distance(s.home_enu_m) < 1.0, "{s:?}");
    }

    #[test]
    fn messages_are_handled_at_their_arrival_time_when_the_world_runs_late() {
        let gcs = MavHeader { system_id: 254, component_id: 190, sequence: 0 };
        let mut quiet = |_: usize, _: &MavMessage| {};
        // The world loop was held off from 10 s to 13 s while setpoints kept arriving: handled
        // at their times, none is older than COM_OF_LOSS_T (1 s) when the world steps on.
        let (mut world, setpoint) = offboard_at_ten_seconds(Vec::new());
        for i in 1..=60 {
            let (t, sp) = setpoint(10.0 + f64::from(i) * 0.05);
            world.deliver_at(t, 0, gcs, &sp, &mut quiet);
        }
        assert_eq!((world.time_s(), world.snapshot()[0].mode), (13.0, FlightMode::Offboard));
        // Stepping to 13 s before handling them is the offboard loss a late loop would fake.
        let (mut world, setpoint) = offboard_at_ten_seconds(Vec::new());
        world.advance_to(13.0, &mut quiet);
        let (t, sp) = setpoint(13.0);
        world.deliver_at(t, 0, gcs, &sp, &mut quiet);
        assert_eq!(world.snapshot()[0].mode, FlightMode::AutoRtl);
    }

    #[test]
    fn a_dropout_ends_and_the_vehicle_talks_again() {
        let config = SitlConfig {
            vehicles: 1,
            faults: vec![Fault::Dropout { vehicle: 0, at_s: 2.5, for_s: 5.0 }],
            ..Default::default()
        };
        let mut world = World::new(&config, config.layout().unwrap());
        let mut heartbeats = 0;
        world
            .advance_to(7.0, &mut |_, m: &MavMessage| heartbeats += usize::from(matches!(m, MavMessage::HEARTBEAT(_))));
        assert_eq!(heartbeats, 3, "t = 0.02, 1, 2: silent from 2.5");
        assert!(world.is_silent(0));
        world.advance_to(10.0, &mut |_, m: &MavMessage| {
            heartbeats += usize::from(matches!(m, MavMessage::HEARTBEAT(_)))
        });
        assert_eq!(heartbeats, 6, "and again at 8, 9, 10 once the dropout ended at 7.5");
        assert!(!world.is_silent(0));
    }
}
