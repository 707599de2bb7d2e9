//! The simulator's async shell: one task per vehicle steps its `SimVehicle` at the time scale and
//! answers lines from any number of TCP connections (and a pty, and in-memory connections for
//! the lab's virtual time); ground truth goes to CSV.

mod connections;
mod start;
mod truth;
mod vehicle_task;

use std::net::SocketAddr;
use std::path::PathBuf;

use message_text::Num;
use tokio::net::TcpListener;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use drivers::transport::memory::MemoryListener;
use drivers::transport::ByteStream;

use super::config::{ConfigError, SimConfig};
use super::faults::Fault;
use super::uvc::TruthRow;
use vehicle_task::Pace;

/// Why the server could not start or finish.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("vehicle {vehicle:?}: cannot listen on {address}: {source}")]
    Bind {
        vehicle: String,
        address: SocketAddr,
        source: std::io::Error,
    },
    #[error("vehicle {vehicle:?}: cannot listen in memory as {name:?}: {source}")]
    Memory {
        vehicle: String,
        name: String,
        source: std::io::Error,
    },
    #[error("vehicle {vehicle:?}: cannot open a pseudo-terminal: {source}")]
    Pty {
        vehicle: String,
        source: tokio_serial::Error,
    },
    #[error("vehicle {vehicle:?}: ground truth file {path}: {source}")]
    Truth {
        vehicle: String,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("vehicle task failed: {0}")]
    Task(String),
    #[error("time scale {} with step_s = {} s needs {} physics steps per wall second per vehicle; at most {max} can be kept: lower the time scale to <= {} or raise step_s", Num(*.scale), Num(*.step_s), Num(.needed.ceil()), Num(*.max_scale))]
    TooFast {
        scale: f64,
        step_s: f64,
        needed: f64,
        max: u32,
        max_scale: f64,
    },
    #[error("vehicle {vehicle:?}: the simulation fell {behind_s:.1} mission s ({wall_s:.2} wall s) behind the clock at time scale {}: this machine cannot keep that scale; lower it", Num(*.scale))]
    Behind {
        vehicle: String,
        behind_s: f64,
        wall_s: f64,
        scale: f64,
    },
}

/// Physics steps per wall second one vehicle's task may be asked for (a step and its truth row
/// take a few microseconds; this leaves the task most of its core).
pub const MAX_STEPS_PER_WALL_S: u32 = 100_000;

/// Steps one wake of a vehicle's task takes at most, so it answers lines and shutdown between.
const MAX_STEPS_PER_WAKE: u32 = 2_000;

/// Wall seconds the simulation may lag its clock before it stops with [`ServerError::Behind`].
const MAX_BEHIND_WALL_S: f64 = 1.0;

/// Refuses a time scale the step size cannot follow.
fn check_pace(scale: f64, step_s: f64) -> Result<(), ServerError> {
    let needed = scale / step_s;
    let max = MAX_STEPS_PER_WALL_S;
    if needed > max as f64 {
        return Err(ServerError::TooFast {
            scale,
            step_s,
            needed,
            max,
            max_scale: max as f64 * step_s,
        });
    }
    Ok(())
}

/// Overrides from the command line.
#[derive(Debug, Clone, Default)]
pub struct ServeOptions {
    /// Vehicle i listens on `port + i` (0: every port picked by the OS).
    pub port: Option<u16>,
    /// Replaces the config's time scale.
    pub time_scale: Option<f64>,
    /// Also serve each vehicle on a pseudo-terminal.
    pub pty: bool,
    /// Also serve each vehicle (and its receiver) on an in-memory listener
    /// ([`drivers::transport::memory`]), for a backseat in this process on virtual time.
    pub memory: bool,
    /// Write each vehicle's ground truth to `DIR/<name>-truth.csv`.
    pub truth_dir: Option<PathBuf>,
    /// Faults added to every vehicle.
    pub faults: Vec<Fault>,
    /// Every vehicle's ground truth rows, tagged with its index in the config (for a logger that
    /// writes them elsewhere, e.g. MCAP).
    pub truth_tx: Option<mpsc::UnboundedSender<(usize, TruthRow)>>,
    /// Every animal's truth, tagged with its index in `[[animal]]`.
    pub animal_tx: Option<mpsc::UnboundedSender<(usize, super::animal::AnimalState)>>,
}

/// Where one vehicle is served.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint {
    pub vehicle: String,
    pub tcp: SocketAddr,
    /// The pty slave's path, for a backseat to open as a serial port.
    pub pty: Option<PathBuf>,
    pub truth_csv: Option<PathBuf>,
    /// The in-memory listener's name ([`ServeOptions::memory`]).
    pub memory: Option<String>,
    /// The acoustic receiver's port, pty and in-memory listener, when the vehicle has one.
    pub receiver: Option<SocketAddr>,
    pub receiver_pty: Option<PathBuf>,
    pub receiver_memory: Option<String>,
}

impl Endpoint {
    /// `listening vehicle=auv1 tcp=127.0.0.1:5000[ pty=/dev/pts/3][ truth=path]`: one line, no spaces
    /// inside values (a path with spaces is printed as is; don't use one).
    pub fn listening_line(&self) -> String {
        let mut line = format!("listening vehicle={} tcp={}", self.vehicle, self.tcp);
        if let Some(p) = &self.pty {
            line.push_str(&format!(" pty={}", p.display()));
        }
        if let Some(p) = &self.truth_csv {
            line.push_str(&format!(" truth={}", p.display()));
        }
        if let Some(name) = &self.memory {
            line.push_str(&format!(" memory={name}"));
        }
        if let Some(a) = &self.receiver {
            line.push_str(&format!(" receiver={a}"));
        }
        if let Some(p) = &self.receiver_pty {
            line.push_str(&format!(" receiver_pty={}", p.display()));
        }
        if let Some(name) = &self.receiver_memory {
            line.push_str(&format!(" receiver_memory={name}"));
        }
        line
    }
}

/// A task of the simulator's: a listener, a connection's pty or a vehicle.
type Task = JoinHandle<Result<(), ServerError>>;

/// A running simulator.
pub struct Server {
    endpoints: Vec<Endpoint>,
    shutdown: watch::Sender<bool>,
    tasks: Vec<JoinHandle<Result<(), ServerError>>>,
    /// Told when a vehicle's task ends in an error (e.g. [`ServerError::Behind`]).
    failed: std::sync::Arc<tokio::sync::Notify>,
}

enum ToVehicle {
    Open {
        id: u64,
        tx: mpsc::Sender<Vec<u8>>,
    },
    Request {
        id: u64,
        request: Box<super::uvc::Request>,
    },
    Closed {
        id: u64,
    },
}

/// Where connections to a vehicle's frontseat or receiver come from.
pub(super) enum Listener {
    Tcp(TcpListener),
    Memory(MemoryListener),
}

impl Listener {
    /// The next connection; cancel-safe.
    pub(super) async fn accept(&mut self) -> std::io::Result<Box<dyn ByteStream>> {
        match self {
            Listener::Tcp(l) => {
                let (stream, _) = l.accept().await?;
                let _ = stream.set_nodelay(true);
                Ok(Box::new(stream))
            }
            Listener::Memory(l) => Ok(Box::new(l.accept().await?)),
        }
    }
}

/// The in-memory listener `name` of `vehicle`.
fn bind_memory(vehicle: &str, name: &str) -> Result<MemoryListener, ServerError> {
    MemoryListener::bind(name).map_err(|source| ServerError::Memory {
        vehicle: vehicle.to_string(),
        name: name.to_string(),
        source,
    })
}

/// Connection ids of the in-memory accept loop start here, apart from the TCP loop's (from 1)
/// and the pty's (0).
const FIRST_MEMORY_CONNECTION: u64 = 1 << 32;

/// How a connection behaves while the link is down.
#[derive(Clone, Copy, PartialEq, Eq)]
enum LinkKind {
    /// Closed at once.
    Tcp,
    /// Kept open, deaf and mute.
    Pty,
}

impl Server {
    /// Binds every vehicle's port (and pty) and starts simulating; time 0 is now.
    pub async fn start(config: SimConfig, options: ServeOptions) -> Result<Server, ServerError> {
        let config = start::configured(config, &options)?;
        let (shutdown, _) = watch::channel(false);
        let failed = std::sync::Arc::new(tokio::sync::Notify::new());
        let mut endpoints = Vec::new();
        let mut tasks = Vec::new();
        let world = start::start_world(&config, &options)?;
        let memory_prefix = options
            .memory
            .then(|| drivers::transport::memory::unique_prefix("uvc-sim"));
        let starting = start::Starting {
            options: &options,
            world: &world,
            memory_prefix: memory_prefix.as_deref(),
            shutdown: &shutdown,
            failed: &failed,
            pace: Pace {
                time_scale: config.time_scale,
                step_s: config.step_s,
            },
        };
        for (i, vc) in config.vehicle.iter().enumerate() {
            endpoints.push(starting.serve_vehicle(i, vc, &mut tasks).await?);
        }
        Ok(Server {
            endpoints,
            shutdown,
            tasks,
            failed,
        })
    }

    pub fn endpoints(&self) -> &[Endpoint] {
        &self.endpoints
    }

    /// Stops every task and flushes the ground truth files.
    /// Resolves once a vehicle's task has failed; [`Server::shutdown`] then returns its error.
    pub async fn failed(&self) {
        self.failed.notified().await
    }

    pub async fn shutdown(self) -> Result<(), ServerError> {
        let _ = self.shutdown.send(true);
        let mut first_error = None;
        for task in self.tasks {
            let result = match task.await {
                Ok(r) => r,
                Err(e) => Err(ServerError::Task(e.to_string())),
            };
            if let Err(e) = result {
                first_error.get_or_insert(e);
            }
        }
        first_error.map_or(Ok(()), Err)
    }
}
