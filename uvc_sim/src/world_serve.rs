//! The server's side of the shared world: the animals behind one lock (stepped by whichever
//! vehicle task gets there first, their truth to CSV and the truth channel), and each vehicle's
//! receiver lines broadcast to its TCP connections and pty.

use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use estimation::tracker::ObserverPose;
use tokio::io::AsyncWriteExt;
use tokio::sync::{broadcast, mpsc, watch};

use super::animal::AnimalState;
use super::server::{Listener, ServerError};
use super::world::{animal_csv_line, AnimalWorld, ReceiverSim, ANIMAL_CSV_HEADER};

/// Lines a slow receiver connection may fall behind by before it loses the oldest.
const LINE_BACKLOG: usize = 256;

/// The simulator's name of animal `index`.
pub fn animal_name(index: usize) -> String {
    format!("animal{}", index + 1)
}

struct Csv {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
}

/// The animals and where their truth goes.
pub(super) struct SharedWorld {
    world: AnimalWorld,
    csv: Vec<Csv>,
    tx: Option<mpsc::UnboundedSender<(usize, AnimalState)>>,
}

pub(super) type World = Arc<Mutex<SharedWorld>>;

fn truth_error(index: usize, path: &std::path::Path, source: std::io::Error) -> ServerError {
    ServerError::Truth {
        vehicle: animal_name(index),
        path: path.to_path_buf(),
        source,
    }
}

impl SharedWorld {
    /// The world, with `DIR/animal<i>-truth.csv` per animal when `dir` is given.
    pub(super) fn create(
        world: AnimalWorld,
        count: usize,
        dir: Option<&std::path::Path>,
        tx: Option<mpsc::UnboundedSender<(usize, AnimalState)>>,
    ) -> Result<World, ServerError> {
        let mut csv = Vec::new();
        if let Some(dir) = dir {
            for i in 0..count {
                let path = dir.join(format!("{}-truth.csv", animal_name(i)));
                let err = |e| truth_error(i, &path, e);
                std::fs::create_dir_all(dir).map_err(err)?;
                let file = std::fs::File::create(&path).map_err(err)?;
                let mut out = std::io::BufWriter::new(file);
                out.write_all(ANIMAL_CSV_HEADER.as_bytes()).map_err(err)?;
                csv.push(Csv { path, out });
            }
        }
        Ok(Arc::new(Mutex::new(SharedWorld { world, csv, tx })))
    }

    fn advance_to(&mut self, t: f64) -> Result<(), ServerError> {
        for (i, row) in self.world.advance_to(t) {
            if let Some(c) = self.csv.get_mut(i) {
                let path = c.path.clone();
                c.out
                    .write_all(animal_csv_line(&row).as_bytes())
                    .map_err(|e| truth_error(i, &path, e))?;
            }
            if let Some(tx) = &self.tx {
                // A logger that has gone away loses the rest; the simulation goes on.
                let _ = tx.send((i, row));
            }
        }
        Ok(())
    }

    pub(super) fn flush(&mut self) -> Result<(), ServerError> {
        for (i, c) in self.csv.iter_mut().enumerate() {
            let path = c.path.clone();
            c.out.flush().map_err(|e| truth_error(i, &path, e))?;
        }
        Ok(())
    }
}

/// One vehicle task's view of the world: the shared animals and its own receiver.
#[derive(Default)]
pub(super) struct VehicleWorld {
    pub(super) world: Option<World>,
    pub(super) receiver: Option<(ReceiverSim, broadcast::Sender<Vec<u8>>)>,
}

impl VehicleWorld {
    /// After a vehicle step to `t` at true `pose`: the animals stepped to `t`, and the receiver
    /// given every ping due by then (the vehicle moves under a centimetre within one step).
    pub(super) fn on_step(&mut self, t: f64, pose: ObserverPose) -> Result<(), ServerError> {
        let Some(world) = &self.world else {
            return Ok(());
        };
        // A panic elsewhere while holding the lock leaves a usable world: take it anyway.
        let mut w = world.lock().unwrap_or_else(|e| e.into_inner());
        w.advance_to(t)?;
        let Some((sim, lines)) = &mut self.receiver else {
            return Ok(());
        };
        let Some(animal) = w.world.tagged() else {
            return Ok(());
        };
        while let Some(ping) = sim.pop_due(t) {
            if let Some((_, line)) = sim.hear(ping, pose, animal) {
                // No listener: the line is lost, as on an unplugged serial port.
                let _ = lines.send(line.into_bytes());
            }
        }
        Ok(())
    }

    pub(super) fn flush(&self) -> Result<(), ServerError> {
        match &self.world {
            Some(w) => w.lock().unwrap_or_else(|e| e.into_inner()).flush(),
            None => Ok(()),
        }
    }
}

/// A receiver's line channel.
pub(super) fn line_channel() -> broadcast::Sender<Vec<u8>> {
    broadcast::channel(LINE_BACKLOG).0
}

/// Every connection to the receiver's port gets every line from then on.
pub(super) async fn receiver_accept(
    mut listener: Listener,
    lines: broadcast::Sender<Vec<u8>>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    loop {
        tokio::select! {
            _ = shutdown.changed() => return Ok(()),
            accepted = listener.accept() => {
                let Ok(stream) = accepted else { continue };
                tokio::spawn(write_lines(stream, lines.subscribe(), shutdown.clone()));
            }
        }
    }
}

/// The receiver on a pty: its lines written to the master (the slave held open, as for the
/// frontseat's pty).
pub(super) async fn receiver_pty(
    master: tokio_serial::SerialStream,
    slave: tokio_serial::SerialStream,
    lines: broadcast::Receiver<Vec<u8>>,
    shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    // Held open (unlocked: see `server::pty_pair`) so the pty lives while readers come and go.
    write_lines(master, lines, shutdown).await;
    drop(slave);
    Ok(())
}

async fn write_lines<W: tokio::io::AsyncWrite + Unpin>(
    mut out: W,
    mut lines: broadcast::Receiver<Vec<u8>>,
    mut shutdown: watch::Receiver<bool>,
) {
    loop {
        tokio::select! {
            _ = shutdown.changed() => break,
            line = lines.recv() => match line {
                Ok(bytes) => {
                    if out.write_all(&bytes).await.is_err() {
                        break;
                    }
                }
                // Fell behind: the oldest lines are lost, as in a full UART buffer.
                Err(broadcast::error::RecvError::Lagged(_)) => continue,
                Err(broadcast::error::RecvError::Closed) => break,
            },
        }
    }
    let _ = out.shutdown().await;
}
