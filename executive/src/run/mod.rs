//! The async shell of the executive: it owns the frontseat task, the fleet and target-feed
//! sockets, the period timer and the log writer, and moves their bytes and times into the core.
//! It decides nothing the core can: the core says when the helm changed and when a report is
//! due, and the [`PeriodScheduler`] when a period runs.

mod frontseat_task;
mod links;
mod log;
mod receiver;
mod shell;

use std::path::PathBuf;
use std::sync::Arc;

use drivers::frontseat::FrontseatConfig;
use drivers::transport::TransportConfig;
use message_text::Num;
use tokio::time::Instant;

use self::frontseat_task::Iver2Task;
pub use self::links::Datagrams;
use self::log::{LogSetup, Logger};
pub use self::shell::run;
use crate::config::ExecutiveConfig;
use crate::core::{Clock, ExecutiveCore};
use mission::config::MissionConfig;
use telemetry::write::LogSummary;

/// How one run is started.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The mission's vehicle id this executive drives.
    pub vehicle: u32,
    /// Mission seconds per wall second (match `circum uvc-sim --time-scale`).
    pub time_scale: f64,
    /// Stop after this many mission seconds (default: the mission's duration).
    pub duration: Option<f64>,
    /// Log directory (default: the config's).
    pub log_dir: Option<PathBuf>,
    /// The mission file's text, stored in the log.
    pub config_text: String,
    /// The UTC clock: the system's on the vehicle, the lab's simulated UTC at a time scale
    /// ([`crate::core::ScaledUtc`]), or [`TokioClock`] in tests on tokio's paused time. It
    /// must run at `time_scale` UTC seconds per tokio second.
    pub clock: Arc<dyn Clock>,
    /// Shared by the logs of the executives of one run (see [`telemetry::write::epoch_run_id`]).
    pub run_id: String,
    /// Start the frontseat's mission of this name (the Iver2's `$OMSTART`, acknowledged)
    /// before taking the helm.
    pub start_mission: Option<String>,
    /// The live view to show this vehicle's records in (see [`crate::live_view`]); none: off.
    pub live: Option<live::LiveTx>,
    /// How the fleet link and the target feed move datagrams (UDP but in the lab's virtual
    /// time).
    pub datagrams: Datagrams,
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub log: LogSummary,
    pub periods: u64,
    /// Mission time at the end (s).
    pub end_time: f64,
    /// Periods that started late by more than a quarter period, whatever the cause.
    pub overruns: u64,
    /// Periods of the nominal schedule that never ran.
    pub missed: u64,
    /// Wall seconds from a frontseat answer (`$OSI`) arriving to the command computed from it
    /// being written (first `MAX_LATENCY_SAMPLES` new commands).
    pub answer_to_command_s: Vec<f64>,
    /// Events the frontseat client dropped because the shell fell behind (also on
    /// `/link/counters`).
    pub frontseat_events_dropped: u64,
    /// Periods commanded and circling, and what held the others.
    pub progress: crate::core::progress::Progress,
    /// Why the run fell short (never commanded, or never circled), if it did.
    pub shortfall: Option<crate::core::progress::Shortfall>,
}

/// Latency samples kept by a run (bounded, so a long mission's memory stays flat).
pub const MAX_LATENCY_SAMPLES: usize = 100_000;

/// Why a run could not start or had to end.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("mission: {0}")]
    Mission(String),
    #[error("the mission file has no [executive] table")]
    NoExecutive,
    #[error("executive: {0}")]
    Executive(#[from] crate::ExecutiveConfigError),
    #[error("executive core: {0}")]
    Core(#[from] crate::core::CoreError),
    #[error("fleet link: {0}")]
    Fleet(String),
    #[error("log: {0}")]
    Log(#[from] telemetry::write::LogError),
    #[error("log write failed: {0}; the helm was released and the run stopped")]
    LogFailed(String),
    #[error("--time-scale {} must be finite and > 0", Num(*.0))]
    TimeScale(f64),
    #[error("{0}")]
    MissionStart(String),
    #[error(
        "--time-scale {} with the serial frontseat {path}: a real frontseat runs at time \
         scale 1",
        Num(*.scale)
    )]
    ScaledSerial { scale: f64, path: String },
}

/// UTC on tokio's `Instant`: it reads `start_unix` at `anchor` and runs `scale` times faster,
/// so it stands still and jumps with tokio's paused time (tests).
#[derive(Debug, Clone, Copy)]
pub struct TokioClock {
    start_unix: f64,
    anchor: Instant,
    scale: f64,
}

impl TokioClock {
    /// Reads `start_unix` now.
    pub fn starting_at(start_unix: f64, scale: f64) -> Self {
        TokioClock {
            start_unix,
            anchor: Instant::now(),
            scale,
        }
    }
}

impl Clock for TokioClock {
    fn now(&self) -> f64 {
        self.start_unix + self.anchor.elapsed().as_secs_f64() * self.scale
    }
}

/// What a run is started with, checked.
struct Setup {
    me: u32,
    scale: f64,
    exec: ExecutiveConfig,
    frontseat: FrontseatConfig,
    clock: Arc<dyn Clock>,
    /// UTC at the start.
    t0: f64,
    duration: f64,
    dt: f64,
}

/// A checked start and the core it starts (apart: the core is not `Sync`, so no borrow of it
/// may be held across an await).
struct Checked {
    setup: Setup,
    core: ExecutiveCore,
}

impl Setup {
    fn check(
        mission: &MissionConfig,
        exec: &ExecutiveConfig,
        options: &RunOptions,
    ) -> Result<Checked, RunError> {
        let scale = options.time_scale;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(RunError::TimeScale(scale));
        }
        let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
        exec.validate(&ids)?;
        let me = options.vehicle;
        let frontseat = exec
            .vehicle(me)?
            .frontseat
            .clone()
            .ok_or(crate::ExecutiveConfigError::NoFrontseat { id: me })?;
        if let TransportConfig::Serial { path, .. } = &frontseat.transport {
            if scale != 1.0 {
                let path = path.clone();
                return Err(RunError::ScaledSerial { scale, path });
            }
        }
        let facts = mission
            .check()
            .map_err(|e| RunError::Mission(e.to_string()))?;
        let clock = options.clock.clone();
        let t0 = clock.now();
        let duration = options.duration.unwrap_or(mission.duration);
        let core = ExecutiveCore::new(mission, &facts, exec, me, t0)?.run_for(duration);
        let setup = Setup {
            me,
            scale,
            exec: exec.clone(),
            frontseat,
            clock,
            t0,
            duration,
            dt: mission.control.dt,
        };
        Ok(Checked { setup, core })
    }

    /// The log task, told of the start; its file is created before anything is connected.
    async fn start_log(&self, options: &RunOptions) -> Result<Logger, RunError> {
        let mut config = self.exec.log.clone();
        if let Some(dir) = &options.log_dir {
            config.dir = dir.clone();
        }
        config.flush_interval_s *= self.scale;
        let origin = self.exec.origin;
        let logger = Logger::start(LogSetup {
            config,
            vehicle: self.me.to_string(),
            config_text: options.config_text.clone(),
            origin,
            clock: self.clock.clone(),
            run_id: options.run_id.clone(),
            live: options.live.clone().map(|tx| (tx, self.me)),
        })?;
        let (me, scale, dt, duration) = (self.me, self.scale, self.dt, self.duration);
        let message = format!(
            "vehicle {me} starting; time scale {}, period {} s, duration {} s",
            Num(scale),
            Num(dt),
            Num(duration)
        );
        let numbers = [("scale", scale), ("period_s", dt), ("duration_s", duration)];
        logger.event(self.t0, "starting", &numbers, message).await;
        Ok(logger)
    }

    /// The Iver2's link task, at the control period and the time scale.
    async fn start_frontseat(&self, log: &Logger) -> Iver2Task {
        Iver2Task::start(self.frontseat.clone(), self.dt, self.scale, self.t0, log).await
    }
}
