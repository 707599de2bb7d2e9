//! A pure simulation written as the executive's MCAP topics (one log per vehicle: fixes,
//! headings, the estimate, the control state, its neighbours' reports, the targets, the truth),
//! so replay treats a simulation and a field day alike. The I/O half of `mission`'s pure
//! simulator: it lives here, with the threads and the file format, so `mission` has neither.
//!
//! The logs are written by a few threads, each owning some vehicles' logs, fed batches of steps
//! while the simulation goes on: logging is most of a run's time, and the vehicles' logs are
//! independent.
//!
//! Each log holds the reports of only the peers its controller uses, its predecessor and
//! successor in its cluster's order (replay's gamma reads the predecessor), so a step costs a
//! fixed number of records per vehicle and a fleet of n costs O(n), not O(n^2).

use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::SystemTime;

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use estimation::heading::yaw_to_compass;

use mission::allocation::{Allocation, Assignment};
use mission::config::MissionConfig;
use mission::sim::Row;
use mission::targets::Target;
use telemetry::write::{LogCompression, LogConfig, LogError, LogWriter, RunInfo};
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

/// Which run the logs belong to and when it began: the caller reads the clock (and makes the id,
/// e.g. with [`telemetry::write::new_run_id`]), so a test can fix both.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunStamp {
    /// Shared by every vehicle's log of the run.
    pub run_id: String,
    /// UTC start of the run.
    pub start: SystemTime,
}

/// Moving targets are logged this often (s) so replay's extrapolation stays short.
const MOVING_TARGETS_EVERY_S: f64 = 1.0;

/// A batch is handed to the writer threads once it holds this many rows (about 250 kB), so
/// the simulation runs ahead of the logs by at most a few batches.
const BATCH_ROWS: usize = 2048;

/// Batches in flight per writer thread before the simulation waits for it.
const BATCHES_IN_FLIGHT: usize = 2;

/// How a simulation's logs are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SimLogOptions {
    /// Writer threads: at least one, at most one per vehicle.
    pub threads: usize,
    /// Uncompressed by default: a simulation's logs are made again from its config in seconds,
    /// and lz4 was a quarter of a `circum sim` run's instructions (3.30 G with it, 2.47 G
    /// without; Fig. 2's ten logs are 17 MB with lz4, 55 MB without).
    pub compression: LogCompression,
}

impl SimLogOptions {
    /// Uncompressed, one writer thread per core this process may use (its affinity), at most
    /// one per vehicle of a fleet of `vehicles`.
    pub fn for_fleet(vehicles: usize) -> SimLogOptions {
        SimLogOptions {
            threads: std::thread::available_parallelism()
                .map_or(1, |n| n.get())
                .min(vehicles)
                .max(1),
            compression: LogCompression::None,
        }
    }
}

/// What the writer threads log, in the order the simulation made it.
enum Entry {
    /// One step's rows, in vehicle order.
    Step(Box<[Row]>),
    /// The targets in effect from this time on.
    Targets(f64, Box<[Target]>),
}

/// (cluster, order) of a vehicle in the allocation.
type Place = (Option<u32>, Option<u32>);

/// One vehicle's log and what its records need.
struct VehicleLog {
    /// The vehicle's index in the mission's vehicle order.
    index: usize,
    place: Place,
    /// Its predecessor and successor in its cluster: (index, place).
    neighbours: Vec<(usize, Place)>,
    frame: LocalFrame,
    writer: LogWriter,
}

/// The files a writer thread wrote: (vehicle index, its files) per vehicle it owned.
type Written = Vec<(usize, Vec<PathBuf>)>;

/// A writer thread: the channel that feeds it and what it returns.
struct Worker {
    batches: SyncSender<Arc<Vec<Entry>>>,
    thread: JoinHandle<Result<Written, SimLogError>>,
}

/// The per-vehicle logs of one simulation run, written by a few threads (each owning some of
/// the vehicles' logs) while the simulation goes on; each file's records are in the same order
/// whatever the thread count.
pub struct SimLog {
    workers: Vec<Worker>,
    /// The open batch, not yet handed to the writers.
    batch: Vec<Entry>,
    batch_rows: usize,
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
    #[error("starting a log writer thread: {0}")]
    Thread(std::io::Error),
}

/// Per vehicle (by index), the vehicles of order one less and one more in its cluster.
fn chain_neighbours(allocation: &Allocation) -> Vec<Vec<usize>> {
    let place = |a: &Option<Assignment>| a.map(|a| (a.cluster, a.order));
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
fn peer_report(row: &Row, (cluster, order): Place) -> Telemetry {
    Telemetry::PeerReport(PeerReport {
        direction: telemetry::Direction::Rx,
        id: row.vehicle,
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
    Telemetry::TargetSet(mission::targets::target_set_record(
        t,
        telemetry::TargetOrigin::Sim,
        targets,
    ))
}

/// A vehicle's own records of a step: what its executive would have logged.
fn own_records(frame: &LocalFrame, row: &Row, (cluster, order): Place) -> [Telemetry; 6] {
    let t = row.t;
    let geo = frame.to_geodetic(&Enu::new(row.x, row.y, 0.0));
    [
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
    ]
}

impl VehicleLog {
    fn write(&mut self, entry: &Entry) -> Result<(), LogError> {
        match entry {
            Entry::Step(rows) => {
                let Some(row) = rows.get(self.index) else {
                    return Ok(());
                };
                let t = row.t;
                for r in &own_records(&self.frame, row, self.place) {
                    self.writer.write_telemetry(t, t, r)?;
                }
                // The neighbours' poses, as the fleet link would have brought them.
                for &(j, place) in &self.neighbours {
                    if let Some(peer) = rows.get(j) {
                        self.writer
                            .write_telemetry(t, t, &peer_report(peer, place))?;
                    }
                }
                Ok(())
            }
            Entry::Targets(t, targets) => {
                self.writer
                    .write_telemetry(*t, *t, &target_set(*t, targets))
            }
        }
    }
}

/// A writer thread's loop: every batch to each of its logs, then each log finished.
fn write_batches(
    batches: Receiver<Arc<Vec<Entry>>>,
    mut logs: Vec<VehicleLog>,
) -> Result<Written, SimLogError> {
    for batch in batches {
        for log in &mut logs {
            for entry in batch.iter() {
                log.write(entry)?;
            }
        }
    }
    let mut files = Vec::new();
    for log in logs {
        files.push((log.index, log.writer.finish()?.files));
    }
    Ok(files)
}

/// One writer thread per share of the vehicles' logs.
fn spawn_workers(shares: Vec<Vec<VehicleLog>>) -> Result<Vec<Worker>, SimLogError> {
    let mut workers = Vec::new();
    for (k, logs) in shares.into_iter().enumerate() {
        let (batches, receiver) = sync_channel(BATCHES_IN_FLIGHT);
        let thread = std::thread::Builder::new()
            .name(format!("sim-log-{k}"))
            .spawn(move || write_batches(receiver, logs))
            .map_err(SimLogError::Thread)?;
        workers.push(Worker { batches, thread });
    }
    Ok(workers)
}

impl SimLog {
    /// One log per vehicle in `dir`, each holding the mission text, placed at `origin`, named
    /// and dated by `stamp`.
    pub fn create(
        dir: &Path,
        config: &MissionConfig,
        config_text: &str,
        allocation: &Allocation,
        origin: Geodetic,
        stamp: &RunStamp,
        options: SimLogOptions,
    ) -> Result<SimLog, SimLogError> {
        let frame = LocalFrame::new(origin).map_err(|e| SimLogError::Origin(e.to_string()))?;
        // Whole chunks every 10 simulated seconds: the run is not at risk of a power cut.
        let log_config = LogConfig {
            dir: dir.to_path_buf(),
            flush_interval_s: 10.0,
            compression: options.compression,
            sync: false,
            ..LogConfig::default()
        };
        let places: Vec<Place> = allocation
            .assignments
            .iter()
            .map(|a| match a {
                Some(a) => (Some(a.cluster as u32), Some(a.order as u32)),
                None => (None, None),
            })
            .collect();
        let place = |i: usize| places.get(i).copied().unwrap_or((None, None));
        let neighbours = chain_neighbours(allocation);
        let threads = options.threads.clamp(1, config.vehicles.len().max(1));
        let mut shares: Vec<Vec<VehicleLog>> = (0..threads).map(|_| Vec::new()).collect();
        for (index, v) in config.vehicles.iter().enumerate() {
            let run = RunInfo {
                run_id: stamp.run_id.clone(),
                vehicle: v.id.to_string(),
                start: stamp.start,
                config_toml: config_text.to_string(),
                origin,
            };
            shares[index % threads].push(VehicleLog {
                index,
                place: place(index),
                neighbours: neighbours
                    .get(index)
                    .map(|n| n.iter().map(|&j| (j, place(j))).collect())
                    .unwrap_or_default(),
                frame: frame.clone(),
                writer: LogWriter::create(log_config.clone(), run)?,
            });
        }
        let workers = spawn_workers(shares)?;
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
            workers,
            batch: Vec::new(),
            batch_rows: 0,
            jump_times,
            moving,
            dt: config.control.dt,
            targets_logged_t: f64::NEG_INFINITY,
        })
    }

    /// The targets in effect from `t` on.
    pub fn targets(&mut self, t: f64, targets: &[Target]) -> Result<(), SimLogError> {
        self.targets_logged_t = t;
        self.batch.push(Entry::Targets(t, targets.into()));
        self.batch_rows += targets.len();
        self.hand_over_if_full()
    }

    /// One step's rows (time t, vehicle order) and the targets after the step (time t + dt).
    pub fn step(&mut self, rows: &[Row], targets_after: &[Target]) -> Result<(), SimLogError> {
        let Some(t) = rows.first().map(|r| r.t) else {
            return Ok(());
        };
        self.batch.push(Entry::Step(rows.into()));
        self.batch_rows += rows.len();
        let next = t + self.dt;
        let jumped = self
            .jump_times
            .iter()
            .any(|&j| j > t - 0.5 * self.dt && j <= t + 0.5 * self.dt);
        if jumped || (self.moving && next - self.targets_logged_t >= MOVING_TARGETS_EVERY_S) {
            self.targets(next, targets_after)?;
        }
        self.hand_over_if_full()
    }

    /// Hands the open batch over once it is full. A thread that stopped (on an error) has
    /// dropped its end; its error is collected now instead of simulating on into a lost log.
    fn hand_over_if_full(&mut self) -> Result<(), SimLogError> {
        if self.batch_rows >= BATCH_ROWS && !self.send_batch() {
            return self.close(true).map(|_| ());
        }
        Ok(())
    }

    /// Gives the open batch (if any) to every writer thread; false if one has stopped.
    fn send_batch(&mut self) -> bool {
        if self.batch.is_empty() {
            return true;
        }
        let batch = Arc::new(std::mem::take(&mut self.batch));
        self.batch_rows = 0;
        let mut all_took_it = true;
        for w in &self.workers {
            all_took_it &= w.batches.send(Arc::clone(&batch)).is_ok();
        }
        all_took_it
    }

    /// Hands over the last batch, then waits for every thread to finish its logs; the files
    /// written, in vehicle order, or the first error. A panic in a thread goes on here when
    /// `rethrow` (not from `drop`, where a second panic would abort).
    fn close(&mut self, rethrow: bool) -> Result<Vec<PathBuf>, SimLogError> {
        // A thread that stopped reports why below.
        self.send_batch();
        let mut files = Vec::new();
        let mut first_error = None;
        for w in self.workers.drain(..) {
            drop(w.batches);
            match w.thread.join() {
                Ok(Ok(written)) => files.extend(written),
                Ok(Err(e)) => {
                    first_error.get_or_insert(e);
                }
                Err(panic) if rethrow => std::panic::resume_unwind(panic),
                Err(_) => {}
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        files.sort_by_key(|(index, _)| *index);
        Ok(files.into_iter().flat_map(|(_, f)| f).collect())
    }

    /// Finishes every log with its index; the files written, in vehicle order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, SimLogError> {
        self.close(true)
    }
}

impl Drop for SimLog {
    /// A run that stopped early still leaves whole, indexed logs of what it simulated.
    fn drop(&mut self) {
        if !self.workers.is_empty() {
            let _ = self.close(false);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mission::allocation::Cluster;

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
