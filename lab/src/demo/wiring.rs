//! How a lab run's parts reach each other: the executives' frontseat, receiver and fleet
//! links at a pace, the shared clock, the fleet key and the mission text each log keeps.

use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use drivers::frontseat::FrontseatConfig;
use drivers::transport::memory::DatagramBus;
use drivers::transport::TransportConfig;
use executive::run::Datagrams;
use executive::ExecutiveConfig;
use mission::config::MissionConfig;
use rand::Rng;
use uvc_sim::Endpoint;

use super::{io, LabError, Pace};

/// 32 random bytes as hex: a fresh fleet key for one run.
pub fn random_key() -> String {
    let bytes: [u8; 32] = rand::rng().random();
    bytes.iter().fold(String::new(), |mut s, b| {
        let _ = write!(s, "{b:02x}");
        s
    })
}

/// `n` distinct free UDP ports on 127.0.0.1 (held together while picked, then released).
pub fn free_udp_addresses(n: usize) -> Result<Vec<SocketAddr>, LabError> {
    let what = "cannot find a free UDP port on 127.0.0.1";
    let sockets = (0..n)
        .map(|_| UdpSocket::bind("127.0.0.1:0"))
        .collect::<Result<Vec<_>, _>>()
        .map_err(io(what))?;
    sockets
        .iter()
        .map(|s| s.local_addr().map_err(io(what)))
        .collect()
}

/// Points every real vehicle's frontseat at its simulator endpoint's TCP port and its fleet link
/// at a fresh loopback port.
pub fn wire_addresses(
    exec: &mut ExecutiveConfig,
    ids: &[u32],
    frontseats: &[SocketAddr],
    fleet: &[SocketAddr],
) -> Result<(), LabError> {
    let transports: Vec<TransportConfig> = frontseats
        .iter()
        .map(|tcp| TransportConfig::Tcp {
            address: tcp.to_string(),
        })
        .collect();
    wire_transports(exec, ids, &transports, fleet)
}

/// Points every real vehicle's frontseat at `frontseats` and its fleet link at `fleet`.
pub fn wire_transports(
    exec: &mut ExecutiveConfig,
    ids: &[u32],
    frontseats: &[TransportConfig],
    fleet: &[SocketAddr],
) -> Result<(), LabError> {
    for ((id, transport), udp) in ids.iter().zip(frontseats).zip(fleet) {
        let v = exec
            .vehicles
            .iter_mut()
            .find(|v| v.id == *id)
            .ok_or_else(|| {
                LabError::Mission(format!("vehicle {id} vanished from [[executive.vehicles]]"))
            })?;
        let transport = transport.clone();
        v.frontseat = Some(match v.frontseat.take() {
            Some(f) => FrontseatConfig { transport, ..f },
            None => {
                return Err(LabError::Mission(format!(
                    "vehicle {id} has no frontseat table to point at the simulator"
                )))
            }
        });
        v.fleet_address = Some(*udp);
    }
    Ok(())
}

/// Points every real vehicle's receiver at its simulated one (when both exist), over the links
/// of `pace`.
pub fn wire_receivers(exec: &mut ExecutiveConfig, ids: &[u32], endpoints: &[Endpoint], pace: Pace) {
    for (id, e) in ids.iter().zip(endpoints) {
        let (Some(v), Some(rx)) = (
            exec.vehicles.iter_mut().find(|v| v.id == *id),
            receiver_transport(e, pace),
        ) else {
            continue;
        };
        v.receiver = Some(rx);
    }
}

/// How a backseat at `pace` reaches the simulated frontseat of `e`.
pub(super) fn frontseat_transport(e: &Endpoint, pace: Pace) -> Result<TransportConfig, LabError> {
    match pace {
        Pace::Wall { .. } => Ok(TransportConfig::Tcp {
            address: e.tcp.to_string(),
        }),
        Pace::Virtual => match &e.memory {
            Some(name) => Ok(TransportConfig::Memory { name: name.clone() }),
            None => Err(LabError::Mission(format!(
                "the simulator serves {} on no in-memory listener",
                e.vehicle
            ))),
        },
    }
}

/// How a backseat at `pace` reaches the simulated receiver of `e` (none: it has none).
fn receiver_transport(e: &Endpoint, pace: Pace) -> Option<TransportConfig> {
    match pace {
        Pace::Wall { .. } => e.receiver.map(|rx| TransportConfig::Tcp {
            address: rx.to_string(),
        }),
        Pace::Virtual => e
            .receiver_memory
            .clone()
            .map(|name| TransportConfig::Memory { name }),
    }
}

/// First port of the fleet addresses on a virtual run's own datagram bus (one per vehicle).
const VIRTUAL_FLEET_PORT: u16 = 7400;

/// The fleet's addresses and datagram transport at `pace`: free loopback UDP ports, or fixed
/// ports on a fresh bus (a bus per run, so runs in parallel cannot meet).
pub(super) fn fleet_network(
    n: usize,
    pace: Pace,
) -> Result<(Vec<SocketAddr>, Datagrams), LabError> {
    match pace {
        Pace::Wall { .. } => Ok((free_udp_addresses(n)?, Datagrams::Udp)),
        Pace::Virtual => {
            let addresses = (0..n)
                .map(|i| {
                    let port =
                        u16::try_from(i).map_or(u16::MAX, |i| VIRTUAL_FLEET_PORT.saturating_add(i));
                    SocketAddr::from(([127, 0, 0, 1], port))
                })
                .collect();
            Ok((addresses, Datagrams::Memory(DatagramBus::new())))
        }
    }
}

/// The simulated UTC of the simulator's time 0 and the clock the executives share: on the wall
/// clock the real UTC now, running at the time scale; in virtual time the real UTC now in whole
/// seconds (so its rounding, and with it the run, does not depend on the start's fraction of a
/// second), running on tokio's paused time.
pub(super) fn fleet_clock(pace: Pace) -> (SystemTime, Arc<dyn executive::core::Clock>) {
    let now = SystemTime::now();
    match pace {
        Pace::Wall { time_scale } => {
            let clock =
                executive::core::ScaledUtc::new(executive::core::clock::unix_s(now), time_scale);
            (now, Arc::new(clock))
        }
        Pace::Virtual => {
            let whole_s = now
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let epoch = std::time::UNIX_EPOCH + Duration::from_secs(whole_s);
            let clock = executive::TokioClock::starting_at(whole_s as f64, 1.0);
            (epoch, Arc::new(clock))
        }
    }
}

/// The mission file of a run (stored in each log): `mission` with `exec` as its `[executive]`.
pub fn mission_text(mission: &MissionConfig, exec: &ExecutiveConfig) -> Result<String, LabError> {
    let mut mission = mission.clone();
    mission.executive = Some(
        toml::Table::try_from(exec)
            .map_err(|e| LabError::Mission(format!("cannot write the [executive] table: {e}")))?,
    );
    toml::to_string(&mission)
        .map_err(|e| LabError::Mission(format!("cannot write the run's mission TOML: {e}")))
}
