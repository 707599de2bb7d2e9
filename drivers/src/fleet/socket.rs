//! The thin tokio shell around the fleet datagram: one UDP socket, sending to every destination and
//! receiving into the sans-IO [`Receiver`].

use std::io;
use std::marker::PhantomData;
use std::net::SocketAddr;
use std::sync::Arc;

use serde::{de::DeserializeOwned, Serialize};
use socket2::{Domain, Protocol, Socket, Type};
use tokio::net::UdpSocket;

use super::config::{FleetConfig, FleetConfigError, FleetKey};
use super::wire::{Accepted, Dropped, EncodeError, Receiver, RxCounters, Sender};

/// Why the link could not be opened or could not send.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    #[error("fleet config: {0}")]
    Config(#[from] FleetConfigError),
    #[error("fleet socket {address}: {source}")]
    Socket {
        address: SocketAddr,
        source: io::Error,
    },
    #[error("fleet encode: {0}")]
    Encode(#[from] EncodeError),
}

/// What one send did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SendOutcome {
    /// Destinations the datagram was handed to.
    pub sent: usize,
    /// Destinations the socket refused (each logged as a warning).
    pub failed: usize,
    /// Datagram size, bytes.
    pub bytes: usize,
}

/// An epoch for [`Sender::new`]: microseconds since the UNIX epoch on this machine's clock, so a
/// restarted sender's epoch is larger than its last run's.
pub fn boot_epoch_now() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0)
}

/// An open fleet endpoint; [`FleetLink::split`] it into a sending and a receiving half.
pub struct FleetLink {
    socket: Arc<UdpSocket>,
    destinations: Vec<SocketAddr>,
    sender: Sender,
    receiver: Receiver,
}

impl FleetLink {
    /// Validates `config`, binds its socket (joining the multicast group if set) and keys both halves.
    /// `own_id` is this endpoint's sender id; `epoch` as for [`Sender::new`].
    pub async fn bind(
        config: &FleetConfig,
        own_id: u32,
        epoch: u64,
        key: &FleetKey,
    ) -> Result<Self, FleetError> {
        config.validate()?;
        let socket = open_socket(config).map_err(|source| FleetError::Socket {
            address: config.bind,
            source,
        })?;
        Ok(Self::keyed(config, socket, own_id, epoch, key))
    }

    /// [`FleetLink::bind`] on a socket the caller bound already at `config.bind` (unicast), so
    /// nothing can take the port between a check and the bind. Must run in a tokio runtime.
    pub fn with_socket(
        config: &FleetConfig,
        socket: std::net::UdpSocket,
        own_id: u32,
        epoch: u64,
        key: &FleetKey,
    ) -> Result<Self, FleetError> {
        config.validate()?;
        let socket_error = |source| FleetError::Socket {
            address: config.bind,
            source,
        };
        if config.multicast.is_some() {
            return Err(socket_error(io::Error::new(
                io::ErrorKind::InvalidInput,
                "a multicast link binds its own socket (it joins the group)",
            )));
        }
        socket.set_nonblocking(true).map_err(socket_error)?;
        let socket = UdpSocket::from_std(socket).map_err(socket_error)?;
        Ok(Self::keyed(config, socket, own_id, epoch, key))
    }

    fn keyed(
        config: &FleetConfig,
        socket: UdpSocket,
        own_id: u32,
        epoch: u64,
        key: &FleetKey,
    ) -> Self {
        Self {
            socket: Arc::new(socket),
            destinations: config.destinations(),
            sender: Sender::new(own_id, epoch, key),
            receiver: Receiver::new(own_id, key, config.max_age_s)
                .with_clock_skew(config.clock_skew_s),
        }
    }

    /// The bound address (useful when `bind` asked for port 0).
    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// The halves; the receiving one decodes payloads as `T`.
    pub fn split<T>(self) -> (FleetTx, FleetRx<T>) {
        (
            FleetTx {
                socket: self.socket.clone(),
                destinations: self.destinations,
                sender: self.sender,
            },
            FleetRx {
                socket: self.socket,
                receiver: self.receiver,
                buffer: vec![0; 65_536],
                _payload: PhantomData,
            },
        )
    }
}

fn open_socket(config: &FleetConfig) -> io::Result<UdpSocket> {
    let socket = Socket::new(
        Domain::for_address(config.bind),
        Type::DGRAM,
        Some(Protocol::UDP),
    )?;
    if let Some(m) = &config.multicast {
        // Several endpoints on one host share the group's port.
        socket.set_reuse_address(true)?;
        socket.bind(&config.bind.into())?;
        socket.join_multicast_v4(m.group.ip(), &m.interface)?;
        socket.set_multicast_if_v4(&m.interface)?;
        socket.set_multicast_ttl_v4(m.ttl)?;
        socket.set_multicast_loop_v4(m.loopback)?;
    } else {
        socket.bind(&config.bind.into())?;
    }
    socket.set_nonblocking(true)?;
    UdpSocket::from_std(socket.into())
}

/// The sending half: encodes and sends each payload to every destination.
pub struct FleetTx {
    socket: Arc<UdpSocket>,
    destinations: Vec<SocketAddr>,
    sender: Sender,
}

impl FleetTx {
    /// Sends `payload` stamped `now` (seconds, the fleet's shared time base) to every destination.
    /// A destination the socket refuses does not stop the others.
    pub async fn send<T: Serialize>(
        &mut self,
        now: f64,
        payload: &T,
    ) -> Result<SendOutcome, EncodeError> {
        let bytes = self.sender.encode(now, payload)?;
        let mut outcome = SendOutcome {
            bytes: bytes.len(),
            ..SendOutcome::default()
        };
        for destination in &self.destinations {
            match self.socket.send_to(&bytes, destination).await {
                Ok(_) => outcome.sent += 1,
                Err(e) => {
                    tracing::warn!(%destination, error = %e, "fleet send failed");
                    outcome.failed += 1;
                }
            }
        }
        Ok(outcome)
    }

    pub fn destinations(&self) -> &[SocketAddr] {
        &self.destinations
    }

    pub fn sender(&self) -> &Sender {
        &self.sender
    }
}

/// The receiving half, for payload type `T`.
pub struct FleetRx<T> {
    socket: Arc<UdpSocket>,
    receiver: Receiver,
    buffer: Vec<u8>,
    _payload: PhantomData<fn() -> T>,
}

impl<T: DeserializeOwned> FleetRx<T> {
    /// Waits for one datagram and judges it at `clock()` (read when it arrives). The outer error is
    /// a socket failure; the inner one a dropped datagram (already counted).
    pub async fn recv_one(
        &mut self,
        clock: impl Fn() -> f64,
    ) -> io::Result<(SocketAddr, Result<Accepted<T>, Dropped>)> {
        loop {
            match self.socket.recv_from(&mut self.buffer).await {
                Ok((len, from)) => {
                    let verdict = self.receiver.accept(&self.buffer[..len], clock());
                    return Ok((from, verdict));
                }
                // ICMP errors from an earlier send (some systems report them on recv): not fatal.
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionReset
                    ) => {}
                Err(e) => return Err(e),
            }
        }
    }

    /// Waits for the next accepted datagram, dropping (and counting, and logging at debug) the rest.
    pub async fn recv(&mut self, clock: impl Fn() -> f64) -> io::Result<Accepted<T>> {
        loop {
            match self.recv_one(&clock).await? {
                (_, Ok(accepted)) => return Ok(accepted),
                (from, Err(dropped)) => tracing::debug!(%from, %dropped, "fleet datagram dropped"),
            }
        }
    }

    pub fn counters(&self) -> RxCounters {
        self.receiver.counters()
    }

    /// The sans-IO receiver (e.g. to [`Receiver::forget`] a sender).
    pub fn receiver_mut(&mut self) -> &mut Receiver {
        &mut self.receiver
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }
}
