//! MAVLink's UDP sockets, bound alike on both sides: with kernel buffers large enough that a
//! fleet sharing one socket loses no datagram to a scheduling pause of its reader.
//!
//! A shared socket carries every vehicle of a network: 100 vehicles at 10× time are about
//! 40,000 telemetry datagrams a second. Linux's default receive buffer (208 KiB, about 270
//! such datagrams) then overflows whenever the reader is held off for 7 ms, and the datagrams
//! are dropped (`RcvbufErrors` in `/proc/net/snmp`): setpoints missing for a second are PX4's
//! offboard-loss failsafe.
use std::io;
use std::net::SocketAddr;
use tokio::net::UdpSocket;

/// The receive and send buffer asked of the kernel for every socket. An unprivileged process
/// gets at most `net.core.rmem_max` / `wmem_max` (Linux reports twice the granted size, the
/// other half being its bookkeeping).
pub const BUFFER_BYTES: usize = 8 << 20;
/// Above this many vehicles on one socket a smaller buffer than asked for is worth a warning:
/// fleets up to this size were flown at 10× on the default buffer.
pub const VEHICLES_ON_DEFAULT_BUFFER: usize = 40;

/// Binds `addr` with [`BUFFER_BYTES`] buffers (or what the kernel grants); warns, naming the
/// sysctl, when a socket for more than [`VEHICLES_ON_DEFAULT_BUFFER`] vehicles got less.
pub async fn bind(addr: SocketAddr, vehicles: usize) -> io::Result<UdpSocket> {
    let socket = UdpSocket::bind(addr).await?;
    let sock = socket2::SockRef::from(&socket);
    sock.set_recv_buffer_size(BUFFER_BYTES)?;
    sock.set_send_buffer_size(BUFFER_BYTES)?;
    let granted = sock.recv_buffer_size()?;
    if granted < BUFFER_BYTES && vehicles > VEHICLES_ON_DEFAULT_BUFFER {
        tracing::warn!(
            %addr,
            vehicles,
            granted,
            "UDP receive buffer smaller than the {BUFFER_BYTES} bytes asked for: datagrams may be \
             dropped at high speedups (raise it with `sysctl -w net.core.rmem_max={BUFFER_BYTES}`)"
        );
    }
    tracing::debug!(%addr, vehicles, receive = granted, send = sock.send_buffer_size()?, "UDP buffers");
    Ok(socket)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn buffers_are_raised_above_the_default() {
        let socket = bind("127.0.0.1:0".parse().unwrap(), 1).await.unwrap();
        let default =
            socket2::SockRef::from(&std::net::UdpSocket::bind("127.0.0.1:0").unwrap()).recv_buffer_size().unwrap();
        let granted = socket2::SockRef::from(&socket).recv_buffer_size().unwrap();
        let cap = std::fs::read_to_string("/proc/sys/net/core/rmem_max").map_or(0, |s| s.trim().parse().unwrap_or(0));
        if cap > default {
            assert!(granted > default, "granted {granted}, default {default}, rmem_max {cap}");
        }
        assert!(granted >= default);
    }
}
