//! The async station: the fleet link's receiving half, the feed's sending half, the log and the
//! live view, on one mission clock shared with the executives (`--epoch-unix`, `--time-scale`): UTC.

use std::collections::BTreeMap;
use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, UNIX_EPOCH};

use drivers::fleet::{boot_epoch_now, Accepted, Dropped, FleetLink, FleetRx, FleetTx, RxCounters};
use executive::core::clock::wall;
use executive::core::{peer_record, Clock};
use executive::{ExecutiveConfig, FeedTargets, FleetReport};
use live::status::LinkSource;
use live::{LiveOptions, LiveServer, LiveTx, MissionNow};
use message_text::Num;
use mission::config::MissionConfig;
use mission::targets::Target;
use telemetry::write::{Geodetic, LogSummary, LogWriter, RunInfo};
use telemetry::{self as tm, LogLevel, Telemetry};
use tokio::time::MissedTickBehavior;

use crate::config::{StationConfig, StationConfigError, TargetsFile};
use crate::silence::SilenceWatch;

/// Where a started station listens (the ports asked as 0 are known only then).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Started {
    pub fleet: std::net::SocketAddr,
    pub live: Option<std::net::SocketAddr>,
}

/// How one station run is started.
#[derive(Debug)]
pub struct StationOptions {
    /// The UTC clock the executives run on: the system's, or the lab's simulated UTC
    /// (`--epoch-unix`, `--time-scale`; see [`executive::core::ScaledUtc`]).
    pub clock: Arc<dyn Clock>,
    /// Mission seconds per wall second, as the executives run.
    pub time_scale: f64,
    /// Stop after this many mission seconds (default: when `shutdown` resolves).
    pub duration: Option<f64>,
    /// Log directory (default: the station file's).
    pub log_dir: Option<PathBuf>,
    /// The station file's text, stored in the log.
    pub config_text: String,
    /// The targets file, if the feed reads one (resolved against the station file).
    pub targets_file: Option<PathBuf>,
    /// Told where the station listens, once it does.
    pub started: Option<tokio::sync::oneshot::Sender<Started>>,
}

/// What a finished station run did.
#[derive(Debug, Clone)]
pub struct StationReport {
    pub log: LogSummary,
    /// Reports accepted, by vehicle.
    pub reports: BTreeMap<u32, u64>,
    pub fleet_counters: RxCounters,
    /// Target sets sent.
    pub feeds_sent: u64,
    /// Silence warnings raised.
    pub silence_warnings: u64,
    pub live: Option<live::LiveCounts>,
}

/// Why the station could not start or had to stop.
#[derive(Debug, thiserror::Error)]
pub enum StationError {
    #[error(transparent)]
    Config(#[from] StationConfigError),
    #[error("mission: {0}")]
    Mission(String),
    #[error("fleet link: {0}")]
    Fleet(String),
    #[error("target feed: {0}")]
    Feed(String),
    #[error("log: {0}")]
    Log(#[from] telemetry::write::LogError),
    #[error("live view: {0}")]
    Live(#[from] live::LiveError),
    #[error("--time-scale {} must be finite and > 0", Num(*.0))]
    TimeScale(f64),
}

/// What the station writes: the log, and the live view when there is one.
struct Outputs {
    log: LogWriter,
    live: Option<LiveTx>,
}

impl Outputs {
    /// Logs `record` at mission time `now` (published at `source_t`, the sender's time) and shows
    /// it live as vehicle `vehicle`'s (or the station's own, with none).
    fn record(
        &mut self,
        now: f64,
        source_t: f64,
        vehicle: Option<u32>,
        record: Telemetry,
    ) -> Result<(), StationError> {
        // A log time must be >= 0 (UTC before 1970 only in a mistaken lab clock): log at 0.
        let (log_t, pub_t) = (now.max(0.0), source_t.max(0.0));
        self.log.write_telemetry(log_t, pub_t, &record)?;
        if let Some(live) = &self.live {
            live.publish(vehicle, log_t, record);
        }
        Ok(())
    }
}

fn counters_record(link: &str, c: &RxCounters) -> Telemetry {
    Telemetry::LinkCounters(tm::LinkCounters {
        link: link.into(),
        counts: c
            .named()
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
    })
}

/// The targets to send now: the config's, or the file's (a file that fails keeps the last).
fn feed_targets(
    inline: Option<&Vec<Target>>,
    file: Option<&PathBuf>,
) -> Result<Vec<Target>, String> {
    if let Some(t) = inline {
        return Ok(t.clone());
    }
    let path = file.ok_or("no targets file")?;
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let parsed: TargetsFile =
        toml::from_str(&text).map_err(|e| format!("{}: {}", path.display(), e.message()))?;
    Ok(parsed.targets)
}

/// A log event of the station's own at mission time `t`.
fn station_event(t: f64, level: LogLevel, kind: &str, message: String) -> Telemetry {
    Telemetry::LogEvent(tm::LogEvent::new(t, level, "station", kind, message))
}

/// The mission's `[executive]` table, which the station shares with the vehicles.
fn executive_config(mission: &MissionConfig) -> Result<ExecutiveConfig, StationError> {
    ExecutiveConfig::from_mission(mission)
        .map_err(|e| StationError::Mission(e.to_string()))?
        .ok_or_else(|| StationError::Mission("the mission has no [executive] table".into()))
}

/// Binds the fleet link: where it listens, its (unused) sending half and its receiving half.
async fn bind_fleet(
    config: &StationConfig,
    exec: &ExecutiveConfig,
) -> Result<(std::net::SocketAddr, FleetTx, FleetRx<FleetReport>), StationError> {
    let fleet_config = config.fleet_link(exec)?;
    let key = fleet_config
        .load_key()
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let link = FleetLink::bind(&fleet_config, config.id, boot_epoch_now(), &key)
        .await
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let fleet_address = link
        .local_addr()
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let (never_sends, fleet_rx) = link.split();
    Ok((fleet_address, never_sends, fleet_rx))
}

/// Binds the target feed's sending half and its period (mission seconds), if there is a feed.
async fn bind_feed(
    config: &StationConfig,
    exec: &ExecutiveConfig,
) -> Result<Option<(FleetTx, f64)>, StationError> {
    let Some(fc) = config.feed_link(exec)? else {
        return Ok(None);
    };
    let key = fc
        .load_key()
        .map_err(|e| StationError::Feed(e.to_string()))?;
    let link = FleetLink::bind(&fc, config.id, boot_epoch_now(), &key)
        .await
        .map_err(|e| StationError::Feed(e.to_string()))?;
    Ok(Some((link.split::<()>().0, fc.period_s())))
}

/// Creates the station's log, started at mission time `t0`, in the options' directory if given.
fn open_log(
    config: &StationConfig,
    exec: &ExecutiveConfig,
    options: &StationOptions,
    t0: f64,
) -> Result<LogWriter, StationError> {
    let mut log_config = config.log.clone();
    if let Some(dir) = &options.log_dir {
        log_config.dir = dir.clone();
    }
    log_config.flush_interval_s *= options.time_scale;
    let unknown = Geodetic::new(f64::NAN, f64::NAN, f64::NAN);
    let origin = exec.origin.unwrap_or(unknown);
    let log = LogWriter::create(
        log_config,
        RunInfo {
            vehicle: "station".into(),
            start: UNIX_EPOCH + Duration::try_from_secs_f64(t0).unwrap_or_default(),
            config_toml: options.config_text.clone(),
            origin,
            // The station's log is its own run, not one of the vehicles'.
            run_id: telemetry::write::new_run_id(),
        },
    )?;
    Ok(log)
}

/// Starts the live view on the mission clock, if the station file asks for one.
async fn start_live(
    config: &StationConfig,
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    vehicles: &[u32],
    clock: &Arc<dyn Clock>,
) -> Result<Option<LiveServer>, StationError> {
    let Some(lc) = &config.live else {
        return Ok(None);
    };
    let server = LiveServer::start(LiveOptions {
        config: lc.clone(),
        name: "circum station".into(),
        scene: executive::live_view::scene_config(mission, exec),
        origin: exec.origin,
        link: LinkSource::Fleet {
            silent_after_s: config.silent_after_s,
        },
        vehicles: vehicles.to_vec(),
        clock: Some(MissionNow({
            let clock = clock.clone();
            Arc::new(move || clock.now())
        })),
    })
    .await?;
    Ok(Some(server))
}

/// The housekeeping timer (each mission second) and the feed's timer (each feed period).
fn timers(
    scale: f64,
    feed_period_s: Option<f64>,
) -> (tokio::time::Interval, tokio::time::Interval) {
    let mut housekeeping = tokio::time::interval(wall(1.0, scale).max(Duration::from_millis(10)));
    housekeeping.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let feed_period = feed_period_s.map_or(Duration::from_secs(3600), |p| wall(p, scale));
    let mut feed_timer = tokio::time::interval(feed_period.max(Duration::from_millis(10)));
    feed_timer.set_missed_tick_behavior(MissedTickBehavior::Delay);
    (housekeeping, feed_timer)
}

/// What a running station keeps between events: its outputs, who was heard, what was sent.
struct Session {
    out: Outputs,
    watch: SilenceWatch,
    reports: BTreeMap<u32, u64>,
    logged_counters: RxCounters,
    feeds_sent: u64,
    silence_warnings: u64,
    last_targets: Option<Vec<Target>>,
}

impl Session {
    /// Handles one fleet receive at mission time `now`: an accepted report is counted and logged.
    fn received(
        &mut self,
        now: f64,
        received: std::io::Result<(std::net::SocketAddr, Result<Accepted<FleetReport>, Dropped>)>,
    ) -> Result<(), StationError> {
        match received {
            Ok((_, Ok(accepted))) => {
                let report = accepted.datagram.payload;
                *self.reports.entry(report.id).or_default() += 1;
                self.watch.heard(report.id, now);
                let id = report.id;
                let record = peer_record(&report, tm::Direction::Rx, false);
                self.out.record(now, report.t, Some(id), record)?;
            }
            Ok((from, Err(dropped))) => tracing::debug!(%from, %dropped, "fleet datagram dropped"),
            Err(e) => tracing::warn!(error = %e, "fleet receive failed"),
        }
        Ok(())
    }

    /// The housekeeping at mission time `now`: silence events, changed link counters, log flush.
    fn housekeeping(&mut self, now: f64, counters: RxCounters) -> Result<(), StationError> {
        for e in self.watch.check(now) {
            if e.level == LogLevel::Warning as u8 {
                self.silence_warnings += 1;
                tracing::warn!("{}", e.message);
            }
            self.out.record(now, now, None, Telemetry::LogEvent(e))?;
        }
        if counters != self.logged_counters {
            self.logged_counters = counters;
            self.out
                .record(now, now, None, counters_record("fleet", &counters))?;
        }
        self.out.log.maybe_flush(now.max(0.0))?;
        Ok(())
    }

    /// Sends the feed's targets at mission time `now` (the last set if the file fails) and logs it.
    async fn send_feed(
        &mut self,
        now: f64,
        feed_tx: Option<&mut (FleetTx, f64)>,
        inline: Option<&Vec<Target>>,
        targets_file: Option<&PathBuf>,
    ) -> Result<(), StationError> {
        let targets = match feed_targets(inline, targets_file) {
            Ok(t) => t,
            Err(why) => {
                let message = format!("target feed: {why}; sending the last set");
                let record = station_event(now, LogLevel::Warning, "feed_unreadable", message);
                self.out.record(now, now, None, record)?;
                match &self.last_targets {
                    Some(t) => t.clone(),
                    None => return Ok(()),
                }
            }
        };
        let payload = FeedTargets {
            t: now,
            targets: targets.clone(),
        };
        if let Some((tx, _)) = feed_tx {
            match tx.send(now, &payload).await {
                Ok(_) => {
                    self.feeds_sent += 1;
                    let points = targets.iter().map(tm::TargetPoint::from);
                    let set = tm::TargetSet::new(now, tm::TargetOrigin::Station, points);
                    self.out.record(now, now, None, Telemetry::TargetSet(set))?;
                }
                Err(e) => {
                    let message = format!("target feed not sent: {e}");
                    let record = station_event(now, LogLevel::Warning, "feed_not_sent", message);
                    self.out.record(now, now, None, record)?;
                }
            }
        }
        self.last_targets = Some(targets);
        Ok(())
    }

    /// Logs the last counters and the stop at mission time `end`, stops the live view and closes
    /// the log.
    async fn finish(
        mut self,
        end: f64,
        counters: RxCounters,
        server: Option<LiveServer>,
    ) -> Result<StationReport, StationError> {
        let out = &mut self.out;
        out.record(end, end, None, counters_record("fleet", &counters))?;
        if let Some(live) = &out.live {
            let record = Telemetry::LinkCounters(live.counts().record());
            out.record(end, end, None, record)?;
        }
        let (reports, feeds_sent) = (&self.reports, self.feeds_sent);
        let message = format!(
            "station stopping; reports by vehicle {reports:?}, {feeds_sent} target sets sent"
        );
        let record = station_event(end, LogLevel::Info, "stopping", message);
        out.record(end, end, None, record)?;
        let live = match server {
            Some(s) => Some(s.stop().await),
            None => None,
        };
        let summary = self.out.log.finish()?;
        Ok(StationReport {
            log: summary,
            reports: self.reports,
            fleet_counters: counters,
            feeds_sent: self.feeds_sent,
            silence_warnings: self.silence_warnings,
            live,
        })
    }
}

/// Runs the station until `options.duration` mission seconds pass or `shutdown` resolves; then
/// closes the log (with its index) and stops the live view.
pub async fn run(
    config: &StationConfig,
    mission: &MissionConfig,
    options: StationOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<StationReport, StationError> {
    let scale = options.time_scale;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(StationError::TimeScale(scale));
    }
    let exec = executive_config(mission)?;
    let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
    config.validate(&exec, &ids)?;
    let vehicles = executive::live_view::real_vehicles(&exec);
    let clock = options.clock.clone();
    let t0 = clock.now();

    let (fleet_address, _never_sends, mut fleet_rx) = bind_fleet(config, &exec).await?;
    let mut feed_tx = bind_feed(config, &exec).await?;
    let log = open_log(config, &exec, &options, t0)?;
    let server = start_live(config, mission, &exec, &vehicles, &clock).await?;
    if let Some(tell) = options.started {
        let _ = tell.send(Started {
            fleet: fleet_address,
            live: server.as_ref().map(LiveServer::address),
        });
    }
    let mut out = Outputs {
        log,
        live: server.as_ref().map(LiveServer::tx),
    };
    let message = format!(
        "station {} listening on {} for vehicles {vehicles:?}; time scale {}",
        config.id,
        fleet_address,
        Num(scale)
    );
    let record = station_event(t0, LogLevel::Info, "listening", message);
    out.record(t0, t0, None, record)?;

    let mut session = Session {
        out,
        watch: SilenceWatch::new(&vehicles, config.silent_after_s, t0),
        reports: BTreeMap::new(),
        logged_counters: fleet_rx.counters(),
        feeds_sent: 0,
        silence_warnings: 0,
        last_targets: None,
    };
    let (mut housekeeping, mut feed_timer) = timers(scale, feed_tx.as_ref().map(|(_, p)| *p));
    let inline = config.target_feed.as_ref().and_then(|f| f.targets.as_ref());
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            received = fleet_rx.recv_one(|| clock.now()) => {
                session.received(clock.now(), received)?;
            }
            _ = housekeeping.tick() => {
                let now = clock.now();
                session.housekeeping(now, fleet_rx.counters())?;
                if options.duration.is_some_and(|d| now - t0 >= d) {
                    break;
                }
            }
            _ = feed_timer.tick(), if feed_tx.is_some() => {
                let targets_file = options.targets_file.as_ref();
                session.send_feed(clock.now(), feed_tx.as_mut(), inline, targets_file).await?;
            }
        }
    }
    let end = clock.now();
    session.finish(end, fleet_rx.counters(), server).await
}
