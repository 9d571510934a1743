//! Where the vehicles are, as flying and `setup-signing` take it: `--connect [NET=]ENDPOINT`
//! (repeatable; endpoints grouped into MAVLink networks by NET, 0 when left out),
//! `--vehicles-per-network N` (the fleet split over the networks in index order), and
//! `--vehicle-address [NET:]SYSID=HOST:PORT`. Every check names its flag, and runs before
//! anything binds or connects.
use super::{input, CliError};
use std::net::SocketAddr;
use swarm_fleet::{check_networks, Endpoint, Layout, NetworkId, VehicleAddr};

/// `ENDPOINT`: `HOST:PORT` / `udpin://HOST:PORT` to listen on, `udpout://HOST:PORT` to speak
/// first to.
fn parse_endpoint(s: &str, whole: &str) -> Result<Endpoint, CliError> {
    if let Some(remote) = s.strip_prefix("udpout://") {
        let remote = remote
            .parse()
            .map_err(|e| input(anyhow::anyhow!("--connect {whole:?}: expected udpout://HOST:PORT to send to ({e})")))?;
        return Ok(Endpoint::UdpOut { remote });
    }
    let addr = s.strip_prefix("udpin://").or_else(|| s.strip_prefix("udp://")).unwrap_or(s);
    let listen: SocketAddr = addr
        .parse()
        .map_err(|e| input(anyhow::anyhow!("--connect {whole:?}: expected HOST:PORT to listen on ({e})")))?;
    Ok(Endpoint::Udp { listen })
}

/// `[NET=]ENDPOINT`: the network (0 when left out; endpoints hold no `=`) and the endpoint.
fn parse_connect(s: &str) -> Result<(NetworkId, Endpoint), CliError> {
    match s.split_once('=') {
        Some((net, endpoint)) => {
            let net = net.trim().parse().map_err(|e| {
                input(anyhow::anyhow!("--connect {s:?}: expected NET=ENDPOINT with NET a network number 0, 1, … ({e})"))
            })?;
            Ok((NetworkId(net), parse_endpoint(endpoint.trim(), s)?))
        }
        None => Ok((NetworkId(0), parse_endpoint(s, s)?)),
    }
}

/// The `--connect` endpoints grouped by network (index = network), for a fleet of `vehicles`
/// (which has no more networks than vehicles).
fn group(connect: &[String], vehicles: usize) -> Result<Vec<Vec<Endpoint>>, CliError> {
    let mut networks: Vec<Vec<Endpoint>> = Vec::new();
    for s in connect {
        let (NetworkId(net), endpoint) = parse_connect(s)?;
        if net >= vehicles {
            return Err(input(anyhow::anyhow!(
                "--connect {s:?}: network {net}, but {vehicles} vehicles make at most {vehicles} networks (0..)"
            )));
        }
        if networks.len() <= net {
            networks.resize(net + 1, Vec::new());
        }
        networks[net].push(endpoint);
    }
    Ok(networks)
}

/// The layout of `vehicles` (`fleet`: where that number came from, e.g. `fleet.size 300`) over
/// `networks` networks: `--vehicles-per-network` if given, else split evenly in order.
pub(super) fn layout(
    fleet: &str,
    vehicles: usize,
    networks: usize,
    per_network: Option<usize>,
) -> Result<Layout, CliError> {
    match per_network {
        Some(n) => Layout::new(vehicles, n).map_err(|e| input(anyhow::anyhow!("--vehicles-per-network {n}: {e}"))),
        None => {
            let k = networks.max(1);
            Layout::new(vehicles, vehicles.div_ceil(k)).map_err(|e| {
                input(anyhow::anyhow!(
                    "{fleet} on {k} network(s): {e}; more vehicles need more networks: --vehicles-per-network N and a --connect NET=ENDPOINT for each network"
                ))
            })
        }
    }
}

/// The networks of `--connect` and the layout of the fleet over them, checked against each
/// other (every network of the layout has an endpoint, no endpoint twice).
pub(super) fn networks(
    connect: &[String],
    fleet: &str,
    vehicles: usize,
    per_network: Option<usize>,
) -> Result<(Vec<Vec<Endpoint>>, Layout), CliError> {
    let networks = group(connect, vehicles)?;
    let layout = layout(fleet, vehicles, networks.len(), per_network)?;
    check_networks(&networks, layout).map_err(|e| input(anyhow::anyhow!("--connect: {e}")))?;
    Ok((networks, layout))
}

/// `--vehicle-address [NET:]SYSID=HOST:PORT`: the vehicle at that (network, system id) and its
/// fixed address.
pub(super) fn parse_vehicle_address(s: &str, layout: Layout) -> Result<(usize, SocketAddr), CliError> {
    let bad = |why: String| input(anyhow::anyhow!("--vehicle-address {s:?}: {why}"));
    let (id, addr) = s.split_once('=').ok_or_else(|| bad("expected [NET:]SYSID=HOST:PORT".into()))?;
    let (net, sysid) = id.split_once(':').unwrap_or(("0", id));
    let network = NetworkId(net.trim().parse().map_err(|e| bad(format!("network: {e}")))?);
    let system_id = sysid.trim().parse().map_err(|e| bad(format!("system id: {e}")))?;
    let at = VehicleAddr { network, system_id };
    let vehicle = layout.vehicle(at).ok_or_else(|| {
        let on = layout.vehicles_on(network).len();
        bad(match on {
            0 => format!("the fleet has networks 0..{}", layout.networks()),
            n => format!("network {network}'s system ids are 1..={n}"),
        })
    })?;
    Ok((vehicle, addr.trim().parse().map_err(|e| bad(format!("address: {e}")))?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(r: Result<impl std::fmt::Debug, CliError>) -> String {
        match r {
            Err(CliError::Input(e)) => e.to_string(),
            other => panic!("not an input error: {other:?}"),
        }
    }

    fn strings(s: &[&str]) -> Vec<String> {
        s.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn endpoints_group_into_networks_by_their_prefix() {
        let connect = strings(&["udpout://127.0.0.1:5000", "1=udpout://127.0.0.1:5001", "1 = 0.0.0.0:14550"]);
        let (grouped, layout) = networks(&connect, "fleet.size 4", 4, None).unwrap();
        assert_eq!(grouped.len(), 2);
        assert_eq!(grouped[0], [Endpoint::UdpOut { remote: "127.0.0.1:5000".parse().unwrap() }]);
        assert_eq!(grouped[1][1], Endpoint::Udp { listen: "0.0.0.0:14550".parse().unwrap() });
        assert_eq!((layout.networks(), layout.per_network()), (2, 2), "split evenly by default");
        let (_, layout) = networks(&connect, "fleet.size 4", 4, Some(3)).unwrap();
        assert_eq!(layout.vehicles_on(NetworkId(1)), 3..4);
    }

    #[test]
    fn bad_layouts_name_the_flag() {
        let two = strings(&["0=udpout://127.0.0.1:5000", "1=udpout://127.0.0.1:5001"]);
        let e = err(networks(&two, "fleet.size 600", 600, None));
        assert!(
            e.starts_with("fleet.size 600 on 2 network(s): 300 vehicles on one network")
                && e.contains("--vehicles-per-network"),
            "{e}"
        );
        let e = err(networks(&two, "fleet.size 300", 300, Some(255)));
        assert!(e.starts_with("--vehicles-per-network 255: 255 vehicles on one network"), "{e}");
        let e = err(networks(&two, "fleet.size 300", 300, Some(100)));
        assert!(e.starts_with("--connect: 2 network(s) given, but 300 vehicles at 100 per network are 3"), "{e}");
        let e = err(networks(&strings(&["1=udpout://127.0.0.1:5001"]), "fleet.size 4", 4, None));
        assert_eq!(e, "--connect: network 0 has no endpoint");
        let twice = strings(&["0=udpout://127.0.0.1:5000", "1=udpout://127.0.0.1:5000"]);
        let e = err(networks(&twice, "fleet.size 4", 4, None));
        assert!(e.starts_with("--connect: udpout://127.0.0.1:5000 is given twice (networks 0 and 1)"), "{e}");
        let e = err(networks(&strings(&["x=udpout://127.0.0.1:5000"]), "fleet.size 4", 4, None));
        assert!(e.starts_with("--connect \"x=udpout://127.0.0.1:5000\": expected NET=ENDPOINT"), "{e}");
        let e = err(networks(&strings(&["9=udpout://127.0.0.1:5000"]), "fleet.size 4", 4, None));
        assert!(e.contains("network 9, but 4 vehicles make at most 4 networks"), "{e}");
        let e = err(networks(&strings(&["udpout://nowhere"]), "fleet.size 4", 4, None));
        assert!(e.starts_with("--connect \"udpout://nowhere\": expected udpout://HOST:PORT"), "{e}");
    }

    #[test]
    fn vehicle_addresses_are_by_network_and_system_id() {
        let layout = Layout::new(5, 3).unwrap();
        let addr: SocketAddr = "10.0.0.7:14540".parse().unwrap();
        assert_eq!(parse_vehicle_address("2=10.0.0.7:14540", layout).unwrap(), (1, addr));
        assert_eq!(parse_vehicle_address("1:2=10.0.0.7:14540", layout).unwrap(), (4, addr));
        let e = err(parse_vehicle_address("1:3=10.0.0.7:14540", layout));
        assert!(e.ends_with("network 1's system ids are 1..=2"), "{e}");
        let e = err(parse_vehicle_address("2:1=10.0.0.7:14540", layout));
        assert!(e.ends_with("the fleet has networks 0..2"), "{e}");
        assert!(err(parse_vehicle_address("1", layout)).starts_with("--vehicle-address \"1\""));
    }
}
