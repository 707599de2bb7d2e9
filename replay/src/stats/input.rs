//! From logs to engine inputs: each log's stored config gives the vehicle's parameters, its
//! records become [`Input`]s (fixes to ENU through the stored origin), and [`stats_from_logs`]
//! streams several logs, merged by log time in the reader, through the [`StatsEngine`].

use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};

use mission::targets::Target;
use telemetry::{Direction, MissionState, Telemetry};

use super::engine::{Input, StatsEngine, StatsOptions, VehicleParams, VehicleStats};

/// Why a log cannot give statistics.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error("{log}: no mission config stored in the log (the mission.toml attachment): R_des is unknown")]
    NoConfig { log: String },
    #[error("{log}: the stored mission config does not parse: {message}")]
    BadConfig { log: String, message: String },
    #[error(transparent)]
    Read(#[from] telemetry::read::ReadError),
    #[error("--name given {names} times for {logs} logs: give it once, or once per log")]
    Names { names: usize, logs: usize },
    #[error("{log}: the stored ENU origin is unusable: {source}")]
    BadOrigin {
        log: String,
        source: estimation::geodesy::GeodesyError,
    },
    #[error("{log} is given twice (as {first}): its samples would count twice")]
    Duplicate { log: String, first: String },
    #[error("{log} is a ground-truth log (vehicle {vehicle:?}, written by the simulator), not an executive's: give it to `replay truth` or the demo, and give `replay stats` the executive's logs")]
    GroundTruth { log: String, vehicle: String },
}

/// The vehicle's parameters from its log's stored mission config. The vehicle is found in the
/// config by id: the log's vehicle name equal to the id, or ending in it ("iver-2" is id 2).
/// Delta gamma_des is `formation.phase_offset`, else 2 pi / n (one cluster of all n vehicles).
pub fn vehicle_params(
    log: &str,
    vehicle: &str,
    config_toml: Option<&str>,
) -> Result<VehicleParams, StatsError> {
    let text = config_toml.ok_or_else(|| StatsError::NoConfig { log: log.into() })?;
    let config =
        mission::config::MissionConfig::from_toml_str(text).map_err(|e| StatsError::BadConfig {
            log: log.into(),
            message: e.to_string(),
        })?;
    let digits: String = vehicle
        .chars()
        .rev()
        .take_while(char::is_ascii_digit)
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    let index = config
        .vehicles
        .iter()
        .position(|v| v.id.to_string() == vehicle || digits.parse() == Ok(v.id))
        .or((config.vehicles.len() == 1).then_some(0));
    let r_des = match index {
        Some(i) => config.vehicle_radius(i),
        None => config.formation.radius,
    };
    let n = config.vehicles.len().max(1) as f64;
    Ok(VehicleParams {
        name: vehicle.to_string(),
        r_des,
        delta_gamma_des: config
            .formation
            .phase_offset
            .unwrap_or(std::f64::consts::TAU / n),
        direction: config.formation.direction,
    })
}

/// Turns logged telemetry into stats inputs: GPS fixes to ENU with the log's stored origin (or,
/// without one, the executive's own /gps/enu fixes), compass yaw, target sets, control states, and
/// peer reports received (/fleet/rx; our own /fleet/tx reports are not neighbours).
///
/// Only the fixes the executive accepted count, as on the /gps/enu path: a `/gps/fix` waits for
/// the `/gps/enu` record of the same time, which says whether the estimator took it. A fix with
/// no such record (a log from before they were paired) counts when the next fix comes, or at
/// [`Converter::flush`].
#[derive(Debug, Clone)]
pub struct Converter {
    frame: Option<estimation::geodesy::LocalFrame>,
    /// A `/gps/fix` converted through the stored origin, waiting for its `/gps/enu` verdict.
    pending_fix: Option<Input>,
}

impl Converter {
    /// `origin` is the log's stored (lat_deg, lon_deg, alt_m).
    pub fn new(log: &str, origin: Option<(f64, f64, f64)>) -> Result<Self, StatsError> {
        let frame = origin
            .map(|(lat, lon, alt)| {
                estimation::geodesy::LocalFrame::new(estimation::geodesy::Geodetic::new(
                    lat, lon, alt,
                ))
            })
            .transpose()
            .map_err(|source| StatsError::BadOrigin {
                log: log.into(),
                source,
            })?;
        Ok(Converter {
            frame,
            pending_fix: None,
        })
    }

    /// The fix still waiting for its verdict at the end of the log, if any.
    pub fn flush(&mut self) -> Option<Input> {
        self.pending_fix.take()
    }

    /// True if fixes come from lat/lon through the stored origin.
    pub fn has_origin(&self) -> bool {
        self.frame.is_some()
    }

    /// The stats input a record gives, if any.
    pub fn input(&mut self, record: &Telemetry) -> Option<Input> {
        match record {
            Telemetry::LocationFix(fix) => self.location_fix(
                fix.timestamp.as_secs(),
                fix.latitude,
                fix.longitude,
                fix.altitude,
            ),
            Telemetry::EnuFix(fix) => self.enu_fix(fix.t, fix.x, fix.y, fix.accepted),
            Telemetry::CompassHeading(h) => heading(h.t, h.yaw),
            Telemetry::TargetSet(set) => targets(set.t, &set.targets),
            Telemetry::ControlState(c) => control(c.t, c.state, c.order_index, c.cluster),
            Telemetry::PeerReport(p) => peer(
                p.direction,
                p.t,
                || p.id.to_string(),
                p.x,
                p.y,
                p.order_index,
                p.cluster,
            ),
            _ => None,
        }
    }

    /// The stats input of a message on one of [`STATS_TOPICS`], decoded from its JSON with only
    /// the fields the statistics read (borrowed where they are text): the same input as
    /// [`Converter::input`] on the full record gives. A message on another topic gives none.
    pub fn decode_input(
        &mut self,
        topic: &str,
        json: &[u8],
    ) -> Result<Option<Input>, serde_json::Error> {
        use lean::*;
        use serde::de::Error as _;
        // one UTF-8 check of the whole message, not one per key and string
        let text = std::str::from_utf8(json).map_err(serde_json::Error::custom)?;
        Ok(match topic {
            telemetry::TOPIC_GPS_FIX => {
                let f: Fix = serde_json::from_str(text)?;
                self.location_fix(f.timestamp.as_secs(), f.latitude, f.longitude, f.altitude)
            }
            telemetry::TOPIC_GPS_ENU => {
                let f: EnuFix = serde_json::from_str(text)?;
                self.enu_fix(f.t, f.x, f.y, f.accepted)
            }
            telemetry::TOPIC_COMPASS => {
                let h: Heading = serde_json::from_str(text)?;
                heading(h.t, h.yaw)
            }
            telemetry::TOPIC_TARGETS => {
                let set: Targets = serde_json::from_str(text)?;
                targets(set.t, &set.targets)
            }
            telemetry::TOPIC_CONTROL => {
                let c: Control = serde_json::from_str(text)?;
                control(c.t, c.state, c.order_index, c.cluster)
            }
            telemetry::TOPIC_FLEET_RX => {
                let p: Peer = serde_json::from_str(text)?;
                peer(
                    p.direction,
                    p.t,
                    || p.id.to_string(),
                    p.x,
                    p.y,
                    p.order_index,
                    p.cluster,
                )
            }
            _ => None,
        })
    }

    /// A `/gps/fix`: converted through the stored origin, it waits for its `/gps/enu` verdict.
    fn location_fix(&mut self, t: f64, lat: f64, lon: f64, alt: f64) -> Option<Input> {
        let frame = self.frame.as_ref()?;
        let geo = estimation::geodesy::Geodetic::new(lat, lon, alt);
        geo.validate().ok()?;
        let enu = frame.to_enu(&geo);
        let fix = Input::Fix {
            t,
            x: enu.e,
            y: enu.n,
        };
        self.pending_fix.replace(fix)
    }

    /// A `/gps/enu` record: the verdict on the pending fix with an origin, the fix itself
    /// without one.
    fn enu_fix(&mut self, t: f64, x: f64, y: f64, accepted: bool) -> Option<Input> {
        if self.frame.is_some() {
            let pending = self.pending_fix.take()?;
            return match pending {
                // Its verdict: counted only when the estimator took it.
                Input::Fix { t: fix_t, .. } if (fix_t - t).abs() < 1e-6 => {
                    accepted.then_some(pending)
                }
                // Not its verdict: the pending fix had none and counts.
                other => Some(other),
            };
        }
        (accepted && finite(&[t, x, y])).then_some(Input::Fix { t, x, y })
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn heading(t: f64, yaw: f64) -> Option<Input> {
    finite(&[t, yaw]).then_some(Input::Heading { t, yaw })
}

fn targets(t: f64, points: &[telemetry::TargetPoint]) -> Option<Input> {
    t.is_finite().then(|| Input::Targets {
        t,
        targets: points
            .iter()
            .filter(|p| finite(&[p.x, p.y, p.theta, p.v, p.omega]))
            .map(Target::from)
            .collect(),
    })
}

fn control(t: f64, state: MissionState, order: Option<u32>, cluster: Option<u32>) -> Option<Input> {
    t.is_finite().then(|| Input::Control {
        t,
        circumnavigating: state == MissionState::Circumnavigate,
        order: order.map(|o| o as usize),
        cluster,
    })
}

/// A peer report received (our own, sent, are not neighbours).
fn peer(
    direction: Direction,
    t: f64,
    name: impl FnOnce() -> String,
    x: f64,
    y: f64,
    order: Option<u32>,
    cluster: Option<u32>,
) -> Option<Input> {
    (direction == Direction::Rx && finite(&[t, x, y])).then(|| Input::Peer {
        t,
        name: name(),
        x,
        y,
        order: order.map(|o| o as usize),
        cluster,
    })
}

/// The fields of each record the statistics read; serde skips the others without building them.
mod lean {
    use serde::Deserialize;
    use telemetry::{Direction, MissionState, TargetPoint, Timestamp};

    #[derive(Deserialize)]
    pub struct Fix {
        pub timestamp: Timestamp,
        pub latitude: f64,
        pub longitude: f64,
        pub altitude: f64,
    }

    #[derive(Deserialize)]
    pub struct EnuFix {
        pub t: f64,
        pub x: f64,
        pub y: f64,
        pub accepted: bool,
    }

    #[derive(Deserialize)]
    pub struct Heading {
        pub t: f64,
        pub yaw: f64,
    }

    #[derive(Deserialize)]
    pub struct Targets {
        pub t: f64,
        pub targets: Vec<TargetPoint>,
    }

    #[derive(Deserialize)]
    pub struct Control {
        pub t: f64,
        pub state: MissionState,
        pub order_index: Option<u32>,
        #[serde(default)]
        pub cluster: Option<u32>,
    }

    #[derive(Deserialize)]
    pub struct Peer {
        pub direction: Direction,
        #[serde(deserialize_with = "telemetry::vehicle_id")]
        pub id: u32,
        pub t: f64,
        pub x: f64,
        pub y: f64,
        pub order_index: Option<u32>,
        #[serde(default)]
        pub cluster: Option<u32>,
    }
}

/// The topics [`Converter::input`] takes records from; [`stats_from_logs`] decodes no others
/// (/fleet/tx holds our own reports, never a neighbour's).
pub const STATS_TOPICS: [&str; 6] = [
    telemetry::TOPIC_GPS_FIX,
    telemetry::TOPIC_GPS_ENU,
    telemetry::TOPIC_COMPASS,
    telemetry::TOPIC_TARGETS,
    telemetry::TOPIC_CONTROL,
    telemetry::TOPIC_FLEET_RX,
];

/// What [`stats_from_logs`] found.
#[derive(Debug, Clone)]
pub struct LogsStats {
    /// The distinct run ids of the logs (more than one: logs of different runs were mixed).
    pub runs: Vec<String>,
    /// (test name, stats) per vehicle per test, in the order the logs were given.
    pub tests: Vec<(String, VehicleStats)>,
    /// Each log's read report (what was skipped).
    pub reports: Vec<telemetry::read::ReadReport>,
    /// Logs without a stored origin (their /gps/enu fixes were used).
    pub without_origin: Vec<String>,
    /// Messages on the topics the statistics read ([`STATS_TOPICS`]) whose fields the statistics
    /// use did not decode (fields they do not use are not looked at).
    pub undecodable: u64,
    /// Messages read.
    pub messages: u64,
}

fn file_stem(path: &std::path::Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Reads the logs (merged by log time, streaming) through the engine. `names` gives the test
/// name: none (each log's file name), one for all, or one per log. Parts of one vehicle's run
/// given together (same test and vehicle) make one entry. `progress` shows a bar on a terminal.
pub fn stats_from_logs<P: AsRef<std::path::Path>>(
    logs: &[P],
    names: &[String],
    options: StatsOptions,
    progress: bool,
) -> Result<LogsStats, StatsError> {
    let names = test_names(logs, names)?;
    let counter = std::sync::Arc::new(AtomicU64::new(0));
    let (readers, runs) = open_logs(logs, &counter)?;
    let mut engine = StatsEngine::new(options);
    let Slots {
        order,
        mut per_log,
        without_origin,
    } = add_vehicles(&mut engine, &readers, &names)?;
    let total: u64 = logs
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    let bar = if progress {
        progress_bar(total)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut merged = telemetry::read::MergedReader::new(readers)?;
    let (undecodable, messages) =
        push_messages(&mut merged, &mut per_log, &mut engine, &bar, &counter)?;
    bar.finish_and_clear();
    for (slot, converter) in &mut per_log {
        if let Some(fix) = converter.flush() {
            let t = match fix {
                Input::Fix { t, .. } => t,
                _ => 0.0,
            };
            engine.push(*slot, t, fix);
        }
    }
    let reports = merged
        .readers()
        .iter()
        .map(|r| r.report().clone())
        .collect();
    let stats = engine.finish();
    let tests = order
        .into_iter()
        .map(|(test, slot)| (test, stats[slot].clone()))
        .collect();
    Ok(LogsStats {
        runs,
        tests,
        reports,
        without_origin,
        undecodable,
        messages,
    })
}

/// A log open for reading.
type Reader = telemetry::read::LogReader<std::io::BufReader<std::fs::File>>;

/// Each log's test name: its file name, the one name given, or its own of one per log.
fn test_names<P: AsRef<std::path::Path>>(
    logs: &[P],
    names: &[String],
) -> Result<Vec<String>, StatsError> {
    Ok(match names.len() {
        0 => logs.iter().map(|p| file_stem(p.as_ref())).collect(),
        1 => vec![names[0].clone(); logs.len()],
        n if n == logs.len() => names.to_vec(),
        n => {
            return Err(StatsError::Names {
                names: n,
                logs: logs.len(),
            })
        }
    })
}

/// Opens every log (its bytes counted on `counter`) and the distinct run ids, refusing a log
/// given twice (by path or as a copy of the same run, vehicle and part) and a ground-truth log.
fn open_logs<P: AsRef<std::path::Path>>(
    logs: &[P],
    counter: &std::sync::Arc<AtomicU64>,
) -> Result<(Vec<Reader>, Vec<String>), StatsError> {
    let mut readers = Vec::with_capacity(logs.len());
    let mut seen: HashMap<std::path::PathBuf, String> = HashMap::new();
    let mut parts: HashMap<(String, String, u32), String> = HashMap::new();
    let mut runs: Vec<String> = Vec::new();
    for path in logs {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let canonical = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        if let Some(first) = seen.insert(canonical, shown.clone()) {
            return Err(StatsError::Duplicate { log: shown, first });
        }
        let reader = telemetry::read::LogReader::open(path)?.with_progress(counter.clone());
        let info = reader.info();
        if let Some(vehicle) = info.vehicle.as_ref().filter(|v| v.ends_with("-truth")) {
            return Err(StatsError::GroundTruth {
                log: shown,
                vehicle: vehicle.clone(),
            });
        }
        if let Some(run) = &info.run_id {
            // A copy of a file under another name: the same run, vehicle and part.
            let key = (
                run.clone(),
                info.vehicle.clone().unwrap_or_default(),
                info.part.unwrap_or(0),
            );
            if let Some(first) = parts.insert(key, shown.clone()) {
                return Err(StatsError::Duplicate { log: shown, first });
            }
            if !runs.contains(run) {
                runs.push(run.clone());
            }
        }
        readers.push(reader);
    }
    Ok((readers, runs))
}

/// Where each log's records go in the engine.
struct Slots {
    /// (test name, engine slot) per vehicle per test, in the order the logs were given.
    order: Vec<(String, usize)>,
    /// Each log's engine slot and converter, in the readers' order.
    per_log: Vec<(usize, Converter)>,
    /// Logs without a stored origin.
    without_origin: Vec<String>,
}

/// One engine vehicle per test and vehicle (parts of one run share it), with its parameters from
/// its first log's config.
fn add_vehicles(
    engine: &mut StatsEngine,
    readers: &[Reader],
    names: &[String],
) -> Result<Slots, StatsError> {
    let mut slots: HashMap<(String, String), usize> = HashMap::new();
    let mut order: Vec<(String, usize)> = Vec::new();
    let mut per_log = Vec::new();
    let mut without_origin = Vec::new();
    for (reader, test) in readers.iter().zip(names) {
        let info = reader.info();
        let vehicle = info
            .vehicle
            .clone()
            .unwrap_or_else(|| file_stem(std::path::Path::new(reader.name())));
        let origin = info
            .origin
            .as_ref()
            .map(|o| (o.lat_deg, o.lon_deg, o.alt_m));
        let converter = Converter::new(reader.name(), origin)?;
        if !converter.has_origin() {
            without_origin.push(reader.name().to_string());
        }
        let key = (test.clone(), vehicle.clone());
        let slot = match slots.get(&key) {
            Some(&slot) => slot,
            None => {
                let params = vehicle_params(reader.name(), &vehicle, info.config_toml.as_deref())?;
                let slot = engine.add_vehicle(params);
                slots.insert(key, slot);
                order.push((test.clone(), slot));
                slot
            }
        };
        per_log.push((slot, converter));
    }
    Ok(Slots {
        order,
        per_log,
        without_origin,
    })
}

/// Every message of the merged logs on [`STATS_TOPICS`] into the engine, the bar kept at the
/// bytes read; (undecodable, messages read).
fn push_messages(
    merged: &mut telemetry::read::MergedReader<std::io::BufReader<std::fs::File>>,
    per_log: &mut [(usize, Converter)],
    engine: &mut StatsEngine,
    bar: &indicatif::ProgressBar,
    counter: &AtomicU64,
) -> Result<(u64, u64), StatsError> {
    let (mut undecodable, mut messages) = (0u64, 0u64);
    while let Some((log, message)) = merged.next_view()? {
        messages += 1;
        if messages % 8192 == 0 {
            bar.set_position(counter.load(Ordering::Relaxed));
        }
        let Some((slot, converter)) = per_log.get_mut(log) else {
            continue;
        };
        if !STATS_TOPICS.contains(&&**message.topic) {
            continue;
        }
        match converter.decode_input(message.topic, message.data) {
            Ok(Some(input)) => engine.push(*slot, message.log_time_s(), input),
            Ok(None) => {}
            Err(_) => undecodable += 1,
        }
    }
    Ok((undecodable, messages))
}

/// A progress bar over `total_bytes` of logs on stderr, hidden when stderr is not a terminal.
pub fn progress_bar(total_bytes: u64) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(total_bytes);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {wide_bar} {bytes}/{total_bytes} ({bytes_per_sec}, eta {eta})",
    ) {
        bar.set_style(style);
    }
    bar
}

#[cfg(test)]
mod converter_tests {
    use super::*;
    use telemetry::{EnuFix, LocationFix};

    fn fix(t: f64) -> Telemetry {
        Telemetry::LocationFix(LocationFix::new(t, 40.0 + t * 1e-6, -74.0, 0.0))
    }

    fn verdict(t: f64, accepted: bool) -> Telemetry {
        Telemetry::EnuFix(EnuFix {
            t,
            x: 0.0,
            y: 0.0,
            z: 0.0,
            source: "gprmc".into(),
            accepted,
        })
    }

    fn fix_time(input: Option<Input>) -> Option<f64> {
        match input {
            Some(Input::Fix { t, .. }) => Some(t),
            _ => None,
        }
    }

    /// The same run through both paths: lat/lon through the stored origin, and the executive's
    /// own /gps/enu fixes. Every fifth fix is a 30 m outlier the estimator rejected; both paths
    /// leave them out and agree to a micrometre (rejected ones counted would move the mean rho
    /// by about 6 m).
    #[test]
    fn the_location_fix_and_the_enu_fix_paths_give_the_same_statistics() {
        use crate::stats::engine::{Direction, StatsEngine, StatsOptions, VehicleParams};
        let origin = (40.0, -74.0, 0.0);
        let frame = estimation::geodesy::LocalFrame::new(estimation::geodesy::Geodetic::new(
            origin.0, origin.1, origin.2,
        ))
        .unwrap();
        use telemetry::testing::{control, heading, targets_at_origin};
        let circling = control(0.0, MissionState::Circumnavigate, Some(0));
        let mut records = vec![
            (0.0, Telemetry::TargetSet(targets_at_origin(0.0))),
            (0.0, Telemetry::ControlState(circling)),
        ];
        for k in 0..100 {
            let t = 1.0 + k as f64;
            let phi = -0.06 * t;
            let rejected = k % 5 == 0;
            // 7 m from the target (rho = 1 m at R_des 8 m); the outliers 30 m further out
            let r = if rejected { 37.0 } else { 7.0 };
            let (x, y) = (r * phi.cos(), r * phi.sin());
            let yaw = phi - std::f64::consts::FRAC_PI_2;
            records.push((t, Telemetry::CompassHeading(heading(t, yaw))));
            let g = frame.to_geodetic(&estimation::geodesy::Enu { e: x, n: y, u: 0.0 });
            records.push((
                t,
                Telemetry::LocationFix(LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0)),
            ));
            let enu = EnuFix {
                t,
                x,
                y,
                z: 0.0,
                source: "gprmc".into(),
                accepted: !rejected,
            };
            records.push((t, Telemetry::EnuFix(enu)));
        }
        let stats = |origin: Option<(f64, f64, f64)>| {
            let mut converter = Converter::new("test", origin).unwrap();
            let mut engine = StatsEngine::new(StatsOptions::default());
            let v = engine.add_vehicle(VehicleParams {
                name: "iver-1".into(),
                r_des: 8.0,
                delta_gamma_des: std::f64::consts::PI,
                direction: Direction::Clockwise,
            });
            for (t, record) in &records {
                if let Some(input) = converter.input(record) {
                    engine.push(v, *t, input);
                }
            }
            if let Some(input) = converter.flush() {
                engine.push(v, 101.0, input);
            }
            engine.finish().remove(0)
        };
        let (through_origin, enu) = (stats(Some(origin)), stats(None));
        assert_eq!(through_origin.rho.count, 80);
        assert_eq!(enu.rho.count, 80);
        for (a, b) in [
            (through_origin.rho, enu.rho),
            (through_origin.beta, enu.beta),
        ] {
            assert!(
                (a.mean().unwrap() - b.mean().unwrap()).abs() < 1e-6,
                "{a:?} {b:?}"
            );
            let (sa, sb) = (a.std_population().unwrap(), b.std_population().unwrap());
            assert!((sa - sb).abs() < 1e-6, "{a:?} {b:?}");
        }
        assert!(
            (enu.rho.mean().unwrap() - 1.0).abs() < 1e-9,
            "{:?}",
            enu.rho
        );
    }

    #[test]
    fn with_an_origin_only_the_fixes_the_estimator_accepted_count() {
        let mut c = Converter::new("test", Some((40.0, -74.0, 0.0))).unwrap();
        // Accepted: counted at its verdict. Rejected: never.
        assert_eq!(fix_time(c.input(&fix(1.0))), None);
        assert_eq!(fix_time(c.input(&verdict(1.0, true))), Some(1.0));
        assert_eq!(fix_time(c.input(&fix(2.0))), None);
        assert_eq!(fix_time(c.input(&verdict(2.0, false))), None);
        // A fix without a verdict (an older log) counts when the next comes, or at the end.
        assert_eq!(fix_time(c.input(&fix(3.0))), None);
        assert_eq!(fix_time(c.input(&fix(4.0))), Some(3.0));
        assert_eq!(fix_time(c.flush()), Some(4.0));
        assert_eq!(fix_time(c.flush()), None);
    }
}
