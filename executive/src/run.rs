//! The async shell of the executive: it owns the frontseat task, the fleet and target-feed
//! sockets, the control timer and the log writer, and moves their bytes and times into the core.

use std::future::Future;
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use drivers::fleet::{boot_epoch_now, FleetConfig, FleetLink, FleetRx};
use drivers::frontseat::{FrontseatClient, FrontseatConfig, FrontseatEvent};
use tokio::sync::mpsc;
use tokio::time::{Instant, MissedTickBehavior};

use crate::config::ExecutiveConfig;
use crate::core::peer_record;
use crate::core::{ExecutiveCore, FeedTargets, FleetReport, HelmAction};
use mission::config::MissionConfig;
use telemetry::write::{GeoOrigin, LogConfig, LogSummary, LogWriter, RunInfo};
use telemetry::{self as tm, LogLevel, Telemetry};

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
    /// Mission time zero as wall-clock time; executives that exchange reports share it.
    pub epoch: SystemTime,
}

/// What a finished run did.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub log: LogSummary,
    pub periods: u64,
    /// Mission time at the end (s).
    pub end_time: f64,
    /// Periods whose computation took longer than the period.
    pub overruns: u64,
    /// Wall seconds from a frontseat answer (`$OSI`) arriving to the command computed from it
    /// being written (first `MAX_LATENCY_SAMPLES` new commands).
    pub answer_to_command_s: Vec<f64>,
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
    #[error("--time-scale {0} must be finite and > 0")]
    TimeScale(f64),
}

/// Mission time from a shared wall-clock epoch, at a time scale.
#[derive(Debug, Clone, Copy)]
pub struct MissionClock {
    epoch: SystemTime,
    scale: f64,
}

impl MissionClock {
    pub fn new(epoch: SystemTime, scale: f64) -> Self {
        MissionClock { epoch, scale }
    }
    /// Mission seconds now (negative before the epoch).
    pub fn now(&self) -> f64 {
        let wall = match SystemTime::now().duration_since(self.epoch) {
            Ok(d) => d.as_secs_f64(),
            Err(e) => -e.duration().as_secs_f64(),
        };
        wall * self.scale
    }
    /// Wall time for `mission_s` mission seconds.
    pub fn wall(&self, mission_s: f64) -> Duration {
        Duration::from_secs_f64((mission_s / self.scale).max(0.0))
    }
}

/// The frontseat link runs on wall time: at time scale N every duration it keeps is N times shorter,
/// and the held command is re-sent N times sooner (its timeout is in mission seconds).
pub fn scale_frontseat(mut c: FrontseatConfig, scale: f64) -> FrontseatConfig {
    let l = &mut c.link;
    l.poll_period_s /= scale;
    l.no_data_timeout_s /= scale;
    l.resend_fraction /= scale;
    l.min_command_interval_s /= scale;
    c.reconnect_initial_s /= scale;
    c.reconnect_max_s /= scale;
    c.silence_reconnect_s = c.silence_reconnect_s.map(|s| s / scale);
    c
}

enum LogMsg {
    Record { t: f64, record: Telemetry },
    Origin(GeoOrigin),
}

/// Writes records as they come; holds them until the ENU origin is known (first-fix origin).
async fn log_task(
    mut rx: mpsc::Receiver<LogMsg>,
    config: LogConfig,
    vehicle: String,
    config_text: String,
    start: SystemTime,
    mut origin: Option<GeoOrigin>,
    clock: MissionClock,
) -> Result<LogSummary, telemetry::write::LogError> {
    let mut pending: Vec<(f64, Telemetry)> = Vec::new();
    let mut writer: Option<LogWriter> = None;
    let open = |origin: GeoOrigin| {
        LogWriter::create(
            config.clone(),
            RunInfo {
                vehicle: vehicle.clone(),
                start,
                config_toml: config_text.clone(),
                origin,
            },
        )
    };
    if let Some(o) = origin {
        writer = Some(open(o)?);
    }
    let mut flush = tokio::time::interval(Duration::from_millis(100));
    flush.set_missed_tick_behavior(MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            msg = rx.recv() => match msg {
                None => break,
                Some(LogMsg::Origin(o)) => {
                    if writer.is_none() {
                        origin = Some(o);
                        let mut w = open(o)?;
                        for (t, r) in pending.drain(..) {
                            w.write_telemetry(t, t, &r)?;
                        }
                        writer = Some(w);
                    }
                }
                Some(LogMsg::Record { t, record }) => match writer.as_mut() {
                    Some(w) => w.write_telemetry(t, t, &record)?,
                    None => pending.push((t, record)),
                },
            },
            _ = flush.tick() => {
                if let Some(w) = writer.as_mut() {
                    w.maybe_flush(clock.now())?;
                }
            }
        }
    }
    let w = match writer {
        Some(w) => w,
        // No fix ever came: keep what was seen, with an unknown origin.
        None => {
            let mut w = open(origin.unwrap_or(GeoOrigin {
                lat_deg: f64::NAN,
                lon_deg: f64::NAN,
                alt_m: f64::NAN,
            }))?;
            for (t, r) in pending.drain(..) {
                w.write_telemetry(t, t, &r)?;
            }
            w
        }
    };
    w.finish()
}

fn counters_record(link: &str, c: &drivers::fleet::RxCounters) -> Telemetry {
    let counts = [
        ("accepted", c.accepted),
        ("forged", c.forged),
        ("replayed", c.replayed),
        ("late", c.late),
        ("future", c.future),
        ("malformed", c.malformed),
        ("from_self", c.from_self),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    Telemetry::LinkCounters(tm::LinkCounters {
        link: link.into(),
        counts,
    })
}

async fn bind_fleet<T>(
    config: &FleetConfig,
    me: u32,
) -> Result<(drivers::fleet::FleetTx, FleetRx<T>), RunError> {
    let key = config
        .load_key()
        .map_err(|e| RunError::Fleet(e.to_string()))?;
    let link = FleetLink::bind(config, me, boot_epoch_now(), &key)
        .await
        .map_err(|e| RunError::Fleet(e.to_string()))?;
    Ok(link.split())
}

/// Least mission time between two counters records of one link, so a flood of refused datagrams
/// cannot flood the log.
const COUNTERS_INTERVAL_S: f64 = 1.0;

/// A receive loop: forwards each accepted payload to `out` and sends `link`'s counters to
/// `counters` when any datagram changed them, refused ones included (waiting for the next accepted
/// one would hide refusals after the last accepted datagram), at most every
/// [`COUNTERS_INTERVAL_S`]; a change held back is sent when the interval is up.
async fn forward_accepted<T: serde::de::DeserializeOwned>(
    mut rx: FleetRx<T>,
    clock: MissionClock,
    out: mpsc::Sender<T>,
    counters: mpsc::Sender<Telemetry>,
    link: &'static str,
) {
    let mut logged = rx.counters();
    let mut logged_t = f64::NEG_INFINITY;
    loop {
        let received = if rx.counters() != logged {
            // A change is held back: wait for a datagram only until it is due (recv is
            // cancel-safe: a datagram is judged only once it has been read).
            let due = clock.wall(logged_t + COUNTERS_INTERVAL_S - clock.now());
            tokio::time::timeout(due, rx.recv_one(|| clock.now()))
                .await
                .ok()
        } else {
            Some(rx.recv_one(|| clock.now()).await)
        };
        let payload = match received {
            Some(Ok((_, Ok(a)))) => Some(a.datagram.payload),
            Some(Ok((from, Err(dropped)))) => {
                tracing::debug!(%from, %dropped, "{link} datagram dropped");
                None
            }
            Some(Err(e)) => {
                tracing::warn!(error = %e, "{link} receive failed");
                None
            }
            // Timed out: the held-back change is due.
            None => None,
        };
        if let Some(p) = payload {
            if out.send(p).await.is_err() {
                break;
            }
        }
        let now = rx.counters();
        if now != logged && clock.now() - logged_t >= COUNTERS_INTERVAL_S {
            if counters.send(counters_record(link, &now)).await.is_err() {
                break;
            }
            logged = now;
            logged_t = clock.now();
        }
    }
}

/// Runs vehicle `options.vehicle`'s mission until its duration ends or `shutdown` resolves;
/// then stops commanding and closes the log (with its index).
pub async fn run(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    options: RunOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<RunReport, RunError> {
    let scale = options.time_scale;
    if !(scale.is_finite() && scale > 0.0) {
        return Err(RunError::TimeScale(scale));
    }
    let ids: Vec<u32> = mission.vehicles.iter().map(|v| v.id).collect();
    exec.validate(&ids)?;
    let exec = exec.clone();
    let me = options.vehicle;
    let own = exec.vehicle(me)?.clone();
    let mut frontseat_config = own
        .frontseat
        .clone()
        .ok_or(crate::ExecutiveConfigError::NoFrontseat { id: me })?;
    let facts = mission
        .check()
        .map_err(|e| RunError::Mission(e.to_string()))?;
    let clock = MissionClock::new(options.epoch, scale);
    let t0 = clock.now();
    let mut core = ExecutiveCore::new(mission, &facts, &exec, me, t0)?;
    let duration = options.duration.unwrap_or(mission.duration);
    let dt = mission.control.dt;

    // Logger.
    let mut log_config = exec.log.clone();
    if let Some(dir) = &options.log_dir {
        log_config.dir = dir.clone();
    }
    log_config.flush_interval_s *= scale;
    let origin = exec.origin.map(|o| GeoOrigin {
        lat_deg: o.lat_deg,
        lon_deg: o.lon_deg,
        alt_m: o.alt_m,
    });
    let (log_tx, log_rx) = mpsc::channel::<LogMsg>(65_536);
    let logger = tokio::spawn(log_task(
        log_rx,
        log_config,
        me.to_string(),
        options.config_text.clone(),
        SystemTime::now(),
        origin,
        clock,
    ));
    let log = |t: f64, record: Telemetry| LogMsg::Record { t, record };
    let executive_event = |t: f64, message: String| {
        log(
            t,
            Telemetry::LogEvent(tm::LogEvent::new(t, LogLevel::Info, "executive", message)),
        )
    };
    let mut origin_sent = origin.is_some();
    let _ = log_tx
        .send(executive_event(
            t0,
            format!(
                "vehicle {me} starting; time scale {scale}, period {dt} s, duration {duration} s"
            ),
        ))
        .await;

    // Frontseat. A period runs on the answer to the poll, so the poll runs at the control period:
    // a slower poll would stretch the periods the gains and virtual peers assume.
    if frontseat_config.link.poll_period_s != dt {
        let _ = log_tx
            .send(executive_event(
                t0,
                format!(
                    "frontseat poll period {} s set to the control period {dt} s",
                    frontseat_config.link.poll_period_s
                ),
            ))
            .await;
        frontseat_config.link.poll_period_s = dt;
    }
    let mut frontseat =
        FrontseatClient::spawn(scale_frontseat(frontseat_config, scale), Instant::now());

    // Fleet link and target feed: their receive loops forward accepted payloads.
    let (peer_tx, mut peer_rx) = mpsc::channel::<FleetReport>(1024);
    let (feed_tx, mut feed_rx) = mpsc::channel::<FeedTargets>(16);
    let (counters_tx, mut counters_rx) = mpsc::channel::<Telemetry>(64);
    let mut fleet_tx = None;
    let mut receivers = Vec::new();
    if let Some(fc) = exec.fleet_link(me) {
        let (tx, rx) = bind_fleet::<FleetReport>(&fc, me).await?;
        fleet_tx = Some((tx, 1.0 / fc.rate_hz.max(1e-3)));
        receivers.push(tokio::spawn(forward_accepted(
            rx,
            clock,
            peer_tx,
            counters_tx.clone(),
            "fleet",
        )));
    }
    if let Some(fc) = &exec.target_feed {
        let (_tx, rx) = bind_fleet::<FeedTargets>(fc, me).await?;
        receivers.push(tokio::spawn(forward_accepted(
            rx,
            clock,
            feed_tx,
            counters_tx.clone(),
            "targets",
        )));
    }
    drop(counters_tx);

    // A period runs when the frontseat's answer to the poll (its `$OSI`) arrives, so the command
    // acts on the freshest data, but never sooner than 3/4 of a period after the last (the gains
    // are per period: a faster poll must not speed the loop up); the ticker runs one anyway when
    // no answer came for 1.5 periods.
    let period_wall = clock.wall(dt);
    let mut ticker = tokio::time::interval(period_wall / 4);
    ticker.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut last_period: Option<Instant> = None;
    let mut last_report_t = f64::NEG_INFINITY;
    let mut last_helm: Option<HelmAction> = None;
    let mut periods = 0u64;
    let mut overruns = 0u64;
    // Link time of the answer a period acted on, until the command it produced is written.
    let mut answer_t: Option<f64> = None;
    let mut pending_answer: Option<f64> = None;
    let mut latencies: Vec<f64> = Vec::new();
    tokio::pin!(shutdown);
    let end_reason;
    loop {
        let mut run_period = false;
        tokio::select! {
            _ = &mut shutdown => { end_reason = "shutdown requested"; break; }
            ev = frontseat.next_event() => {
                let Some(ev) = ev else { end_reason = "frontseat task ended"; break; };
                let now = clock.now();
                for r in core.on_frontseat(now, &ev) {
                    let _ = log_tx.send(log(now, r)).await;
                }
                if !origin_sent {
                    if let Some(frame) = core.frame() {
                        let o = frame.origin();
                        origin_sent = true;
                        let _ = log_tx.send(LogMsg::Origin(GeoOrigin { lat_deg: o.lat_deg, lon_deg: o.lon_deg, alt_m: o.alt_m })).await;
                    }
                }
                match &ev {
                    FrontseatEvent::Disconnected { .. } => last_helm = None,
                    FrontseatEvent::Osi { t, .. }
                        if last_period.is_none_or(|p| p.elapsed() >= period_wall * 3 / 4) =>
                    {
                        run_period = true;
                        answer_t = Some(*t);
                    }
                    FrontseatEvent::Line { t, direction: drivers::frontseat::Direction::Out, line }
                        if line.starts_with("$OMP") || line.starts_with("$OMS") =>
                    {
                        if let Some(a) = pending_answer.take() {
                            if latencies.len() < MAX_LATENCY_SAMPLES {
                                latencies.push(t - a);
                            }
                        }
                    }
                    _ => {}
                }
            }
            Some(report) = peer_rx.recv() => {
                let now = clock.now();
                for r in core.on_peer_report(now, report) {
                    let _ = log_tx.send(log(now, r)).await;
                }
            }
            Some(feed) = feed_rx.recv() => {
                let now = clock.now();
                for r in core.on_target_set(now, feed) {
                    let _ = log_tx.send(log(now, r)).await;
                }
            }
            Some(rec) = counters_rx.recv() => {
                let _ = log_tx.send(log(clock.now(), rec)).await;
            }
            _ = ticker.tick() => {
                if last_period.is_none_or(|p| p.elapsed() >= period_wall * 3 / 2) {
                    run_period = true;
                    answer_t = None;
                }
            }
        }
        if clock.now() - t0 >= duration {
            end_reason = "mission duration reached";
            break;
        }
        if !run_period {
            continue;
        }
        last_period = Some(Instant::now());
        let now = clock.now();
        let started = std::time::Instant::now();
        let mut period = core.period(now);
        let compute = started.elapsed();
        if compute > period_wall {
            overruns += 1;
        }
        periods += 1;
        for r in &mut period.records {
            if let Telemetry::ControlState(c) = r {
                c.compute_us = compute.as_secs_f64() * 1e6;
            }
        }
        if last_helm != Some(period.helm) {
            let sent = match period.helm {
                HelmAction::Hold(c) => frontseat.hold(c).await,
                HelmAction::Release => frontseat.release().await,
            };
            if sent.is_err() {
                end_reason = "frontseat task ended";
                break;
            }
            if matches!(period.helm, HelmAction::Hold(_)) {
                pending_answer = answer_t;
            }
            last_helm = Some(period.helm);
        }
        for r in period.records {
            let _ = log_tx.send(log(now, r)).await;
        }
        if let (Some((tx, report_period)), Some(report)) = (fleet_tx.as_mut(), period.report) {
            if now - last_report_t >= *report_period {
                last_report_t = now;
                if let Err(e) = tx.send(now, &report).await {
                    tracing::warn!(error = %e, "fleet report not sent");
                }
                let _ = log_tx
                    .send(log(now, peer_record(&report, tm::Direction::Tx, false)))
                    .await;
            }
        }
    }
    // Stop commanding first: the frontseat's own mission takes over.
    let end = clock.now();
    let _ = frontseat.release().await;
    let _ = log_tx
        .send(log(
            end,
            Telemetry::LogEvent(tm::LogEvent::new(
                end,
                LogLevel::Info,
                "executive",
                format!("stopping: {end_reason}; commanding released after {periods} periods"),
            )),
        ))
        .await;
    // Let the release go out, then drain what the link still reports.
    let drain_until = tokio::time::Instant::now() + Duration::from_millis(200);
    while let Ok(Some(ev)) = tokio::time::timeout_at(drain_until, frontseat.next_event()).await {
        let now = clock.now();
        for r in core.on_frontseat(now, &ev) {
            let _ = log_tx.send(log(now, r)).await;
        }
    }
    frontseat.shutdown().await;
    for r in receivers {
        r.abort();
    }
    drop(log_tx);
    let summary = logger
        .await
        .map_err(|e| RunError::Mission(format!("log task failed: {e}")))??;
    Ok(RunReport {
        log: summary,
        periods,
        end_time: end,
        overruns,
        answer_to_command_s: latencies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::fleet::{FleetKey, Sender};

    const KEY: &[u8] = b"run-test-key-0123456789abcdef0123456789";

    /// A target feed on loopback running `forward_accepted` at time scale 10 (its 1 s counters
    /// interval is 0.1 s of wall time).
    struct Forwarder {
        address: std::net::SocketAddr,
        out_rx: mpsc::Receiver<FeedTargets>,
        counters_rx: mpsc::Receiver<Telemetry>,
        clock: MissionClock,
        task: tokio::task::JoinHandle<()>,
    }

    async fn forwarder(key: &FleetKey) -> Forwarder {
        let config: FleetConfig = toml::from_str(
            "bind = \"127.0.0.1:0\"\nrate_hz = 1.0\nkey_env = \"UNUSED\"\nmax_age_s = 1000.0\n",
        )
        .unwrap();
        let link = FleetLink::bind(&config, 0, 1, key).await.unwrap();
        let address = link.local_addr().unwrap();
        let (_tx, rx) = link.split::<FeedTargets>();
        let (out_tx, out_rx) = mpsc::channel(4);
        let (counters_tx, counters_rx) = mpsc::channel(64);
        let clock = MissionClock::new(SystemTime::now(), 10.0);
        let task = tokio::spawn(forward_accepted(rx, clock, out_tx, counters_tx, "targets"));
        Forwarder {
            address,
            out_rx,
            counters_rx,
            clock,
            task,
        }
    }

    /// A refused datagram after the last accepted one reaches the counters channel (within the
    /// interval) though no datagram follows it; the accepted payload is forwarded.
    #[tokio::test]
    async fn refusals_after_the_last_accepted_datagram_are_reported() {
        let key = FleetKey::new(KEY.to_vec()).unwrap();
        let Forwarder {
            address,
            mut out_rx,
            mut counters_rx,
            clock,
            task,
        } = forwarder(&key).await;

        let socket = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let payload = FeedTargets {
            t: 0.0,
            targets: vec![mission::targets::Target::at(45.0, 30.0)],
        };
        let mut shore = Sender::new(100, 1, &key);
        let good = shore.encode(clock.now(), &payload).unwrap();
        let other = FleetKey::new(b"another-key-0123456789abcdef0123456789".to_vec()).unwrap();
        let forged = Sender::new(100, 1, &other)
            .encode(clock.now(), &payload)
            .unwrap();
        let within = Duration::from_secs(5);
        let counts = |r: Telemetry| match r {
            Telemetry::LinkCounters(c) => (c.link, c.counts["accepted"], c.counts["forged"]),
            other => panic!("not a counters record: {other:?}"),
        };

        socket.send_to(&good, address).await.unwrap();
        let got = tokio::time::timeout(within, out_rx.recv()).await.unwrap();
        assert_eq!(got, Some(payload));
        let r = tokio::time::timeout(within, counters_rx.recv())
            .await
            .unwrap();
        assert_eq!(counts(r.unwrap()), ("targets".to_string(), 1, 0));

        socket.send_to(&forged, address).await.unwrap();
        let r = tokio::time::timeout(within, counters_rx.recv())
            .await
            .unwrap();
        assert_eq!(counts(r.unwrap()), ("targets".to_string(), 1, 1));
        task.abort();
    }

    /// A flood of refused datagrams is logged at most every COUNTERS_INTERVAL_S, and the last
    /// change is logged when the interval is up even though no datagram follows it.
    #[tokio::test]
    async fn a_flood_of_refusals_is_logged_at_most_every_interval_and_in_full() {
        let Forwarder {
            address,
            mut counters_rx,
            clock,
            task,
            ..
        } = forwarder(&FleetKey::new(KEY.to_vec()).unwrap()).await;

        let socket = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let other = FleetKey::new(b"another-key-0123456789abcdef0123456789".to_vec()).unwrap();
        let mut forger = Sender::new(100, 1, &other);
        let payload = FeedTargets {
            t: 0.0,
            targets: vec![],
        };
        let flood = 50u64;
        for _ in 0..flood {
            let bytes = forger.encode(clock.now(), &payload).unwrap();
            socket.send_to(&bytes, address).await.unwrap();
        }
        let mut forged = Vec::new();
        while let Ok(Some(Telemetry::LinkCounters(c))) =
            tokio::time::timeout(Duration::from_millis(500), counters_rx.recv()).await
        {
            forged.push(c.counts["forged"]);
            if c.counts["forged"] == flood {
                break;
            }
        }
        task.abort();
        assert_eq!(forged.last(), Some(&flood), "{forged:?}");
        // 50 datagrams in a few ms of wall time: the first and the held-back rest, or one
        // more record if the flood spans an interval on a loaded machine.
        assert!(
            forged.len() <= 3,
            "{} records for {flood}: {forged:?}",
            forged.len()
        );
    }
}
