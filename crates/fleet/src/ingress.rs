//! Who a received frame speaks for, and whether it is believed: pinned routes and signatures.
//! Pure: no sockets, no clock (the caller passes the time of receipt).
//!
//! Owns each vehicle's [`Route`] and the per-vehicle counts of refused frames. The rules:
//! - only the autopilot component (1) of a fleet system id speaks for a vehicle, and only for
//!   the vehicle with that id on the network the frame came in on ([`Layout::vehicle`]): a
//!   frame with an id outside that network's space is nobody's, whoever else has the id;
//! - a vehicle's route is **pinned** by its first HEARTBEAT (or fixed by the operator); frames
//!   claiming its system id from any other address are spoofed: dropped, counted, warned about
//!   at most once per wall second. The route moves only when the pinned address has been silent
//!   for longer than `lost_after_s`, to the address of a new HEARTBEAT, and that is logged; an
//!   operator-fixed route never moves;
//! - with a signing key, only validly signed frames are believed and may pin a route: an
//!   unsigned HEARTBEAT from the pinned address is proof of life and nothing else (never a
//!   mode, a position or an arrival); everything else unsigned, badly signed or replayed is
//!   refused and counted as spoofed.
//!
//! Pinning happens during preflight, so a spoofer who is on the network before the vehicles are
//! heard can take a route: without signing, preflight has to happen on a network the operator
//! trusts (docs/security.md).

use mavlink::dialects::common::MavMessage;
use mavlink::MavHeader;
use std::net::SocketAddr;
use swarm_px4::signing::Signature;
use swarm_px4::{Layout, NetworkId, VehicleAddr, AUTOPILOT_COMPONENT_ID};

/// Where a vehicle is reached: the network, the executor's socket on it, and the vehicle's
/// address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Route {
    pub network: NetworkId,
    pub socket: usize,
    pub addr: SocketAddr,
}

/// What to do with a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Verdict {
    /// From `vehicle`: apply it.
    Accept(usize),
    /// An unsigned HEARTBEAT of `vehicle` from its pinned address on a signed link: it is alive.
    Alive(usize),
    /// Claims `vehicle` but is not from it: dropped and counted.
    Spoofed(usize),
    /// Not a fleet vehicle's autopilot, or nothing to believe yet (before the route is pinned).
    Ignored,
}

#[derive(Debug, Clone, Default)]
struct Vehicle {
    route: Option<Route>,
    /// Mission time of the last believed frame from the route.
    last_heard_s: f64,
    /// Set by the operator: the route's address, never moved.
    fixed: Option<SocketAddr>,
    spoofed: u64,
    /// Of `spoofed`, frames whose signature did not verify.
    bad_signatures: u64,
    /// Frames claiming it without a signature, on a signed link (its unsigned HEARTBEATs too).
    unsigned: u64,
    warned_s: Option<f64>,
}

pub(crate) struct Ingress {
    signed: bool,
    lost_after_s: f64,
    /// Mission seconds per wall second: spoofing warnings come at most once per wall second.
    speedup: f64,
    layout: Layout,
    vehicles: Vec<Vehicle>,
}

impl Ingress {
    /// `fixed[i]`: the operator's address for vehicle `i`, if any.
    pub fn new(
        layout: Layout,
        fixed: &[(usize, SocketAddr)],
        signed: bool,
        lost_after_s: f64,
        speedup: f64,
    ) -> Ingress {
        let mut v = vec![Vehicle::default(); layout.vehicles()];
        for &(i, addr) in fixed {
            if let Some(slot) = v.get_mut(i) {
                slot.fixed = Some(addr);
            }
        }
        Ingress { signed, lost_after_s, speedup, layout, vehicles: v }
    }

    pub fn route(&self, vehicle: usize) -> Option<Route> {
        self.vehicles.get(vehicle).and_then(|v| v.route)
    }

    /// Every pinned route.
    pub fn routes(&self) -> impl Iterator<Item = Route> + '_ {
        self.vehicles.iter().filter_map(|v| v.route)
    }

    /// Frames refused as not from `vehicle`.
    pub fn spoofed(&self, vehicle: usize) -> u64 {
        self.vehicles[vehicle].spoofed
    }

    /// Frames claiming `vehicle` whose signature did not verify.
    pub fn bad_signatures(&self, vehicle: usize) -> u64 {
        self.vehicles[vehicle].bad_signatures
    }

    /// Frames claiming `vehicle` that were not signed, on a signed link.
    pub fn unsigned(&self, vehicle: usize) -> u64 {
        self.vehicles[vehicle].unsigned
    }

    /// Judges one frame received at mission time `now_s` on `from` (its network included).
    pub fn judge(
        &mut self,
        header: &MavHeader,
        msg: &MavMessage,
        signature: Signature,
        from: Route,
        now_s: f64,
    ) -> Verdict {
        let Some(index) = vehicle_of(header, from.network, self.layout) else {
            return Verdict::Ignored;
        };
        let addr = self.layout.addr(index);
        let (signed, lost_after_s) = (self.signed, self.lost_after_s);
        let v = &mut self.vehicles[index];
        let heartbeat = matches!(msg, MavMessage::HEARTBEAT(_));
        let believed = !signed || signature == Signature::Valid;
        match signature {
            Signature::Invalid if signed => v.bad_signatures += 1,
            Signature::Unsigned if signed => v.unsigned += 1,
            _ => {}
        }
        let at_fixed = v.fixed.is_none_or(|a| a == from.addr);
        let verdict = match v.route {
            Some(route) if route == from => {
                if believed {
                    v.last_heard_s = now_s;
                    Verdict::Accept(index)
                } else if heartbeat && signature == Signature::Unsigned {
                    Verdict::Alive(index)
                } else {
                    Verdict::Spoofed(index)
                }
            }
            None if believed && heartbeat && at_fixed => {
                tracing::info!(vehicle = index, %addr, from = %from.addr, "route pinned");
                Verdict::Accept(index)
            }
            None if at_fixed => Verdict::Ignored,
            Some(route) if believed && heartbeat && v.fixed.is_none() && now_s - v.last_heard_s > lost_after_s => {
                tracing::warn!(
                    vehicle = index,
                    %addr,
                    from = %route.addr,
                    to = %from.addr,
                    "route moved: the pinned address was silent for {:.1} s",
                    now_s - v.last_heard_s
                );
                Verdict::Accept(index)
            }
            _ => Verdict::Spoofed(index),
        };
        match verdict {
            Verdict::Accept(_) => {
                v.route = Some(from);
                v.last_heard_s = now_s;
            }
            Verdict::Spoofed(_) => {
                v.spoofed += 1;
                if v.warned_s.is_none_or(|t| now_s - t >= self.speedup) {
                    v.warned_s = Some(now_s);
                    tracing::warn!(
                        vehicle = index,
                        %addr,
                        from = %from.addr,
                        route = %v.route.map_or_else(|| "none".into(), |r| r.addr.to_string()),
                        ?signature,
                        spoofed = v.spoofed,
                        "frame for this vehicle not from it: dropped"
                    );
                }
            }
            Verdict::Alive(_) | Verdict::Ignored => {}
        }
        verdict
    }
}

/// The fleet index of a frame's sender, received on `network`: the vehicle with its system id
/// there ([`Layout::vehicle`]), and only its autopilot component speaks for it.
pub(crate) fn vehicle_of(header: &MavHeader, network: NetworkId, layout: Layout) -> Option<usize> {
    if header.component_id != AUTOPILOT_COMPONENT_ID {
        return None;
    }
    layout.vehicle(VehicleAddr { network, system_id: u8::try_from(header.system_id).ok()? })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA};

    fn h(system_id: u32, component_id: u8) -> MavHeader {
        MavHeader { system_id, component_id, sequence: 0 }
    }

    fn at(port: u16) -> Route {
        Route { network: NetworkId(0), socket: 0, addr: SocketAddr::from(([127, 0, 0, 1], port)) }
    }

    fn one(vehicles: usize) -> Layout {
        Layout::one_network(vehicles).unwrap()
    }

    fn hb() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::default())
    }

    fn pos() -> MavMessage {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA::default())
    }

    #[test]
    fn only_autopilots_of_the_fleet_are_vehicles() {
        let of = |header, vehicles| vehicle_of(&header, NetworkId(0), one(vehicles));
        assert_eq!(of(h(1, 1), 3), Some(0));
        assert_eq!(of(h(3, 1), 3), Some(2));
        assert_eq!(of(h(4, 1), 3), None, "beyond the fleet");
        assert_eq!(of(h(0, 1), 3), None);
        assert_eq!(of(h(200, 190), 3), None, "our own echo through a router");
        assert_eq!(of(h(2, 100), 3), None, "a camera on vehicle 2");
        assert_eq!(of(h(257, 1), 3), None, "no MAVLink system id");
    }

    #[test]
    fn a_frame_speaks_for_its_system_id_on_the_network_it_came_in_on() {
        // Network 0: vehicles 0..3 (sysids 1..=3); network 1: vehicles 3, 4 (sysids 1, 2).
        let layout = Layout::new(5, 3).unwrap();
        let (net0, net1) = (NetworkId(0), NetworkId(1));
        assert_eq!(vehicle_of(&h(1, 1), net0, layout), Some(0));
        assert_eq!(vehicle_of(&h(1, 1), net1, layout), Some(3));
        assert_eq!(vehicle_of(&h(3, 1), net1, layout), None, "sysid 3 is network 0's only");
        assert_eq!(vehicle_of(&h(1, 1), NetworkId(2), layout), None, "no such network");
        let mut ing = Ingress::new(layout, &[], false, 2.0, 1.0);
        let on1 = Route { network: net1, ..at(5) };
        assert_eq!(ing.judge(&h(1, 1), &hb(), Signature::Unsigned, on1, 0.0), Verdict::Accept(3));
        assert_eq!((ing.route(3), ing.route(0)), (Some(on1), None), "network 0's sysid 1 is not pinned");
        assert_eq!(ing.judge(&h(3, 1), &hb(), Signature::Unsigned, on1, 0.1), Verdict::Ignored);
        assert_eq!(ing.route(2), None);
    }

    #[test]
    fn the_first_heartbeat_pins_the_route_and_others_are_spoofed() {
        let mut ing = Ingress::new(one(2), &[], false, 2.0, 1.0);
        let u = Signature::Unsigned;
        assert_eq!(ing.judge(&h(1, 1), &pos(), u, at(5), 0.0), Verdict::Ignored, "not before a HEARTBEAT");
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(5), 0.1), Verdict::Accept(0));
        assert_eq!(ing.route(0), Some(at(5)));
        assert_eq!(ing.judge(&h(1, 1), &pos(), u, at(5), 0.2), Verdict::Accept(0));
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(6), 0.3), Verdict::Spoofed(0));
        assert_eq!(ing.judge(&h(1, 1), &pos(), u, at(6), 0.4), Verdict::Spoofed(0));
        assert_eq!(ing.route(0), Some(at(5)), "the route stays");
        assert_eq!((ing.spoofed(0), ing.spoofed(1)), (2, 0));
        // Silent for longer than lost_after_s: a HEARTBEAT from elsewhere moves the route.
        assert_eq!(ing.judge(&h(1, 1), &pos(), u, at(6), 2.5), Verdict::Spoofed(0), "only a HEARTBEAT moves it");
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(6), 2.5), Verdict::Accept(0));
        assert_eq!(ing.route(0), Some(at(6)));
        assert_eq!(ing.judge(&h(1, 1), &pos(), u, at(5), 2.6), Verdict::Spoofed(0));
        assert_eq!(ing.judge(&h(9, 1), &hb(), u, at(5), 2.6), Verdict::Ignored);
    }

    #[test]
    fn an_operator_fixed_route_never_moves() {
        let fixed = SocketAddr::from(([127, 0, 0, 1], 7));
        let mut ing = Ingress::new(one(1), &[(0, fixed)], false, 2.0, 1.0);
        let u = Signature::Unsigned;
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(8), 0.0), Verdict::Spoofed(0), "not the operator's address");
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(7), 0.1), Verdict::Accept(0));
        assert_eq!(ing.judge(&h(1, 1), &hb(), u, at(8), 100.0), Verdict::Spoofed(0), "even after a silence");
    }

    #[test]
    fn with_a_key_only_valid_signatures_are_believed() {
        let mut ing = Ingress::new(one(1), &[], true, 2.0, 1.0);
        use Signature::*;
        assert_eq!(
            ing.judge(&h(1, 1), &hb(), Unsigned, at(5), 0.0),
            Verdict::Ignored,
            "an unsigned HEARTBEAT does not pin"
        );
        assert_eq!(ing.judge(&h(1, 1), &hb(), Invalid, at(5), 0.0), Verdict::Ignored);
        assert_eq!(ing.bad_signatures(0), 1);
        assert_eq!(ing.judge(&h(1, 1), &hb(), Valid, at(5), 0.1), Verdict::Accept(0));
        assert_eq!(ing.judge(&h(1, 1), &hb(), Unsigned, at(5), 0.2), Verdict::Alive(0));
        assert_eq!(ing.judge(&h(1, 1), &pos(), Unsigned, at(5), 0.2), Verdict::Spoofed(0));
        assert_eq!(ing.judge(&h(1, 1), &pos(), Invalid, at(5), 0.3), Verdict::Spoofed(0), "a replay from the route");
        assert_eq!(ing.judge(&h(1, 1), &pos(), Valid, at(5), 0.4), Verdict::Accept(0));
        assert_eq!(ing.judge(&h(1, 1), &hb(), Unsigned, at(6), 9.0), Verdict::Spoofed(0), "unsigned never moves it");
        assert_eq!((ing.spoofed(0), ing.bad_signatures(0)), (3, 2));
        assert!(ing.unsigned(0) > 0);
    }
}
