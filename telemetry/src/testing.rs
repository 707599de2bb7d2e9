//! Test support (feature `test-support`): the one way tests and benches write synthetic circum
//! logs. A fixed run (start, origin, config), writers with test settings, record builders, a
//! stream that cycles through every record type, and a vehicle circling a target at the origin.
//! Written with the real writer, so the files are what the executive writes.

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};
use std::time::{Duration, UNIX_EPOCH};

use crate::record::*;
use crate::write::{Geodetic, LogCompression, LogConfig, LogSummary, LogWriter, RunInfo};
use estimation::heading::wrap_pi;

/// 2026-12-13T14:15:00Z.
pub const START_UNIX_S: u64 = 20_800 * 86_400 + 51_300;

/// The config stored by [`run_info`]: enough for the reader, not a mission.
pub const CONFIG_TOML: &str = "[mission]\nname = \"test\"\nr_des = 20.0\n";

pub const ORIGIN: Geodetic = Geodetic {
    lat_deg: 41.5249,
    lon_deg: -70.6712,
    alt_m: 0.0,
};

/// The run of `vehicle`, storing [`CONFIG_TOML`].
pub fn run_info(vehicle: &str) -> RunInfo {
    run_info_with(vehicle, CONFIG_TOML)
}

/// The run of `vehicle`, storing `config_toml`.
pub fn run_info_with(vehicle: &str, config_toml: &str) -> RunInfo {
    RunInfo {
        vehicle: vehicle.into(),
        start: UNIX_EPOCH + Duration::from_secs(START_UNIX_S),
        config_toml: config_toml.into(),
        origin: ORIGIN,
        run_id: "test-run".into(),
    }
}

/// Writer settings for tests: in `dir`, no fsync.
pub fn config(dir: &Path, compression: LogCompression) -> LogConfig {
    LogConfig {
        dir: dir.to_path_buf(),
        sync: false,
        compression,
        ..LogConfig::default()
    }
}

/// An uncompressed writer for `vehicle` in `dir` storing `config_toml`, closing chunks at
/// `chunk_bytes`.
pub fn writer(dir: &Path, vehicle: &str, config_toml: &str, chunk_bytes: u64) -> LogWriter {
    let cfg = LogConfig {
        chunk_bytes,
        ..config(dir, LogCompression::None)
    };
    LogWriter::create(cfg, run_info_with(vehicle, config_toml)).expect("create log")
}

/// Finishes a writer that wrote one file; returns it.
pub fn finish_one(w: LogWriter) -> PathBuf {
    let summary = w.finish().expect("finish log");
    assert_eq!(summary.files.len(), 1, "{:?}", summary.files);
    summary.files[0].clone()
}

/// A control state of a vehicle circling target 0 at 0.5 m/s.
pub fn control(t: f64, state: MissionState, order: Option<u32>) -> ControlState {
    ControlState {
        t,
        state,
        target_index: Some(0),
        rho: None,
        beta: None,
        gamma: None,
        e: None,
        v: 0.5,
        omega: 0.0,
        order_index: order,
        e_next: None,
        cluster: None,
        guard: None,
        compute_us: 1.0,
    }
}

pub fn heading(t: f64, yaw: f64) -> CompassHeading {
    CompassHeading {
        t,
        compass_deg: 0.0,
        declination_deg: 0.0,
        yaw,
    }
}

/// One still target at the origin, from the config.
pub fn targets_at_origin(t: f64) -> TargetSet {
    let still = TargetPoint {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        v: 0.0,
        omega: 0.0,
    };
    TargetSet::new(t, TargetOrigin::Config, [still])
}

/// A circling peer's report, received.
pub fn peer(t: f64, id: u32, x: f64, y: f64, order: u32) -> PeerReport {
    PeerReport {
        direction: Direction::Rx,
        id,
        t,
        x,
        y,
        yaw: 0.0,
        v: 0.5,
        omega: 0.0,
        order_index: Some(order),
        cluster: None,
        state: MissionState::Circumnavigate,
        simulated: true,
    }
}

/// Clockwise circle of radius `r` about the origin at `w` rad/s, phase `phi0` at t = 0:
/// (x, y, yaw tangent to the circle).
pub fn circle(r: f64, w: f64, phi0: f64, t: f64) -> (f64, f64, f64) {
    let phi = phi0 - w * t;
    (r * phi.cos(), r * phi.sin(), wrap_pi(phi - FRAC_PI_2))
}

/// One vehicle on a circle about a target at the origin: the target set once, a control state
/// each second, a heading at 4 Hz, a fix at 1 Hz (logged 0.3 s late, as a GPS lags). `leader`
/// adds peer reports of a vehicle ahead of it by `lead_phase` on the same circle.
pub struct CircleRun {
    pub vehicle: &'static str,
    pub order: u32,
    pub radius: f64,
    pub phi0: f64,
    pub w: f64,
    pub seconds: usize,
    /// (id, lead_phase) of the vehicle ahead.
    pub leader: Option<(u32, f64)>,
}

impl CircleRun {
    /// Writes the run to a new log in `dir`; `fix` makes the GPS fix valid at `t` at ENU (x, y)
    /// (the caller owns geodesy).
    pub fn write(
        &self,
        dir: &Path,
        config_toml: &str,
        chunk_bytes: u64,
        fix: impl Fn(f64, f64, f64) -> LocationFix,
    ) -> PathBuf {
        self.write_in_run(dir, config_toml, chunk_bytes, "test-run", fix)
    }

    /// [`CircleRun::write`] with the run id `run_id` in the log's metadata.
    pub fn write_in_run(
        &self,
        dir: &Path,
        config_toml: &str,
        chunk_bytes: u64,
        run_id: &str,
        fix: impl Fn(f64, f64, f64) -> LocationFix,
    ) -> PathBuf {
        let cfg = LogConfig {
            chunk_bytes,
            ..config(dir, LogCompression::None)
        };
        let run = RunInfo {
            run_id: run_id.into(),
            ..run_info_with(self.vehicle, config_toml)
        };
        let mut w = LogWriter::create(cfg, run).expect("create log");
        w.write(0.0, 0.0, &targets_at_origin(0.0)).unwrap();
        let circling = MissionState::Circumnavigate;
        for k in 0..self.seconds * 4 {
            let t = k as f64 * 0.25;
            let (x, y, yaw) = circle(self.radius, self.w, self.phi0, t);
            if k.is_multiple_of(4) {
                w.write(t, t, &control(t, circling, Some(self.order)))
                    .unwrap();
                if let Some((id, lead)) = self.leader {
                    let (px, py, _) = circle(self.radius, self.w, self.phi0 - lead, t);
                    w.write(t, t, &peer(t, id, px, py, self.order - 1)).unwrap();
                }
            }
            w.write(t, t, &heading(t, yaw)).unwrap();
            if k % 4 == 2 {
                // the fix valid at t, received 0.3 s later
                w.write(t + 0.3, t, &fix(t, x, y)).unwrap();
            }
        }
        if let Some((id, lead)) = self.leader {
            // one report past the last fix, so every fix lies between two (none is held)
            let t = self.seconds as f64;
            let (px, py, _) = circle(self.radius, self.w, self.phi0 - lead, t);
            w.write(t, t, &peer(t, id, px, py, self.order - 1)).unwrap();
        }
        finish_one(w)
    }
}

/// A vehicle circling the origin clockwise at `w` rad/s whose radius, heading error and lag
/// behind its predecessor each take one value before `switch_s` and another after, so the signed
/// and the absolute averages differ in a known way. Per second: a control state, a fix (valid at
/// n + 0.5, logged 0.3 s late) and the predecessor's report valid at the fix's own time; headings
/// at 4 Hz, so each fix has a heading of its own time. Pairs are (before, after) `switch_s`.
pub struct SteppedCircleRun {
    pub vehicle: &'static str,
    pub order: u32,
    /// The predecessor's id (its order is `order - 1`).
    pub leader: u32,
    pub phi0: f64,
    pub w: f64,
    pub seconds: usize,
    pub switch_s: f64,
    /// The vehicle's distance from the target (m).
    pub radius: [f64; 2],
    /// beta = theta_des - theta (rad), clockwise.
    pub beta: [f64; 2],
    /// How far the predecessor is ahead along the motion (rad): our gamma.
    pub lead: [f64; 2],
}

impl SteppedCircleRun {
    fn pick(&self, t: f64, pair: [f64; 2]) -> f64 {
        if t < self.switch_s {
            pair[0]
        } else {
            pair[1]
        }
    }

    /// Writes the run to a new log in `dir`; `fix` makes the GPS fix valid at `t` at ENU (x, y).
    pub fn write(
        &self,
        dir: &Path,
        config_toml: &str,
        fix: impl Fn(f64, f64, f64) -> LocationFix,
    ) -> PathBuf {
        let mut w = writer(dir, self.vehicle, config_toml, 64 * 1024);
        w.write(0.0, 0.0, &targets_at_origin(0.0)).unwrap();
        let circling = MissionState::Circumnavigate;
        for k in 0..self.seconds * 4 {
            let t = k as f64 * 0.25;
            let (_, _, tangent) = circle(1.0, self.w, self.phi0, t);
            if k.is_multiple_of(4) {
                w.write(t, t, &control(t, circling, Some(self.order)))
                    .unwrap();
            }
            let yaw = wrap_pi(tangent - self.pick(t, self.beta));
            w.write(t, t, &heading(t, yaw)).unwrap();
            if k % 4 == 2 {
                let (x, y, _) = circle(self.pick(t, self.radius), self.w, self.phi0, t);
                let lead = self.pick(t, self.lead);
                let (px, py, _) = circle(1.0, self.w, self.phi0 - lead, t);
                let report = peer(t, self.leader, px, py, self.order - 1);
                w.write(t + 0.3, t, &fix(t, x, y)).unwrap();
                w.write(t + 0.3, t, &report).unwrap();
            }
        }
        finish_one(w)
    }
}

/// A value with few significant digits, so JSON gives back the very same f64.
pub fn q(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The i-th record of a stream that cycles through every record type, at time t.
// A table (one example record per kind), long by nature: kept whole, not split.
pub fn record(i: usize, t: f64) -> Telemetry {
    let a = q((i as f64 * 0.37).sin() * 50.0);
    let b = q((i as f64 * 0.11).cos() * 50.0);
    // by cycle of the record kinds, so each kind comes both ways
    let dir = if (i / 23).is_multiple_of(2) {
        Direction::Rx
    } else {
        Direction::Tx
    };
    match i % 23 {
        0 => Telemetry::FrontseatSentence(FrontseatSentence {
            direction: dir,
            text: format!("$OSI,8080808080,N,{i},41.5,-70.6*{:02X}", i % 256),
        }),
        1 => Telemetry::LocationFix(LocationFix::new(t, 41.5 + a * 1e-5, -70.6 + b * 1e-5, 0.0)),
        2 => Telemetry::EnuFix(EnuFix {
            t,
            x: a,
            y: b,
            z: 0.0,
            source: "osi".into(),
            accepted: !i.is_multiple_of(7),
        }),
        3 => Telemetry::CompassHeading(CompassHeading {
            t,
            compass_deg: q((a + 50.0) * 3.6),
            declination_deg: -14.5,
            yaw: q(a / 20.0),
        }),
        4 => Telemetry::PoseInFrame(PoseInFrame {
            timestamp: Timestamp::from_secs(t),
            frame_id: "enu".into(),
            pose: Pose3 {
                position: Vector3 { x: a, y: b, z: 0.0 },
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.6,
                    w: 0.8,
                },
            },
        }),
        5 => Telemetry::MotionEstimate(MotionEstimate {
            t,
            v: 1.5,
            omega: q(a / 1000.0),
            covariance: (i.is_multiple_of(3)).then(|| (0..25).map(|k| k as f64 * 0.5).collect()),
            current_mps: [0.05, q(b / 1000.0)],
            estimator: "kalman".into(),
            fix_latency_s: None,
            fixes_rejected: (i % 4) as u64,
        }),
        6 => Telemetry::ControlState(ControlState {
            target_index: Some(1),
            rho: Some(q(a / 10.0)),
            beta: Some(q(b / 100.0)),
            gamma: (i.is_multiple_of(4)).then_some(0.25),
            v: 1.5,
            omega: -0.05,
            compute_us: 37.5,
            guard: (i.is_multiple_of(3)).then_some(Guard::CosBeta),
            ..control(t, MissionState::Circumnavigate, Some(2))
        }),
        7 => Telemetry::Command(Command {
            t,
            kind: CommandKind::Omp,
            v: 1.5,
            omega: -0.05,
            omp: Some(ActuatorBytes {
                yaw_top: 120,
                yaw_bottom: 136,
                pitch_left: 128,
                pitch_right: 128,
                motor: (i % 256) as u8,
            }),
            oms: None,
            timeout_s: Some(2.0),
        }),
        8 => Telemetry::PeerReport(PeerReport {
            direction: dir,
            yaw: 0.5,
            v: 1.4,
            omega: 0.07,
            state: MissionState::Wait,
            simulated: i.is_multiple_of(5),
            ..peer(t, (i % 3) as u32, a, b, (i % 3) as u32)
        }),
        9 => Telemetry::TargetSet(TargetSet::new(
            t,
            TargetOrigin::Config,
            (0..(i % 4)).map(|k| TargetPoint {
                x: k as f64,
                y: a,
                theta: 0.0,
                v: 0.1,
                omega: 0.0,
            }),
        )),
        10 => Telemetry::LinkState(LinkState {
            link: "frontseat".into(),
            state: "connected".into(),
            previous: Some("connecting".into()),
            detail: format!("after {i} tries"),
        }),
        11 => Telemetry::LinkCounters(LinkCounters {
            link: "fleet".into(),
            counts: BTreeMap::from([
                ("accepted".to_string(), i as u64),
                ("forged".to_string(), 1),
            ]),
        }),
        12 => Telemetry::LogEvent(
            LogEvent::new(
                t,
                LogLevel::Warning,
                "safety",
                "test_event",
                format!("event {i}"),
            )
            .with("i", i as f64),
        ),
        13 => Telemetry::Truth(Truth {
            t,
            vehicle: "auv1".into(),
            x: a,
            y: b,
            yaw: 0.1,
            v: 1.5,
            omega: 0.0,
            actuators: None,
        }),
        15 => Telemetry::ReceiverLine(ReceiverLine {
            t,
            text: format!("$CRDET,000014.00,010126,4711,{:.1},,26.7*6D", (i % 18) * 10),
            error: (i.is_multiple_of(3)).then(|| "bad checksum".to_string()),
        }),
        16 => Telemetry::TagDetection(TagDetection {
            t,
            vehicle: (i % 3) as u32,
            origin: if i.is_multiple_of(2) {
                DetectionOrigin::Own
            } else {
                DetectionOrigin::Peer
            },
            tag: 4711,
            observer_x: a,
            observer_y: b,
            observer_yaw: 0.5,
            bearing: q((a + 50.0) / 40.0),
            range: (i.is_multiple_of(4)).then_some(30.5),
            outcome: "updated".into(),
        }),
        17 => Telemetry::TrackerEstimate(TrackerEstimate(LocationFix::new(
            t,
            41.5 + b * 1e-5,
            -70.6 + a * 1e-5,
            0.0,
        ))),
        18 => Telemetry::TrackerState(TrackerState {
            t,
            status: "tracking".into(),
            detail: String::new(),
            mean: Some([a, b]),
            covariance: Some([4.0, 0.5, 0.5, 9.0]),
            ess: Some(q(a.abs() * 10.0)),
            particles: 1000,
            applied: i as u64,
            refused: 1,
            keep_clear: (i.is_multiple_of(2)).then_some(TrackerKeepClear {
                region_m: q(a.abs() + 3.0),
                mass: 0.95,
                credible_m: 3.0,
                since_detection_s: q(b.abs()),
                reach_m: q(a.abs()),
                widen_m: 0.0,
            }),
            consistency: (i.is_multiple_of(3)).then_some(TrackerConsistency {
                consistent: i.is_multiple_of(2),
                nis_mean: q(b.abs()),
                window: 20,
                lower: 0.5,
                upper: 1.75,
                inflation: 1.0,
            }),
        }),
        19 => Telemetry::PointCloud(PointCloud::from_xy(
            t,
            "enu",
            (0..(i % 5)).map(|k| [k as f64, a]),
        )),
        20 => Telemetry::AnimalTruth(AnimalTruth {
            t,
            animal: "animal1".into(),
            x: a,
            y: b,
            heading: 0.3,
            speed: 0.25,
        }),
        21 => Telemetry::Condition(Condition {
            t,
            source: "safety".into(),
            kind: "standoff".into(),
            raised: i.is_multiple_of(2),
            numbers: BTreeMap::from([("distance_m".to_string(), a), ("min_m".to_string(), 10.0)]),
            text: format!("standoff: {a:.1} m from target 0 < 10 m"),
        }),
        22 => Telemetry::FrontseatState(FrontseatState {
            t,
            mode: "Normal".into(),
            accepts_commands: true,
            fault: None,
            power_fault: i
                .is_multiple_of(3)
                .then(|| "leak ($OPI leak flag 1)".into()),
            battery_percent: Some(q(80.0 + a / 10.0)),
            leak: Some(i.is_multiple_of(3)),
        }),
        _ => Telemetry::EnuFix(EnuFix {
            t,
            x: b,
            y: a,
            z: 0.0,
            source: "sim".into(),
            accepted: true,
        }),
    }
}

/// One record as written.
#[derive(Debug, Clone, PartialEq)]
pub struct Written {
    pub topic: &'static str,
    pub log_time: u64,
    pub publish_time: u64,
    pub json: Vec<u8>,
    pub record: Telemetry,
}

/// Writes `n` records of the [`record`] stream from index `first`, every `dt` s from t = 10 s
/// (publish time 1 ms earlier), timer-flushing as it goes; `finish` or not.
pub fn write_records(writer: &mut LogWriter, n: usize, dt: f64, first: usize) -> Vec<Written> {
    let mut out = Vec::with_capacity(n);
    for i in first..first + n {
        let t = q(10.0 + i as f64 * dt);
        let rec = record(i, t);
        writer.write_telemetry(t, t - 0.001, &rec).expect("write");
        writer.maybe_flush(t).expect("flush");
        out.push(Written {
            topic: rec.topic(),
            log_time: secs_to_ns(t),
            publish_time: secs_to_ns(t - 0.001),
            json: json_of(&rec),
            record: rec,
        });
    }
    out
}

/// The JSON the writer logs for a record.
pub fn json_of(rec: &Telemetry) -> Vec<u8> {
    match rec {
        Telemetry::FrontseatSentence(r) => serde_json::to_vec(r),
        Telemetry::LocationFix(r) => serde_json::to_vec(r),
        Telemetry::EnuFix(r) => serde_json::to_vec(r),
        Telemetry::CompassHeading(r) => serde_json::to_vec(r),
        Telemetry::PoseInFrame(r) => serde_json::to_vec(r),
        Telemetry::MotionEstimate(r) => serde_json::to_vec(r),
        Telemetry::ControlState(r) => serde_json::to_vec(r),
        Telemetry::Command(r) => serde_json::to_vec(r),
        Telemetry::PeerReport(r) => serde_json::to_vec(r),
        Telemetry::TargetSet(r) => serde_json::to_vec(r),
        Telemetry::LinkState(r) => serde_json::to_vec(r),
        Telemetry::LinkCounters(r) => serde_json::to_vec(r),
        Telemetry::LogEvent(r) => serde_json::to_vec(r),
        Telemetry::Condition(r) => serde_json::to_vec(r),
        Telemetry::FrontseatState(r) => serde_json::to_vec(r),
        Telemetry::Truth(r) => serde_json::to_vec(r),
        Telemetry::ReceiverLine(r) => serde_json::to_vec(r),
        Telemetry::TagDetection(r) => serde_json::to_vec(r),
        Telemetry::TrackerEstimate(r) => serde_json::to_vec(r),
        Telemetry::TrackerState(r) => serde_json::to_vec(r),
        Telemetry::PointCloud(r) => serde_json::to_vec(r),
        Telemetry::AnimalTruth(r) => serde_json::to_vec(r),
    }
    .expect("serialize")
}

/// A finished log of `n` records of the [`record`] stream.
pub fn write_log(cfg: LogConfig, vehicle: &str, n: usize, dt: f64) -> (LogSummary, Vec<Written>) {
    let mut writer = LogWriter::create(cfg, run_info(vehicle)).expect("create");
    let written = write_records(&mut writer, n, dt, 0);
    (writer.finish().expect("finish"), written)
}
