//! The pure kinematic simulator: every vehicle's agent stepped against the paper's model (eq. 2-4, Euler, as written), targets moving by eq. 27.
//!
//! Deterministic for a config (and its seed): no clock, no threads, no files. Every agent sees the
//! others as peers with their poses and states at the same time t (perfect, instant links, as
//! in the paper's simulation). The CLI writes what this returns.

use std::io::{self, Write};

use serde::{Deserialize, Serialize};

use crate::agent::{MissionState, OwnState, PeerState, VehicleAgent};
use crate::allocation::Allocation;
use crate::config::{ConfigError, Facts, MissionConfig, Tolerances};
use crate::geometry::{wrap_pi, Pose};
use crate::schedule::{Jump, TargetSchedule};
use crate::targets::{Target, TargetSet};

/// The header of trajectory.csv.
pub const CSV_HEADER: &str = "t,vehicle,x,y,theta,v,omega,rho,beta,e,target,state";

/// One vehicle at one step: the pose at t, the command computed at t and the errors at t.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Mission time, s.
    pub t: f64,
    /// Vehicle id.
    pub vehicle: u32,
    pub x: f64,
    pub y: f64,
    /// Yaw wrapped to (-pi, pi].
    pub theta: f64,
    /// Commanded speed, m/s.
    pub v: f64,
    /// Commanded turn rate, rad/s.
    pub omega: f64,
    /// rho about the tracked target (None outside circling).
    pub rho: Option<f64>,
    /// beta about the tracked target (None outside circling).
    pub beta: Option<f64>,
    /// e_i to the predecessor (None for the first of the chain or outside circling).
    pub e: Option<f64>,
    /// Index of the tracked target.
    pub target: Option<usize>,
    /// State machine state.
    pub state: MissionState,
}

impl Row {
    /// The CSV line (no newline); empty fields where there is no value.
    pub fn csv_line(&self) -> String {
        let mut line = Vec::new();
        self.push_csv_line(&mut line);
        String::from_utf8(line).expect("the line is ASCII")
    }

    /// Appends the CSV line (no newline): numbers in `{}`'s spelling (see [`push_shortest`]).
    pub fn push_csv_line(&self, out: &mut Vec<u8>) {
        let mut number = zmij::Buffer::new();
        let mut integer = itoa::Buffer::new();
        push_shortest(out, &mut number, self.t);
        out.push(b',');
        out.extend_from_slice(integer.format(self.vehicle).as_bytes());
        for x in [self.x, self.y, self.theta, self.v, self.omega] {
            out.push(b',');
            push_shortest(out, &mut number, x);
        }
        for x in [self.rho, self.beta, self.e] {
            out.push(b',');
            if let Some(x) = x {
                push_shortest(out, &mut number, x);
            }
        }
        out.push(b',');
        if let Some(j) = self.target {
            out.extend_from_slice(integer.format(j).as_bytes());
        }
        out.push(b',');
        out.extend_from_slice(self.state.as_str().as_bytes());
    }
}

/// Appends the shortest digits that read back to `x`, by zmij, spelt as `{}` (Display) spells
/// them: a whole number loses zmij's `.0`, and an exponent form (|x| below 1e-4 or from 1e16)
/// goes to std. The text is std's own except on an exact tie (`x` half way between the two
/// nearest shortest candidates), which the two round different ways; both read back to `x`.
/// std's shortest formatting was a tenth of a `circum sim` run.
pub fn push_shortest(out: &mut Vec<u8>, number: &mut zmij::Buffer, x: f64) {
    let text = number.format(x);
    if text.as_bytes().contains(&b'e') {
        let _ = write!(out, "{x}");
    } else {
        out.extend_from_slice(text.strip_suffix(".0").unwrap_or(text).as_bytes());
    }
}

/// trajectory.csv written as the rows come: the header first, then each step's rows.
pub struct CsvWriter<W: Write> {
    out: W,
    /// A step's lines, reused.
    lines: Vec<u8>,
}

impl<W: Write> CsvWriter<W> {
    /// Writes the header.
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{CSV_HEADER}")?;
        Ok(Self {
            out,
            lines: Vec::new(),
        })
    }

    /// Writes one line per row.
    pub fn write_rows(&mut self, rows: &[Row]) -> io::Result<()> {
        self.lines.clear();
        for r in rows {
            r.push_csv_line(&mut self.lines);
            self.lines.push(b'\n');
        }
        self.out.write_all(&self.lines)
    }

    /// Flushes and gives the writer back.
    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Writes trajectory.csv (header, then one line per row) from rows in memory.
pub fn write_csv<W: Write>(w: W, rows: &[Row]) -> io::Result<()> {
    let mut csv = CsvWriter::new(w)?;
    csv.write_rows(rows)?;
    csv.finish().map(drop)
}

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The config was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Per-vehicle results in summary.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleSummary {
    pub id: u32,
    /// Cluster and order from Alg. 1 (None: not assigned).
    pub cluster: Option<usize>,
    pub order: Option<usize>,
    /// The last row's state.
    pub final_state: MissionState,
    /// The last row's rho, beta, e (e None for the first of a chain).
    pub final_rho: Option<f64>,
    pub final_beta: Option<f64>,
    pub final_e: Option<f64>,
    /// The first time after which the vehicle circles with |rho|, |beta| and |e| within the
    /// tolerances up to the end; None when the last row is outside them.
    pub settled_at: Option<f64>,
    /// The same for each error alone.
    pub rho_settled_at: Option<f64>,
    pub beta_settled_at: Option<f64>,
    pub e_settled_at: Option<f64>,
    /// Smallest distance to any target over the whole run, m.
    pub closest_approach: f64,
    /// Smallest distance to any target from `settled_at` on, m (None when not settled).
    pub closest_approach_settled: Option<f64>,
}

/// summary.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub name: Option<String>,
    pub seed: u64,
    pub dt: f64,
    pub steps: u64,
    pub duration: f64,
    pub tolerances: Tolerances,
    pub vehicles: Vec<VehicleSummary>,
    /// When the last vehicle settled (None if any did not).
    pub all_settled_at: Option<f64>,
}

/// Streaming settle-time tracker for one quantity: remembers the row after the last violation.
#[derive(Debug, Clone, Copy, Default)]
struct Settle {
    since: Option<f64>,
}

impl Settle {
    fn update(&mut self, t: f64, within: bool) {
        if !within {
            self.since = None;
        } else if self.since.is_none() {
            self.since = Some(t);
        }
    }
}

#[derive(Debug, Clone)]
struct Tracker {
    all: Settle,
    rho: Settle,
    beta: Settle,
    e: Settle,
    closest: f64,
    closest_settled: f64,
    last: Option<Row>,
}

impl Tracker {
    fn new() -> Self {
        Self {
            all: Settle::default(),
            rho: Settle::default(),
            beta: Settle::default(),
            e: Settle::default(),
            closest: f64::INFINITY,
            closest_settled: f64::INFINITY,
            last: None,
        }
    }

    fn update(&mut self, row: &Row, tol: &Tolerances, distance: f64) {
        let circling = row.state == MissionState::Circumnavigate;
        let ok = |v: Option<f64>, tol: f64| v.is_some_and(|v| v.abs() <= tol);
        let rho_ok = circling && ok(row.rho, tol.rho);
        let beta_ok = circling && ok(row.beta, tol.beta);
        // The first of a chain has no e_i: nothing to violate.
        let e_ok = circling && row.e.is_none_or(|e| e.abs() <= tol.e);
        self.rho.update(row.t, rho_ok);
        self.beta.update(row.t, beta_ok);
        self.e.update(row.t, e_ok);
        let was = self.all.since.is_some();
        self.all.update(row.t, rho_ok && beta_ok && e_ok);
        if self.all.since.is_none() || !was {
            self.closest_settled = f64::INFINITY;
        }
        if self.all.since.is_some() {
            self.closest_settled = self.closest_settled.min(distance);
        }
        self.closest = self.closest.min(distance);
        self.last = Some(*row);
    }
}

/// The simulation: agents, poses and targets, stepped one control period at a time.
pub struct Simulation {
    config: MissionConfig,
    facts: Facts,
    agents: Vec<VehicleAgent>,
    poses: Vec<Pose>,
    /// The last command (v, omega): the pure sim's "estimate" of the vehicle's motion.
    motion: Vec<(f64, f64)>,
    states: Vec<MissionState>,
    /// The targets over time (eq. 27 motion and the configured jumps), shared with the executive.
    schedule: TargetSchedule,
    step: u64,
    rows: Vec<Row>,
    trackers: Vec<Tracker>,
    /// Per vehicle and cluster, the target nearest at the last step (where the search starts).
    distance_hints: Vec<Vec<Option<usize>>>,
    peers: Vec<PeerState>,
}

impl Simulation {
    /// A simulation of a checked config (runs `check`: a refused config is an error).
    pub fn new(config: &MissionConfig) -> Result<Self, SimError> {
        let facts = config.check()?;
        Ok(Self::with_facts(config, facts))
    }

    /// A simulation from a config and the facts `config.check()` gave.
    pub fn with_facts(config: &MissionConfig, facts: Facts) -> Self {
        let agents = facts.agents(config);
        let jumps = config
            .targets
            .iter()
            .enumerate()
            .flat_map(|(g, tg)| {
                tg.jumps.iter().map(move |j| Jump {
                    t: j.t,
                    group: g,
                    to: j.to,
                })
            })
            .collect();
        let schedule = TargetSchedule::new(
            0.0,
            facts.targets.clone(),
            facts.target_group.clone(),
            facts.allocation.groups(),
            jumps,
        )
        .with_walks();
        let n = config.n();
        let states = agents.iter().map(|a| a.state()).collect();
        Self {
            config: config.clone(),
            poses: facts.initial_poses.clone(),
            facts,
            agents,
            motion: vec![(0.0, 0.0); n],
            states,
            schedule,
            step: 0,
            rows: Vec::with_capacity(n),
            trackers: vec![Tracker::new(); n],
            distance_hints: vec![Vec::new(); n],
            peers: Vec::with_capacity(n),
        }
    }

    /// Mission time of the next step, s: step * dt rounded to the microsecond, so times read
    /// as 7.3 rather than 7.300000000000001 in the CSV and summary.
    pub fn time(&self) -> f64 {
        let t = self.step as f64 * self.config.control.dt;
        (t * 1e6).round() / 1e6
    }

    /// Steps taken so far.
    pub fn steps_done(&self) -> u64 {
        self.step
    }

    /// Steps in the configured duration.
    pub fn steps_total(&self) -> u64 {
        self.config.steps()
    }

    /// True once the configured duration has been simulated.
    pub fn is_done(&self) -> bool {
        self.step >= self.steps_total()
    }

    /// Current poses, one per vehicle in file order.
    pub fn poses(&self) -> &[Pose] {
        &self.poses
    }

    /// Current targets and their search structure.
    pub fn targets(&self) -> &TargetSet {
        self.schedule.set()
    }

    /// The derived facts (allocation, margins, initial state).
    pub fn facts(&self) -> &Facts {
        &self.facts
    }

    /// The allocation of Alg. 1.
    pub fn allocation(&self) -> &Allocation {
        &self.facts.allocation
    }

    /// The distance from (x, y) to the nearest target of any cluster.
    pub fn nearest_target_distance(&self, x: f64, y: f64) -> f64 {
        nearest_distance(self.schedule.set(), x, y, &mut Vec::new())
    }

    /// One control period: jumps due, every agent's step at time t (all seeing the same peer
    /// poses at t), the Euler step of eq. 2-4 for every vehicle, targets moved by eq. 27.
    /// Returns the rows of time t, one per vehicle.
    pub fn step(&mut self) -> &[Row] {
        let dt = self.config.control.dt;
        let now = self.time();
        // Half a step of slack so a jump at t lands on the step nearest t.
        self.schedule.apply_jumps(now, 0.5 * dt);

        self.peers.clear();
        for (i, agent) in self.agents.iter().enumerate() {
            if let Some(a) = agent.assignment {
                self.peers.push(PeerState {
                    id: agent.id,
                    cluster: a.cluster,
                    order: a.order,
                    pose: self.poses[i],
                    state: self.states[i],
                    t: now,
                });
            }
        }

        self.rows.clear();
        for i in 0..self.agents.len() {
            let pose = self.poses[i];
            let (v_est, omega_est) = self.motion[i];
            let own = OwnState {
                t: now,
                pose,
                v: v_est,
                omega: omega_est,
            };
            let out = self.agents[i].step(now, &own, &self.peers, self.schedule.set());
            let row = Row {
                t: now,
                vehicle: self.agents[i].id,
                x: pose.x,
                y: pose.y,
                theta: wrap_pi(pose.theta),
                v: out.v,
                omega: out.omega,
                rho: out.rho,
                beta: out.beta,
                e: out.e,
                target: out.target,
                state: out.state,
            };
            self.rows.push(row);
            self.motion[i] = (out.v, out.omega);
        }
        for (i, row) in self.rows.iter().enumerate() {
            let distance = nearest_distance(
                self.schedule.set(),
                row.x,
                row.y,
                &mut self.distance_hints[i],
            );
            self.trackers[i].update(row, &self.config.tolerances, distance);
            self.states[i] = row.state;
            // Eq. 2-4 exactly: position with the old heading, then the heading.
            self.poses[i] = self.poses[i].step(row.v, row.omega, dt);
        }
        self.schedule.step(dt);
        self.step += 1;
        &self.rows
    }

    /// The rows of the last step (empty before the first).
    pub fn rows(&self) -> &[Row] {
        &self.rows
    }

    /// The summary of what has been simulated so far.
    pub fn summary(&self) -> Summary {
        let vehicles: Vec<VehicleSummary> = self
            .agents
            .iter()
            .zip(&self.trackers)
            .map(|(a, tr)| {
                let last = tr.last;
                VehicleSummary {
                    id: a.id,
                    cluster: a.assignment.map(|s| s.cluster),
                    order: a.assignment.map(|s| s.order),
                    final_state: last.map_or(a.state(), |r| r.state),
                    final_rho: last.and_then(|r| r.rho),
                    final_beta: last.and_then(|r| r.beta),
                    final_e: last.and_then(|r| r.e),
                    settled_at: tr.all.since,
                    rho_settled_at: tr.rho.since,
                    beta_settled_at: tr.beta.since,
                    e_settled_at: tr.e.since,
                    closest_approach: tr.closest,
                    closest_approach_settled: tr.all.since.map(|_| tr.closest_settled),
                }
            })
            .collect();
        let all_settled_at = vehicles
            .iter()
            .map(|v| v.settled_at)
            .try_fold(0.0f64, |acc, s| s.map(|s| acc.max(s)));
        Summary {
            name: self.config.name.clone(),
            seed: self.config.seed,
            dt: self.config.control.dt,
            steps: self.step,
            duration: self.config.duration,
            tolerances: self.config.tolerances,
            vehicles,
            all_settled_at,
        }
    }
}

/// Figure points kept per vehicle at most (the CSV and the logs keep every row).
pub const FIGURE_POINTS_PER_VEHICLE: usize = 8000;
/// Figure points kept over all vehicles at most, so the figures' memory does not grow with the
/// fleet either (1000 vehicles keep 400 points each).
pub const FIGURE_POINTS_TOTAL: usize = 400_000;

/// What the figures draw of one vehicle at one kept step (NaN where the row has no value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FigurePoint {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub rho: f64,
    pub beta: f64,
    pub e: f64,
}

impl From<&Row> for FigurePoint {
    fn from(r: &Row) -> Self {
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        FigurePoint {
            t: r.t,
            x: r.x,
            y: r.y,
            theta: r.theta,
            rho: nan(r.rho),
            beta: nan(r.beta),
            e: nan(r.e),
        }
    }
}

/// A bounded decimation of a run for its figures: every `stride`-th step and the last, per
/// vehicle, and the cluster centroids at the same steps. The stride follows from the run's
/// length and fleet, known before it starts, so memory stays flat however long the run.
#[derive(Debug, Clone, PartialEq)]
pub struct FigureSamples {
    /// 1 keeps every step; k keeps one step in k.
    pub stride: u64,
    /// Per vehicle (file order), its kept points in time order.
    pub vehicles: Vec<Vec<FigurePoint>>,
    /// Per cluster, its centroid at the kept steps (tracks of moving distributions).
    pub centroid_tracks: Vec<Vec<(f64, f64)>>,
    total_steps: u64,
}

impl FigureSamples {
    /// Samples for a run of `total_steps` steps of `vehicles` vehicles and `clusters` clusters.
    pub fn new(total_steps: u64, vehicles: usize, clusters: usize) -> Self {
        let per_vehicle =
            (FIGURE_POINTS_TOTAL / vehicles.max(1)).clamp(2, FIGURE_POINTS_PER_VEHICLE);
        // A run within the cap keeps every step; a longer one keeps one fewer than the cap at
        // the stride, so the always-kept last step still fits.
        let stride = if total_steps <= per_vehicle as u64 {
            1
        } else {
            total_steps.div_ceil((per_vehicle - 1) as u64)
        };
        let keep = (total_steps.div_ceil(stride) + 1).min(per_vehicle as u64) as usize;
        FigureSamples {
            stride,
            vehicles: vec![Vec::with_capacity(keep); vehicles],
            centroid_tracks: vec![Vec::with_capacity(keep); clusters],
            total_steps,
        }
    }

    /// True if step `k` (from 0) is kept: every stride-th and the last.
    pub fn keeps(&self, k: u64) -> bool {
        k % self.stride == 0 || k + 1 == self.total_steps
    }

    fn push(&mut self, rows: &[Row]) {
        for (points, row) in self.vehicles.iter_mut().zip(rows) {
            points.push(FigurePoint::from(row));
        }
    }

    /// Points kept over all vehicles.
    pub fn len(&self) -> usize {
        self.vehicles.iter().map(Vec::len).sum()
    }

    /// True when nothing was kept (a run of no steps).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What a whole run keeps: the summary, the targets at start and end and the figures' samples;
/// the rows themselves go to the caller's sink as they are made.
#[derive(Debug, Clone)]
pub struct SimOutput {
    pub summary: Summary,
    /// Targets at time 0 and at the end.
    pub targets_start: Vec<Target>,
    pub targets_end: Vec<Target>,
    /// The bounded decimation the figures draw.
    pub samples: FigureSamples,
    /// Each vehicle's desired radius (for drawing circles).
    pub radii: Vec<f64>,
    pub allocation: Allocation,
}

/// A run with every row held in memory: [`run`]'s result, for tests and short runs.
#[derive(Debug, Clone)]
pub struct CollectedRun {
    /// One row per vehicle per step, by time then vehicle (file order).
    pub rows: Vec<Row>,
    pub output: SimOutput,
}

/// Runs a config to its duration holding every row (steps x vehicles of them: for tests and
/// short runs; `circum sim` streams with [`run_streaming`]). `progress(done, total)` is called
/// every `every` steps.
pub fn run(
    config: &MissionConfig,
    every: u64,
    progress: impl FnMut(u64, u64),
) -> Result<CollectedRun, SimError> {
    let mut rows = Vec::new();
    let output = run_streaming(config, every, progress, |step: &[Row], _: &[Target]| {
        rows.extend_from_slice(step);
        Ok::<(), SimError>(())
    })?;
    Ok(CollectedRun { rows, output })
}

/// Runs a config to its duration, handing `sink` every step's rows and the targets after the
/// step as they are made, and keeping only the summary and the bounded [`FigureSamples`]. The
/// first error of `sink` stops the run and is returned.
pub fn run_streaming<E: From<SimError>>(
    config: &MissionConfig,
    every: u64,
    mut progress: impl FnMut(u64, u64),
    mut sink: impl FnMut(&[Row], &[Target]) -> Result<(), E>,
) -> Result<SimOutput, E> {
    let mut sim = Simulation::new(config)?;
    let total = sim.steps_total();
    let clusters = sim.targets().group_count();
    let mut samples = FigureSamples::new(total, config.n(), clusters);
    let targets_start = sim.targets().targets().to_vec();
    while !sim.is_done() {
        let k = sim.steps_done();
        let kept = samples.keeps(k);
        if kept {
            for (c, track) in samples.centroid_tracks.iter_mut().enumerate() {
                if let Some(p) = sim.targets().centroid(c) {
                    track.push(p);
                }
            }
        }
        sim.step();
        if kept {
            samples.push(sim.rows());
        }
        sink(sim.rows(), sim.targets().targets())?;
        if every > 0 && sim.steps_done() % every == 0 {
            progress(sim.steps_done(), total);
        }
    }
    progress(total, total);
    Ok(SimOutput {
        summary: sim.summary(),
        targets_start,
        targets_end: sim.targets().targets().to_vec(),
        samples,
        radii: (0..config.n()).map(|i| config.vehicle_radius(i)).collect(),
        allocation: sim.allocation().clone(),
    })
}

/// The distance from (x, y) to the nearest target of any cluster of `targets`, each search
/// starting from `hints` (one per cluster, grown as needed), which it updates.
fn nearest_distance(targets: &TargetSet, x: f64, y: f64, hints: &mut Vec<Option<usize>>) -> f64 {
    hints.resize(targets.group_count(), None);
    let mut best = f64::INFINITY;
    for (g, hint) in hints.iter_mut().enumerate() {
        if let Some(j) = targets.nearest_from(g, x, y, *hint) {
            *hint = Some(j);
            let t = targets.targets()[j];
            best = best.min((t.x - x).hypot(t.y - y));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(extra_vehicle: &str, targets: &str) -> MissionConfig {
        let text = format!(
            r#"
duration = 1.0
seed = 4
[control]
k_rho = 0.3
k_beta = 1.5
k_gamma = 0.5
v_nom = 2.5
v_min = 1.0
v_max = 3.0
dt = 0.1
[formation]
radius = 8.0
rho_o = 2.0
[[vehicles]]
id = 7
{extra_vehicle}
[[targets]]
{targets}
"#
        );
        MissionConfig::from_toml_str(&text).unwrap()
    }

    #[test]
    fn euler_step_is_eq_2_to_4_exactly() {
        // On the circle, tangent (clockwise: theta = gamma - pi/2 = -pi/2 at (8, 0)).
        let c = config(
            "pose = { x = 8.0, y = 0.0, theta = -1.5707963267948966 }\nstart = \"circumnavigate\"",
            "points = [[0.0, 0.0]]",
        );
        let mut sim = Simulation::new(&c).unwrap();
        let row = sim.step()[0];
        assert_eq!(row.t, 0.0);
        assert_eq!(row.vehicle, 7);
        assert_eq!(row.state, MissionState::Circumnavigate);
        // rho = beta = 0: eq. 22 gives v_nom, eq. 16 gives -v / R (clockwise).
        assert!(row.rho.unwrap().abs() < 1e-12 && row.beta.unwrap().abs() < 1e-12);
        assert!((row.v - 2.5).abs() < 1e-12, "v {}", row.v);
        assert!((row.omega + 2.5 / 8.0).abs() < 1e-12, "omega {}", row.omega);
        assert_eq!(row.e, None, "a single vehicle has no e");
        assert_eq!(row.target, Some(0));
        // x += v cos(theta) dt, y += v sin(theta) dt, theta += omega dt, with the old theta.
        let p = sim.poses()[0];
        let th = -std::f64::consts::FRAC_PI_2;
        assert_eq!(p.x, 8.0 + row.v * th.cos() * 0.1);
        assert_eq!(p.y, row.v * th.sin() * 0.1);
        assert_eq!(p.theta, th + row.omega * 0.1);
        assert!((sim.time() - 0.1).abs() < 1e-15);
    }

    #[test]
    fn csv_rows_leave_missing_values_empty() {
        let row = Row {
            t: 0.5,
            vehicle: 3,
            x: 1.0,
            y: -2.0,
            theta: 0.25,
            v: 2.5,
            omega: -0.3,
            rho: None,
            beta: None,
            e: None,
            target: None,
            state: MissionState::Transit,
        };
        assert_eq!(row.csv_line(), "0.5,3,1,-2,0.25,2.5,-0.3,,,,,transit");
        let row = Row {
            rho: Some(0.1),
            beta: Some(-0.02),
            e: Some(0.003),
            target: Some(12),
            state: MissionState::Circumnavigate,
            ..row
        };
        assert_eq!(
            row.csv_line(),
            "0.5,3,1,-2,0.25,2.5,-0.3,0.1,-0.02,0.003,12,circumnavigate"
        );
        let mut buf = Vec::new();
        write_csv(&mut buf, &[row]).unwrap();
        let text = String::from_utf8(buf).unwrap();
        assert_eq!(text.lines().next(), Some(CSV_HEADER));
        assert_eq!(text.lines().count(), 2);
    }

    #[test]
    fn targets_move_by_eq_27_and_jump_to_the_given_centroid() {
        let c = config(
            "pose = { x = 30.0, y = 0.0 }",
            "points = [[0.0, 0.0], [2.0, 0.0]]\nmotion = { v = 1.0, theta = 0.0, omega = 0.0 }\njumps = [{ t = 0.5, to = [10.0, 20.0] }]",
        );
        let mut sim = Simulation::new(&c).unwrap();
        for _ in 0..5 {
            sim.step();
        }
        // Five steps of 0.1 s at 1 m/s east.
        let t = sim.targets().targets();
        assert!((t[0].x - 0.5).abs() < 1e-12 && (t[1].x - 2.5).abs() < 1e-12);
        sim.step(); // t = 0.5: the jump lands, then the step moves them 0.1 m on.
        let t = sim.targets().targets();
        let (cx, cy) = ((t[0].x + t[1].x) / 2.0, (t[0].y + t[1].y) / 2.0);
        assert!(
            (cx - 10.1).abs() < 1e-9 && (cy - 20.0).abs() < 1e-9,
            "({cx}, {cy})"
        );
        assert!(
            (t[1].x - t[0].x - 2.0).abs() < 1e-12,
            "the group keeps its shape"
        );
    }

    #[test]
    fn settle_time_is_the_start_of_the_last_run_within() {
        let mut s = Settle::default();
        for (t, ok) in [
            (0.0, false),
            (0.1, true),
            (0.2, false),
            (0.3, true),
            (0.4, true),
        ] {
            s.update(t, ok);
        }
        assert_eq!(s.since, Some(0.3));
        s.update(0.5, false);
        assert_eq!(s.since, None);
    }

    #[test]
    fn summary_reports_settling_and_closest_approach() {
        let c = config(
            "pose = { x = 8.0, y = 0.0, theta = -1.5707963267948966 }\nstart = \"circumnavigate\"",
            "points = [[0.0, 0.0]]",
        );
        let run = run(&c, 0, |_, _| {}).unwrap();
        assert_eq!(run.rows.len(), 10);
        let out = run.output;
        let v = &out.summary.vehicles[0];
        assert_eq!(v.id, 7);
        assert_eq!(v.settled_at, Some(0.0), "it starts on the circle");
        assert!(
            (v.closest_approach - 8.0).abs() < 0.05,
            "{}",
            v.closest_approach
        );
        assert_eq!(out.summary.all_settled_at, Some(0.0));
        assert_eq!(out.summary.steps, 10);
    }

    #[test]
    fn the_sink_gets_each_steps_rows_before_the_next_step_is_made() {
        let mut c = config("pose = { x = 30.0, y = 0.0 }", "points = [[0.0, 0.0]]");
        c.duration = 2.0;
        #[derive(Debug, PartialEq)]
        enum Event {
            Rows(f64, usize),
            Progress(u64),
        }
        let events = std::cell::RefCell::new(Vec::new());
        run_streaming(
            &c,
            1,
            |done, _| events.borrow_mut().push(Event::Progress(done)),
            |rows: &[Row], _: &[Target]| {
                events.borrow_mut().push(Event::Rows(rows[0].t, rows.len()));
                Ok::<(), SimError>(())
            },
        )
        .unwrap();
        let events = events.into_inner();
        // Rows of step k, then progress k + 1, for every step: nothing is held to the end.
        let mut want = Vec::new();
        for k in 0..20u64 {
            want.push(Event::Rows((k as f64 * 0.1 * 1e6).round() / 1e6, 1));
            want.push(Event::Progress(k + 1));
        }
        want.push(Event::Progress(20));
        assert_eq!(events, want);
    }

    #[test]
    fn a_failing_sink_stops_the_run_at_once() {
        #[derive(Debug, thiserror::Error)]
        enum Stop {
            #[error("sim")]
            Sim(#[from] SimError),
            #[error("full after {0} steps")]
            Full(usize),
        }
        let mut c = config("pose = { x = 30.0, y = 0.0 }", "points = [[0.0, 0.0]]");
        c.duration = 100.0;
        let mut calls = 0;
        let result = run_streaming(
            &c,
            0,
            |_, _| {},
            |_: &[Row], _: &[Target]| {
                calls += 1;
                if calls == 3 {
                    Err(Stop::Full(calls))
                } else {
                    Ok(())
                }
            },
        );
        assert!(matches!(result, Err(Stop::Full(3))), "{result:?}");
        assert_eq!(calls, 3);
    }

    #[test]
    fn figure_samples_stay_under_the_caps_and_keep_the_ends() {
        for vehicles in [1usize, 10, 1000, 1_000_000] {
            for total in [0u64, 1, 2, 7999, 8000, 8001, 123_457, 1_000_000] {
                let samples = FigureSamples::new(total, vehicles, 1);
                let kept = (0..total).filter(|&k| samples.keeps(k)).count();
                let cap = (FIGURE_POINTS_TOTAL / vehicles).clamp(2, FIGURE_POINTS_PER_VEHICLE);
                assert!(
                    kept <= cap,
                    "{vehicles} vehicles, {total} steps: {kept} kept > {cap}"
                );
                if total > 0 {
                    assert!(samples.keeps(0) && samples.keeps(total - 1));
                }
                if total as usize <= cap {
                    assert_eq!(kept as u64, total, "a short run keeps every step");
                }
            }
        }
        assert!(FIGURE_POINTS_TOTAL / 1000 * 1000 * std::mem::size_of::<FigurePoint>() < 64 << 20);
    }

    #[test]
    fn a_long_run_keeps_a_bounded_decimation_ending_at_the_last_row() {
        let mut c = config("pose = { x = 30.0, y = 0.0 }", "points = [[0.0, 0.0]]");
        c.duration = 2000.0; // 20000 steps, more than one vehicle's cap
        let mut last = None;
        let out = run_streaming(
            &c,
            0,
            |_, _| {},
            |rows: &[Row], _: &[Target]| {
                last = Some(rows[0]);
                Ok::<(), SimError>(())
            },
        )
        .unwrap();
        let kept = &out.samples.vehicles[0];
        assert!(kept.len() <= FIGURE_POINTS_PER_VEHICLE, "{}", kept.len());
        assert_eq!(out.samples.stride, 3);
        assert_eq!(kept[0].t, 0.0);
        assert_eq!(kept[1].t, 0.3);
        let last = last.unwrap();
        assert_eq!(kept.last().unwrap().t, last.t);
        assert_eq!(out.samples.centroid_tracks[0].len(), kept.len());
    }
}
