//! The async station: the fleet link's receiving half, the feed's sending half, the log and the
//! live view, on one mission clock shared with the executives (`--epoch-unix`, `--time-scale`): UTC.

use std::collections::BTreeMap;
use std::future::Future;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, UNIX_EPOCH};

use drivers::fleet::{boot_epoch_now, FleetLink, FleetRx, FleetTx, RxCounters};
use executive::core::{peer_record, Clock};
use executive::{ExecutiveConfig, FeedTargets, FleetReport};
use live::status::LinkSource;
use live::{LiveOptions, LiveServer, LiveTx, MissionNow};
use message_text::Num;
use mission::config::MissionConfig;
use mission::targets::Target;
use telemetry::write::{GeoOrigin, LogSummary, LogWriter, RunInfo};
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
    let exec = ExecutiveConfig::from_mission(mission)
        .map_err(|e| StationError::Mission(e.to_string()))?
        .ok_or_else(|| StationError::Mission("the mission has no [executive] table".into()))?;
    let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
    config.validate(&exec, &ids)?;
    let vehicles = executive::live_view::real_vehicles(&exec);
    let clock = options.clock.clone();
    let t0 = clock.now();
    // Wall (tokio) time for `utc_s` UTC seconds at the time scale.
    // Saturating: a feed period of 1 / rate_hz from a tiny rate must not panic the conversion.
    let wall =
        |utc_s: f64| Duration::try_from_secs_f64((utc_s / scale).max(0.0)).unwrap_or(Duration::MAX);

    let fleet_config = config.fleet_link(&exec)?;
    let key = fleet_config
        .load_key()
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let link = FleetLink::bind(&fleet_config, config.id, boot_epoch_now(), &key)
        .await
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let fleet_address = link
        .local_addr()
        .map_err(|e| StationError::Fleet(e.to_string()))?;
    let (_never_sends, mut fleet_rx): (FleetTx, FleetRx<FleetReport>) = link.split();
    let mut feed_tx = match config.feed_link(&exec)? {
        Some(fc) => {
            let key = fc
                .load_key()
                .map_err(|e| StationError::Feed(e.to_string()))?;
            let link = FleetLink::bind(&fc, config.id, boot_epoch_now(), &key)
                .await
                .map_err(|e| StationError::Feed(e.to_string()))?;
            Some((link.split::<()>().0, fc.period_s()))
        }
        None => None,
    };

    let mut log_config = config.log.clone();
    if let Some(dir) = &options.log_dir {
        log_config.dir = dir.clone();
    }
    log_config.flush_interval_s *= scale;
    let origin = exec.origin.map_or(
        GeoOrigin {
            lat_deg: f64::NAN,
            lon_deg: f64::NAN,
            alt_m: f64::NAN,
        },
        |o| GeoOrigin {
            lat_deg: o.lat_deg,
            lon_deg: o.lon_deg,
            alt_m: o.alt_m,
        },
    );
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

    let server = match &config.live {
        Some(lc) => {
            let server = LiveServer::start(LiveOptions {
                config: lc.clone(),
                name: "circum station".into(),
                scene: executive::live_view::scene_config(mission, &exec),
                origin: exec.origin,
                link: LinkSource::Fleet {
                    silent_after_s: config.silent_after_s,
                },
                vehicles: vehicles.clone(),
                clock: Some(MissionNow({
                    let clock = clock.clone();
                    Arc::new(move || clock.now())
                })),
            })
            .await?;
            Some(server)
        }
        None => None,
    };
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
    let event = |t: f64, level, message: String| {
        Telemetry::LogEvent(tm::LogEvent::new(t, level, "station", message))
    };
    out.record(
        t0,
        t0,
        None,
        event(
            t0,
            LogLevel::Info,
            format!(
                "station {} listening on {} for vehicles {vehicles:?}; time scale {}",
                config.id,
                fleet_address,
                Num(scale)
            ),
        ),
    )?;

    let mut watch = SilenceWatch::new(&vehicles, config.silent_after_s, t0);
    let mut reports: BTreeMap<u32, u64> = BTreeMap::new();
    let mut logged_counters = fleet_rx.counters();
    let mut feeds_sent = 0u64;
    let mut silence_warnings = 0u64;
    let mut housekeeping = tokio::time::interval(wall(1.0).max(Duration::from_millis(10)));
    housekeeping.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let feed_period = feed_tx
        .as_ref()
        .map_or(Duration::from_secs(3600), |(_, p)| wall(*p));
    let mut feed_timer = tokio::time::interval(feed_period.max(Duration::from_millis(10)));
    feed_timer.set_missed_tick_behavior(MissedTickBehavior::Delay);
    let inline = config.target_feed.as_ref().and_then(|f| f.targets.as_ref());
    let mut last_targets: Option<Vec<Target>> = None;
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            received = fleet_rx.recv_one(|| clock.now()) => {
                let now = clock.now();
                match received {
                    Ok((_, Ok(accepted))) => {
                        let report = accepted.datagram.payload;
                        *reports.entry(report.id).or_default() += 1;
                        watch.heard(report.id, now);
                        let id = report.id;
                        out.record(now, report.t, Some(id), peer_record(&report, tm::Direction::Rx, false))?;
                    }
                    Ok((from, Err(dropped))) => tracing::debug!(%from, %dropped, "fleet datagram dropped"),
                    Err(e) => tracing::warn!(error = %e, "fleet receive failed"),
                }
            }
            _ = housekeeping.tick() => {
                let now = clock.now();
                for e in watch.check(now) {
                    if e.level == LogLevel::Warning as u8 {
                        silence_warnings += 1;
                        tracing::warn!("{}", e.message);
                    }
                    out.record(now, now, None, Telemetry::LogEvent(e))?;
                }
                let counters = fleet_rx.counters();
                if counters != logged_counters {
                    logged_counters = counters;
                    out.record(now, now, None, counters_record("fleet", &counters))?;
                }
                out.log.maybe_flush(now.max(0.0))?;
                if options.duration.is_some_and(|d| now - t0 >= d) {
                    break;
                }
            }
            _ = feed_timer.tick(), if feed_tx.is_some() => {
                let now = clock.now();
                let targets = match feed_targets(inline, options.targets_file.as_ref()) {
                    Ok(t) => t,
                    Err(why) => {
                        out.record(now, now, None, event(now, LogLevel::Warning, format!("target feed: {why}; sending the last set")))?;
                        match &last_targets {
                            Some(t) => t.clone(),
                            None => continue,
                        }
                    }
                };
                let payload = FeedTargets { t: now, targets: targets.clone() };
                if let Some((tx, _)) = feed_tx.as_mut() {
                    match tx.send(now, &payload).await {
                        Ok(_) => {
                            feeds_sent += 1;
                            let set = tm::TargetSet::new(now, "station", targets.iter().map(tm::TargetPoint::from));
                            out.record(now, now, None, Telemetry::TargetSet(set))?;
                        }
                        Err(e) => {
                            out.record(now, now, None, event(now, LogLevel::Warning, format!("target feed not sent: {e}")))?;
                        }
                    }
                }
                last_targets = Some(targets);
            }
        }
    }
    let end = clock.now();
    let counters = fleet_rx.counters();
    out.record(end, end, None, counters_record("fleet", &counters))?;
    if let Some(live) = &out.live {
        let record = Telemetry::LinkCounters(live.counts().record());
        out.record(end, end, None, record)?;
    }
    out.record(
        end,
        end,
        None,
        event(
            end,
            LogLevel::Info,
            format!(
                "station stopping; reports by vehicle {reports:?}, {feeds_sent} target sets sent"
            ),
        ),
    )?;
    let live = match server {
        Some(s) => Some(s.stop().await),
        None => None,
    };
    let summary = out.log.finish()?;
    Ok(StationReport {
        log: summary,
        reports,
        fleet_counters: counters,
        feeds_sent,
        silence_warnings,
        live,
    })
}
