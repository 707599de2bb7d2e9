//! Shared fixtures for the log-based stats, export and calibration tests: synthetic circum logs
//! written with the real writer (telemetry::write).
#![allow(dead_code)]

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};
use std::time::{Duration, UNIX_EPOCH};

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use telemetry::write::{GeoOrigin, LogCompression, LogConfig, LogWriter, RunInfo};
use telemetry::*;

pub const ORIGIN: GeoOrigin = GeoOrigin {
    lat_deg: 40.3367,
    lon_deg: -74.6606,
    alt_m: 0.0,
};

/// A two-vehicle mission (R_des 8 m, Delta gamma_des = pi/2) around a target at the origin.
pub fn config_toml(radius: f64, phase_offset: f64) -> String {
    format!(
        r#"name = "synthetic"
duration = 600.0
[control]
k_rho = 0.1
k_beta = 0.4
k_gamma = 0.5
v_nom = 0.56
v_min = 0.3
v_max = 0.8
dt = 0.5
[formation]
radius = {radius}
phase_offset = {phase_offset}
rho_o = 3.0
[[targets]]
points = [[0.0, 0.0]]
[[vehicles]]
id = 1
[[vehicles]]
id = 2
"#
    )
}

pub fn frame() -> LocalFrame {
    LocalFrame::new(Geodetic::new(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_m)).unwrap()
}

/// Opens a writer for `vehicle` in `dir`.
pub fn writer(dir: &Path, vehicle: &str, config: &str, chunk_bytes: u64) -> LogWriter {
    LogWriter::create(
        LogConfig {
            dir: dir.to_path_buf(),
            sync: false,
            chunk_bytes,
            compression: LogCompression::None,
            ..LogConfig::default()
        },
        RunInfo {
            vehicle: vehicle.into(),
            start: UNIX_EPOCH + Duration::from_secs(1_797_000_000),
            config_toml: config.into(),
            origin: ORIGIN,
        },
    )
    .unwrap()
}

/// Finishes a writer; returns its one file.
pub fn finish(w: LogWriter) -> PathBuf {
    let summary = w.finish().unwrap();
    assert_eq!(summary.files.len(), 1, "{:?}", summary.files);
    summary.files[0].clone()
}

/// Clockwise circle of radius `r` about the origin at `w` rad/s, phase `phi0` at t = 0:
/// (x, y, yaw tangent to the circle).
pub fn circle(r: f64, w: f64, phi0: f64, t: f64) -> (f64, f64, f64) {
    let phi = phi0 - w * t;
    (
        r * phi.cos(),
        r * phi.sin(),
        mission::geometry::wrap_pi(phi - FRAC_PI_2),
    )
}

/// A GPS fix record at ENU (x, y), valid at `t`.
pub fn fix(frame: &LocalFrame, t: f64, x: f64, y: f64) -> LocationFix {
    let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
    LocationFix::new(t, g.lat_deg, g.lon_deg, g.alt_m)
}

pub fn heading(t: f64, yaw: f64) -> CompassHeading {
    CompassHeading {
        t,
        compass_deg: 0.0,
        declination_deg: 0.0,
        yaw,
    }
}

pub fn control(t: f64, state: &str, order: Option<u32>) -> ControlState {
    ControlState {
        t,
        state: state.into(),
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

pub fn targets_at_origin(t: f64) -> TargetSet {
    TargetSet {
        t,
        source: "config".into(),
        targets: vec![TargetPoint {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.0,
            omega: 0.0,
        }],
    }
}

pub fn peer(t: f64, id: &str, x: f64, y: f64, order: u32) -> PeerReport {
    PeerReport {
        direction: Direction::Rx,
        id: id.into(),
        t,
        x,
        y,
        yaw: 0.0,
        v: 0.5,
        omega: 0.0,
        order_index: Some(order),
        state: "circumnavigate".into(),
        simulated: true,
    }
}

/// One vehicle on a circle: targets once, control state each second, heading at 4 Hz, fixes at
/// 1 Hz (logged 0.3 s late, as a GPS lags). `leader` adds peer reports of a vehicle ahead of it
/// by `lead_phase` on the same circle.
pub struct CircleRun {
    pub vehicle: &'static str,
    pub order: u32,
    pub radius: f64,
    pub phi0: f64,
    pub w: f64,
    pub seconds: usize,
    pub leader: Option<(&'static str, f64)>,
}

impl CircleRun {
    pub fn write(&self, dir: &Path, config: &str, chunk_bytes: u64) -> PathBuf {
        let frame = frame();
        let mut w = writer(dir, self.vehicle, config, chunk_bytes);
        w.write(0.0, 0.0, &targets_at_origin(0.0)).unwrap();
        for k in 0..self.seconds * 4 {
            let t = k as f64 * 0.25;
            let (x, y, yaw) = circle(self.radius, self.w, self.phi0, t);
            if k % 4 == 0 {
                w.write(t, t, &control(t, "circumnavigate", Some(self.order)))
                    .unwrap();
                if let Some((id, lead)) = self.leader {
                    let (px, py, _) = circle(self.radius, self.w, self.phi0 - lead, t);
                    w.write(t, t, &peer(t, id, px, py, self.order - 1)).unwrap();
                }
            }
            w.write(t, t, &heading(t, yaw)).unwrap();
            if k % 4 == 2 {
                // the fix valid at t, received 0.3 s later
                w.write(t + 0.3, t, &fix(&frame, t, x, y)).unwrap();
            }
        }
        if let Some((id, lead)) = self.leader {
            // one report past the last fix, so every fix lies between two (none is held)
            let t = self.seconds as f64;
            let (px, py, _) = circle(self.radius, self.w, self.phi0 - lead, t);
            w.write(t, t, &peer(t, id, px, py, self.order - 1)).unwrap();
        }
        finish(w)
    }
}
