//! The target feed's ports in the lab, where every vehicle runs on one host: each real vehicle
//! gets a port of its own for the shore station's feed. Its configured address (its
//! `target_feed_address`, else `[executive.target_feed] bind`) when that is free, so a station
//! file naming it reaches it (configs/station.toml and the demo); any free loopback port when it
//! is taken (another demo holds it, or another vehicle of this run), and the run says so.
//!
//! On the wall clock the lab binds each port here and holds it for the run (the executives take
//! the bound sockets, [`Datagrams::UdpHeld`]), so two demos started together cannot both find a
//! port free and then both bind it. In virtual time the ports are on the run's own bus, where a
//! taken address is only another vehicle's of this run.

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;

use executive::run::Datagrams;
use executive::ExecutiveConfig;

use crate::demo::{LabError, Pace};

/// One vehicle's feed port.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FeedPort {
    pub id: u32,
    /// Where the vehicle listens (port 0 in virtual time: the bus picks one).
    pub address: SocketAddr,
    /// The configured address, when it was taken and `address` is another.
    pub instead_of: Option<SocketAddr>,
}

/// Gives every vehicle of `ids` its feed port (see the module) and points its
/// `target_feed_address` there; returns the ports (none without a feed) and `datagrams` with the
/// held sockets added.
pub fn wire_feeds(
    exec: &mut ExecutiveConfig,
    ids: &[u32],
    pace: Pace,
    datagrams: Datagrams,
) -> Result<(Vec<FeedPort>, Datagrams), LabError> {
    let mut ports = Vec::new();
    let mut held = BTreeMap::new();
    for &id in ids {
        let Some(wanted) = exec.target_feed_link(id).map(|f| f.bind) else {
            continue;
        };
        let port = match pace {
            Pace::Wall { .. } => hold(id, wanted, &mut held)?,
            Pace::Virtual => on_bus(id, wanted, &ports),
        };
        let vehicle = exec.vehicles.iter_mut().find(|v| v.id == id);
        let vehicle = vehicle.ok_or_else(|| {
            LabError::Mission(format!("vehicle {id} vanished from [[executive.vehicles]]"))
        })?;
        vehicle.target_feed_address = Some(port.address);
        ports.push(port);
    }
    let datagrams = match datagrams {
        Datagrams::Udp if !held.is_empty() => Datagrams::UdpHeld(Arc::new(held)),
        other => other,
    };
    Ok((ports, datagrams))
}

/// Binds `wanted` (or, taken, any free loopback port) and keeps the socket in `held`.
fn hold(
    id: u32,
    wanted: SocketAddr,
    held: &mut BTreeMap<SocketAddr, UdpSocket>,
) -> Result<FeedPort, LabError> {
    let (socket, instead_of) = match UdpSocket::bind(wanted) {
        Ok(socket) if wanted.port() != 0 => (socket, None),
        _ => {
            let any = SocketAddr::from(([127, 0, 0, 1], 0));
            let socket = UdpSocket::bind(any).map_err(|source| LabError::Io {
                what: format!("vehicle {id}: no free UDP port for the target feed"),
                source,
            })?;
            (socket, Some(wanted).filter(|w| w.port() != 0))
        }
    };
    let address = socket.local_addr().map_err(|source| LabError::Io {
        what: format!("vehicle {id}: the target feed's port"),
        source,
    })?;
    held.insert(address, socket);
    Ok(FeedPort {
        id,
        address,
        instead_of,
    })
}

/// `wanted` on the run's bus, unless an earlier vehicle of `ports` has it (then port 0).
fn on_bus(id: u32, wanted: SocketAddr, ports: &[FeedPort]) -> FeedPort {
    if ports.iter().any(|p| p.address == wanted) && wanted.port() != 0 {
        let mut any = wanted;
        any.set_port(0);
        return FeedPort {
            id,
            address: any,
            instead_of: Some(wanted),
        };
    }
    FeedPort {
        id,
        address: wanted,
        instead_of: None,
    }
}
