//! Property tests of the receive path (decode → ingress → telemetry) against hostile input:
//! arbitrary bytes, and CRC-valid frames of any message id with arbitrary payloads (extreme
//! values, NaN floats, bad enum values), any system and component id, and forged signatures.
//! Never a panic, nothing believed from an attacker's address or without a valid signature,
//! and no position that is not finite and plausible. `PROPTEST_CASES` sets the run's length.

use super::ingress::Route;
use super::link::{Identity, Link, LinkSetup};
use super::plausibility::Plausibility;
use super::vehicle::Telemetry;
use super::Endpoint;
use mavlink::dialects::common::{MavMessage, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA};
use mavlink::{MavHeader, Message, MessageData};
use proptest::prelude::*;
use std::net::SocketAddr;
use swarm_geo::Geodetic;
use swarm_px4::signing::{self, SigningKey};
use swarm_px4::{Clock, Layout, NetworkId};

const ORIGIN: Geodetic = Geodetic::PX4_SITL_HOME;
const VEHICLE: &str = "127.0.0.1:40001";
const ATTACKER: &str = "127.0.0.1:40002";

fn route(addr: &str) -> Route {
    Route { network: NetworkId(0), socket: 0, addr: addr.parse().unwrap() }
}

/// A link with one vehicle pinned at [`VEHICLE`] and its telemetry after one position at the
/// origin; with `key`, both sides sign.
fn pinned(key: Option<&SigningKey>) -> (Link, Telemetry, tokio::runtime::Runtime) {
    let runtime = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let any: SocketAddr = "127.0.0.1:0".parse().unwrap();
    let link = runtime
        .block_on(Link::bind(
            &[vec![Endpoint::Udp { listen: any }]],
            LinkSetup {
                layout: Layout::one_network(1).unwrap(),
                identity: Identity { system_id: 200, component_id: Identity::COMPONENT_ID },
                key,
                fixed: &[],
                lost_after_s: 2.0,
                clock: Clock::start(1.0),
            },
        ))
        .unwrap();
    let signer = key.map(|k| k.signer(0));
    let header = MavHeader { system_id: 1, component_id: 1, sequence: 0 };
    let mut t = Telemetry::default();
    for msg in [
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            lat: 473_977_420,
            lon: 85_455_940,
            ..Default::default()
        }),
    ] {
        let bytes = signing::encode(header, &msg, signer.as_ref()).unwrap();
        for r in link.judge(&bytes, route(VEHICLE)) {
            t.apply(&r.msg, 0.0, &ORIGIN, &PLAUSIBLE);
        }
    }
    assert!(t.position.is_some(), "the vehicle is pinned and placed");
    (link, t, runtime)
}

const PLAUSIBLE: Plausibility = Plausibility::for_fleet_speed(5.0);

/// A CRC-valid MAVLink 2 frame of message `id` (an index into the dialect's ids) with `payload`
/// (cut to the message's length), from `system_id`/`component_id`, flagged as signed with
/// `signature` (13 bytes) when given.
fn hostile_frame(id: usize, payload: &[u8], system_id: u8, component_id: u8, signature: Option<&[u8]>) -> Vec<u8> {
    let ids = MavMessage::all_ids();
    let msg_id = ids[id % ids.len()];
    let full = MavMessage::default_message_from_id(msg_id).unwrap();
    let mut tmp = [0u8; 255];
    let len = full.ser(mavlink::MavlinkVersion::V2, &mut tmp).min(payload.len()).max(1);
    let mut body = payload[..len].to_vec();
    body.resize(len, 0);
    let mut frame = vec![
        0xFD,
        len as u8,
        u8::from(signature.is_some()),
        0,
        0,
        system_id,
        component_id,
        msg_id as u8,
        (msg_id >> 8) as u8,
        (msg_id >> 16) as u8,
    ];
    frame.extend(&body);
    let crc = mavlink::calculate_crc(&frame[1..], MavMessage::extra_crc(msg_id));
    frame.extend(crc.to_le_bytes());
    if let Some(s) = signature {
        frame.extend(s);
    }
    frame
}

/// Feeds `datagram` from `from` through the link into `t` at `now_s`; the frames believed.
fn feed(link: &Link, t: &mut Telemetry, datagram: &[u8], from: &str, now_s: f64) -> usize {
    let received = link.judge(datagram, route(from));
    for r in &received {
        if !r.alive_only {
            t.apply(&r.msg, now_s, &ORIGIN, &PLAUSIBLE);
        }
    }
    received.len()
}

/// The telemetry's position is finite and a plausible move from `before` at `now_s`.
fn sane(t: &Telemetry, before: &Telemetry, now_s: f64) -> bool {
    let (p, q) = (t.position.unwrap(), before.position.unwrap());
    p.is_finite() && (p == q || PLAUSIBLE.position(before.position.zip(before.position_s), p, now_s))
}

fn arb_signature() -> impl Strategy<Value = Option<Vec<u8>>> {
    prop::option::of(prop::collection::vec(any::<u8>(), 13))
}

proptest! {
    // proptest's default: 256 cases in CI, PROPTEST_CASES for a long run.
    #![proptest_config(ProptestConfig::default())]

    #[test]
    fn arbitrary_bytes_change_nothing(bytes in prop::collection::vec(any::<u8>(), 0..600), keyed in any::<bool>()) {
        let key = keyed.then(SigningKey::generate);
        let (link, mut t, _rt) = pinned(key.as_ref());
        let before = t.clone();
        prop_assert_eq!(feed(&link, &mut t, &bytes, ATTACKER, 1.0), 0);
        feed(&link, &mut t, &bytes, VEHICLE, 1.0);
        prop_assert!(sane(&t, &before, 1.0));
        if keyed {
            prop_assert_eq!(t.position, before.position, "unsigned junk moved a keyed vehicle");
        }
    }

    #[test]
    fn hostile_frames_from_elsewhere_or_unsigned_are_not_believed(
        id in any::<usize>(),
        payload in prop::collection::vec(any::<u8>(), 255),
        system_id in prop_oneof![Just(1u8), any::<u8>()],
        component_id in prop_oneof![Just(1u8), any::<u8>()],
        signature in arb_signature(),
        now_s in 0.0f64..10.0,
    ) {
        let frame = hostile_frame(id, &payload, system_id, component_id, signature.as_deref());
        // Unsigned link: nothing from the attacker's address; from the vehicle's, only sane positions.
        let (link, mut t, _rt) = pinned(None);
        let before = t.clone();
        prop_assert_eq!(feed(&link, &mut t, &frame, ATTACKER, now_s), 0);
        prop_assert_eq!(t.position, before.position);
        feed(&link, &mut t, &frame, VEHICLE, now_s);
        prop_assert!(sane(&t, &before, now_s));
        // Signed link: a forged or missing signature is never believed, from anywhere.
        let key = SigningKey::generate();
        let (link, mut t, _rt) = pinned(Some(&key));
        let before = t.clone();
        prop_assert_eq!(feed(&link, &mut t, &frame, ATTACKER, now_s), 0);
        let believed = link.judge(&frame, route(VEHICLE));
        prop_assert!(believed.iter().all(|r| r.alive_only), "a forged frame was believed");
        feed(&link, &mut t, &frame, VEHICLE, now_s);
        prop_assert_eq!(t.position, before.position);
    }

    #[test]
    fn hostile_positions_from_the_vehicle_are_finite_and_plausible(
        lat in any::<i32>(), lon in any::<i32>(), alt in any::<i32>(), rel in any::<i32>(),
        vx in any::<i16>(), now_s in 0.0f64..5.0,
    ) {
        let (link, mut t, _rt) = pinned(None);
        let before = t.clone();
        let msg = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { lat, lon, alt, relative_alt: rel, vx, ..Default::default() });
        let header = MavHeader { system_id: 1, component_id: 1, sequence: 1 };
        feed(&link, &mut t, &signing::encode(header, &msg, None).unwrap(), VEHICLE, now_s);
        prop_assert!(sane(&t, &before, now_s));
    }
}

#[test]
fn the_hostile_frame_builder_makes_frames_the_reader_accepts() {
    let id = MavMessage::all_ids().iter().position(|&i| i == GLOBAL_POSITION_INT_DATA::ID).unwrap();
    let frame = hostile_frame(id, &[0x11; 255], 1, 1, None);
    let (frames, malformed) = signing::decode(&frame, None);
    assert_eq!((frames.len(), malformed), (1, 0));
    assert!(matches!(frames[0].msg, MavMessage::GLOBAL_POSITION_INT(_)));
}
