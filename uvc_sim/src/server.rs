//! The simulator's async shell: one task per vehicle steps its `SimVehicle` at the time scale and
//! answers lines from any number of TCP connections (and a pty, and in-memory connections for
//! the lab's virtual time); ground truth goes to CSV.

use std::collections::HashMap;
use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr};
use std::path::{Path, PathBuf};
use std::time::Duration;

use futures::StreamExt;
use message_text::Num;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpListener;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;
use tokio::time::Instant;
use tokio_util::codec::FramedRead;

use drivers::transport::memory::MemoryListener;
use drivers::transport::ByteStream;

use super::config::{ConfigError, SimConfig};
use super::faults::Fault;
use super::inbound::{Inbound, InboundCodec};
use super::uvc::{SimVehicle, TruthRow};
use super::wire;
use super::world::{AnimalWorld, ReceiverSim};
use super::world_serve::{self, SharedWorld, VehicleWorld, World};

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
        let mut config = config;
        if let Some(scale) = options.time_scale {
            config.time_scale = scale;
        }
        for v in &mut config.vehicle {
            v.faults.extend(options.faults.iter().cloned());
            if let Some(dir) = &options.truth_dir {
                v.truth_csv = Some(dir.join(format!("{}-truth.csv", v.name)));
            }
        }
        config.resolve_uvc()?;
        config.validate()?;
        check_pace(config.time_scale, config.step_s)?;
        let (shutdown, _) = watch::channel(false);
        let failed = std::sync::Arc::new(tokio::sync::Notify::new());
        let mut endpoints = Vec::new();
        let mut tasks = Vec::new();
        let world = start_world(&config, &options)?;
        let memory_prefix = options
            .memory
            .then(|| drivers::transport::memory::unique_prefix("uvc-sim"));
        for (i, vc) in config.vehicle.iter().enumerate() {
            let offset = u16::try_from(i).unwrap_or(u16::MAX);
            let port = match (options.port, vc.port) {
                (Some(0), _) => 0,
                (Some(p), _) => p.saturating_add(offset),
                (None, Some(p)) => p,
                (None, None) => 5000u16.saturating_add(offset),
            };
            let address = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
            let listener =
                TcpListener::bind(address)
                    .await
                    .map_err(|source| ServerError::Bind {
                        vehicle: vc.name.clone(),
                        address,
                        source,
                    })?;
            let tcp = listener.local_addr().map_err(|source| ServerError::Bind {
                vehicle: vc.name.clone(),
                address,
                source,
            })?;
            let csv = match &vc.truth_csv {
                Some(path) => Some(open_truth(&vc.name, path)?),
                None => None,
            };
            let truth = TruthSinks {
                csv,
                tx: options.truth_tx.clone().map(|tx| (i, tx)),
            };
            let vehicle = SimVehicle::new(vc.clone())?;
            let (to_vehicle, from_conns) = mpsc::channel(256);
            let (link_tx, link_rx) = watch::channel(false);
            let mut pty_path = None;
            if options.pty {
                let (master, slave, path) = pty_pair(vc.name.clone())?;
                pty_path = path;
                tasks.push(tokio::spawn(serve_pty(
                    master,
                    slave,
                    to_vehicle.clone(),
                    link_rx.clone(),
                    shutdown.subscribe(),
                )));
            }
            let memory = memory_prefix.as_ref().map(|p| format!("{p}/{}", vc.name));
            if let Some(name) = &memory {
                tasks.push(tokio::spawn(accept_loop(
                    Listener::Memory(bind_memory(&vc.name, name)?),
                    FIRST_MEMORY_CONNECTION,
                    to_vehicle.clone(),
                    link_rx.clone(),
                    shutdown.subscribe(),
                )));
            }
            let served = start_receiver(
                vc,
                tcp.port(),
                memory.as_deref(),
                &world,
                &options,
                &shutdown,
                &mut tasks,
            )
            .await?;
            endpoints.push(Endpoint {
                vehicle: vc.name.clone(),
                tcp,
                pty: pty_path,
                truth_csv: vc.truth_csv.clone(),
                memory,
                receiver: served.tcp,
                receiver_pty: served.pty,
                receiver_memory: served.memory,
            });
            tasks.push(tokio::spawn(accept_loop(
                Listener::Tcp(listener),
                1,
                to_vehicle,
                link_rx,
                shutdown.subscribe(),
            )));
            let pace = Pace {
                time_scale: config.time_scale,
                step_s: config.step_s,
            };
            let vehicle_task = run_vehicle(
                vehicle,
                pace,
                truth,
                served.world,
                from_conns,
                link_tx,
                shutdown.subscribe(),
            );
            let told = failed.clone();
            tasks.push(tokio::spawn(async move {
                let result = vehicle_task.await;
                if result.is_err() {
                    told.notify_one();
                }
                result
            }));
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

struct Truth {
    vehicle: String,
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    /// One row's text, reused.
    line: String,
}

fn open_truth(vehicle: &str, path: &Path) -> Result<Truth, ServerError> {
    let err = |source| ServerError::Truth {
        vehicle: vehicle.to_string(),
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(err)?;
    }
    let file = std::fs::File::create(path).map_err(err)?;
    let mut out = std::io::BufWriter::new(file);
    out.write_all(TruthRow::CSV_HEADER.as_bytes())
        .map_err(err)?;
    Ok(Truth {
        vehicle: vehicle.to_string(),
        path: path.to_path_buf(),
        out,
        line: String::with_capacity(160),
    })
}

impl Truth {
    fn error(&self, source: std::io::Error) -> ServerError {
        ServerError::Truth {
            vehicle: self.vehicle.clone(),
            path: self.path.clone(),
            source,
        }
    }
    fn write(&mut self, row: &TruthRow) -> Result<(), ServerError> {
        self.line.clear();
        row.push_csv_line(&mut self.line);
        self.out
            .write_all(self.line.as_bytes())
            .map_err(|e| self.error(e))
    }
    fn flush(&mut self) -> Result<(), ServerError> {
        self.out.flush().map_err(|e| self.error(e))
    }
}

/// Where a vehicle's ground truth goes: its CSV file, and the server's truth channel.
struct TruthSinks {
    csv: Option<Truth>,
    tx: Option<(usize, mpsc::UnboundedSender<(usize, TruthRow)>)>,
}

impl TruthSinks {
    fn as_mut(&mut self) -> Option<&mut Truth> {
        self.csv.as_mut()
    }
}

/// Steps the vehicle toward `target` simulation time in whole steps (at most
/// [`MAX_STEPS_PER_WAKE`]), writing truth rows; an error once it lags more than
/// [`MAX_BEHIND_WALL_S`] of wall time.
fn advance(
    vehicle: &mut SimVehicle,
    target: f64,
    step_s: f64,
    truth: &mut TruthSinks,
    time_scale: f64,
    world: &mut VehicleWorld,
) -> Result<(), ServerError> {
    let mut steps = 0;
    while vehicle.time() + step_s <= target + 1e-9 {
        if steps == MAX_STEPS_PER_WAKE {
            let behind_s = target - vehicle.time();
            let wall_s = behind_s / time_scale;
            if wall_s > MAX_BEHIND_WALL_S {
                return Err(ServerError::Behind {
                    vehicle: vehicle.name().to_string(),
                    behind_s,
                    wall_s,
                    scale: time_scale,
                });
            }
            break;
        }
        steps += 1;
        let row = vehicle.step(step_s);
        let s = &row.state;
        let pose = estimation::tracker::ObserverPose {
            x: s.x,
            y: s.y,
            yaw: s.yaw,
        };
        world.on_step(s.t, pose)?;
        if let Some(t) = truth.csv.as_mut() {
            t.write(&row)?;
        }
        if let Some((index, tx)) = &truth.tx {
            // A logger that has gone away loses the rest; the simulation goes on.
            let _ = tx.send((*index, row));
        }
    }
    Ok(())
}

/// How fast a vehicle's simulation runs: simulation seconds per wall second, and its step (s).
#[derive(Debug, Clone, Copy)]
struct Pace {
    time_scale: f64,
    step_s: f64,
}

async fn run_vehicle(
    mut vehicle: SimVehicle,
    pace: Pace,
    mut truth: TruthSinks,
    mut world: VehicleWorld,
    mut from_conns: mpsc::Receiver<ToVehicle>,
    link: watch::Sender<bool>,
    mut shutdown: watch::Receiver<bool>,
) -> Result<(), ServerError> {
    let Pace { time_scale, step_s } = pace;
    let started = Instant::now();
    let sim_now = |at: Instant| at.duration_since(started).as_secs_f64() * time_scale;
    // one wake per physics step (at least 1 ms apart: faster paces take several steps a wake);
    // nothing the vehicle does changes between steps
    let tick = Duration::from_secs_f64((step_s / time_scale).max(0.001));
    let mut ticker = tokio::time::interval(tick);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut flush_at = Instant::now();
    let mut conns: HashMap<u64, mpsc::Sender<Vec<u8>>> = HashMap::new();
    let result = loop {
        tokio::select! {
            _ = shutdown.changed() => break Ok(()),
            _ = ticker.tick() => {
                if let Err(e) = advance(&mut vehicle, sim_now(Instant::now()), step_s, &mut truth, time_scale, &mut world) {
                    break Err(e);
                }
                link.send_if_modified(|down| {
                    let now = vehicle.link_down();
                    let changed = *down != now;
                    *down = now;
                    changed
                });
                if flush_at.elapsed() > Duration::from_millis(500) {
                    flush_at = Instant::now();
                    if let Some(t) = truth.as_mut() {
                        if let Err(e) = t.flush() {
                            break Err(e);
                        }
                    }
                    if let Err(e) = world.flush() {
                        break Err(e);
                    }
                }
            }
            message = from_conns.recv() => match message {
                None => break Ok(()),
                Some(ToVehicle::Open { id, tx }) => { conns.insert(id, tx); }
                Some(ToVehicle::Closed { id }) => { conns.remove(&id); }
                Some(ToVehicle::Request { id, request }) => {
                    if let Err(e) = advance(&mut vehicle, sim_now(Instant::now()), step_s, &mut truth, time_scale, &mut world) {
                        break Err(e);
                    }
                    if vehicle.link_down() {
                        continue;
                    }
                    let replies = vehicle.handle(&request);
                    let bytes = vehicle.corrupt_output(&wire::lines_of(&replies));
                    if let Some(tx) = conns.get(&id) {
                        // A backseat that does not read loses replies, as on a serial line.
                        let _ = tx.try_send(bytes);
                    }
                }
            },
        }
    };
    if let Some(t) = truth.as_mut() {
        t.flush()?;
    }
    world.flush()?;
    result
}

/// The animals of `config`, shared by every vehicle task (none: no world).
fn start_world(config: &SimConfig, options: &ServeOptions) -> Result<Option<World>, ServerError> {
    if config.animal.is_empty() {
        return Ok(None);
    }
    let animals = config
        .animal
        .iter()
        .enumerate()
        .map(|(index, a)| {
            super::animal::Animal::new(a.clone())
                .map_err(|source| ServerError::Config(ConfigError::Animal { index, source }))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let world = AnimalWorld::new(animals, config.step_s);
    let dir = options.truth_dir.as_deref();
    SharedWorld::create(world, config.animal.len(), dir, options.animal_tx.clone()).map(Some)
}

/// A vehicle's view of the world and where its receiver is served (none: no receiver).
struct ServedReceiver {
    world: VehicleWorld,
    tcp: Option<SocketAddr>,
    pty: Option<PathBuf>,
    memory: Option<String>,
}

/// Vehicle `vc`'s receiver (when it has one and there is an animal): its port (and pty, and
/// in-memory listener `<frontseat_memory>/receiver`) served.
async fn start_receiver(
    vc: &super::config::VehicleConfig,
    frontseat_port: u16,
    frontseat_memory: Option<&str>,
    world: &Option<World>,
    options: &ServeOptions,
    shutdown: &watch::Sender<bool>,
    tasks: &mut Vec<JoinHandle<Result<(), ServerError>>>,
) -> Result<ServedReceiver, ServerError> {
    let mut served = ServedReceiver {
        world: VehicleWorld {
            world: world.clone(),
            receiver: None,
        },
        tcp: None,
        pty: None,
        memory: None,
    };
    let (Some(rc), Some(_)) = (&vc.receiver, world) else {
        return Ok(served);
    };
    // One tag: every vehicle hears the same pings, so the schedule's seed is the tag's.
    let sim = ReceiverSim::new(rc, u64::from(rc.tag)).map_err(ServerError::Task)?;
    let port = match (options.port, vc.receiver_port) {
        (Some(0), _) => 0,
        (_, Some(p)) => p,
        _ if frontseat_port == 0 => 0,
        _ => frontseat_port.saturating_add(1000),
    };
    let address = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
    let bind_err = |source| ServerError::Bind {
        vehicle: format!("{} receiver", vc.name),
        address,
        source,
    };
    let listener = TcpListener::bind(address).await.map_err(bind_err)?;
    let tcp = listener.local_addr().map_err(bind_err)?;
    let lines = world_serve::line_channel();
    if options.pty {
        let (master, slave, path) = pty_pair(format!("{} receiver", vc.name))?;
        served.pty = path;
        tasks.push(tokio::spawn(world_serve::receiver_pty(
            master,
            slave,
            lines.subscribe(),
            shutdown.subscribe(),
        )));
    }
    if let Some(frontseat) = frontseat_memory {
        let name = format!("{frontseat}/receiver");
        let listener = bind_memory(&format!("{} receiver", vc.name), &name)?;
        tasks.push(tokio::spawn(world_serve::receiver_accept(
            Listener::Memory(listener),
            lines.clone(),
            shutdown.subscribe(),
        )));
        served.memory = Some(name);
    }
    tasks.push(tokio::spawn(world_serve::receiver_accept(
        Listener::Tcp(listener),
        lines.clone(),
        shutdown.subscribe(),
    )));
    served.world.receiver = Some((sim, lines));
    served.tcp = Some(tcp);
    Ok(served)
}

/// Serves each connection `listener` accepts; their ids count up from `first_id`.
async fn accept_loop(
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
fn pty_pair(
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

async fn serve_pty(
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
