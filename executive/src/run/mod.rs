//! The async shell of the executive: it owns the frontseat task, the fleet and target-feed
//! sockets, the period timer and the log writer, and moves their bytes and times into the core.
//! It decides nothing the core can: the core says when the helm changed and when a report is
//! due, and the [`PeriodScheduler`] when a period runs.

mod links;
mod log;
mod receiver;

use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use drivers::frontseat::{
    FrontseatClient, FrontseatConfig, FrontseatEvent, LinkConfig, LinkEvent, MissionEvent,
};
use drivers::sentence::{AckType, OmStart};
use drivers::transport::TransportConfig;
use message_text::Num;
use tokio::time::Instant;

pub use self::links::Datagrams;
use self::links::Links;
use self::log::{LogSetup, Logger};
use crate::config::ExecutiveConfig;
use crate::core::{
    AbortProgress, Clock, CommandWritten, ExecutiveCore, FeedTargets, FleetReport, HelmAction,
    PeriodScheduler,
};
use mission::config::MissionConfig;
use telemetry::write::{GeoOrigin, LogSummary};
use telemetry::Telemetry;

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
    /// Start this frontseat mission (`$OMSTART`, acknowledged) before taking the helm.
    pub start_mission: Option<OmStart>,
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

/// Wall (tokio) time for `mission_s` UTC seconds at time scale `scale`.
pub(crate) fn wall(mission_s: f64, scale: f64) -> Duration {
    Duration::try_from_secs_f64((mission_s / scale).max(0.0)).unwrap_or(Duration::MAX)
}

/// The frontseat link runs on wall time: at time scale N every duration it keeps is N times shorter,
/// and the held command is re-sent N times sooner (its timeout is in mission seconds).
pub fn scale_frontseat(mut c: FrontseatConfig, scale: f64) -> FrontseatConfig {
    let l = &mut c.link;
    l.poll_period_s /= scale;
    l.no_data_timeout_s /= scale;
    l.resend_fraction /= scale;
    l.min_command_interval_s /= scale;
    // The end of a run waits for the `$OMSTOP`'s answer on this clock too.
    l.omstop_resend_s /= scale;
    c.reconnect_initial_s /= scale;
    c.reconnect_max_s /= scale;
    c.silence_reconnect_s = c.silence_reconnect_s.map(|s| s / scale);
    c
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
        let origin = self.exec.origin.map(|o| GeoOrigin {
            lat_deg: o.lat_deg,
            lon_deg: o.lon_deg,
            alt_m: o.alt_m,
        });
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
        logger.event(self.t0, message).await;
        Ok(logger)
    }

    /// The frontseat task. A period runs on the answer to the poll, so the poll runs at the
    /// control period: a slower poll would stretch the periods the gains and virtual peers assume.
    async fn start_frontseat(&self, log: &Logger) -> FrontseatClient {
        let mut config = self.frontseat.clone();
        if config.link.poll_period_s != self.dt {
            let message = format!(
                "frontseat poll period {} s set to the control period {} s",
                Num(config.link.poll_period_s),
                Num(self.dt)
            );
            log.event(self.t0, message).await;
            config.link.poll_period_s = self.dt;
        }
        // A new command each period must not wait: a 0.2 s interval at dt = 0.1 s held every
        // other one up to 0.1 s (the 113 ms p99 answer-to-command). Half a period still spaces
        // out a burst.
        let most = self.dt / 2.0;
        if config.link.min_command_interval_s > most {
            let message = format!(
                "frontseat min command interval {} s set to half the control period, {} s",
                Num(config.link.min_command_interval_s),
                Num(most)
            );
            log.event(self.t0, message).await;
            config.link.min_command_interval_s = most;
        }
        FrontseatClient::spawn(scale_frontseat(config, self.scale), Instant::now())
    }
}

/// Wall seconds from a frontseat answer to the command computed from it being written.
#[derive(Debug, Default)]
struct LatencyProbe {
    /// Link time of the answer whose command is not written yet.
    pending: Option<f64>,
    samples: Vec<f64>,
}

impl LatencyProbe {
    /// The core said a helm command went out.
    fn on_command(&mut self, written: CommandWritten) {
        if let Some(a) = self.pending.take() {
            if self.samples.len() < MAX_LATENCY_SAMPLES {
                self.samples.push(written.t - a);
            }
        }
    }
}

/// One event's time, read once: UTC for the core, and the scheduler's monotonic time.
#[derive(Debug, Clone, Copy)]
struct Now {
    utc: f64,
    /// Since the scheduler's time zero.
    mono: Duration,
}

/// What woke the main loop.
enum Wake {
    Shutdown,
    LogFailed(String),
    Frontseat(Option<FrontseatEvent>),
    Input(Input),
    Timer,
}

/// An input that runs no period.
enum Input {
    Peer(FleetReport),
    PeerDetection(crate::core::SharedDetection),
    Receiver(drivers::receiver::ReceivedLine),
    Feed(FeedTargets),
    /// A link's counters, for the log only.
    Counters(Telemetry),
}

/// A period to run, and the link time of the answer it acts on (none for the fallback).
struct Due {
    answer_t: Option<f64>,
}

/// A running executive: the core and everything the shell moves its inputs and outputs with.
struct Shell {
    core: ExecutiveCore,
    clock: Arc<dyn Clock>,
    log: Logger,
    frontseat: FrontseatClient,
    /// The link settings the frontseat task runs with, scaled as it runs them (mission-control
    /// timeouts).
    frontseat_link: LinkConfig,
    links: Links,
    scheduler: PeriodScheduler,
    /// Monotonic time zero of the scheduler.
    started: Instant,
    /// When the core's end is due ([`ExecutiveCore::end_t`]), on the same clock.
    end_at: Instant,
    periods: u64,
    latency: LatencyProbe,
    /// The live view and this vehicle's id in it, told directly when the log fails.
    live: Option<(live::LiveTx, u32)>,
}

/// Why the main loop ended.
enum End {
    /// The log is still written: close it and report.
    Logged(&'static str),
    /// The log cannot be written: stop, say so everywhere else, and fail the run.
    LogFailed(String),
}

impl Shell {
    /// The time of an event, read once: every record of it has the same time.
    fn now(&self) -> Now {
        Now {
            utc: self.clock.now(),
            mono: self.started.elapsed(),
        }
    }

    /// Runs until the mission ends; why it ended.
    async fn main_loop(&mut self, shutdown: impl Future<Output = ()>) -> End {
        tokio::pin!(shutdown);
        loop {
            let wake = self.wait(&mut shutdown).await;
            let now = self.now();
            let due = match wake {
                Wake::Shutdown => return End::Logged("shutdown requested"),
                Wake::LogFailed(reason) => return End::LogFailed(reason),
                Wake::Frontseat(None) => return End::Logged("frontseat task ended"),
                Wake::Frontseat(Some(ev)) => self.on_frontseat(now, ev).await,
                Wake::Timer => {
                    let fallback = self.scheduler.handle_timeout(now.mono);
                    fallback.map(|_| Due { answer_t: None })
                }
                Wake::Input(input) => {
                    self.on_input(now.utc, input).await;
                    None
                }
            };
            if let Some(end) = self.core.end(now.utc) {
                return End::Logged(end.reason());
            }
            if let Some(due) = due {
                if let Err(reason) = self.period(now.utc, due).await {
                    return End::Logged(reason);
                }
            }
        }
    }

    /// An input that runs no period: to the core (or, the link's counters, to the log).
    async fn on_input(&mut self, now: f64, input: Input) {
        let records = match input {
            Input::Peer(report) => self.core.on_peer_report(now, report),
            Input::PeerDetection(d) => self.core.on_peer_detection(now, d),
            Input::Receiver(line) => self.core.on_receiver_line(now, &line),
            Input::Feed(feed) => self.core.on_target_set(now, feed),
            Input::Counters(record) => vec![record],
        };
        self.log.records(now, records).await;
    }

    /// Sleeps until an input comes or the scheduler's timeout (or the mission's end) is up.
    async fn wait(&mut self, shutdown: &mut (impl Future<Output = ()> + Unpin)) -> Wake {
        let fallback = self.started + self.scheduler.poll_timeout().unwrap_or_default();
        // Once passed, the end is checked at each wake; a past deadline would spin.
        let deadline = if self.end_at > Instant::now() {
            fallback.min(self.end_at)
        } else {
            fallback
        };
        let links = &mut self.links;
        tokio::select! {
            _ = shutdown => Wake::Shutdown,
            reason = self.log.failed() => Wake::LogFailed(reason),
            ev = self.frontseat.next_event() => Wake::Frontseat(ev),
            Some(report) = links.peers.recv() => Wake::Input(Input::Peer(report)),
            Some(feed) = links.feed.recv() => Wake::Input(Input::Feed(feed)),
            Some(d) = links.detections.recv() => Wake::Input(Input::PeerDetection(d)),
            Some(line) = links.receiver.recv() => Wake::Input(Input::Receiver(line)),
            Some(record) = links.counters.recv() => Wake::Input(Input::Counters(record)),
            _ = tokio::time::sleep_until(deadline) => Wake::Timer,
        }
    }

    /// `$OMSTART` and wait (feeding the core every event meanwhile) until it is acknowledged
    /// or the link gives up; Err with the reason.
    async fn start_mission(&mut self, start: OmStart) -> Result<(), String> {
        let name = start.mission.clone();
        self.frontseat
            .start_mission(start)
            .await
            .map_err(|e| format!("start mission {name}: {e}"))?;
        let link = &self.frontseat_link;
        let wait = Duration::from_secs_f64(
            link.omstart_ack_timeout_s * f64::from(link.omstart_attempts.max(1)),
        ) + START_MISSION_SLACK;
        let until = Instant::now() + wait;
        loop {
            let ev = match tokio::time::timeout_at(until, self.frontseat.next_event()).await {
                Ok(Some(ev)) => ev,
                Ok(None) => return Err(format!("start mission {name}: frontseat task ended")),
                Err(_) => {
                    return Err(format!(
                        "start mission {name}: no outcome within {:.1} s",
                        wait.as_secs_f64()
                    ))
                }
            };
            let outcome = match &ev {
                FrontseatEvent::Link(LinkEvent::Mission { event, .. }) => match event {
                    MissionEvent::Acknowledged {
                        command: AckType::OmStart,
                    }
                    | MissionEvent::Running {
                        command: AckType::OmStart,
                        ..
                    } => Some(Ok(())),
                    MissionEvent::Failed {
                        command: AckType::OmStart,
                        attempts,
                    } => Some(Err(format!(
                        "start mission {name}: no ok $ACK,3 and no $OSI showing a mission running \
                         after {attempts} $OMSTART"
                    ))),
                    _ => None,
                },
                _ => None,
            };
            let _ = self.on_frontseat(self.now(), ev).await;
            if let Some(outcome) = outcome {
                return outcome;
            }
        }
    }

    async fn on_frontseat(&mut self, now: Now, ev: FrontseatEvent) -> Option<Due> {
        let records = self.core.on_frontseat(now.utc, &ev);
        self.log.records(now.utc, records).await;
        let origin = self.core.frame().map(|f| f.origin());
        self.log.origin(origin).await;
        if let Some(written) = crate::core::command_written(&ev) {
            self.latency.on_command(written);
        }
        match ev {
            FrontseatEvent::Osi { t, .. } => {
                let answer = self.scheduler.on_answer(now.mono);
                answer.map(|_| Due { answer_t: Some(t) })
            }
            _ => None,
        }
    }

    /// One period: the core's, timed; its helm to the frontseat when it changed, its records to
    /// the log, its report to the fleet when due. Err: the frontseat task ended.
    async fn period(&mut self, now: f64, due: Due) -> Result<(), &'static str> {
        self.core
            .on_frontseat_dropped(self.frontseat.dropped_events());
        let started = std::time::Instant::now();
        let period = self.core.period(now);
        let period = period.timed(started.elapsed());
        self.periods += 1;
        if period.helm_changed {
            let sent = match period.helm {
                HelmAction::Hold(c) => self.frontseat.hold(c).await,
                HelmAction::Release => self.frontseat.release().await,
                // The core logs how it goes (acknowledged, failed) from the link's events.
                HelmAction::Abort => self.frontseat.stop_mission().await,
            };
            if sent.is_err() {
                return Err("frontseat task ended");
            }
            if matches!(period.helm, HelmAction::Hold(_)) {
                self.latency.pending = due.answer_t;
            }
        }
        self.log.records(now, period.records).await;
        if let (Some(tx), Some(report)) = (self.links.fleet_tx.as_mut(), period.send_report) {
            if let Err(e) = tx.send(now, &report).await {
                tracing::warn!(error = %e, "fleet report not sent");
            }
        }
        if let Some(tx) = self.links.fleet_tx.as_mut() {
            for detection in period.share {
                let payload = crate::core::FleetPayload::Detection { detection };
                if let Err(e) = tx.send(now, &payload).await {
                    tracing::warn!(error = %e, "detection not sent");
                }
            }
        }
        Ok(())
    }

    /// Hands the vehicle back, as every end does (the run's end, an abort's, a failed start, a
    /// service stop, a failed log): the helm released and `$OMSTOP` through the link until an
    /// ok `$ACK,1`, or until the link gives up after `omstop_attempts` (every
    /// `omstop_resend_s`), and never longer than those times plus [`STOP_SLACK`]. An abort's
    /// stop already acknowledged is not sent again. Each link event goes to the core, and its
    /// records to the log when `logged`. Returns the outcome in words.
    async fn stop_frontseat(&mut self, logged: bool) -> String {
        if let AbortProgress::Acknowledged { attempts } = self.core.abort_progress() {
            return format!("the abort's $OMSTOP was acknowledged already ({attempts} attempt(s))");
        }
        if self.frontseat.stop_mission().await.is_err() {
            return "$OMSTOP not sent: the frontseat task has ended".into();
        }
        let link = &self.frontseat_link;
        let bound_s = link.omstop_resend_s * f64::from(link.omstop_attempts.max(1));
        // The link's own times are wall seconds (scaled at the start, as the task's).
        let wait = Duration::try_from_secs_f64(bound_s).unwrap_or(Duration::MAX) + STOP_SLACK;
        let until = Instant::now() + wait;
        let mut attempts = 0;
        loop {
            let ev = match tokio::time::timeout_at(until, self.frontseat.next_event()).await {
                Ok(Some(ev)) => ev,
                Ok(None) => {
                    return format!(
                        "$OMSTOP not acknowledged after {attempts} attempt(s): the frontseat \
                         task ended; the frontseat's mission may still run"
                    )
                }
                Err(_) => {
                    return format!(
                        "$OMSTOP not acknowledged after {attempts} attempt(s) within {} s: the \
                         frontseat's mission may still run",
                        Num(wait.as_secs_f64())
                    )
                }
            };
            let outcome = match &ev {
                FrontseatEvent::Link(LinkEvent::Mission { event, .. }) => match event {
                    MissionEvent::Sent {
                        command: AckType::OmStop,
                        attempt,
                    } => {
                        attempts = *attempt;
                        None
                    }
                    MissionEvent::Acknowledged {
                        command: AckType::OmStop,
                    } => Some(format!(
                        "$OMSTOP acknowledged after {attempts} attempt(s): the frontseat's \
                         mission is stopped"
                    )),
                    MissionEvent::Failed {
                        command: AckType::OmStop,
                        attempts,
                    } => Some(format!(
                        "$OMSTOP not acknowledged after {attempts} attempt(s) in {} s: the \
                         frontseat's mission may still run",
                        Num(bound_s)
                    )),
                    _ => None,
                },
                _ => None,
            };
            let now = self.clock.now();
            let records = self.core.on_frontseat(now, &ev);
            if logged {
                self.log.records(now, records).await;
            }
            if let Some(outcome) = outcome {
                return outcome;
            }
        }
    }

    /// Hands the vehicle back ([`Self::stop_frontseat`]), drains what the link still reports,
    /// and closes the log.
    async fn shut_down(mut self, end_reason: &str) -> Result<RunReport, RunError> {
        let end = self.clock.now();
        let _ = self.frontseat.release().await;
        let periods = self.periods;
        let late = self.scheduler.lateness();
        let message = format!(
            "stopping: {end_reason}; commanding released after {periods} periods \
             ({} late by more than a quarter period, {} missed); sending $OMSTOP",
            late.late, late.missed
        );
        self.log.event(end, message).await;
        let stopped = self.stop_frontseat(true).await;
        self.log.event(self.clock.now(), stopped).await;
        // Let the stop's last words go out, then drain what the link still reports.
        let drain_until = Instant::now() + SHUTDOWN_DRAIN;
        while let Ok(Some(ev)) =
            tokio::time::timeout_at(drain_until, self.frontseat.next_event()).await
        {
            let now = self.clock.now();
            let records = self.core.on_frontseat(now, &ev);
            self.log.records(now, records).await;
        }
        let now = self.clock.now();
        let dropped = self.frontseat.dropped_events();
        self.core.on_frontseat_dropped(dropped);
        let mut records = self.core.on_end(now);
        // The live view's counts so far: its clients, drops and slow-client episodes.
        if let Some((live, _)) = &self.live {
            records.push(Telemetry::LinkCounters(live.counts().record()));
        }
        self.log.records(now, records).await;
        self.frontseat.shutdown().await;
        self.links.stop();
        let progress = self.core.progress().clone();
        let shortfall = self.core.shortfall();
        Ok(RunReport {
            log: self.log.finish().await?,
            periods,
            end_time: end,
            overruns: late.late,
            missed: late.missed,
            answer_to_command_s: self.latency.samples,
            frontseat_events_dropped: dropped,
            progress,
            shortfall,
        })
    }
}

impl Shell {
    /// The log failed: release the helm first, then say so on every channel still open (the
    /// tracing output, the live view, the fleet as this vehicle's last report in state abort),
    /// drain the link without logging, and fail the run with the reason.
    async fn stop_unlogged(mut self, reason: String) -> RunError {
        let now = self.clock.now();
        let _ = self.frontseat.release().await;
        let periods = self.periods;
        let message = format!(
            "log write failed: {reason}; commanding released after {periods} periods, the run stops"
        );
        tracing::error!("{message}");
        if let Some((live, me)) = &self.live {
            let event = telemetry::LogEvent::new(now, telemetry::LogLevel::Error, "log", &message);
            live.publish(Some(*me), now, Telemetry::LogEvent(event));
        }
        if let (Some(tx), Some(report)) = (self.links.fleet_tx.as_mut(), self.core.stop_report()) {
            if let Err(e) = tx.send(now, &report).await {
                tracing::warn!(error = %e, "last fleet report not sent");
            }
        }
        let stopped = self.stop_frontseat(false).await;
        tracing::error!("{stopped}");
        // Let the release go out; what the link still says cannot be logged.
        let drain_until = Instant::now() + SHUTDOWN_DRAIN;
        while let Ok(Some(_)) =
            tokio::time::timeout_at(drain_until, self.frontseat.next_event()).await
        {}
        self.frontseat.shutdown().await;
        self.links.stop();
        let _ = self.log.finish().await;
        RunError::LogFailed(reason)
    }
}

/// Wall time the shell still listens to the frontseat after releasing it.
const SHUTDOWN_DRAIN: Duration = Duration::from_millis(200);

/// Wall time an end of run waits for the `$OMSTOP`'s outcome beyond the link's own attempts.
const STOP_SLACK: Duration = Duration::from_secs(2);

/// Runs vehicle `options.vehicle`'s mission until its duration ends or `shutdown` resolves;
/// then stops commanding and closes the log (with its index).
pub async fn run(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    options: RunOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<RunReport, RunError> {
    let Checked { setup, core } = Setup::check(mission, exec, &options)?;
    let log = setup.start_log(&options).await?;
    let links = Links::start(
        &setup.exec,
        setup.me,
        setup.clock.clone(),
        setup.scale,
        &options.datagrams,
    );
    let links = match links.await {
        Ok(links) => links,
        Err(e) => {
            let message = format!("not started: {e}");
            log.event(setup.t0, message).await;
            let _ = log.finish().await;
            return Err(e);
        }
    };
    let frontseat = setup.start_frontseat(&log).await;
    let clock = setup.clock.clone();
    let scale = setup.scale;
    let started = Instant::now();
    let mut shell = Shell {
        end_at: started + wall(core.end_t() - clock.now(), scale),
        scheduler: PeriodScheduler::new(wall(setup.dt, scale)),
        core,
        clock,
        log,
        frontseat,
        frontseat_link: scale_frontseat(setup.frontseat.clone(), scale).link,
        links,
        started,
        periods: 0,
        latency: LatencyProbe::default(),
        live: options.live.clone().map(|tx| (tx, setup.me)),
    };
    if let Some(start) = options.start_mission.clone() {
        if let Err(why) = shell.start_mission(start).await {
            shell.shut_down(&why).await?;
            return Err(RunError::MissionStart(why));
        }
    }
    match shell.main_loop(shutdown).await {
        End::Logged(reason) => shell.shut_down(reason).await,
        End::LogFailed(reason) => Err(shell.stop_unlogged(reason).await),
    }
}

/// Wall time `--start-mission` waits beyond the link's own attempts for the outcome.
const START_MISSION_SLACK: Duration = Duration::from_secs(5);
