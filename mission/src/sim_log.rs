//! A pure simulation written as the executive's MCAP topics (one log per vehicle: fixes,
//! headings, the estimate, the control state, its neighbours' reports, the targets, the truth),
//! so replay treats a simulation and a field day alike.
//!
//! Each log holds the reports of only the peers its controller uses, its predecessor and
//! successor in its cluster's order (replay's gamma reads the predecessor), so a step costs a
//! fixed number of records per vehicle and a fleet of n costs O(n), not O(n^2).

use std::path::{Path, PathBuf};
use std::time::SystemTime;

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use estimation::heading::yaw_to_compass;

use crate::allocation::Allocation;
use crate::config::MissionConfig;
use crate::sim::Row;
use crate::targets::Target;
use telemetry::write::{GeoOrigin, LogCompression, LogConfig, LogError, LogWriter, RunInfo};
use telemetry::{
    CompassHeading, ControlState, EnuFix, LocationFix, PeerReport, PoseInFrame, Telemetry, Truth,
};

/// Where a simulation is placed on Earth when the mission gives no `[executive] origin`:
/// Carnegie Lake, Princeton NJ (the paper's field site, and the simulated frontseat's default).
pub const DEFAULT_ORIGIN: Geodetic = Geodetic {
    lat_deg: 40.3378,
    lon_deg: -74.6336,
    alt_m: 0.0,
};

/// Moving targets are logged this often (s) so replay's extrapolation stays short.
const MOVING_TARGETS_EVERY_S: f64 = 1.0;

/// The per-vehicle logs of one simulation run.
pub struct SimLog {
    frame: LocalFrame,
    /// (vehicle id, its writer), in the mission's vehicle order.
    writers: Vec<(u32, LogWriter)>,
    /// (cluster, order) of each vehicle, in the same order.
    places: Vec<(Option<u32>, Option<u32>)>,
    /// Each vehicle's predecessor and successor in its cluster (indices, same order).
    neighbours: Vec<Vec<usize>>,
    jump_times: Vec<f64>,
    moving: bool,
    dt: f64,
    targets_logged_t: f64,
}

/// Why the simulation could not be logged.
#[derive(Debug, thiserror::Error)]
pub enum SimLogError {
    #[error("log: {0}")]
    Log(#[from] LogError),
    #[error("origin: {0}")]
    Origin(String),
}

/// Per vehicle (by index), the vehicles of order one less and one more in its cluster.
fn chain_neighbours(allocation: &Allocation) -> Vec<Vec<usize>> {
    let place = |a: &Option<crate::allocation::Assignment>| a.map(|a| (a.cluster, a.order));
    allocation
        .assignments
        .iter()
        .map(|own| {
            let Some((cluster, order)) = place(own) else {
                return Vec::new();
            };
            allocation
                .assignments
                .iter()
                .enumerate()
                .filter(|(_, other)| {
                    place(other).is_some_and(|(c, o)| c == cluster && o.abs_diff(order) == 1)
                })
                .map(|(j, _)| j)
                .collect()
        })
        .collect()
}

/// A row as the fleet link brings it to the others.
fn peer_report(row: &Row, (cluster, order): (Option<u32>, Option<u32>)) -> Telemetry {
    Telemetry::PeerReport(PeerReport {
        direction: telemetry::Direction::Rx,
        id: row.vehicle.to_string(),
        t: row.t,
        x: row.x,
        y: row.y,
        yaw: row.theta,
        v: row.v,
        omega: row.omega,
        order_index: order,
        cluster,
        state: row.state.into(),
        simulated: true,
    })
}

fn target_set(t: f64, targets: &[Target]) -> Telemetry {
    Telemetry::TargetSet(crate::targets::target_set_record(t, "sim", targets))
}

impl SimLog {
    /// One log per vehicle in `dir`, each holding the mission text, placed at `origin`.
    pub fn create(
        dir: &Path,
        config: &MissionConfig,
        config_text: &str,
        allocation: &Allocation,
        origin: Geodetic,
        start: SystemTime,
    ) -> Result<SimLog, SimLogError> {
        let frame = LocalFrame::new(origin).map_err(|e| SimLogError::Origin(e.to_string()))?;
        // Whole chunks every simulated second: the run is not at risk of a power cut. lz4 (the
        // default) also keeps zstd's 1 MB context per open writer away.
        let log_config = LogConfig {
            dir: dir.to_path_buf(),
            flush_interval_s: 1.0,
            compression: LogCompression::Lz4,
            ..LogConfig::default()
        };
        let mut writers = Vec::new();
        let run_id = telemetry::write::new_run_id();
        for v in &config.vehicles {
            let run = RunInfo {
                run_id: run_id.clone(),
                vehicle: v.id.to_string(),
                start,
                config_toml: config_text.to_string(),
                origin: GeoOrigin {
                    lat_deg: origin.lat_deg,
                    lon_deg: origin.lon_deg,
                    alt_m: origin.alt_m,
                },
            };
            let mut c = log_config.clone();
            c.sync = false;
            writers.push((v.id, LogWriter::create(c, run)?));
        }
        let places = allocation
            .assignments
            .iter()
            .map(|a| match a {
                Some(a) => (Some(a.cluster as u32), Some(a.order as u32)),
                None => (None, None),
            })
            .collect();
        let neighbours = chain_neighbours(allocation);
        let jump_times = config
            .targets
            .iter()
            .flat_map(|g| g.jumps.iter().map(|j| j.t))
            .collect();
        let moving = config
            .targets
            .iter()
            .any(|g| g.motion.is_some_and(|m| m.v != 0.0 || m.omega != 0.0));
        Ok(SimLog {
            frame,
            writers,
            places,
            neighbours,
            jump_times,
            moving,
            dt: config.control.dt,
            targets_logged_t: f64::NEG_INFINITY,
        })
    }

    fn write_all(&mut self, t: f64, record: &Telemetry) -> Result<(), SimLogError> {
        for (_, w) in &mut self.writers {
            w.write_telemetry(t, t, record)?;
        }
        Ok(())
    }

    /// The targets in effect from `t` on.
    pub fn targets(&mut self, t: f64, targets: &[Target]) -> Result<(), SimLogError> {
        self.targets_logged_t = t;
        self.write_all(t, &target_set(t, targets))
    }

    /// One step's rows (time t, vehicle order) and the targets after the step (time t + dt).
    pub fn step(&mut self, rows: &[Row], targets_after: &[Target]) -> Result<(), SimLogError> {
        let Some(t) = rows.first().map(|r| r.t) else {
            return Ok(());
        };
        for (i, row) in rows.iter().enumerate() {
            let geo = self.frame.to_geodetic(&Enu::new(row.x, row.y, 0.0));
            let (cluster, order) = self.places.get(i).copied().unwrap_or((None, None));
            let records = [
                Telemetry::LocationFix(LocationFix::new(t, geo.lat_deg, geo.lon_deg, 0.0)),
                Telemetry::EnuFix(EnuFix {
                    t,
                    x: row.x,
                    y: row.y,
                    z: 0.0,
                    source: "sim".into(),
                    accepted: true,
                }),
                Telemetry::CompassHeading(CompassHeading {
                    t,
                    compass_deg: yaw_to_compass(row.theta, 0.0),
                    declination_deg: 0.0,
                    yaw: row.theta,
                }),
                Telemetry::PoseInFrame(PoseInFrame::enu(t, row.x, row.y, row.theta)),
                Telemetry::ControlState(ControlState {
                    t,
                    state: row.state.into(),
                    target_index: row.target.map(|j| j as u32),
                    rho: row.rho,
                    beta: row.beta,
                    gamma: None,
                    e: row.e,
                    e_next: None,
                    cluster,
                    guard: None,
                    v: row.v,
                    omega: row.omega,
                    order_index: order,
                    compute_us: 0.0,
                }),
                Telemetry::Truth(Truth {
                    t,
                    vehicle: row.vehicle.to_string(),
                    x: row.x,
                    y: row.y,
                    yaw: row.theta,
                    v: row.v,
                    omega: row.omega,
                    actuators: None,
                }),
            ];
            let w = &mut self.writers[i].1;
            for r in &records {
                w.write_telemetry(t, t, r)?;
            }
        }
        // The neighbours' poses, as the fleet link would have brought them.
        for (i, neighbours) in self.neighbours.iter().enumerate() {
            for &j in neighbours {
                let (Some(row), Some(w)) = (rows.get(j), self.writers.get_mut(i)) else {
                    continue;
                };
                let place = self.places.get(j).copied().unwrap_or((None, None));
                w.1.write_telemetry(t, t, &peer_report(row, place))?;
            }
        }
        let next = t + self.dt;
        let jumped = self
            .jump_times
            .iter()
            .any(|&j| j > t - 0.5 * self.dt && j <= t + 0.5 * self.dt);
        if jumped || (self.moving && next - self.targets_logged_t >= MOVING_TARGETS_EVERY_S) {
            self.targets(next, targets_after)?;
        }
        Ok(())
    }

    /// Finishes every log with its index; the files written.
    pub fn finish(self) -> Result<Vec<PathBuf>, SimLogError> {
        let mut files = Vec::new();
        for (_, w) in self.writers {
            files.extend(w.finish()?.files);
        }
        Ok(files)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::{Assignment, Cluster};

    fn at(cluster: usize, order: usize, cluster_size: usize) -> Option<Assignment> {
        Some(Assignment {
            cluster,
            order,
            cluster_size,
            boundary_point: (0.0, 0.0),
        })
    }

    #[test]
    fn each_vehicle_hears_only_its_predecessor_and_successor_in_its_cluster() {
        let cluster = Cluster {
            members: vec![0],
            centroid: (0.0, 0.0),
            r_max: 1.0,
        };
        // Cluster 0: orders 0, 1, 2 at indices 2, 0, 3; cluster 1: orders 0, 1 at 1, 4; 5 unplaced.
        let allocation = Allocation {
            clusters: vec![cluster.clone(), cluster],
            assignments: vec![
                at(0, 1, 3),
                at(1, 0, 2),
                at(0, 0, 3),
                at(0, 2, 3),
                at(1, 1, 2),
                None,
            ],
        };
        let neighbours = chain_neighbours(&allocation);
        assert_eq!(
            neighbours,
            vec![vec![2, 3], vec![4], vec![0], vec![0], vec![1], vec![]]
        );
    }
}
