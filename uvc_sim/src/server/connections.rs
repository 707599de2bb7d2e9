//! The connections to a vehicle: its TCP and in-memory accept loops, its pty, and each
//! connection's lines to the vehicle's task and replies back.

use std::path::PathBuf;

use futures::StreamExt;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::sync::{mpsc, watch};
use tokio_util::codec::FramedRead;

use super::{LinkKind, Listener, ServerError, ToVehicle};
use crate::inbound::{Inbound, InboundCodec};

/// Serves each connection `listener` accepts; their ids count up from `first_id`.
pub(super) async fn accept_loop(
    mut listener: Listener,
    first_id: u64,
    to_vehicle: mpsc::Sender<ToVehicle>,
    link: watch::Receiver<bool>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    let mut next_id = first_id;
    loop {
        tokio::select! {
            _ = shutdown.changed() => return Ok(()),
            accepted = listener.accept() => {
                let Ok(stream) = accepted else { continue };
                if *link.borrow() {
                    // The link is down: the connection is dropped at once.
                    drop(stream);
                    continue;
                }
                let id = next_id;
                next_id += 1;
                tokio::spawn(serve_stream(
                    stream,
                    id,
                    LinkKind::Tcp,
                    to_vehicle.clone(),
                    link.clone(),
                    shutdown.clone(),
                ));
            }
        }
    }
}

/// A pseudo-terminal for `vehicle`: its master, its slave (held open by the simulator) and the
/// slave's path. The held slave takes no lock, so a backseat can open the path exclusively as it
/// opens a real serial port (serialport's exclusive open takes an exclusive `flock`, which any
/// lock on the held slave, shared included, refuses).
pub(super) fn pty_pair(
    vehicle: String,
) -> Result<
    (
        tokio_serial::SerialStream,
        tokio_serial::SerialStream,
        Option<PathBuf>,
    ),
    ServerError,
> {
    let (master, mut slave) = tokio_serial::SerialStream::pair()
        .map_err(|source| ServerError::Pty { vehicle, source })?;
    let _ = slave.set_exclusive(false);
    // Best effort: a lock left on the slave only makes the path refuse exclusive openers.
    #[allow(deprecated)] // nix's `Flock` wants to own the file; the stream owns this one
    let _ = nix::fcntl::flock(
        std::os::fd::AsRawFd::as_raw_fd(&slave),
        nix::fcntl::FlockArg::Unlock,
    );
    let path = tokio_serial::SerialPort::name(&slave).map(PathBuf::from);
    Ok((master, slave, path))
}

pub(super) async fn serve_pty(
    master: tokio_serial::SerialStream,
    slave: tokio_serial::SerialStream,
    to_vehicle: mpsc::Sender<ToVehicle>,
    link: watch::Receiver<bool>,
    shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    // Holding the slave open keeps the pty alive while backseats open and close it (unlocked:
    // see `pty_pair`).
    serve_stream(master, 0, LinkKind::Pty, to_vehicle, link, shutdown).await;
    drop(slave);
    Ok(())
}

async fn serve_stream<S>(
    stream: S,
    id: u64,
    kind: LinkKind,
    to_vehicle: mpsc::Sender<ToVehicle>,
    mut link: watch::Receiver<bool>,
    mut shutdown: watch::Receiver<bool>,
) where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    let (read, mut write) = tokio::io::split(stream);
    let mut lines = FramedRead::new(read, InboundCodec::new());
    let (tx, mut rx) = mpsc::channel::<Vec<u8>>(64);
    if to_vehicle.send(ToVehicle::Open { id, tx }).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            changed = link.changed() => {
                if changed.is_err() || (kind == LinkKind::Tcp && *link.borrow()) {
                    break;
                }
            }
            item = lines.next() => match item {
                Some(Ok(inbound)) => {
                    // Lines it cannot read and sentences it has no answer for get none.
                    let Inbound::Request(request) = inbound else { continue };
                    if *link.borrow() {
                        continue;
                    }
                    if to_vehicle.send(ToVehicle::Request { id, request: Box::new(request) }).await.is_err() {
                        break;
                    }
                }
                // End of stream or an I/O error (the held slave keeps a pty from reading EIO).
                _ => break,
            },
            bytes = rx.recv() => match bytes {
                Some(bytes) => {
                    if *link.borrow() {
                        continue;
                    }
                    if write.write_all(&bytes).await.is_err() {
                        break;
                    }
                }
                None => break,
            },
        }
    }
    let _ = write.shutdown().await;
    let _ = to_vehicle.send(ToVehicle::Closed { id }).await;
}
