//! The simulated frontseat's ground truth as MCAP logs (`/truth`), one file per vehicle, so a lab
//! run's truth and the executive's log are read by the same tools.

use std::path::Path;
use std::time::SystemTime;

use uvc_sim::{SimConfig, TruthRow};

use telemetry::write::{Geodetic, LogConfig, LogError, LogSummary, LogWriter, RunInfo};
use telemetry::{ActuatorBytes, Truth};

/// The `/truth` record of one simulator step.
pub fn truth_record(vehicle: &str, row: &TruthRow) -> Truth {
    let s = &row.state;
    let a = &row.actuators;
    Truth {
        t: s.t,
        vehicle: vehicle.to_string(),
        x: s.x,
        y: s.y,
        yaw: s.yaw,
        v: s.v,
        omega: s.omega,
        actuators: Some(ActuatorBytes {
            yaw_top: a.yaw_top,
            yaw_bottom: a.yaw_bottom,
            pitch_left: a.pitch_left,
            pitch_right: a.pitch_right,
            motor: a.motor,
        }),
    }
}

/// One truth log per simulated vehicle, in config order.
pub struct TruthLog {
    writers: Vec<(String, LogWriter)>,
}

impl TruthLog {
    /// Creates `dir/<vehicle>-truth_<UTC>.mcap` for every vehicle of `config`. The flush interval
    /// is in simulation seconds: pass wall seconds times the time scale.
    pub fn create(
        dir: &Path,
        config: &SimConfig,
        start: SystemTime,
        flush_interval_s: f64,
    ) -> Result<TruthLog, LogError> {
        let config_toml = toml::to_string(config).unwrap_or_default();
        let mut writers = Vec::new();
        for v in &config.vehicle {
            let log_config = LogConfig {
                dir: dir.to_path_buf(),
                flush_interval_s,
                ..LogConfig::default()
            };
            let run = RunInfo {
                vehicle: format!("{}-truth", v.name),
                start,
                config_toml: config_toml.clone(),
                origin: Geodetic {
                    lat_deg: v.origin.lat_deg,
                    lon_deg: v.origin.lon_deg,
                    alt_m: 0.0,
                },
                run_id: telemetry::write::epoch_run_id(start),
            };
            writers.push((v.name.clone(), LogWriter::create(log_config, run)?));
        }
        Ok(TruthLog { writers })
    }

    /// Logs vehicle `index`'s row at its own simulation time.
    pub fn write(&mut self, index: usize, row: &TruthRow) -> Result<(), LogError> {
        if let Some((name, w)) = self.writers.get_mut(index) {
            w.write_now(row.state.t, &truth_record(name, row))?;
        }
        Ok(())
    }

    /// Closes chunks older than the flush interval at simulation time `now`.
    pub fn maybe_flush(&mut self, now: f64) -> Result<(), LogError> {
        for (_, w) in &mut self.writers {
            w.maybe_flush(now)?;
        }
        Ok(())
    }

    /// Finishes every file with its index.
    pub fn finish(self) -> Result<Vec<LogSummary>, LogError> {
        self.writers.into_iter().map(|(_, w)| w.finish()).collect()
    }
}
