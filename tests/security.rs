//! Attacks on the MAVLink links, over real loopback UDP: the executor flies against the SITL
//! stub while a second socket on the machine (the attacker) sends MAVLink frames with a fleet
//! vehicle's system id. Each test takes its own free ports and runs at 10× speed.

mod common;

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use swarm_exec::exec::run::{execute, ExecOptions, ExecReport};
use swarm_fleet::{install_key, Endpoint, Fleet, FleetConfig, Layout, NetworkId, Security, SigningSetup, VehicleAddr};
use swarm_geo::{Enu, Geodetic, LocalFrame};
use swarm_learned::{PlanOptions, Planner};
use swarm_mission::Mission;
use swarm_sitl::{start, LandedState, Ports, SitlConfig, SitlHandle};

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};

const K: f64 = 10.0;
const ORIGIN: Geodetic = Geodetic::PX4_SITL_HOME;

/// Two vehicles, three single-vehicle tasks; the attacker fakes vehicle 1 (sysid 2) at `mid`, its first task.
fn mission() -> Mission {
    swarm_mission::parse(
        r#"{"version": 1, "name": "attacked",
            "origin": {"lat": 47.397742, "lon": 8.545594, "alt_m": 488.0},
            "fleet": {"size": 2, "speed_mps": 5.0, "altitude_m": 15.0},
            "depot": {"x": 0.0, "y": 0.0},
            "tasks": [
              {"id": "near", "x": 20.0, "y": 10.0, "requirement": 1, "duration_s": 5.0},
              {"id": "far", "x": 120.0, "y": -60.0, "requirement": 1, "duration_s": 5.0},
              {"id": "mid", "x": -40.0, "y": 50.0, "requirement": 1, "duration_s": 5.0}
            ]}"#,
    )
    .unwrap()
}

fn options() -> ExecOptions {
    ExecOptions {
        replan_budget: Duration::from_millis(20),
        ..ExecOptions::new(PlanOptions {
            planner: Planner::Greedy,
            mode: swarm_rules::Mode::Independent,
            budget: Duration::from_millis(100),
            seed: 0,
            threads: 1,
            samples: 0,
            with_search: false,
        })
    }
}

fn trace() {
    let _ = tracing_subscriber::fmt()
        .with_test_writer()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .try_init();
}

/// A port `p` with `p` and `p + 1 .. p + n` free now (probed; tests run in their own network
/// namespace or on a quiet machine, and a collision only fails the bind loudly).
fn free_ports(n: u16) -> u16 {
    let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut base = probe.local_addr().unwrap().port().clamp(20_000, 60_000);
    drop(probe);
    while !(base..base + n).all(|p| UdpSocket::bind(("127.0.0.1", p)).is_ok()) {
        base += n;
    }
    base
}

/// The stub with `n` vehicles on PX4's port layout and the executor's fleet config for it.
fn layout(n: usize) -> (SitlConfig, FleetConfig) {
    let base = free_ports(2 * n as u16);
    let stub = SitlConfig {
        vehicles: n,
        speedup: K,
        ports: Ports::PerVehicle { listen_base: base, remote_base: Some(base + n as u16) },
        seed: 3,
        ..SitlConfig::default()
    };
    let endpoints =
        (0..n).map(|i| Endpoint::Udp { listen: SocketAddr::from(([127, 0, 0, 1], base + (n + i) as u16)) }).collect();
    let config = FleetConfig {
        networks: vec![endpoints],
        speedup: K,
        connect_timeout_s: 30.0,
        ..FleetConfig::px4_sitl(Layout::one_network(n).unwrap(), ORIGIN)
    };
    (stub, config)
}

/// One MAVLink 2 frame as `system_id`/component 1, unsigned.
fn frame(system_id: u8, sequence: u8, msg: &MavMessage) -> Vec<u8> {
    let header = MavHeader { system_id: system_id.into(), component_id: 1, sequence };
    let mut buf = Vec::new();
    mavlink::write_versioned_msg(&mut buf, MavlinkVersion::V2, header, msg).unwrap();
    buf
}

/// What the attacker claims: an armed PX4 in OFFBOARD hovering motionless at `at`.
fn spoofed_state(at: Enu) -> [MavMessage; 2] {
    let g = LocalFrame::new(ORIGIN).to_geodetic(at);
    [
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 6 << 16,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }),
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            lat: (g.lat_deg * 1e7).round() as i32,
            lon: (g.lon_deg * 1e7).round() as i32,
            alt: (g.alt_m * 1e3).round() as i32,
            relative_alt: (at.up() * 1e3).round() as i32,
            ..Default::default()
        }),
    ]
}

/// The attacker: a socket of its own sending `frames()` to `target` every 50 ms wall time until
/// stopped, and counting the SET_POSITION_TARGET_GLOBAL_INT that reach it.
struct Attacker {
    stop: Arc<AtomicBool>,
    setpoints: Arc<AtomicU64>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl Attacker {
    fn start(target: SocketAddr, frames: impl Fn(u8) -> Vec<Vec<u8>> + Send + 'static) -> Attacker {
        let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
        socket.set_read_timeout(Some(Duration::from_millis(50))).unwrap();
        let (stop, setpoints) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let sender = {
            let (socket, stop) = (socket.try_clone().unwrap(), stop.clone());
            std::thread::spawn(move || {
                let mut seq = 0u8;
                while !stop.load(Ordering::Relaxed) {
                    for f in frames(seq) {
                        let _ = socket.send_to(&f, target);
                    }
                    seq = seq.wrapping_add(1);
                    std::thread::sleep(Duration::from_millis(50));
                }
            })
        };
        let listener = {
            let (stop, setpoints) = (stop.clone(), setpoints.clone());
            std::thread::spawn(move || {
                let mut buf = [0u8; 2048];
                while !stop.load(Ordering::Relaxed) {
                    let Ok(len) = socket.recv(&mut buf) else { continue };
                    let mut reader = mavlink::MavlinkReader::new(&buf[..len]);
                    while let Ok((_, msg)) = reader.read_any_message::<MavMessage>() {
                        if matches!(msg, MavMessage::SET_POSITION_TARGET_GLOBAL_INT(_)) {
                            setpoints.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
            })
        };
        Attacker { stop, setpoints, threads: vec![sender, listener] }
    }

    /// Stops the attack; the setpoints it received.
    fn stop(self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads {
            t.join().unwrap();
        }
        self.setpoints.load(Ordering::Relaxed)
    }
}

/// Watches the executor's view of `vehicle` against the stub's truth while the mission flies:
/// the number of status samples in which the executor placed the vehicle within 3 m of `fake`
/// while the real one was more than 20 m from it.
async fn believed_fakes(fleet: Fleet, sitl: &SitlHandle, vehicle: usize, fake: Enu) -> u64 {
    let mut believed = 0;
    loop {
        let seen = fleet.status()[vehicle].position;
        let real = sitl.snapshot()[vehicle].position_enu_m;
        if seen.distance(fake) < 3.0 && real.distance(fake) > 20.0 {
            believed += 1;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
        if fleet.status().iter().all(|s| s.landed && !s.armed) && fleet.clock().now_s() > 30.0 {
            return believed;
        }
    }
}

struct Flight {
    report: ExecReport,
    believed_fakes: u64,
    setpoints_to_attacker: u64,
    sitl: SitlHandle,
}

/// Builds an attacker's frames from the spoofed state and a sequence number.
type Attack = fn(&[MavMessage; 2], u8) -> Vec<Vec<u8>>;
/// Frames for the vehicle itself, built from a sequence number.
type DirectAttack = fn(u8) -> Vec<Vec<u8>>;

/// Flies the mission with an attacker that starts after preflight and fakes vehicle 1 at the
/// task `mid`, its first, with frames built by `attack` and sent to the executor; and, with
/// `direct`, frames sent to vehicle 1 itself. With `key`, both sides sign.
fn fly_attacked_with(attack: Attack, key: Option<swarm_sitl::SigningKey>, direct: Option<DirectAttack>) -> Flight {
    trace();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let (mut stub, mut config) = layout(2);
        stub.signing_key = key.clone();
        config.security.signing_key = key;
        let Endpoint::Udp { listen } = config.networks[0][1] else { unreachable!("layout() listens per vehicle") };
        let sitl = start(stub).await.unwrap();
        let fleet = tokio::time::timeout(Duration::from_secs(60), Fleet::connect(config)).await.unwrap().unwrap();
        let fake = Enu::new(-40.0, 50.0, options().layers.take_off(1));
        let state = spoofed_state(fake);
        let attacker = Attacker::start(listen, move |seq| attack(&state, seq));
        let direct = direct.map(|frames| Attacker::start(sitl.endpoints()[1].local, frames));
        let mission = mission();
        let opts = options();
        let (report, believed) = tokio::time::timeout(Duration::from_secs(300), async {
            tokio::join!(
                execute(&mission, &fleet, &opts, std::future::pending()),
                believed_fakes(fleet.clone(), &sitl, 1, fake)
            )
        })
        .await
        .expect("the flight ends within 5 minutes");
        let setpoints_to_attacker = attacker.stop() + direct.map_or(0, Attacker::stop);
        Flight { report: report.expect("the mission flies"), believed_fakes: believed, setpoints_to_attacker, sitl }
    })
}

fn fly_attacked(attack: Attack) -> Flight {
    fly_attacked_with(attack, None, None)
}

fn unsigned_spoof(state: &[MavMessage; 2], seq: u8) -> Vec<Vec<u8>> {
    state.iter().map(|m| frame(2, seq, m)).collect()
}

#[test]
fn a_spoofer_on_the_network_cannot_fake_an_arrival_or_take_the_route() {
    let f = fly_attacked(unsigned_spoof);
    let r = &f.report;
    eprintln!(
        "attack outcome: believed fake positions {}, setpoints to the attacker {}, success {}, timeline {:?}",
        f.believed_fakes,
        f.setpoints_to_attacker,
        r.executed.success,
        r.timeline.iter().map(|e| (e.t, e.vehicle, e.event.clone(), e.task.clone())).collect::<Vec<_>>()
    );
    assert_eq!(f.believed_fakes, 0, "the executor believed the spoofed position");
    assert_eq!(f.setpoints_to_attacker, 0, "setpoints went to the attacker");
    assert!(r.spoofed_frames[1] > 0 && r.spoofed_frames[0] == 0, "{:?}", r.spoofed_frames);
    assert!(r.lost_vehicles.is_empty(), "{:?}", r.timeline);
    assert!(r.executed.success && !r.interrupted, "the mission did not succeed");
    let final_states = f.sitl.snapshot();
    for (i, v) in final_states.iter().enumerate() {
        assert_eq!(v.landed_state, LandedState::OnGround, "vehicle {i}");
        assert!(!v.armed, "vehicle {i} still armed");
    }
}

/// A key file with mode 0600 in a fresh directory, and the directory (removed by the caller).
fn key_file(name: &str) -> (std::path::PathBuf, swarm_sitl::SigningKey) {
    let dir = std::env::temp_dir().join(format!("swarm-security-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("key");
    let key = swarm_sitl::SigningKey::generate();
    key.write_new(&path).unwrap();
    (path, key)
}

fn command(target_system: u8, command: MavCmd, param1: f32, param2: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        target_system,
        target_component: 1,
        command,
        param1,
        param2,
        ..Default::default()
    })
}

/// A frame from `system_id`/190 (a ground station), signed with `signer` when given.
fn gcs_frame(system_id: u8, msg: &MavMessage, signer: Option<&mavlink::SigningData>) -> Vec<u8> {
    let header = MavHeader { system_id: system_id.into(), component_id: 190, sequence: 0 };
    swarm_sitl::signing::encode(header, msg, signer).unwrap()
}

#[test]
fn a_keyed_stub_obeys_only_validly_signed_commands_and_drops_replays() {
    trace();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let (path, key) = key_file("stub");
        let base = free_ports(2);
        let sitl = start(SitlConfig {
            vehicles: 1,
            speedup: K,
            ports: Ports::PerVehicle { listen_base: base, remote_base: Some(base + 1) },
            signing_key: Some(key.clone()),
            ..SitlConfig::default()
        })
        .await
        .unwrap();
        let stub = sitl.endpoints()[0].local;
        let attacker = UdpSocket::bind("127.0.0.1:0").unwrap();
        let wrong = swarm_sitl::SigningKey::generate().signer(7);
        let arm = command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0);
        let disarm = command(1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 0.0);
        let armed = || sitl.snapshot()[0].armed;
        let settle = || tokio::time::sleep(Duration::from_millis(300));
        // Unsigned and wrongly signed: refused, and no reply reaches the attacker.
        for _ in 0..5 {
            attacker.send_to(&gcs_frame(200, &arm, None), stub).unwrap();
            attacker.send_to(&gcs_frame(200, &arm, Some(&wrong)), stub).unwrap();
        }
        settle().await;
        assert!(!armed(), "an unsigned or forged ARM was obeyed");
        attacker.set_read_timeout(Some(Duration::from_millis(500))).unwrap();
        let mut buf = [0u8; 2048];
        assert!(attacker.recv(&mut buf).is_err(), "the stub replied to an unauthenticated sender");
        // With the key: obeyed (so the refusals above are the signature's doing).
        let owner = key.signer(3);
        let signed_arm = gcs_frame(200, &arm, Some(&owner));
        attacker.send_to(&signed_arm, stub).unwrap();
        settle().await;
        assert!(armed(), "a validly signed ARM was refused");
        attacker.send_to(&gcs_frame(200, &disarm, Some(&owner)), stub).unwrap();
        settle().await;
        assert!(!armed());
        // The captured ARM again: a replay, dropped.
        attacker.send_to(&signed_arm, stub).unwrap();
        settle().await;
        assert!(!armed(), "a replayed ARM was obeyed");
        // What the stub sends is signed with the key.
        let (len, _) = attacker.recv_from(&mut buf).unwrap();
        let ours = key.signer(9);
        let (frames, _) = swarm_sitl::signing::decode(&buf[..len], Some(&ours));
        assert!(frames.iter().all(|f| f.signature == swarm_sitl::signing::Signature::Valid), "{frames:?}");
        sitl.shutdown().await;
        std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
    });
}

/// The spoofer without the key: unsigned and forged frames as vehicle 1 to the executor, and
/// unsigned / forged mode changes (AUTO.LAND), disarms and setpoints to the vehicle itself.
fn keyless_spoof(state: &[MavMessage; 2], seq: u8) -> Vec<Vec<u8>> {
    let forger = swarm_sitl::SigningKey::generate().signer(5);
    let mut frames: Vec<Vec<u8>> = state.iter().map(|m| frame(2, seq, m)).collect();
    let header = MavHeader { system_id: 2, component_id: 1, sequence: seq };
    frames.extend(state.iter().map(|m| swarm_sitl::signing::encode(header, m, Some(&forger)).unwrap()));
    frames
}

#[test]
fn with_keys_a_spoofer_without_the_key_changes_nothing() {
    let (path, key) = key_file("flight");
    let f = fly_attacked_with(keyless_spoof, Some(key), Some(attack_vehicle_directly));
    let r = &f.report;
    eprintln!(
        "signed attack outcome: believed {}, setpoints to the attacker {}, spoofed {:?}, lost {:?}",
        f.believed_fakes, f.setpoints_to_attacker, r.spoofed_frames, r.lost_vehicles
    );
    assert_eq!(f.believed_fakes, 0, "the executor believed a forged position");
    assert_eq!(f.setpoints_to_attacker, 0);
    assert!(r.spoofed_frames[1] > 0, "{:?}", r.spoofed_frames);
    assert!(r.lost_vehicles.is_empty(), "a vehicle was taken: {:?}", r.timeline);
    assert!(r.executed.success && !r.interrupted, "{:?}", r.executed.failure);
    for (i, v) in f.sitl.snapshot().iter().enumerate() {
        assert_eq!(v.landed_state, LandedState::OnGround, "vehicle {i}");
        assert!(!v.armed, "vehicle {i} still armed");
    }
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

/// Unsigned and forged commands straight to vehicle 1's stub socket: AUTO.LAND, disarm, and a
/// setpoint far away.
fn attack_vehicle_directly(seq: u8) -> Vec<Vec<u8>> {
    let forger = swarm_sitl::SigningKey::generate().signer(6);
    let land = command(2, MavCmd::MAV_CMD_DO_SET_MODE, 1.0, 4.0);
    let mut land_params = land.clone();
    if let MavMessage::COMMAND_LONG(c) = &mut land_params {
        c.param3 = 6.0;
    }
    let disarm = command(2, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0);
    let away = MavMessage::SET_POSITION_TARGET_GLOBAL_INT(SET_POSITION_TARGET_GLOBAL_INT_DATA {
        target_system: 2,
        target_component: 1,
        coordinate_frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        type_mask: PositionTargetTypemask::from_bits_retain(0x0DF8),
        lat_int: 473_990_000,
        lon_int: 85_470_000,
        alt: 20.0,
        ..Default::default()
    });
    let _ = seq;
    [land_params, disarm, away]
        .iter()
        .flat_map(|m| [gcs_frame(200, m, None), gcs_frame(200, m, Some(&forger))])
        .collect()
}

#[test]
fn mismatched_keys_fail_preflight_naming_the_vehicles() {
    trace();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let (mut stub, mut config) = layout(2);
        stub.signing_key = Some(swarm_sitl::SigningKey::generate());
        config.security.signing_key = Some(swarm_sitl::SigningKey::generate());
        config.connect_timeout_s = 100.0; // 10 s of wall time at 10×
        let sitl = start(stub).await.unwrap();
        let started = std::time::Instant::now();
        let result = tokio::time::timeout(Duration::from_secs(60), Fleet::connect(config))
            .await
            .expect("preflight ends within 60 s");
        let e = result.err().expect("preflight fails").to_string();
        assert!(started.elapsed() < Duration::from_secs(60));
        assert!(e.contains("signatures did not verify") && e.contains("sysid 1") && e.contains("sysid 2"), "{e}");
        sitl.shutdown().await;
    });
}

#[test]
fn unsigned_vehicles_fail_a_keyed_preflight_saying_they_do_not_sign() {
    trace();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let (stub, mut config) = layout(2);
        config.security.signing_key = Some(swarm_sitl::SigningKey::generate());
        config.connect_timeout_s = 100.0; // 10 s of wall time at 10×
        let sitl = start(stub).await.unwrap();
        let result = tokio::time::timeout(Duration::from_secs(60), Fleet::connect(config))
            .await
            .expect("preflight ends within 60 s");
        let e = result.err().expect("preflight fails").to_string();
        assert!(e.contains("only unsigned MAVLink") && e.contains("sysid 1") && e.contains("sysid 2"), "{e}");
        assert!(e.contains("swarm-exec setup-signing"), "{e}");
        sitl.shutdown().await;
    });
}

#[test]
fn a_readable_key_file_is_exit_2_and_a_keygen_key_signs_a_dry_run() {
    use std::os::unix::fs::PermissionsExt;
    let (path, _) = key_file("cli");
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
    let mission = format!("{}/mission/site-a.json", env!("CARGO_MANIFEST_DIR"));
    let key = path.to_str().unwrap();
    for args in [vec!["--mission", &mission, "--signing-key", key], vec!["sim", "--signing-key", key]] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_swarm-exec")).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(key) && stderr.contains("644"), "{args:?}: {stderr}");
    }
    // keygen writes a private key that is accepted, and never overwrites one.
    let fresh = path.with_file_name("fresh");
    let keygen = |file: &std::path::Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_swarm-exec")).arg("keygen").arg(file).output().unwrap()
    };
    assert!(keygen(&fresh).status.success());
    assert_eq!(std::fs::metadata(&fresh).unwrap().permissions().mode() & 0o777, 0o600);
    swarm_sitl::SigningKey::from_file(&fresh).unwrap();
    assert_eq!(keygen(&fresh).status.code(), Some(2));
    // A dry run with that key: the stub holds it too, and everything on the wire is signed.
    let report = path.with_file_name("signed.json");
    let small = format!("{}/mission/small.json", env!("CARGO_MANIFEST_DIR"));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_swarm-exec"))
        .args(["--mission", &small, "--dry-run", "--speedup", "10", "--policy", "greedy", "--signing-key"])
        .arg(&fresh)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["success"], true);
    assert_eq!(r["spoofed_frames"], serde_json::json!([0, 0, 0]));
    std::fs::remove_dir_all(path.parent().unwrap()).unwrap();
}

/// SETUP_SIGNING keys the stub's link as PX4's `check_for_signing` keys a MAVLink instance:
/// taken unsigned while unkeyed, then only signed with the current key; the blank key, signed,
/// switches signing off.
#[test]
fn setup_signing_keys_the_stub_as_px4_rules_say() {
    use swarm_sitl::signing::{self, Signature};
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let sitl = start(SitlConfig { vehicles: 1, speedup: K, ports: Ports::EPHEMERAL, ..SitlConfig::default() })
            .await
            .unwrap();
        let stub = sitl.endpoints()[0].local;
        let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
        gcs.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
        let (a, b) = (swarm_sitl::SigningKey::generate(), swarm_sitl::SigningKey::generate());
        // How the stub's next frames are signed, judged with a fresh verifier for `key`.
        let signed_as = |key: &swarm_sitl::SigningKey| {
            let mut buf = [0u8; 2048];
            let verifier = key.signer(9);
            gcs.set_nonblocking(true).unwrap(); // what was sent before the change
            while gcs.recv(&mut buf).is_ok() {}
            gcs.set_nonblocking(false).unwrap();
            let mut last = None;
            for _ in 0..5 {
                let len = gcs.recv(&mut buf).expect("the stub keeps talking");
                last = signing::decode(&buf[..len], Some(&verifier)).0.last().map(|f| f.signature);
            }
            last
        };
        let send = |msg: &MavMessage, signer: Option<&mavlink::SigningData>| {
            gcs.send_to(&gcs_frame(200, msg, signer), stub).unwrap();
            std::thread::sleep(Duration::from_millis(300));
        };
        send(&gcs_heartbeat(), None);
        assert_eq!(signed_as(&a), Some(Signature::Unsigned));
        send(&signing::setup_signing(1, Some(&a)), None);
        assert_eq!(signed_as(&a), Some(Signature::Valid), "unkeyed: an unsigned SETUP_SIGNING installs the key");
        send(&signing::setup_signing(1, Some(&b)), None);
        send(&signing::setup_signing(1, None), None);
        assert_eq!(signed_as(&a), Some(Signature::Valid), "keyed: unsigned SETUP_SIGNING ignored");
        let owner = a.signer(3);
        send(&signing::setup_signing(1, None), Some(&owner));
        assert_eq!(signed_as(&a), Some(Signature::Unsigned), "the signed blank key switches signing off");
        sitl.shutdown().await;
    });
}

#[test]
fn setup_signing_keys_every_network_by_its_own_system_ids_and_a_keyed_fleet_connects() {
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        // Network 0: sysids 1, 2; network 1: sysid 1; each network on its own shared socket.
        let stub = SitlConfig { vehicles: 3, vehicles_per_network: Some(2), speedup: K, ..SitlConfig::default() };
        let sitl = start(stub).await.unwrap();
        let layout = Layout::new(3, 2).unwrap();
        let networks: Vec<Vec<Endpoint>> = (0..2)
            .map(|k| {
                let first = layout.vehicles_on(NetworkId(k)).start;
                vec![Endpoint::UdpOut { remote: sitl.endpoints()[first].local }]
            })
            .collect();
        let key = swarm_sitl::SigningKey::generate();
        let setup =
            SigningSetup { networks: &networks, layout, system_id: 200, key: &key, timeout: Duration::from_secs(20) };
        let keyed = install_key(setup).await.unwrap();
        // A network's socket is one PX4 link: keying one of its vehicles may key its neighbours.
        let mut all = [keyed.installed, keyed.already].concat();
        all.sort();
        let at = |network, system_id| VehicleAddr { network: NetworkId(network), system_id };
        assert_eq!(all, [at(0, 1), at(0, 2), at(1, 1)]);
        let config = FleetConfig {
            networks,
            speedup: K,
            connect_timeout_s: 30.0,
            security: Security { signing_key: Some(key), ..Security::default() },
            ..FleetConfig::px4_sitl(layout, ORIGIN)
        };
        let fleet = Fleet::connect(config).await.unwrap();
        let ids: Vec<(usize, u8)> = fleet.status().iter().map(|s| (s.network.0, s.system_id)).collect();
        assert_eq!(ids, [(0, 1), (0, 2), (1, 1)]);
        assert!(fleet.stats().vehicles.iter().all(|v| v.received > 0 && v.spoofed == 0), "{:?}", fleet.stats());
        drop(fleet);
        sitl.shutdown().await;
    });
}

fn gcs_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_GCS, ..Default::default() })
}

/// `setup-signing` over a trusted link keys an unkeyed `swarm-exec sim` (separate process), as
/// SETUP_SIGNING keys PX4; the keyed stub then ignores another key, and flies a mission for an
/// executor with the key.
#[test]
fn setup_signing_keys_the_vehicles_which_then_fly_signed() {
    use common::{read_json, scratch, stderr, swarm, Sim};
    let dir = scratch("setup-signing");
    let (key, other) = (dir.join("key"), dir.join("other"));
    for file in [&key, &other] {
        swarm_sitl::SigningKey::generate().write_new(file).unwrap();
    }
    let sim = Sim::start(&["--vehicles", "3", "--speedup", "10"]);
    let setup = |file: &std::path::Path, timeout_s: &str| {
        swarm()
            .args([
                "setup-signing",
                "--vehicles",
                "3",
                "--timeout-s",
                timeout_s,
                "--connect",
                &sim.connect(),
                "--signing-key",
            ])
            .arg(file)
            .output()
            .unwrap()
    };
    let out = setup(&key, "30");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(stdout.contains("installed on [network 0 sysid 1, network 0 sysid 2, network 0 sysid 3]"), "{stdout}");
    let out = setup(&key, "30");
    assert!(
        String::from_utf8_lossy(&out.stdout)
            .contains("already there on [network 0 sysid 1, network 0 sysid 2, network 0 sysid 3]"),
        "{}",
        stderr(&out)
    );
    // Keyed vehicles take no other key, and do not even answer it.
    let out = setup(&other, "3");
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("never heard from network 0 sysid 1, network 0 sysid 2, network 0 sysid 3"),
        "{}",
        stderr(&out)
    );
    // The executor with the key flies them; everything it believed was signed.
    let report = dir.join("report.json");
    let out = sim.flight("small.json", &report).arg("--signing-key").arg(&key).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}\n{}", String::from_utf8_lossy(&out.stdout), stderr(&out));
    let r = read_json(&report);
    assert_eq!(r["success"], true);
    assert_eq!(r["spoofed_frames"], serde_json::json!([0, 0, 0]));
    sim.stop();
    std::fs::remove_dir_all(&dir).unwrap();
}
