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

mod report;
mod run;
mod wiring;
mod world;

pub use report::{replay_logs, tracking_text, truth_table};
pub use run::{run_fleet, run_virtual, Outcome, Started};
pub use wiring::{
    free_udp_addresses, mission_text, random_key, wire_addresses, wire_receivers, wire_transports,
};
pub use world::{
    lab_world, offset_seeds, read_sim_model, replace_animals, sim_config, LabWorld, SimWorld,
};

use executive::{ExecutiveConfig, RunReport};
use mission::config::{Facts, MissionConfig};
use uvc_sim::SimConfig;

/// The demo mission, built in so that `circum demo` needs nothing but the binary.
pub const DEMO_CONFIG: &str = include_str!("../../../configs/demo.toml");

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
