//! Shared fixtures for the reader tests: a varied stream of telemetry records and a log of them.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, UNIX_EPOCH};

use telemetry::write::{GeoOrigin, LogCompression, LogConfig, LogSummary, LogWriter, RunInfo};
use telemetry::*;

/// 2026-12-13T14:15:00Z.
pub const START_UNIX_S: u64 = 20_800 * 86_400 + 51_300;

pub const CONFIG_TOML: &str = "[mission]\nname = \"test\"\nr_des = 20.0\n";

pub const ORIGIN: GeoOrigin = GeoOrigin {
    lat_deg: 41.5249,
    lon_deg: -70.6712,
    alt_m: 0.0,
};

pub fn run_info(vehicle: &str) -> RunInfo {
    RunInfo {
        vehicle: vehicle.into(),
        start: UNIX_EPOCH + Duration::from_secs(START_UNIX_S),
        config_toml: CONFIG_TOML.into(),
        origin: ORIGIN,
    }
}

pub fn config(dir: &Path, compression: LogCompression) -> LogConfig {
    LogConfig {
        dir: dir.to_path_buf(),
        sync: false,
        compression,
        ..LogConfig::default()
    }
}

/// A value with few significant digits, so JSON gives back the very same f64.
pub fn q(x: f64) -> f64 {
    (x * 1e6).round() / 1e6
}

/// The i-th record of a stream that cycles through every record type, at time t.
pub fn record(i: usize, t: f64) -> Telemetry {
    let a = q((i as f64 * 0.37).sin() * 50.0);
    let b = q((i as f64 * 0.11).cos() * 50.0);
    let dir = if i % 2 == 0 {
        Direction::Rx
    } else {
        Direction::Tx
    };
    match i % 15 {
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
            accepted: i % 7 != 0,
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
            covariance: (i % 3 == 0).then(|| (0..25).map(|k| k as f64 * 0.5).collect()),
            current_mps: [0.05, q(b / 1000.0)],
            estimator: "kalman".into(),
        }),
        6 => Telemetry::ControlState(ControlState {
            t,
            state: "circumnavigate".into(),
            target_index: Some(1),
            rho: Some(q(a / 10.0)),
            beta: Some(q(b / 100.0)),
            gamma: (i % 4 == 0).then_some(0.25),
            e: None,
            v: 1.5,
            omega: -0.05,
            order_index: Some(2),
            compute_us: 37.5,
            e_next: None,
            cluster: None,
            guard: None,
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
            id: format!("auv{}", i % 3),
            t,
            x: a,
            y: b,
            yaw: 0.5,
            v: 1.4,
            omega: 0.07,
            order_index: Some((i % 3) as u32),
            state: "wait".into(),
            simulated: i % 5 == 0,
        }),
        9 => Telemetry::TargetSet(TargetSet {
            t,
            source: "config".into(),
            targets: (0..(i % 4))
                .map(|k| TargetPoint {
                    x: k as f64,
                    y: a,
                    theta: 0.0,
                    v: 0.1,
                    omega: 0.0,
                })
                .collect(),
        }),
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
        12 => Telemetry::LogEvent(LogEvent::new(
            t,
            LogLevel::Warning,
            "safety",
            format!("event {i}"),
        )),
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

/// Write `n` records every `dt` s from t = 10 s (publish time 1 ms earlier), timer-flushing as
/// it goes; `finish` or not.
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
        Telemetry::Truth(r) => serde_json::to_vec(r),
    }
    .expect("serialize")
}

/// A finished log of `n` records.
pub fn write_log(cfg: LogConfig, vehicle: &str, n: usize, dt: f64) -> (LogSummary, Vec<Written>) {
    let mut writer = LogWriter::create(cfg, run_info(vehicle)).expect("create");
    let written = write_records(&mut writer, n, dt, 0);
    (writer.finish().expect("finish"), written)
}
