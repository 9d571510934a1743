//! The fleet against the SITL stub over real loopback UDP: take-off, goto, landing, a silent
//! vehicle, the return failsafe, a missing vehicle, packet loss, and one socket for all.
//! The stub binds ephemeral ports and the fleet speaks first to them (`Endpoint::UdpOut`), so
//! no test binds a fixed port.
//!
//! Most tests fly in lockstep ([`LOCKSTEP`]): the stub and the fleet on the test's paused
//! current-thread runtime, so that they run in parallel, as fast as the CPU allows, and the
//! same under any load. Two keep wall time ([`WALL`], 10×): the first flight again, and the
//! stall of the executor's runtime, which only wall time can show.

use std::time::Duration;
use swarm_fleet::{
    Carrot, Endpoint, Fleet, FleetConfig, FleetError, FlightMode, Layout, Missing, NetworkId, Pace, VehicleAddr,
};
use swarm_geo::{Enu, Geodetic};
use swarm_sitl::{start, Fault, LandedState, OffboardLossAction, Ports, SitlConfig, SitlHandle, VehicleParams};

/// How a test's stub and fleet keep time.
#[derive(Debug, Clone, Copy)]
struct Time {
    pace: Pace,
    speedup: f64,
}

/// 10× wall time, on a multi-thread runtime.
const WALL: Time = Time { pace: Pace::Wall, speedup: 10.0 };
/// Mission time is the paused runtime's time (`#[tokio::test(start_paused = true)]`).
const LOCKSTEP: Time = Time { pace: Pace::Lockstep, speedup: 1.0 };

fn trace() {
    let _ = tracing_subscriber::fmt()
        .with_test_writer()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
}

/// One fleet endpoint per distinct stub socket.
fn endpoints_of(sitl: &SitlHandle) -> Vec<Endpoint> {
    let mut sockets: Vec<_> = sitl.endpoints().iter().map(|e| e.local).collect();
    sockets.dedup();
    sockets.into_iter().map(|remote| Endpoint::UdpOut { remote }).collect()
}

/// PX4's per-vehicle layout on ephemeral ports, silent until the fleet speaks.
const PER_VEHICLE: Ports = Ports::PerVehicle { listen_base: 0, remote_base: None };

/// The fleet for `stub` (whose speedup it shares), at `pace`.
fn fleet_config(stub: &SitlConfig, endpoints: Vec<Endpoint>, vehicles: usize, pace: Pace) -> FleetConfig {
    let o = stub.origin;
    FleetConfig {
        networks: vec![endpoints],
        layout: Layout::one_network(vehicles).unwrap(),
        origin: Geodetic::new(o.lat_deg, o.lon_deg, o.alt_m),
        speedup: stub.speedup,
        pace,
        setpoint_rate_hz: 20.0,
        cruise_speed_mps: 5.0,
        lost_after_s: 2.0,
        connect_timeout_s: 10.0,
        return_timeout_s: 300.0,
        security: Default::default(),
    }
}

/// The stub's configuration for `n` vehicles in `time`.
fn stub(n: usize, time: Time) -> SitlConfig {
    SitlConfig { vehicles: n, speedup: time.speedup, ..SitlConfig::default() }
}

/// `n` stub vehicles, each on its own port pair (PX4's layout), and a fleet connected to them.
async fn fly(n: usize, faults: Vec<Fault>, time: Time) -> (SitlHandle, Fleet) {
    trace();
    let stub = SitlConfig { ports: PER_VEHICLE, faults, seed: 7, ..stub(n, time) };
    let sitl = start(stub.clone()).await.unwrap();
    let config = fleet_config(&stub, endpoints_of(&sitl), n, time.pace);
    let fleet = Fleet::connect(config).await.unwrap();
    (sitl, fleet)
}

/// Fails the test instead of hanging it: `f` gets `mission_s` seconds of mission time.
async fn within<T>(time: Time, mission_s: f64, f: impl std::future::Future<Output = T>) -> T {
    tokio::time::timeout(Duration::from_secs_f64(mission_s / time.speedup), f).await.expect("test timed out")
}

/// Waits (on telemetry, mission time) until vehicle `v` of `targets` is within 1 m of its
/// target and slower than 0.5 m/s, for every listed vehicle.
async fn arrive(fleet: &Fleet, targets: &[(usize, Enu)], timeout_s: f64) {
    let clock = fleet.clock();
    let deadline = clock.now_s() + timeout_s;
    loop {
        let status = fleet.status();
        let there = |&(v, t): &(usize, Enu)| status[v].position.distance(t) < 1.0 && status[v].velocity.norm() < 0.5;
        if targets.iter().all(there) {
            return;
        }
        assert!(clock.now_s() < deadline, "not there within {timeout_s} s: {status:#?}");
        tokio::select! {
            _ = fleet.changed() => {}
            _ = clock.sleep(0.5) => {}
        }
    }
}

fn assert_airborne_at(fleet: &Fleet, altitudes: &[f64]) {
    for (s, alt) in fleet.status().iter().zip(altitudes) {
        assert!(s.armed && s.mode == FlightMode::Offboard, "{s:?}");
        assert!((s.position.up() - alt).abs() <= 0.5, "vehicle {} at {} m, expected {alt}", s.vehicle, s.position.up());
    }
}

#[tokio::test(start_paused = true)]
async fn three_vehicles_take_off_fly_and_land_at_home() {
    take_off_fly_and_land(LOCKSTEP).await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_vehicles_take_off_fly_and_land_at_home_in_wall_time() {
    take_off_fly_and_land(WALL).await;
}

async fn take_off_fly_and_land(time: Time) {
    within(time, 900.0, async {
        let (sitl, fleet) = fly(3, vec![], time).await;
        let altitudes = [10.0, 13.0, 16.0];
        fleet.take_off(&altitudes).await.unwrap();
        assert_airborne_at(&fleet, &altitudes);

        // Legs of 40-50 m at 5 m/s, as the flight loop gives them: the setpoints carry the
        // carrot's velocity and acceleration, so the stub (PX4's position control) keeps within
        // 1 m of it all the way, by its own ground truth, and arrives when the carrot does.
        let targets: Vec<(usize, Enu)> =
            (0..3).map(|v| (v, Enu::new(-30.0 + 30.0 * v as f64, 40.0, altitudes[v]))).collect();
        let depart = fleet.clock().now_s() + 1.0;
        let legs: Vec<Carrot> = targets
            .iter()
            .map(|&(v, t)| {
                let p = fleet.status()[v].position;
                Carrot::leg(p.with_up(altitudes[v]), t, depart, 5.0)
            })
            .collect();
        for (&(v, _), &leg) in targets.iter().zip(&legs) {
            fleet.set_target(v, leg);
        }
        let arrive_s = depart + 50.0_f64.hypot(40.0) / 5.0;
        let mut worst: f64 = 0.0;
        while fleet.clock().now_s() < arrive_s {
            let (now, states) = (fleet.clock().now_s(), sitl.snapshot());
            for (state, leg) in states.iter().zip(&legs) {
                let (p, carrot) = (state.position_enu_m, leg.at(now).position);
                worst = worst.max(p.horizontal_distance(carrot));
            }
            fleet.clock().sleep(0.2).await;
        }
        assert!(worst < 1.0, "{worst} m behind the carrot");
        arrive(&fleet, &targets, 1.0).await;
        // The stub's ground truth agrees (its spherical projection differs from WGS-84 by
        // ~0.3 % east-west: 9 cm at 30 m).
        for (state, &(_, t)) in sitl.snapshot().iter().zip(&targets) {
            let p = state.position_enu_m;
            assert!(p.distance(t) < 1.0, "stub has {p:?} for {t:?}");
        }
        for s in fleet.stats().vehicles {
            assert!((15.0..=25.0).contains(&s.setpoint_rate_hz), "{s:?}");
            assert!(s.sent > 100 && s.received > 100, "{s:?}");
        }
        let status = fleet.status();
        assert!(status.iter().all(|s| s.home.is_some() && s.battery_pct.is_some() && !s.lost));

        let (a, b, c) = tokio::join!(fleet.land_at_home(0), fleet.land_at_home(1), fleet.land_at_home(2));
        a.unwrap();
        b.unwrap();
        c.unwrap();
        for s in fleet.status() {
            assert!(s.landed && !s.armed, "{s:?}");
            assert!(s.position.horizontal_distance(s.home.unwrap()) < 1.0, "{s:?}");
        }
        let record = sitl.shutdown().await;
        for (state, track) in record.final_states.iter().zip(&record.tracks) {
            assert!(!state.armed && state.landed_state == LandedState::OnGround, "{state:?}");
            assert!((state.position_enu_m - state.home_enu_m).horizontal_norm() < 1.0, "{state:?}");
            let top = track.samples.iter().map(|s| s.position_enu_m.up()).fold(0.0, f64::max);
            assert!(top > altitudes[track.vehicle] - 0.5, "vehicle {} flew only up to {top} m", track.vehicle);
        }
        assert!(record.min_separation_m().unwrap() > 2.9, "{:?}", record.closest_approach);
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn a_silent_vehicle_is_lost_and_the_others_fly_on() {
    within(LOCKSTEP, 900.0, async {
        const SILENT_AT_S: f64 = 30.0;
        let (sitl, fleet) = fly(3, vec![Fault::Silent { vehicle: 2, at_s: SILENT_AT_S }], LOCKSTEP).await;
        fleet.take_off(&[10.0, 13.0, 16.0]).await.unwrap();
        assert!(sitl.sim_time() < SILENT_AT_S - 2.0, "take-off took too long for this test");
        assert!(fleet.lost().is_empty());

        let stub_clock = sitl.clock();
        stub_clock.sleep_until(SILENT_AT_S).await;
        while fleet.lost().is_empty() {
            assert!(stub_clock.now_s() < SILENT_AT_S + 5.0, "silence not detected");
            tokio::select! {
                _ = fleet.changed() => {}
                _ = fleet.clock().sleep(0.5) => {}
            }
        }
        let detected_after = stub_clock.now_s() - SILENT_AT_S;
        assert_eq!(fleet.lost(), [2]);
        assert!(detected_after <= 2.6, "lost after {detected_after} s of silence (lost_after_s = 2)");
        assert!(fleet.status()[2].lost);
        assert!(matches!(
            fleet.land_at_home(2).await,
            Err(FleetError::Lost { vehicle: 2, addr: VehicleAddr { system_id: 3, .. }, .. })
        ));

        let targets = [(0, Enu::new(20.0, 0.0, 10.0)), (1, Enu::new(-20.0, 0.0, 13.0))];
        for (v, t) in targets {
            fleet.set_target(v, Carrot::fixed(t));
        }
        arrive(&fleet, &targets, 40.0).await;
        let (a, b) = tokio::join!(fleet.land_at_home(0), fleet.land_at_home(1));
        a.unwrap();
        b.unwrap();
        // The silent one has lost its setpoints too: PX4's offboard failsafe took it.
        let silent = &sitl.snapshot()[2];
        assert!(silent.link_silent && silent.mode != swarm_sitl::FlightMode::Offboard, "{silent:?}");
        sitl.shutdown().await;
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn return_all_mid_flight_lands_everyone_at_home() {
    within(LOCKSTEP, 1200.0, async {
        let (sitl, fleet) = fly(3, vec![], LOCKSTEP).await;
        fleet.take_off(&[10.0, 13.0, 16.0]).await.unwrap();
        for v in 0..3 {
            fleet.set_target(v, Carrot::fixed(Enu::new(40.0, 30.0 - 30.0 * v as f64, 10.0 + 3.0 * v as f64)));
        }
        fleet.clock().sleep(2.0).await;
        assert!(fleet.status().iter().all(|s| s.velocity.norm() > 1.0), "mid-flight");
        fleet.return_all().await;
        for s in fleet.status() {
            assert!(s.landed && !s.armed, "{s:?}");
        }
        for state in sitl.shutdown().await.final_states {
            assert!(!state.armed && state.landed_state == LandedState::OnGround, "{state:?}");
            assert!((state.position_enu_m - state.home_enu_m).horizontal_norm() < 1.0, "RTL lands at home: {state:?}");
        }
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn connect_names_the_missing_vehicle() {
    within(LOCKSTEP, 300.0, async {
        trace();
        let stub = SitlConfig { ports: PER_VEHICLE, ..stub(2, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let config =
            FleetConfig { connect_timeout_s: 3.0, ..fleet_config(&stub, endpoints_of(&sitl), 3, Pace::Lockstep) };
        let err = Fleet::connect(config).await.err().expect("sysid 3 does not exist");
        match &err {
            FleetError::ConnectTimeout { missing, .. } => {
                let addr = VehicleAddr { network: NetworkId(0), system_id: 3 };
                assert_eq!(missing, &[Missing { addr, what: "HEARTBEAT and GLOBAL_POSITION_INT" }]);
            }
            other => panic!("{other}"),
        }
        assert!(err.to_string().contains("sysid 3"), "{err}");
        sitl.shutdown().await;
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn twenty_percent_packet_loss_is_retried_through() {
    within(LOCKSTEP, 900.0, async {
        let (sitl, fleet) = fly(2, vec![Fault::PacketLoss { vehicle: None, probability: 0.2 }], LOCKSTEP).await;
        fleet.take_off(&[10.0, 13.0]).await.unwrap();
        assert_airborne_at(&fleet, &[10.0, 13.0]);
        let targets = [(0, Enu::new(25.0, 10.0, 10.0)), (1, Enu::new(-25.0, 10.0, 13.0))];
        for (v, t) in targets {
            fleet.set_target(v, Carrot::fixed(t));
        }
        arrive(&fleet, &targets, 40.0).await;
        let (a, b) = tokio::join!(fleet.land_at_home(0), fleet.land_at_home(1));
        a.unwrap();
        b.unwrap();
        assert!(fleet.lost().is_empty());
        sitl.shutdown().await;
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn one_socket_carries_every_vehicle() {
    within(LOCKSTEP, 600.0, async {
        trace();
        // As behind mavlink-router: one stub socket for all, one fleet socket.
        let stub = SitlConfig { ports: Ports::EPHEMERAL, ..stub(3, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let config = fleet_config(&stub, endpoints_of(&sitl), 3, Pace::Lockstep);
        assert_eq!(config.networks[0].len(), 1);
        let fleet = Fleet::connect(config).await.unwrap();
        let altitudes = [5.0, 7.0, 9.0];
        fleet.take_off(&altitudes).await.unwrap();
        assert_airborne_at(&fleet, &altitudes);
        for (state, alt) in sitl.snapshot().iter().zip(altitudes) {
            assert!((state.position_enu_m.up() - alt).abs() < 0.6, "each vehicle got its own setpoints: {state:?}");
        }
        fleet.return_all().await;
        assert!(sitl.snapshot().iter().all(|s| !s.armed && s.landed_state == LandedState::OnGround));
        sitl.shutdown().await;
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn more_than_forty_vehicles_connect_on_one_ephemeral_socket() {
    within(LOCKSTEP, 600.0, async {
        trace();
        // 41: PX4's per-vehicle ports would collide here (14540 + 40 = 14580).
        let stub = SitlConfig { ports: Ports::EPHEMERAL, ..stub(41, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let fleet = Fleet::connect(fleet_config(&stub, endpoints_of(&sitl), 41, Pace::Lockstep)).await.unwrap();
        let status = fleet.status();
        assert_eq!(status.len(), 41);
        assert!(fleet.lost().is_empty(), "every vehicle heard: {:?}", fleet.lost());
        sitl.shutdown().await;
    })
    .await;
}

/// A stall of the executor itself (here: its only runtime thread blocked for 10 mission
/// seconds, five times `lost_after_s`) loses nobody; a fleet that really fell silent (the stub
/// gone) is lost after the stall floor.
#[tokio::test(flavor = "current_thread")]
async fn an_executor_stall_loses_nobody_but_a_silent_fleet_is_lost() {
    within(WALL, 900.0, async {
        let (sitl, fleet) = fly(3, vec![], WALL).await;
        assert!(fleet.lost().is_empty());
        std::thread::sleep(Duration::from_secs_f64(10.0 / WALL.speedup)); // the whole runtime stalls
        assert!(fleet.lost().is_empty(), "a stall of 10 s is not 3 lost vehicles");
        sitl.shutdown().await;
        let start = fleet.clock().now_s();
        while fleet.lost().len() < 3 {
            assert!(fleet.clock().now_s() - start < 40.0, "the silent fleet is never lost");
            fleet.clock().sleep(0.2).await;
        }
        let last_heard = fleet.status().iter().map(|s| s.last_heard_s).fold(f64::MIN, f64::max);
        let after = fleet.clock().now_s() - last_heard;
        let floor = swarm_fleet::STALL_FLOOR_WALL_S * WALL.speedup;
        assert!(after >= 2.0 + floor && after <= 2.0 + floor + 3.0, "lost after {after} s of silence");
    })
    .await;
}

/// A vehicle switched to Return in the air (as by a ground station) is seen in Return from
/// CURRENT_MODE, asked for at 20 Hz at connect, within a tenth of a second: not at its next
/// HEARTBEAT, every 4 s here.
#[tokio::test(start_paused = true)]
async fn a_mode_change_is_seen_within_a_tenth_of_a_second() {
    within(LOCKSTEP, 600.0, async {
        trace();
        const RETURN_AT_S: f64 = 30.0;
        let telemetry = swarm_sitl::TelemetryRates { heartbeat_hz: 0.25, ..Default::default() };
        let faults = vec![Fault::Return { vehicle: 1, at_s: RETURN_AT_S }];
        let stub = SitlConfig { ports: PER_VEHICLE, faults, telemetry, ..stub(2, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let fleet = Fleet::connect(fleet_config(&stub, endpoints_of(&sitl), 2, Pace::Lockstep)).await.unwrap();
        fleet.take_off(&[10.0, 13.0]).await.unwrap();
        let stub_clock = sitl.clock();
        assert!(stub_clock.now_s() < RETURN_AT_S - 1.0, "take-off took too long for this test");
        stub_clock.sleep_until(RETURN_AT_S).await;
        while fleet.status()[1].mode != FlightMode::AutoRtl {
            assert!(stub_clock.now_s() < RETURN_AT_S + 0.1, "not seen in Return after 0.1 s: {:?}", fleet.status()[1]);
            stub_clock.sleep(0.01).await;
        }
        assert_eq!(fleet.status()[0].mode, FlightMode::Offboard);
        sitl.shutdown().await;
    })
    .await;
}

/// RTL_RETURN_ALT (REAL32) and RTL_CONE_ANG (INT32) read from each vehicle: the stub's own
/// RTL_RETURN_ALT, and no cone.
#[tokio::test(start_paused = true)]
async fn the_return_altitude_of_every_vehicle_is_read() {
    within(LOCKSTEP, 600.0, async {
        trace();
        let vehicle = VehicleParams { rtl_return_alt_m: 42.5, ..VehicleParams::default() };
        let stub = SitlConfig { ports: PER_VEHICLE, vehicle, ..stub(2, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let fleet = Fleet::connect(fleet_config(&stub, endpoints_of(&sitl), 2, Pace::Lockstep)).await.unwrap();
        let rtl = swarm_px4::param::ReturnAltitude { above_home_m: 42.5, cone: false };
        assert_eq!(fleet.return_altitudes().await, vec![Some(rtl); 2]);
        sitl.shutdown().await;
    })
    .await;
}

/// What PX4 does with a vehicle whose link is lost, read from each: the stub's default
/// offboard-loss failsafe is Return; in Hold, with its NAV_DLL_ACT 0 (no GCS-link-loss
/// failsafe), it hovers where it stops; its COM_OF_LOSS_T as set.
#[tokio::test(start_paused = true)]
async fn what_a_lost_link_does_to_every_vehicle_is_read() {
    within(LOCKSTEP, 600.0, async {
        trace();
        let vehicle = VehicleParams { offboard_loss_timeout_s: 0.7, ..VehicleParams::default() };
        for (action, mode) in
            [(OffboardLossAction::Return, FlightMode::AutoRtl), (OffboardLossAction::Hold, FlightMode::AutoLoiter)]
        {
            let vehicle = VehicleParams { offboard_loss_action: action, ..vehicle.clone() };
            let stub = SitlConfig { ports: PER_VEHICLE, vehicle, ..stub(2, LOCKSTEP) };
            let sitl = start(stub.clone()).await.unwrap();
            let fleet = Fleet::connect(fleet_config(&stub, endpoints_of(&sitl), 2, Pace::Lockstep)).await.unwrap();
            let losses = fleet.link_losses().await;
            assert!(
                losses.iter().all(|l| l.mode == mode && (l.offboard_loss_s - 0.7).abs() < 1e-6),
                "{action:?}: {losses:?}"
            );
            sitl.shutdown().await;
        }
    })
    .await;
}

/// COM_OBL_RC_ACT read from each vehicle (an INT32 in its bytes): the stub's default is PX4's
/// (0, Position mode, which falls back to Return without RC); with Hold nobody is named.
#[tokio::test(start_paused = true)]
async fn vehicles_that_do_not_hold_on_offboard_loss_are_named() {
    within(LOCKSTEP, 600.0, async {
        trace();
        let (sitl, fleet) = fly(3, vec![], LOCKSTEP).await;
        let not_holding = fleet.not_holding_on_offboard_loss().await;
        let addr = |system_id| VehicleAddr { network: NetworkId(0), system_id };
        assert_eq!(not_holding.vehicles, vec![(addr(1), Some(0)), (addr(2), Some(0)), (addr(3), Some(0))]);
        assert_eq!(not_holding.of, 3);
        sitl.shutdown().await;
        let vehicle = VehicleParams { offboard_loss_action: OffboardLossAction::Hold, ..VehicleParams::default() };
        let stub = SitlConfig { ports: PER_VEHICLE, vehicle, ..stub(3, LOCKSTEP) };
        let sitl = start(stub.clone()).await.unwrap();
        let fleet = Fleet::connect(fleet_config(&stub, endpoints_of(&sitl), 3, Pace::Lockstep)).await.unwrap();
        assert_eq!(fleet.not_holding_on_offboard_loss().await.vehicles, vec![]);
        sitl.shutdown().await;
    })
    .await;
}
