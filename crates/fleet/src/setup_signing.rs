//! Putting the signing key on the vehicles: SETUP_SIGNING over a trusted link (USB, a cable, a
//! network nobody else is on), as QGroundControl's and MAVProxy's signing setup do.
//!
//! Owns [`install_key`]. It listens on the endpoints, learns each vehicle's address from its
//! autopilot's frames, and sends it SETUP_SIGNING with the key until its frames come signed
//! with that key; then it reports the vehicles that never did. MAVLink has no acknowledgement
//! for SETUP_SIGNING, so a vehicle's own signed frames are the proof. Everything we send is
//! signed with the key itself: a vehicle without a key ignores signatures and takes the key
//! (PX4 takes one unsigned, or signed with anything, while it has none: `check_for_signing`
//! and `accept_unsigned` in `src/modules/mavlink/mavlink_sign_control.cpp`), and one that
//! already has it answers only validly signed frames, so it hears us too (it counts as done
//! without a new key). A vehicle keyed with another key answers neither.

use super::ingress::{vehicle_of, Route};
use super::link::{bind_endpoints, gcs_heartbeat, Bound, Identity};
use super::{Endpoint, FleetError};
use mavlink::MavHeader;
use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;
use swarm_px4::signing::{self, Signature, SigningKey};
use swarm_px4::{Layout, VehicleAddr};
use tokio::net::UdpSocket;
use tokio::time::Instant;

/// How often the HEARTBEAT and the pending SETUP_SIGNINGs are sent again (UDP may drop them).
const RESEND: Duration = Duration::from_millis(500);

/// What [`install_key`] needs.
pub struct SigningSetup<'a> {
    /// The networks' endpoints (index = network), as [`super::FleetConfig::networks`].
    pub networks: &'a [Vec<Endpoint>],
    /// The vehicles and their (network, system id).
    pub layout: Layout,
    /// Our system id (component 190).
    pub system_id: u8,
    pub key: &'a SigningKey,
    pub timeout: Duration,
}

/// Each vehicle's result, by network and system id.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Keyed {
    /// Took the key from our SETUP_SIGNING.
    pub installed: Vec<VehicleAddr>,
    /// Was already signing with it.
    pub already: Vec<VehicleAddr>,
}

#[derive(Debug, thiserror::Error)]
pub enum SetupError {
    #[error(transparent)]
    Fleet(#[from] FleetError),
    #[error("{}", describe(.0, .1))]
    Incomplete(Keyed, Failed),
}

/// The vehicles that did not end up signing with the key, by why.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Failed {
    /// Never heard on these endpoints (or keyed with another key, and so deaf to us).
    pub unheard: Vec<VehicleAddr>,
    /// Still unsigned after our SETUP_SIGNINGs.
    pub unsigned: Vec<VehicleAddr>,
    /// Signing with another key: PX4 takes a new key only signed with the current one.
    pub other_key: Vec<VehicleAddr>,
}

fn describe(keyed: &Keyed, failed: &Failed) -> String {
    let mut parts = Vec::new();
    let list = |ids: &[VehicleAddr]| ids.iter().map(VehicleAddr::to_string).collect::<Vec<_>>().join(", ");
    if !failed.unheard.is_empty() {
        parts.push(format!(
            "never heard from {} (not on these endpoints, or keyed with another key: a keyed vehicle answers only frames signed with its key)",
            list(&failed.unheard)
        ));
    }
    if !failed.unsigned.is_empty() {
        parts.push(format!(
            "{} kept sending unsigned frames (SETUP_SIGNING not taken: lost, or not a PX4 that signs)",
            list(&failed.unsigned)
        ));
    }
    if !failed.other_key.is_empty() {
        parts.push(format!(
            "{} sign with another key (a vehicle with a key takes a new one only signed with the old; or remove its key file)",
            list(&failed.other_key)
        ));
    }
    let done = keyed.installed.len() + keyed.already.len();
    format!("signing key not installed on every vehicle ({done} done): {}", parts.join("; "))
}

/// Sends SETUP_SIGNING with `setup.key` to every vehicle until each signs with it.
pub async fn install_key(setup: SigningSetup<'_>) -> Result<Keyed, SetupError> {
    let Bound { sockets, networks, remotes } = bind_endpoints(setup.networks, setup.layout.per_network()).await?;
    let sockets: Vec<Arc<UdpSocket>> = sockets.into_iter().map(Arc::new).collect();
    let identity = Identity { system_id: setup.system_id, component_id: Identity::COMPONENT_ID };
    // Signs what we send and verifies what arrives (link id 0, as the fleet's).
    let signer = setup.key.signer(0);
    let (layout, n) = (setup.layout, setup.layout.vehicles());
    let mut routes: Vec<Option<Route>> = vec![None; n];
    let mut last_signature: Vec<Option<Signature>> = vec![None; n];
    let mut sent_setup = vec![false; n];
    let mut done: BTreeSet<usize> = BTreeSet::new();
    let mut keyed = Keyed::default();
    let mut sequence = 0u8;
    let mut send = |route: Route, msg: &mavlink::dialects::common::MavMessage| {
        let header = MavHeader { system_id: identity.system_id.into(), component_id: identity.component_id, sequence };
        sequence = sequence.wrapping_add(1);
        if let Some(bytes) = signing::encode(header, msg, Some(&signer)) {
            let _ = sockets[route.socket].try_send_to(&bytes, route.addr);
        }
    };
    // One receiver task per socket; the set aborts them when this returns.
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let mut receivers = tokio::task::JoinSet::new();
    for (i, socket) in sockets.iter().enumerate() {
        let (socket, tx) = (socket.clone(), tx.clone());
        receivers.spawn(async move {
            let mut buf = vec![0u8; 65_536];
            while let Ok((len, from)) = socket.recv_from(&mut buf).await {
                if tx.send((i, buf[..len].to_vec(), from)).is_err() {
                    break;
                }
            }
        });
    }
    let deadline = Instant::now() + setup.timeout;
    let mut resend = tokio::time::interval(RESEND);
    while done.len() < n && Instant::now() < deadline {
        tokio::select! {
            _ = resend.tick() => {
                let mut to: Vec<Route> = remotes.clone();
                to.extend(routes.iter().flatten());
                to.sort_by_key(|r| (r.socket, r.addr));
                to.dedup();
                to.into_iter().for_each(|r| send(r, &gcs_heartbeat()));
                for v in (0..n).filter(|v| !done.contains(v)) {
                    // A vehicle signing with another key is not sent ours: it would refuse it.
                    if let (Some(route), false) = (routes[v], last_signature[v] == Some(Signature::Invalid)) {
                        send(route, &signing::setup_signing(layout.addr(v).system_id, Some(setup.key)));
                        sent_setup[v] = true;
                    }
                }
            }
            Some((socket, datagram, from)) = rx.recv() => {
                for frame in signing::decode(&datagram, Some(&signer)).0 {
                    let network = networks[socket];
                    let Some(v) = vehicle_of(&frame.header, network, layout).filter(|v| !done.contains(v)) else { continue };
                    routes[v] = Some(Route { network, socket, addr: from });
                    last_signature[v] = Some(frame.signature);
                    if frame.signature == Signature::Valid {
                        done.insert(v);
                        tracing::info!(vehicle = v, addr = %layout.addr(v), "signing with the key");
                        let list = if sent_setup[v] { &mut keyed.installed } else { &mut keyed.already };
                        list.push(layout.addr(v));
                    }
                }
            }
            _ = tokio::time::sleep_until(deadline) => {}
        }
    }
    drop(receivers);
    if done.len() == n {
        keyed.installed.sort_unstable();
        keyed.already.sort_unstable();
        return Ok(keyed);
    }
    let mut failed = Failed::default();
    for v in (0..n).filter(|v| !done.contains(v)) {
        let id = layout.addr(v);
        match last_signature[v] {
            None => failed.unheard.push(id),
            Some(Signature::Invalid) => failed.other_key.push(id),
            Some(_) => failed.unsigned.push(id),
        }
    }
    Err(SetupError::Incomplete(keyed, failed))
}
