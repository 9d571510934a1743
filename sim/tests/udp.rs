//! End-to-end tests over real loopback UDP: the stub on one side, a raw rust-mavlink ground
//! station on the other, each test on ephemeral ports. Both sides run on the test's paused
//! runtime (`start_paused`), in lockstep: time moves only when both wait, so the tests run in
//! parallel, in a fraction of a second, and the same under any load.

mod common;

use common::*;
use mavlink::dialects::common::*;
use mavlink::MessageData;
use std::collections::BTreeSet;
use std::time::Duration;
use swarm_geo::{Enu, MapProjection};
use swarm_sitl::{start, Fault, FlightMode, LandedState, Ports, SitlConfig, SitlHandle, SitlRecord};

/// PX4's per-vehicle layout on ephemeral ports, silent until a ground station speaks.
fn config(vehicles: usize, speedup: f64) -> SitlConfig {
    SitlConfig {
        vehicles,
        speedup,
        ports: Ports::PerVehicle { listen_base: 0, remote_base: None },
        ..SitlConfig::default()
    }
}

/// A ground station talking to vehicle `i`'s socket.
async fn gcs(handle: &SitlHandle, i: usize) -> Gcs {
    Gcs::connect(handle.endpoints()[i].local).await
}

/// How long to wait for `sim_s` of stub time at `speedup`, plus 2 s (paused time: no one waits).
fn budget(sim_s: f64, speedup: f64) -> Duration {
    Duration::from_secs_f64(sim_s / speedup + 2.0)
}

fn heartbeat(m: &MavMessage) -> Option<HEARTBEAT_DATA> {
    match m {
        MavMessage::HEARTBEAT(hb) => Some(hb.clone()),
        _ => None,
    }
}

#[tokio::test(start_paused = true)]
async fn heartbeats_identify_each_vehicle_as_a_px4_quadrotor() {
    let handle = start(config(3, 5.0)).await.unwrap();
    for i in 0..3u16 {
        let e = handle.endpoints()[usize::from(i)];
        assert_eq!((e.addr.network.0, e.addr.system_id, e.remote), (0, i as u8 + 1, None));
        assert_ne!(e.local.port(), 0, "the bound ephemeral port is reported");
        let mut gcs = gcs(&handle, usize::from(i)).await;
        let (h, hb) = gcs.wait_for(budget(2.0, 5.0), "heartbeat", |h, m| heartbeat(m).map(|hb| (*h, hb))).await;
        assert_eq!(h.system_id, u32::from(i) + 1);
        assert_eq!(h.component_id, 1, "MAV_COMP_ID_AUTOPILOT1");
        assert_eq!(hb.mavtype, MavType::MAV_TYPE_QUADROTOR);
        assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_PX4);
        assert!(hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED));
        assert!(!hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED));
        assert_eq!(hb.custom_mode, (4 << 16) | (3 << 24), "AUTO.LOITER");
        assert_eq!(hb.system_status, MavState::MAV_STATE_STANDBY);
        assert_eq!(hb.mavlink_version, 3);
    }
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn arm_takeoff_offboard_setpoint_land_disarm() {
    const K: f64 = 8.0;
    let handle = start(config(1, K)).await.unwrap();
    let mut gcs = gcs(&handle, 0).await;
    let t = |sim_s| budget(sim_s, K);
    gcs.wait_for(t(2.0), "heartbeat", |_, m| heartbeat(m)).await;

    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), t(1.0)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.wait_for(t(2.0), "armed heartbeat", |_, m| {
        heartbeat(m).filter(|hb| hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
    })
    .await;
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, TAKEOFF_DEFAULTS, t(1.0)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.wait_for(t(10.0), "AUTO.LOITER after takeoff", |_, m| {
        heartbeat(m).filter(|hb| hb.custom_mode == FlightMode::AutoLoiter.custom_mode())
    })
    .await;
    let rel_alt = gcs
        .wait_for(t(1.0), "GLOBAL_POSITION_INT", |_, m| match m {
            MavMessage::GLOBAL_POSITION_INT(g) => Some(g.relative_alt),
            _ => None,
        })
        .await;
    assert!((rel_alt - 2500).abs() < 150, "MIS_TAKEOFF_ALT 2.5 m, got {rel_alt} mm");

    let offboard = set_mode_params(6, 0);
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_DO_SET_MODE, offboard, t(1.0)).await,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "no setpoint stream yet"
    );

    // Stream at 20 Hz of sim time from a second task, as an offboard client would.
    let (socket, stub) = (gcs.socket.clone(), gcs.stub);
    let streamer = tokio::spawn(async move {
        let bytes = encode(&position_setpoint(1, 10.0, 5.0, -10.0), 0);
        loop {
            socket.send_to(&bytes, stub).await.unwrap();
            tokio::time::sleep(Duration::from_secs_f64(0.05 / K)).await;
        }
    });
    tokio::time::sleep(Duration::from_secs_f64(1.2 / K)).await;
    assert_eq!(gcs.command(1, MavCmd::MAV_CMD_DO_SET_MODE, offboard, t(1.0)).await, MavResult::MAV_RESULT_ACCEPTED);
    gcs.wait_for(t(20.0), "arrival at the setpoint", |_, m| match m {
        MavMessage::LOCAL_POSITION_NED(p) => {
            let err = ((p.x - 10.0).powi(2) + (p.y - 5.0).powi(2) + (p.z + 10.0).powi(2)).sqrt();
            (err < 0.2).then_some(())
        }
        _ => None,
    })
    .await;
    let hb = gcs.wait_for(t(2.0), "heartbeat", |_, m| heartbeat(m)).await;
    assert_eq!(hb.custom_mode, FlightMode::Offboard.custom_mode());

    // GLOBAL_POSITION_INT agrees with the local position through the depot's projection
    // (one vehicle spawns at the depot).
    let plane = MapProjection::new(handle.config().origin);
    let expect = plane.to_geodetic(Enu::new(5.0, 10.0, 10.0));
    let g = gcs
        .wait_for(t(1.0), "GLOBAL_POSITION_INT", |_, m| match m {
            MavMessage::GLOBAL_POSITION_INT(g) => Some(g.clone()),
            _ => None,
        })
        .await;
    assert!((f64::from(g.lat) - expect.lat_deg * 1e7).abs() < 20.0, "{} vs {}", g.lat, expect.lat_deg);
    assert!((f64::from(g.lon) - expect.lon_deg * 1e7).abs() < 30.0, "{} vs {}", g.lon, expect.lon_deg);
    assert!((g.alt - 498_000).abs() < 200 && (g.relative_alt - 10_000).abs() < 200, "{g:?}");

    streamer.abort();
    assert_eq!(gcs.command(1, MavCmd::MAV_CMD_NAV_LAND, [0.0; 7], t(1.0)).await, MavResult::MAV_RESULT_ACCEPTED);
    let mut saw_landing = false;
    gcs.wait_for(t(25.0), "touchdown", |_, m| match m {
        MavMessage::EXTENDED_SYS_STATE(s) => {
            saw_landing |= s.landed_state == MavLandedState::MAV_LANDED_STATE_LANDING;
            (s.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND).then_some(())
        }
        _ => None,
    })
    .await;
    assert!(saw_landing, "LANDING reported during the descent");
    gcs.wait_for(t(4.0), "auto-disarm after landing", |_, m| {
        heartbeat(m).filter(|hb| !hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
    })
    .await;

    let state = &handle.snapshot()[0];
    assert!(!state.armed);
    assert_eq!(state.landed_state, LandedState::OnGround);
    assert!((state.position_enu_m - Enu::new(5.0, 10.0, 0.0)).norm() < 0.3, "landed below the setpoint");
    let record = handle.shutdown().await;
    assert_eq!(record.min_separation_m(), None, "a single vehicle has no separation");
    assert!(record.tracks[0].samples.iter().any(|s| s.position_enu_m.up() > 9.5));
}

#[tokio::test(start_paused = true)]
async fn each_network_has_its_socket_and_its_own_system_ids() {
    const K: f64 = 5.0;
    let config = SitlConfig { vehicles: 5, vehicles_per_network: Some(3), speedup: K, ..Default::default() };
    let handle = start(config).await.unwrap();
    let e = handle.endpoints();
    let ids: Vec<(usize, u8)> = e.iter().map(|e| (e.addr.network.0, e.addr.system_id)).collect();
    assert_eq!(ids, [(0, 1), (0, 2), (0, 3), (1, 1), (1, 2)]);
    assert!(e[0].local == e[2].local && e[3].local == e[4].local && e[0].local != e[3].local, "{e:?}");
    // Network 1's socket carries network 1's vehicles only, numbered from 1.
    let mut gcs = gcs(&handle, 3).await;
    let mut seen = BTreeSet::new();
    gcs.wait_for(budget(3.0, K), "heartbeats of network 1", |h, m| {
        if heartbeat(m).is_some() {
            seen.insert(h.system_id);
        }
        (seen.len() >= 2).then_some(())
    })
    .await;
    assert_eq!(seen, BTreeSet::from([1, 2]));
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), budget(1.0, K)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let armed: Vec<bool> = handle.snapshot().iter().map(|s| s.armed).collect();
    assert_eq!(armed, [false, false, false, true, false], "sysid 1 of network 1, not of network 0");
    // Sysid 3 is network 0's: on network 1 it is nobody.
    gcs.send(&command_long(3, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true))).await;
    tokio::time::sleep(budget(0.5, K)).await;
    assert!(!handle.snapshot()[2].armed, "a command on network 1 never reaches network 0");
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn shared_port_dispatches_by_target_system() {
    const K: f64 = 5.0;
    let handle =
        start(SitlConfig { vehicles: 3, speedup: K, ports: Ports::EPHEMERAL, ..Default::default() }).await.unwrap();
    let shared = handle.endpoints()[0].local;
    assert_ne!(shared.port(), 0);
    assert!(handle.endpoints().iter().all(|e| e.local == shared && e.remote.is_none()));
    let mut gcs = gcs(&handle, 0).await;
    let mut seen = BTreeSet::new();
    gcs.wait_for(budget(3.0, K), "heartbeats of all three", |h, m| {
        if heartbeat(m).is_some() {
            seen.insert(h.system_id);
        }
        (seen.len() == 3).then_some(())
    })
    .await;
    assert_eq!(seen, BTreeSet::from([1, 2, 3]));

    assert_eq!(
        gcs.command(2, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), budget(1.0, K)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let armed: Vec<bool> = handle.snapshot().iter().map(|s| s.armed).collect();
    assert_eq!(armed, [false, true, false], "only sysid 2 was addressed");

    // A broadcast (target_system 0) reaches every vehicle, and each answers for itself.
    gcs.send(&command_long(0, MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).await;
    let mut acks = BTreeSet::new();
    let mut versions = BTreeSet::new();
    gcs.wait_for(budget(1.0, K), "three ACKs and AUTOPILOT_VERSIONs", |h, m| {
        match m {
            MavMessage::COMMAND_ACK(a) if a.command == MavCmd::MAV_CMD_REQUEST_MESSAGE => {
                assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED);
                acks.insert(h.system_id);
            }
            MavMessage::AUTOPILOT_VERSION(v) => {
                assert!(v.capabilities.contains(MavProtocolCapability::MAV_PROTOCOL_CAPABILITY_MAVLINK2));
                versions.insert(h.system_id);
            }
            _ => {}
        }
        (acks.len() == 3 && versions.len() == 3).then_some(())
    })
    .await;
    handle.shutdown().await;
}

/// (GLOBAL_POSITION_INT messages, sequence-number gaps) received within `window`.
async fn count_positions(gcs: &mut Gcs, window: Duration) -> (usize, usize) {
    let deadline = tokio::time::Instant::now() + window;
    let (mut n, mut gaps, mut last_seq) = (0, 0, None::<u8>);
    while let Some((h, m)) = gcs.recv(deadline.saturating_duration_since(tokio::time::Instant::now())).await {
        if let Some(prev) = last_seq {
            gaps += usize::from(h.sequence != prev.wrapping_add(1));
        }
        last_seq = Some(h.sequence);
        n += usize::from(matches!(m, MavMessage::GLOBAL_POSITION_INT(_)));
    }
    (n, gaps)
}

#[tokio::test(start_paused = true)]
async fn packet_loss_is_per_vehicle_and_both_directions() {
    const K: f64 = 10.0;
    let handle = start(SitlConfig {
        faults: vec![Fault::PacketLoss { vehicle: Some(1), probability: 0.5 }],
        seed: 7,
        ..config(2, K)
    })
    .await
    .unwrap();
    let mut clean = gcs(&handle, 0).await;
    let mut lossy = gcs(&handle, 1).await;

    // 10 sim seconds of GLOBAL_POSITION_INT at 10 Hz: ~100 messages each.
    let window = Duration::from_secs_f64(10.0 / K);
    let ((clean_n, clean_gaps), (lossy_n, lossy_gaps)) =
        tokio::join!(count_positions(&mut clean, window), count_positions(&mut lossy, window));
    assert!(clean_n >= 90 && clean_gaps == 0, "clean link: {clean_n} positions, {clean_gaps} sequence gaps");
    assert!((25..=75).contains(&lossy_n), "lossy link delivered {lossy_n} of ~100");
    assert!(lossy_gaps > 10, "sequence numbers reveal the loss: {lossy_gaps}");

    // Inbound loss too: a command only gets its ACK if both directions survive (~25 %).
    for _ in 0..40 {
        lossy.send(&command_long(2, MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).await;
    }
    let mut acks = 0;
    let deadline = tokio::time::Instant::now() + Duration::from_millis(500);
    while let Some((_, m)) = lossy.recv(deadline.saturating_duration_since(tokio::time::Instant::now())).await {
        acks += usize::from(matches!(m, MavMessage::COMMAND_ACK(_)));
    }
    assert!((2..=20).contains(&acks), "{acks} of 40 commands acknowledged");
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn latency_delays_both_directions() {
    const K: f64 = 2.0;
    let handle = start(SitlConfig { faults: vec![Fault::Latency { vehicle: None, seconds: 0.3 }], ..config(1, K) })
        .await
        .unwrap();
    let mut gcs = gcs(&handle, 0).await;
    gcs.wait_for(budget(2.0, K), "heartbeat", |_, m| heartbeat(m)).await;
    let sent = tokio::time::Instant::now();
    let result =
        gcs.command(1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [242.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], budget(2.0, K)).await;
    let round_trip = sent.elapsed().as_secs_f64();
    assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
    // 0.3 sim s each way at K = 2 is 0.15 s of the runtime's time each way.
    assert!(round_trip >= 0.29, "round trip {round_trip} s");
    assert!(round_trip < 1.0, "round trip {round_trip} s");
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn silent_vehicle_stops_sending_and_receiving() {
    const K: f64 = 5.0;
    let handle =
        start(SitlConfig { faults: vec![Fault::Silent { vehicle: 1, at_s: 3.0 }], ..config(2, K) }).await.unwrap();
    let mut talking = gcs(&handle, 0).await;
    let mut silent = gcs(&handle, 1).await;
    handle.clock().sleep_until(3.5).await;
    while silent.recv(Duration::ZERO).await.is_some() {} // what it said before going silent
    silent.send(&command_long(2, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true))).await;
    assert!(silent.recv(budget(2.0, K) - Duration::from_secs(1)).await.is_none(), "nothing after t = 3 s");
    assert!(!handle.snapshot()[1].armed, "and nothing got in");
    assert!(handle.snapshot()[1].link_silent);
    talking.wait_for(budget(2.0, K), "heartbeat", |_, m| heartbeat(m)).await;
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn malformed_input_is_dropped_and_the_link_survives() {
    const K: f64 = 5.0;
    let handle = start(config(1, K)).await.unwrap();
    let mut gcs = gcs(&handle, 0).await;
    gcs.wait_for(budget(2.0, K), "heartbeat", |_, m| heartbeat(m)).await;

    let good = encode(&command_long(1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), 1);
    let mut bad_crc = good.clone();
    *bad_crc.last_mut().unwrap() ^= 0xFF;
    // A COMMAND_LONG whose command id (65000) is no MAV_CMD: parses to an error, not a panic.
    let mut unknown_cmd = encode(&command_long(1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [0.0; 7]), 2);
    let body = unknown_cmd.len();
    // Payload bytes 28..30 (after the 10-byte MAVLink 2 header) hold the command id;
    // rewrite it and fix the CRC.
    unknown_cmd[10 + 28..10 + 30].copy_from_slice(&65000u16.to_le_bytes());
    let crc = mavlink::calculate_crc(&unknown_cmd[1..body - 2], COMMAND_LONG_DATA::EXTRA_CRC);
    unknown_cmd[body - 2..].copy_from_slice(&crc.to_le_bytes());
    for junk in [&b"\x00\x01garbage"[..], &bad_crc[..], &good[..good.len() / 2], &unknown_cmd[..], &[0xFD; 300][..]] {
        gcs.socket.send_to(junk, gcs.stub).await.unwrap();
    }
    let result =
        gcs.command(1, MavCmd::MAV_CMD_REQUEST_MESSAGE, [148.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0], budget(1.0, K)).await;
    assert_eq!(result, MavResult::MAV_RESULT_ACCEPTED);
    // Unknown (but well-formed) commands are answered UNSUPPORTED.
    let result = gcs.command(1, MavCmd::MAV_CMD_DO_SET_SERVO, [0.0; 7], budget(1.0, K)).await;
    assert_eq!(result, MavResult::MAV_RESULT_UNSUPPORTED);
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn battery_failure_makes_the_vehicle_land() {
    const K: f64 = 10.0;
    let handle = start(SitlConfig { faults: vec![Fault::BatteryFailure { vehicle: 0, at_s: 6.0 }], ..config(1, K) })
        .await
        .unwrap();
    let mut gcs = gcs(&handle, 0).await;
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), budget(1.0, K)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Takeoff to 10 m above home (param7 is AMSL).
    let mut takeoff = TAKEOFF_DEFAULTS;
    takeoff[6] = 498.0;
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, takeoff, budget(1.0, K)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.wait_for(budget(8.0, K), "AUTO.LAND after the battery failure", |_, m| {
        heartbeat(m).filter(|hb| hb.custom_mode == FlightMode::AutoLand.custom_mode())
    })
    .await;
    assert!(handle.sim_time() >= 6.0);
    gcs.wait_for(budget(2.0, K), "SYS_STATUS with an empty battery", |_, m| match m {
        MavMessage::SYS_STATUS(s) => (s.battery_remaining == 0).then_some(()),
        _ => None,
    })
    .await;
    let result = gcs.command(1, MavCmd::MAV_CMD_DO_SET_MODE, set_mode_params(4, 3), budget(1.0, K)).await;
    assert_eq!(result, MavResult::MAV_RESULT_DENIED, "no leaving the battery failsafe");
    gcs.wait_for(budget(25.0, K), "disarm on the ground", |_, m| {
        heartbeat(m).filter(|hb| !hb.base_mode.contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED))
    })
    .await;
    assert_eq!(handle.snapshot()[0].landed_state, LandedState::OnGround);
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn records_tracks_and_minimum_separation() {
    const K: f64 = 10.0;
    let handle = start(config(2, K)).await.unwrap();
    let mut gcs = [gcs(&handle, 0).await, gcs(&handle, 1).await];
    for (i, g) in gcs.iter_mut().enumerate() {
        let id = i as u8 + 1;
        assert_eq!(
            g.command(id, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), budget(1.0, K)).await,
            MavResult::MAV_RESULT_ACCEPTED
        );
        assert_eq!(
            g.command(id, MavCmd::MAV_CMD_NAV_TAKEOFF, TAKEOFF_DEFAULTS, budget(1.0, K)).await,
            MavResult::MAV_RESULT_ACCEPTED
        );
    }
    handle.clock().sleep(5.0).await;
    // Both climbed vertically from spawn points 3 m apart.
    let sep = handle.min_separation_m().expect("two vehicles airborne");
    assert!((sep - 3.0).abs() < 0.05, "{sep}");
    let record = handle.shutdown().await;
    assert_eq!(record.tracks.len(), 2);
    assert!(record.tracks.iter().all(|t| t.samples.len() >= 20), "5 Hz for > 5 sim s");
    let path = std::env::temp_dir().join(format!("swarm-sitl-record-{}.json", std::process::id()));
    record.write_json(&path).unwrap();
    let back: SitlRecord = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert_eq!(back.closest_approach, record.closest_approach);
    assert_eq!(back.tracks.len(), 2);
    assert_eq!(back.final_states[1].mode, FlightMode::AutoLoiter);
}

/// Takes vehicle 1 off to MIS_TAKEOFF_ALT and waits for the hold.
async fn take_off(gcs: &mut Gcs, k: f64) {
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, arm_params(true), budget(1.0, k)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_NAV_TAKEOFF, TAKEOFF_DEFAULTS, budget(1.0, k)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    gcs.wait_for(budget(20.0, k), "the hold after take-off", |_, m| {
        heartbeat(m).filter(|hb| hb.custom_mode == FlightMode::AutoLoiter.custom_mode())
    })
    .await;
}

#[tokio::test(start_paused = true)]
async fn one_setpoint_then_offboard_as_mavsdk_does_and_loss_returns_home() {
    const K: f64 = 2.0;
    let handle = start(config(1, K)).await.unwrap();
    let mut gcs = gcs(&handle, 0).await;
    take_off(&mut gcs, K).await;
    // MAVSDK's example: one setpoint, then offboard.start(). PX4 (offboardCheck.cpp) accepts.
    gcs.send(&position_setpoint(1, 0.0, 0.0, -2.5)).await;
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_DO_SET_MODE, set_mode_params(6, 0), budget(1.0, K)).await,
        MavResult::MAV_RESULT_ACCEPTED
    );
    // Keep streaming for 2 sim s, then go quiet.
    let clock = handle.clock();
    let until = clock.now_s() + 2.0;
    while clock.now_s() < until {
        gcs.send(&position_setpoint(1, 0.0, 0.0, -2.5)).await;
        clock.sleep(0.05).await;
    }
    gcs.send(&position_setpoint(1, 0.0, 0.0, -2.5)).await;
    let stopped = clock.now_s();
    assert_eq!(handle.snapshot()[0].mode, FlightMode::Offboard);
    clock.sleep_until(stopped + 0.7).await;
    assert_eq!(handle.snapshot()[0].mode, FlightMode::Offboard, "within COM_OF_LOSS_T");
    // PX4's default without RC: Return, right after COM_OF_LOSS_T (1 s).
    clock.sleep_until(stopped + 2.0).await;
    assert_eq!(handle.snapshot()[0].mode, FlightMode::AutoRtl);
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn the_strict_stream_rule_is_an_option() {
    const K: f64 = 2.0;
    let mut c = config(1, K);
    c.vehicle.offboard_stream_min_s = 1.0;
    let handle = start(c).await.unwrap();
    let mut gcs = gcs(&handle, 0).await;
    take_off(&mut gcs, K).await;
    gcs.send(&position_setpoint(1, 0.0, 0.0, -2.5)).await;
    assert_eq!(
        gcs.command(1, MavCmd::MAV_CMD_DO_SET_MODE, set_mode_params(6, 0), budget(1.0, K)).await,
        MavResult::MAV_RESULT_TEMPORARILY_REJECTED,
        "one setpoint is not a 1 s stream"
    );
    handle.shutdown().await;
}

#[tokio::test(start_paused = true)]
async fn sim_speedup_is_readable_over_the_parameter_protocol() {
    const K: f64 = 7.0;
    let handle = start(config(1, K)).await.unwrap();
    let mut gcs = gcs(&handle, 0).await;
    gcs.send(&MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
        param_index: -1,
        target_system: 1,
        target_component: 1,
        param_id: "SIM_SPEEDUP".into(),
    }))
    .await;
    let value = gcs
        .wait_for(budget(2.0, K), "PARAM_VALUE", |h, m| match m {
            MavMessage::PARAM_VALUE(v) if h.system_id == 1 => {
                Some((v.param_id.to_str().unwrap().to_string(), v.param_value))
            }
            _ => None,
        })
        .await;
    assert_eq!(value, ("SIM_SPEEDUP".to_string(), 7.0));
    handle.shutdown().await;
}
