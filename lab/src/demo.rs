//! The lab demo as a library: a mission made concrete for the lab (one simulated Iver2 per real
//! vehicle, derived from the mission so the two cannot disagree), the fleet of executives run
//! against it, and replay's statistics with the truth table after.
//!
//! Two paces ([`Pace`]), one code path: on the wall clock the parts meet on loopback TCP and UDP
//! at a time scale ([`run_fleet`], as tasks of the caller's runtime); in virtual time
//! ([`run_virtual`]) they meet through in-memory links (`drivers::transport::memory`) on a
//! current-thread runtime whose clock is paused, so it jumps to the next timer whenever every
//! task idles and a 600 s mission takes a fraction of a second. The codec, the frontseat link,
//! the executive core and shell, the simulator and the MCAP logs are the same code either way.
//!
//! What reads the wall clock in a virtual run, and why it is harmless: the compute time of a
//! period (`std::time::Instant`, logged as `compute_us`, decides nothing), the fleet sender's
//! epoch (`boot_epoch_now`, only ordered across restarts) and the simulated UTC's base (the
//! wall's now, whole seconds, then tokio's paused time). Blocking work (the MCAP and truth-CSV
//! writes) runs inside tasks, so the runtime is busy and its clock stands still meanwhile: it
//! costs wall time, never virtual time. No part uses `spawn_blocking` during the run. The one
//! change a virtual run makes to the configuration: the log's timed flush does not `fsync`.
//!
//! Stopping is one future: the executives release the helm and close their logs, then the
//! simulator shuts down.

use std::fmt::Write as _;
use std::future::Future;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use drivers::frontseat::FrontseatConfig;
use drivers::transport::memory::DatagramBus;
use drivers::transport::TransportConfig;
use executive::run::Datagrams;
use executive::{ExecutiveConfig, RunOptions, RunReport};
use message_text::Num;
use mission::config::{Facts, MissionConfig};
use rand::Rng;
use replay::stats::{
    rows_to_table, stats_from_logs, Convention, StatsOptions, TestRow, VehicleStats, Window,
};
use tokio::sync::watch;
use uvc_sim::{Endpoint, ServeOptions, Server, SimConfig};

/// The demo mission, built in so that `circum demo` needs nothing but the binary.
pub const DEMO_CONFIG: &str = include_str!("../../configs/demo.toml");

/// Wall seconds allowed beyond the mission's own before the demo stops the executives itself.
pub const OVERRUN_GRACE_S: f64 = 20.0;

/// Why the lab could not run or replay a mission.
#[derive(Debug, thiserror::Error)]
pub enum LabError {
    #[error("{0}")]
    Mission(String),
    #[error("the simulated frontseats: {0}")]
    Simulator(#[from] uvc_sim::ServerError),
    #[error("the simulator config: {0}")]
    SimConfig(#[from] uvc_sim::ConfigError),
    #[error("{what}: {source}")]
    Io {
        what: String,
        source: std::io::Error,
    },
    #[error("{}", .0.join("; "))]
    Fleet(Vec<String>),
    #[error("replay: {0}")]
    Replay(String),
    #[error("{}", .0.join("; "))]
    Behind(Vec<String>),
    #[error("{0}")]
    Live(String),
    #[error("{}", .0.join("; "))]
    ShortOfCircling(Vec<String>),
}

/// Missed periods a run may have before its statistics are refused: 5 %. A clean lab run misses
/// none; a loaded machine misses well under 1 % (2-5 of about 735 periods per vehicle at 50x with
/// the whole test suite running) while starting 9-18 % of them more than a quarter period late,
/// so late periods are reported, not refused. A run that could not keep its time scale misses
/// most (479 of 488 at 1000x).
pub const MAX_MISSED_FRACTION: f64 = 0.05;

/// Missed periods as a fraction of the nominal schedule's.
pub fn missed_fraction(report: &RunReport) -> f64 {
    let scheduled = report.periods + report.missed;
    if scheduled == 0 {
        return 0.0;
    }
    report.missed as f64 / scheduled as f64
}

fn io(what: impl Into<String>) -> impl FnOnce(std::io::Error) -> LabError {
    let what = what.into();
    move |source| LabError::Io { what, source }
}

/// How the lab's parts are joined and how its time runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// Loopback TCP and UDP on the wall clock, `time_scale` mission seconds per wall second.
    Wall { time_scale: f64 },
    /// In-memory links on tokio's paused clock ([`run_virtual`]): as fast as it computes.
    Virtual,
}

impl Pace {
    /// Mission seconds per tokio second: a virtual run's tokio time is mission time.
    pub fn time_scale(self) -> f64 {
        match self {
            Pace::Wall { time_scale } => time_scale,
            Pace::Virtual => 1.0,
        }
    }
}

/// The mission made concrete for this run: real vehicles, their simulator, ports and key.
#[derive(Debug, Clone)]
pub struct Demo {
    pub pace: Pace,
    pub mission: MissionConfig,
    pub executive: ExecutiveConfig,
    pub sim: SimConfig,
    /// The real vehicles' ids, in the simulator's vehicle order.
    pub ids: Vec<u32>,
    /// Where the fleet key goes (no fleet link: none).
    pub key_env: Option<String>,
    /// The live view of the whole fleet (one server, every vehicle's records); none: off.
    pub live: Option<live::LiveConfig>,
    /// When the live view's port is taken, listen on any free one instead of failing.
    pub live_any_port_if_taken: bool,
}

impl Demo {
    /// The lab for `mission` (checked, with its facts) on the wall clock at `time_scale`, every
    /// simulated vehicle with the physics, sensors and actuators of `world`.
    pub fn new(
        mission: MissionConfig,
        facts: &Facts,
        time_scale: f64,
        world: SimWorld,
    ) -> Result<Demo, LabError> {
        Demo::with_pace(mission, facts, Pace::Wall { time_scale }, world)
    }

    /// The lab for `mission` at `pace`, every simulated vehicle in `world`.
    pub fn with_pace(
        mission: MissionConfig,
        facts: &Facts,
        pace: Pace,
        world: SimWorld,
    ) -> Result<Demo, LabError> {
        let executive = executive_of(&mission)?;
        let key_env = match &executive.fleet {
            None => None,
            Some(f) => Some(f.key_env.clone().ok_or_else(|| {
                LabError::Mission(
                    "the demo needs key_env in [executive.fleet] (it puts a fresh key there)"
                        .into(),
                )
            })?),
        };
        let sim = sim_config(&mission, facts, pace.time_scale(), world)?;
        let ids = real_vehicle_ids(&executive);
        Ok(Demo {
            pace,
            mission,
            executive,
            sim,
            ids,
            key_env,
            live: None,
            live_any_port_if_taken: false,
        })
    }
}

fn executive_of(mission: &MissionConfig) -> Result<ExecutiveConfig, LabError> {
    ExecutiveConfig::from_mission(mission)
        .map_err(|e| LabError::Mission(e.to_string()))?
        .ok_or_else(|| LabError::Mission("the mission has no [executive] table".into()))
}

/// The ids of the vehicles with a frontseat (not virtual), in the executive table's order.
pub fn real_vehicle_ids(executive: &ExecutiveConfig) -> Vec<u32> {
    executive
        .vehicles
        .iter()
        .filter(|v| !v.is_virtual)
        .map(|v| v.id)
        .collect()
}

/// The simulator's name of vehicle `id`.
pub fn sim_name(id: u32) -> String {
    format!("auv{id}")
}

/// The simulated vehicles' world: what they really are, whatever the mission believes. Every
/// vehicle's physics, sensors and timing (`model`, uvc-sim's `[vehicle.model]`) and its true
/// actuator map (uvc-sim's `[vehicle.actuator]`). The mission's `[executive.actuator]`, lags and
/// latencies are only the executive's belief and never reach the simulator, so a fitted map put
/// into a mission changes what the executive commands, not the vehicle it commands.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SimWorld {
    pub model: uvc_sim::ModelParams,
    pub actuator: drivers::actuator::ActuatorMap,
    /// The UVC's behaviour profile, Remote Helm version and depth limit (uvc-sim's `[uvc]`).
    pub uvc: uvc_sim::UvcSettings,
}

impl From<uvc_sim::ModelParams> for SimWorld {
    fn from(model: uvc_sim::ModelParams) -> Self {
        SimWorld {
            model,
            ..SimWorld::default()
        }
    }
}

/// One simulated Iver2 per real vehicle, placed by the mission: the ENU origin is the
/// executive's, each start is the vehicle's initial pose (as the allocation saw it). What each
/// vehicle is comes from `world` alone.
pub fn sim_config(
    mission: &MissionConfig,
    facts: &Facts,
    time_scale: f64,
    world: SimWorld,
) -> Result<SimConfig, LabError> {
    let SimWorld {
        model,
        actuator,
        uvc,
    } = world;
    let exec = executive_of(mission)?;
    let origin = exec.origin.ok_or_else(|| {
        LabError::Mission(
            "the demo needs executive.origin (the simulator and every executive share it)".into(),
        )
    })?;
    if origin.alt_m != 0.0 {
        return Err(LabError::Mission(format!(
            "executive.origin.alt_m = {} must be 0: the simulated vehicles are at the surface",
            Num(origin.alt_m)
        )));
    }
    let mut vehicles = Vec::new();
    for id in real_vehicle_ids(&exec) {
        let index = mission
            .vehicles
            .iter()
            .position(|v| v.id == id)
            .ok_or_else(|| {
                LabError::Mission(format!("executive vehicle {id} is not in [[vehicles]]"))
            })?;
        let pose = facts.initial_poses[index];
        vehicles.push(uvc_sim::VehicleConfig {
            name: sim_name(id),
            port: Some(0),
            origin: uvc_sim::Origin {
                lat_deg: origin.lat_deg,
                lon_deg: origin.lon_deg,
            },
            start: uvc_sim::Start {
                x_m: pose.x,
                y_m: pose.y,
                yaw_deg: pose.theta.to_degrees(),
            },
            start_in_mission: true,
            seed: mission.seed.wrapping_add(u64::from(id)),
            actuator: actuator.clone(),
            model: model.clone(),
            uvc,
            ..uvc_sim::VehicleConfig::default()
        });
    }
    if vehicles.is_empty() {
        return Err(LabError::Mission(
            "the mission has no real vehicle in [[executive.vehicles]]".into(),
        ));
    }
    let world = lab_world(mission)?;
    for (v, id) in vehicles.iter_mut().zip(real_vehicle_ids(&exec)) {
        // One model, each vehicle's receiver its own noise.
        v.receiver = world
            .receiver
            .clone()
            .map(|r| uvc_sim::acoustic::ReceiverModelConfig {
                seed: r.seed.wrapping_add(u64::from(id)),
                ..r
            });
    }
    let sim = SimConfig {
        time_scale,
        vehicle: vehicles,
        animal: world.animal,
        ..SimConfig::default()
    };
    sim.validate()?;
    Ok(sim)
}

/// The mission's `[lab]` table: the simulated tagged animal and the receivers' model.
///
/// ```toml
/// [[lab.animal]]          # uvc_sim::animal::AnimalConfig
/// start = [30.0, 0.0]
/// seed = 3
/// [lab.receiver]          # uvc_sim::acoustic::ReceiverModelConfig (seed + vehicle id)
/// bearing_sigma = 0.3
/// ```
#[derive(Debug, Clone, Default, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct LabWorld {
    pub animal: Vec<uvc_sim::animal::AnimalConfig>,
    pub receiver: Option<uvc_sim::acoustic::ReceiverModelConfig>,
}

/// The `[lab]` table of `mission` (absent: no animal, no receivers).
pub fn lab_world(mission: &MissionConfig) -> Result<LabWorld, LabError> {
    let Some(table) = &mission.lab else {
        return Ok(LabWorld::default());
    };
    table
        .clone()
        .try_into()
        .map_err(|e: toml::de::Error| LabError::Mission(format!("[lab]: {}", e.message())))
}

/// Another draw of a lab run's chance (`circum demo --seed-offset`, for Monte Carlo runs):
/// every seed of `mission` moved by `offset`: the mission's (its sampled targets and the
/// simulated vehicles' noise), each `[[lab.animal]]`'s (its walk), `[lab.receiver]`'s (every
/// ping's fate) and `[executive.targets.tracker]`'s (the filter's). A seed left out counts as
/// its default. Offset 0 leaves the mission as written; the moved seeds are in the mission the
/// logs keep, so a run can be told from its logs.
pub fn offset_seeds(mission: &mut MissionConfig, offset: u64) -> Result<(), LabError> {
    let moved = |what: &str, seed: u64| {
        seed.checked_add(offset)
            .filter(|s| i64::try_from(*s).is_ok())
            .ok_or_else(|| {
                LabError::Mission(format!(
                    "{what} seed {seed} + offset {offset} is beyond TOML's integers (2^63 - 1)"
                ))
            })
    };
    if offset == 0 {
        return Ok(());
    }
    mission.seed = moved("the mission's", mission.seed)?;
    if mission.lab.is_some() {
        let mut world = lab_world(mission)?;
        for animal in &mut world.animal {
            animal.seed = moved("an animal's", animal.seed)?;
        }
        if let Some(receiver) = &mut world.receiver {
            receiver.seed = moved("the receiver's", receiver.seed)?;
        }
        mission.lab = Some(
            toml::Table::try_from(&world)
                .map_err(|e| LabError::Mission(format!("cannot write the [lab] table: {e}")))?,
        );
    }
    let tracker = mission
        .executive
        .as_mut()
        .and_then(|e| e.get_mut("targets"))
        .and_then(toml::Value::as_table_mut)
        .filter(|t| t.get("source").and_then(toml::Value::as_str) == Some("tracker"));
    if let Some(targets) = tracker {
        let table = targets
            .entry("tracker")
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(table) = table.as_table_mut() else {
            return Err(LabError::Mission(
                "[executive.targets] tracker is not a table".into(),
            ));
        };
        let seed = match table.get("seed") {
            None => estimation::tracker::TrackerConfig::default().seed,
            Some(v) => v
                .as_integer()
                .and_then(|s| u64::try_from(s).ok())
                .ok_or_else(|| {
                    LabError::Mission(format!(
                    "[executive.targets.tracker] seed = {v} is not a seed (a whole number >= 0)"
                ))
                })?,
        };
        let seed = moved("the tracker's", seed)?;
        table.insert("seed".into(), toml::Value::Integer(seed as i64));
    }
    Ok(())
}

/// An `--animal` file's animals (`[[animal]]` tables, uvc-sim's, every key checked) in place of
/// `mission`'s `[[lab.animal]]`: the same mission against another animal. The mission keeps its
/// receivers; a mission with no `[lab]` table gets one.
pub fn replace_animals(mission: &mut MissionConfig, path: &Path) -> Result<(), LabError> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Animals {
        animal: Vec<uvc_sim::animal::AnimalConfig>,
    }
    let text =
        std::fs::read_to_string(path).map_err(io(format!("cannot read {}", path.display())))?;
    let bad = |e: &dyn std::fmt::Display| LabError::Mission(format!("{}: {e}", path.display()));
    let animals: Animals = toml::from_str(&text)
        .map_err(|e: toml::de::Error| bad(&format!("not [[animal]] tables: {}", e.message())))?;
    if animals.animal.is_empty() {
        return Err(bad(&"no [[animal]] table"));
    }
    for (index, a) in animals.animal.iter().enumerate() {
        a.validate()
            .map_err(|e| bad(&format!("animal {index}: {e}")))?;
    }
    let mut world = lab_world(mission)?;
    world.animal = animals.animal;
    mission.lab = Some(
        toml::Table::try_from(&world)
            .map_err(|e| LabError::Mission(format!("cannot write the [lab] table: {e}")))?,
    );
    Ok(())
}

/// A `--sim-model` file: uvc-sim's `[vehicle.model]` keys at the top, and optionally the true
/// actuator map as an `[actuator]` table (uvc-sim's `[vehicle.actuator]`; default: uvc-sim's),
/// every key checked.
pub fn read_sim_model(path: &Path) -> Result<SimWorld, LabError> {
    let text =
        std::fs::read_to_string(path).map_err(io(format!("cannot read {}", path.display())))?;
    let bad = |what: &str, e: &dyn std::fmt::Display| {
        LabError::Mission(format!("{}: {what}: {e}", path.display()))
    };
    let mut table: toml::Table = toml::from_str(&text)
        .map_err(|e: toml::de::Error| bad("not a simulator model", &e.message()))?;
    let actuator: drivers::actuator::ActuatorMap = match table.remove("actuator") {
        None => Default::default(),
        Some(value) => value
            .try_into()
            .map_err(|e: toml::de::Error| bad("[actuator]", &e.message()))?,
    };
    actuator.validate().map_err(|e| bad("bad [actuator]", &e))?;
    let uvc = match table.remove("uvc") {
        None => uvc_sim::UvcSettings::default(),
        Some(value) => {
            let mut uvc_table: uvc_sim::UvcTable = value
                .try_into()
                .map_err(|e: toml::de::Error| bad("[uvc]", &e.message()))?;
            if let Some(p) = uvc_table.profile_file.as_mut() {
                if p.is_relative() {
                    *p = path.parent().unwrap_or(Path::new("")).join(&*p);
                }
            }
            uvc_sim::UvcSettings::from_table(&uvc_table, "[uvc]")
                .map_err(|e| bad("bad [uvc]", &e))?
        }
    };
    let model: uvc_sim::ModelParams = table
        .try_into()
        .map_err(|e: toml::de::Error| bad("not a simulator model", &e.message()))?;
    model
        .validate()
        .map_err(|e| bad("bad simulator model", &e))?;
    Ok(SimWorld {
        model,
        actuator,
        uvc,
    })
}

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

/// What the fleet run left.
#[derive(Debug)]
pub struct Outcome {
    pub reports: Vec<(u32, RunReport)>,
    /// Each real vehicle's ground-truth CSV, by id.
    pub truth: Vec<(u32, PathBuf)>,
    /// The tagged animal's ground-truth CSV, when the world has one.
    pub animal_truth: Option<PathBuf>,
    /// The UTC (Unix s) of the simulator's time 0, the truth files' time base: the executives'
    /// simulated UTC clock starts there.
    pub sim_epoch_unix: f64,
    pub interrupted: bool,
    /// The live view's counts, when it ran.
    pub live: Option<live::LiveCounts>,
}

impl Outcome {
    /// Refuses a run in which a vehicle missed more than [`MAX_MISSED_FRACTION`] of its
    /// periods, naming each such vehicle with its numbers.
    pub fn check_pace(&self) -> Result<(), LabError> {
        let behind: Vec<String> = self
            .reports
            .iter()
            .filter(|(_, r)| missed_fraction(r) > MAX_MISSED_FRACTION)
            .map(|(id, r)| {
                format!(
                    "vehicle {id} fell behind: {} periods never ran ({:.1} % > {:.0} %; {} of {} that ran started late); lower --time-scale",
                    r.missed,
                    100.0 * missed_fraction(r),
                    100.0 * MAX_MISSED_FRACTION,
                    r.overruns,
                    r.periods
                )
            })
            .collect();
        if behind.is_empty() {
            Ok(())
        } else {
            Err(LabError::Behind(behind))
        }
    }

    /// Refuses a run in which a vehicle never commanded or never circled, naming each with the
    /// reason that held it (the statistics of such a run would be of nothing).
    pub fn check_progress(&self) -> Result<(), LabError> {
        let short: Vec<String> = self
            .reports
            .iter()
            .filter_map(|(id, r)| r.shortfall.as_ref().map(|s| format!("vehicle {id} {s}")))
            .collect();
        if short.is_empty() {
            Ok(())
        } else {
            Err(LabError::ShortOfCircling(short))
        }
    }

    /// Every log file the executives wrote.
    pub fn logs(&self) -> Vec<PathBuf> {
        self.reports
            .iter()
            .flat_map(|(_, r)| r.log.files.iter().cloned())
            .collect()
    }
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
fn frontseat_transport(e: &Endpoint, pace: Pace) -> Result<TransportConfig, LabError> {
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
fn fleet_network(n: usize, pace: Pace) -> Result<(Vec<SocketAddr>, Datagrams), LabError> {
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
fn fleet_clock(pace: Pace) -> (SystemTime, Arc<dyn executive::core::Clock>) {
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

/// What a run is listening on once it has started, for the caller to print.
#[derive(Debug, Clone, Copy)]
pub struct Started<'a> {
    /// The simulator's endpoints, in the order of the demo's `ids`.
    pub endpoints: &'a [Endpoint],
    /// Each vehicle's fleet link address, likewise.
    pub fleet: &'a [SocketAddr],
    /// The vehicles' target-feed ports (none without `[executive.target_feed]`).
    pub feeds: &'a [crate::feed::FeedPort],
    /// The live view's address, when it runs.
    pub live: Option<SocketAddr>,
    /// The executives' simulated UTC at the simulator's time 0 (Unix s): what a shore station
    /// joining the run takes as `--epoch-unix` (with the same `--time-scale`).
    pub epoch_unix: f64,
}

/// Starts the simulator and one executive per real vehicle, runs them for `duration` mission
/// seconds at the demo's wall-clock time scale (the simulator's truth goes to `out`), and stops
/// everything when the mission ends, an executive fails, the grace runs out or `interrupt`
/// resolves. `started` is told where the run listens ([`Started`]) once that is known. A [`Pace::Virtual`] demo is refused: it needs a runtime
/// of its own ([`run_virtual`]).
pub async fn run_fleet(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    if demo.pace == Pace::Virtual {
        return Err(LabError::Mission(
            "a virtual-time demo runs on a paused runtime of its own: lab::demo::run_virtual"
                .into(),
        ));
    }
    run_parts(demo, out, duration, started, interrupt).await
}

/// [`run_fleet`] in virtual time: the same run on a current-thread runtime of its own whose
/// clock is paused (it jumps to the next timer whenever every task idles). Blocks the calling
/// thread until the run ends; each call has its own runtime, in-memory listeners and datagram
/// bus, so runs on several threads at once cannot meet.
pub fn run_virtual(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    if demo.pace != Pace::Virtual {
        return Err(LabError::Mission(
            "run_virtual runs a Pace::Virtual demo; a wall-clock one goes to run_fleet".into(),
        ));
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(io("cannot start the virtual-time runtime"))?;
    runtime.block_on(run_parts(demo, out, duration, started, interrupt))
}

async fn run_parts(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    let Demo {
        pace,
        mission,
        executive: mut exec,
        sim,
        ids,
        live,
        live_any_port_if_taken,
        ..
    } = demo;
    if pace == Pace::Virtual && live.is_some() {
        return Err(LabError::Live(
            "the live view is served on the wall clock: a virtual-time run has none".into(),
        ));
    }
    let time_scale = pace.time_scale();
    let server = Server::start(
        sim,
        ServeOptions {
            truth_dir: Some(out.to_path_buf()),
            memory: pace == Pace::Virtual,
            ..ServeOptions::default()
        },
    )
    .await?;
    // The simulator's time 0 is now; the executives share one simulated UTC clock that starts
    // here.
    let (epoch, clock) = fleet_clock(pace);
    let endpoints = server.endpoints().to_vec();
    let frontseats = endpoints
        .iter()
        .map(|e| frontseat_transport(e, pace))
        .collect::<Result<Vec<_>, _>>()?;
    let (fleet, datagrams) = fleet_network(ids.len(), pace)?;
    if pace == Pace::Virtual {
        // The timed flush's fsync guards wall seconds of records against a power cut; a whole
        // virtual run takes less than that, and 1200 fsyncs (every 0.5 mission s) would be most
        // of its wall time. Chunks are still written whole on the same timer.
        exec.log.sync = false;
    }
    wire_transports(&mut exec, &ids, &frontseats, &fleet)?;
    wire_receivers(&mut exec, &ids, &endpoints, pace);
    let (feeds, datagrams) = crate::feed::wire_feeds(&mut exec, &ids, pace, datagrams)?;
    let config_text = mission_text(&mission, &exec)?;
    let live = match live {
        Some(config) => Some(start_live(&mission, &exec, config, live_any_port_if_taken).await?),
        None => None,
    };
    started(&Started {
        endpoints: &endpoints,
        fleet: &fleet,
        feeds: &feeds,
        live: live.as_ref().map(live::LiveServer::address),
        epoch_unix: executive::core::clock::unix_s(epoch),
    });
    let shared = Arc::new((mission, exec));

    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = tokio::task::JoinSet::new();
    for &id in &ids {
        let shared = Arc::clone(&shared);
        let options = RunOptions {
            vehicle: id,
            time_scale,
            duration: Some(duration),
            log_dir: Some(out.to_path_buf()),
            config_text: config_text.clone(),
            clock: Arc::clone(&clock),
            run_id: telemetry::write::epoch_run_id(epoch),
            start_mission: None,
            live: live.as_ref().map(live::LiveServer::tx),
            datagrams: datagrams.clone(),
        };
        let mut stop = stop_rx.clone();
        tasks.spawn(async move {
            let stopped = async move {
                let _ = stop.wait_for(|s| *s).await;
            };
            let (mission, exec) = &*shared;
            (id, executive::run(mission, exec, options, stopped).await)
        });
    }

    let deadline = tokio::time::sleep(Duration::from_secs_f64(
        duration / time_scale + OVERRUN_GRACE_S,
    ));
    tokio::pin!(deadline);
    tokio::pin!(interrupt);
    let mut interrupted = false;
    let mut reports = Vec::new();
    let mut failures = Vec::new();
    loop {
        tokio::select! {
            joined = tasks.join_next() => match joined {
                None => break,
                Some(Ok((id, Ok(report)))) => reports.push((id, report)),
                Some(Ok((id, Err(e)))) => {
                    failures.push(format!("vehicle {id}: {e}"));
                    let _ = stop_tx.send(true);
                }
                Some(Err(e)) => {
                    failures.push(format!("an executive task failed: {e}"));
                    let _ = stop_tx.send(true);
                }
            },
            _ = &mut interrupt, if !interrupted => {
                interrupted = true;
                let _ = stop_tx.send(true);
            }
            // A simulator that fell behind: stop the executives; its error comes from shutdown.
            _ = server.failed(), if !*stop_tx.borrow() => {
                let _ = stop_tx.send(true);
            }
            _ = &mut deadline, if !*stop_tx.borrow() => {
                failures.push(format!(
                    "the executives ran {OVERRUN_GRACE_S} s past the mission's end; stopped them"
                ));
                let _ = stop_tx.send(true);
            }
        }
    }
    let truth = ids
        .iter()
        .zip(&endpoints)
        .filter_map(|(id, e)| Some((*id, e.truth_csv.clone()?)))
        .collect();
    let animal_truth = Some(out.join("animal1-truth.csv")).filter(|p| p.exists());
    server.shutdown().await?;
    let live = match live {
        Some(l) => Some(l.stop().await),
        None => None,
    };
    if !failures.is_empty() {
        return Err(LabError::Fleet(failures));
    }
    reports.sort_by_key(|(id, _)| *id);
    Ok(Outcome {
        reports,
        truth,
        animal_truth,
        sim_epoch_unix: executive::core::clock::unix_s(epoch),
        interrupted,
        live,
    })
}

/// The fleet's live view; a taken port, when allowed, gives way to any free one.
async fn start_live(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    config: live::LiveConfig,
    any_port_if_taken: bool,
) -> Result<live::LiveServer, LabError> {
    let name = "circum demo";
    match executive::live_view::start_live(mission, exec, config.clone(), name).await {
        Err(live::LiveError::Bind { .. }) if any_port_if_taken && config.bind.port() != 0 => {
            let mut any = config;
            any.bind.set_port(0);
            executive::live_view::start_live(mission, exec, any, name)
                .await
                .map_err(|e| LabError::Live(e.to_string()))
        }
        started => started.map_err(|e| LabError::Live(e.to_string())),
    }
}

/// Replay's Table 3-style statistics over the logs (circumnavigation only, from `settle_s` on,
/// signed as `convention` says), the truth table and the figures (written to `figures`), as the
/// text the demo prints.
pub fn replay_logs(
    logs: &[PathBuf],
    test: &str,
    figures: &Path,
    truth: &[(u32, PathBuf)],
    settle_s: f64,
    convention: Convention,
) -> Result<String, LabError> {
    let replay_error = |e: &dyn std::fmt::Display| LabError::Replay(e.to_string());
    let options = StatsOptions {
        window: if settle_s > 0.0 {
            Window::CircumnavigatingBetween {
                from: settle_s,
                to: f64::INFINITY,
            }
        } else {
            Window::Circumnavigating
        },
        convention,
        keep_samples: true,
        ..StatsOptions::default()
    };
    let found =
        stats_from_logs(logs, &[test.to_string()], options, false).map_err(|e| replay_error(&e))?;
    let mut text = String::new();
    for report in &found.reports {
        if !report.is_clean() {
            let _ = writeln!(text, "{report}");
        }
    }
    let rows: Vec<TestRow> = found
        .tests
        .iter()
        .map(|(name, s)| TestRow::new(name, s))
        .collect();
    let window = if settle_s > 0.0 {
        format!("circumnavigation from {settle_s} s on")
    } else {
        "circumnavigation only".to_string()
    };
    let _ = writeln!(text, "\nstatistics (replay, {window}):");
    text.push_str(&rows_to_table(&rows, convention));
    text.push_str(&truth_table(&found.tests, truth, settle_s)?);
    std::fs::create_dir_all(figures).map_err(io(format!("cannot create {}", figures.display())))?;
    let inputs: Vec<replay::log_figures::PlotInput<'_>> = found
        .tests
        .iter()
        .map(|(test, stats)| replay::log_figures::PlotInput { test, stats })
        .collect();
    let written = replay::log_figures::draw_all(figures, &inputs).map_err(|e| replay_error(&e))?;
    let _ = writeln!(text, "figures:");
    for path in written {
        let _ = writeln!(text, "  {}", path.display());
    }
    Ok(text)
}

/// Replay's samples against the simulator's ground truth ([`replay::truth`]): the same samples
/// and targets, the true pose at the fix's time of validity. (Sample times count from each log's
/// first record, a few milliseconds after the simulator's time 0: under a centimetre here.)
pub fn truth_table(
    tests: &[(String, VehicleStats)],
    truth: &[(u32, PathBuf)],
    settle_s: f64,
) -> Result<String, LabError> {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "\nground truth (simulator), same samples and targets:\n{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
        "vehicle",
        "samples",
        "mean |rho| logged",
        "mean |rho| true",
        "sigma_rho true",
        "mean |beta| true",
        "mean |e|"
    );
    for (_, stats) in tests {
        let Some((_, path)) = truth.iter().find(|(id, _)| id.to_string() == stats.name) else {
            continue;
        };
        let track = replay::truth::TruthTrack::read_csv(path)
            .map_err(|e| LabError::Replay(e.to_string()))?;
        let c = replay::truth::compare(stats, &track, settle_s);
        let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
        let _ = writeln!(
            text,
            "{:<8} {:>8} {:>18} {:>16} {:>16} {:>18} {:>10}",
            stats.name,
            c.true_rho.count,
            f(c.logged_abs_rho.mean()),
            f(c.true_abs_rho.mean()),
            f(c.true_rho.std_population()),
            f(c.true_abs_beta.mean()),
            f(c.abs_phase_error.mean())
        );
    }
    Ok(text)
}

/// The tracking paths figure draws the cloud this often (s): sparse enough to see each one.
const CLOUD_EVERY_S: f64 = 60.0;

/// The tracking table (replay's estimate error against the animal truth, from `settle_s` on)
/// and the error figure, as the text the demo prints.
pub fn tracking_text(
    logs: &[PathBuf],
    animal_csv: &Path,
    sim_epoch_unix: f64,
    figures: &Path,
    settle_s: f64,
) -> Result<String, LabError> {
    let replay_error = |e: &dyn std::fmt::Display| LabError::Replay(e.to_string());
    let tracks = replay::tracking::track_logs(logs, animal_csv, sim_epoch_unix)
        .map_err(|e| replay_error(&e))?;
    let mut text = replay::tracking::tracking_table(&tracks, settle_s);
    let figure = figures.join("tracking-error.png");
    replay::tracking::draw_errors(&figure, &tracks).map_err(|e| replay_error(&e))?;
    let paths = figures.join("tracking-paths.png");
    let animal = replay::tracking::read_animal(animal_csv).map_err(|e| replay_error(&e))?;
    replay::tracking::draw_paths(&paths, &tracks, &animal, settle_s, CLOUD_EVERY_S)
        .map_err(|e| replay_error(&e))?;
    let _ = writeln!(
        text,
        "figures:\n  {}\n  {}",
        figure.display(),
        paths.display()
    );
    Ok(text)
}
