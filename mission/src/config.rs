//! The mission file (TOML): gains, formation, vehicles, targets, duration, seed and tolerances, with validation that names the offending key.
//!
//! Parsing is pure (`MissionConfig::from_toml_str`); reading the file is the caller's business.
//! Every section is a plain serde struct with `deny_unknown_fields`, so a misspelt key is an error
//! that names it. New optional sections (executive, safety, ...) can be added as `Option<...>`
//! fields of [`MissionConfig`] without touching the rest.

use std::f64::consts::PI;
use std::fmt;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, Normal};
use serde::{Deserialize, Serialize};

use crate::agent::{AgentConfig, StartMode, VehicleAgent, WaitMode};
use crate::allocation::{allocate, Allocation};
use crate::control::Gains;
use crate::geometry::{Direction, Pose};
use crate::stability::{self, ChainReport, LoopReport, StabilityError};
use crate::targets::Target;

/// The whole mission file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MissionConfig {
    /// A name for the mission (figures and summaries show it).
    #[serde(default)]
    pub name: Option<String>,
    /// Simulated mission length, seconds.
    pub duration: f64,
    /// Seed of every random choice (target distributions, unplaced vehicles).
    #[serde(default)]
    pub seed: u64,
    /// Gains and limits (the paper's Table 1 names) and the control period.
    pub control: Gains,
    /// The circle: radius, phase offset, direction, look-ahead, arrival distance.
    pub formation: FormationConfig,
    /// When a vehicle counts as converged, for the summary.
    #[serde(default)]
    pub tolerances: Tolerances,
    /// The vehicles, in the order given.
    pub vehicles: Vec<VehicleConfig>,
    /// Groups of targets.
    pub targets: Vec<TargetGroupConfig>,
    /// How each vehicle's backseat runs the mission (`circum run`), kept whole: the `executive`
    /// crate parses and validates it (`ExecutiveConfig::from_mission`); the simulator ignores it.
    #[serde(default)]
    pub executive: Option<toml::Table>,
}

/// The circle every vehicle flies and how the team gets onto it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationConfig {
    /// Desired radius R_des, m (a vehicle may override it).
    pub radius: f64,
    /// Desired phase offset Delta gamma_des, rad; default 2 pi / n_c for a cluster of n_c vehicles.
    #[serde(default)]
    pub phase_offset: Option<f64>,
    /// Circling direction.
    #[serde(default)]
    pub direction: Direction,
    /// Look-ahead tau, in control steps, for choosing the tracked target (sec. 2.4).
    #[serde(default)]
    pub tau: u32,
    /// Arrival distance rho_o to the boundary point, m (must be below the radius).
    pub rho_o: f64,
    /// Seconds a cluster waits for a missing vehicle before starting without it.
    #[serde(default = "default_wait_timeout")]
    pub wait_timeout: f64,
    /// What a waiting vehicle does: `stop` (the paper) or `loiter` (an AUV that cannot stop).
    #[serde(default)]
    pub wait_mode: WaitMode,
    /// Transit speed to the boundary point, m/s (default v_nom; clamped to [v_min, v_max]).
    #[serde(default)]
    pub transit_speed: Option<f64>,
    /// Turn-rate limit, rad/s, applied to every command (the paper has none).
    #[serde(default)]
    pub omega_max: Option<f64>,
    /// Inside this distance of the tracked target a vehicle steers away, m (default R_des / 4).
    #[serde(default)]
    pub min_standoff: Option<f64>,
}

fn default_wait_timeout() -> f64 {
    120.0
}

/// Convergence tolerances used by the summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    /// |rho| bound, m.
    pub rho: f64,
    /// |beta| bound, rad.
    pub beta: f64,
    /// |e| bound, rad.
    pub e: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rho: 0.5,
            beta: 0.1,
            e: 0.05,
        }
    }
}

/// A pose in the local ENU frame (m, m, rad counter-clockwise from east).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// East, m.
    pub x: f64,
    /// North, m.
    pub y: f64,
    /// Yaw, rad.
    #[serde(default)]
    pub theta: f64,
}

/// One vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleConfig {
    /// Vehicle id, unique in the mission.
    pub id: u32,
    /// Initial pose; when absent the simulator places the vehicle at random (seeded).
    #[serde(default)]
    pub pose: Option<PoseConfig>,
    /// Own desired radius, m (default: formation.radius).
    #[serde(default)]
    pub radius: Option<f64>,
    /// How this vehicle starts.
    #[serde(default)]
    pub start: StartMode,
}

/// A group of targets: given points or a seeded distribution, optionally moving and jumping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetGroupConfig {
    /// Points given inline, `[[x, y], ...]`.
    #[serde(default)]
    pub points: Option<Vec<[f64; 2]>>,
    /// Points drawn from a distribution with the mission seed.
    #[serde(default)]
    pub distribution: Option<DistributionConfig>,
    /// Every point of the group moves with these kinematics (eq. 27).
    #[serde(default)]
    pub motion: Option<MotionConfig>,
    /// At each time the group is translated so that its centroid lands on `to`.
    #[serde(default)]
    pub jumps: Vec<JumpConfig>,
}

/// A seeded distribution of target points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DistributionConfig {
    /// Normal around `center` with standard deviations `sigma = [sx, sy]`.
    Gaussian {
        center: [f64; 2],
        sigma: [f64; 2],
        count: usize,
    },
    /// Uniform in the disc of `radius` around `center`.
    Disc {
        center: [f64; 2],
        radius: f64,
        count: usize,
    },
    /// Uniform in angle on a ring of `radius`, radially uniform over `width`.
    Ring {
        center: [f64; 2],
        radius: f64,
        #[serde(default)]
        width: f64,
        count: usize,
    },
    /// Uniform along the segment `from`-`to`, with normal sideways `jitter` (standard deviation).
    Line {
        from: [f64; 2],
        to: [f64; 2],
        #[serde(default)]
        jitter: f64,
        count: usize,
    },
}

/// Target kinematics (eq. 27): speed, heading and turn rate shared by a group.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotionConfig {
    /// Speed, m/s.
    pub v: f64,
    /// Initial heading, rad counter-clockwise from east.
    #[serde(default)]
    pub theta: f64,
    /// Turn rate, rad/s.
    #[serde(default)]
    pub omega: f64,
}

/// A sudden relocation of a group (the paper's Fig. 5 experiment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JumpConfig {
    /// Mission time of the jump, s.
    pub t: f64,
    /// Where the group's centroid goes, `[x, y]`.
    pub to: [f64; 2],
}

/// One problem found in a config: the key (a TOML path) and what is wrong with its value.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// Key path, e.g. `control.k_rho` or `targets[1].distribution.count`.
    pub key: String,
    /// What is wrong, with the numbers.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.key, self.message)
    }
}

/// Why a mission file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// Not TOML, a misspelt key, a missing key or a value of the wrong type (the message names the key).
    #[error("{0}")]
    Parse(String),
    /// Values out of range; each problem names its key.
    #[error("{}", join_problems(.0))]
    Invalid(Vec<Problem>),
    /// The gains break a stability bound (the error names the bound and its numbers).
    #[error("control: {0}")]
    Unstable(StabilityError),
}

impl From<StabilityError> for ConfigError {
    fn from(e: StabilityError) -> Self {
        ConfigError::Unstable(e)
    }
}

fn join_problems(problems: &[Problem]) -> String {
    problems
        .iter()
        .map(|p| p.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

impl ConfigError {
    /// The problems (one for a parse error, keyed `toml`).
    pub fn problems(&self) -> Vec<Problem> {
        match self {
            ConfigError::Parse(message) => vec![Problem {
                key: "toml".into(),
                message: message.clone(),
            }],
            ConfigError::Invalid(problems) => problems.clone(),
            ConfigError::Unstable(e) => vec![Problem {
                key: "control".into(),
                message: e.to_string(),
            }],
        }
    }
}

/// Largest number of generated points in one group (keeps a typo from eating the memory).
pub const MAX_GROUP_POINTS: usize = 10_000_000;
/// Largest number of simulation steps (duration / dt).
pub const MAX_STEPS: f64 = 1e8;

impl MissionConfig {
    /// Parses a mission file and checks its values (not yet the stability bounds: see `check`).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: MissionConfig =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let problems = config.value_problems();
        if problems.is_empty() {
            Ok(config)
        } else {
            Err(ConfigError::Invalid(problems))
        }
    }

    /// Number of vehicles n.
    pub fn n(&self) -> usize {
        self.vehicles.len()
    }

    /// The desired radius of vehicle `index` (its own or the formation's).
    pub fn vehicle_radius(&self, index: usize) -> f64 {
        self.vehicles
            .get(index)
            .and_then(|v| v.radius)
            .unwrap_or(self.formation.radius)
    }

    /// Number of simulation steps, round(duration / dt).
    pub fn steps(&self) -> u64 {
        (self.duration / self.control.dt).round().max(0.0) as u64
    }

    /// Every value-range problem of the file, each naming its key.
    pub fn value_problems(&self) -> Vec<Problem> {
        let mut p = Problems::default();
        p.positive("duration", self.duration);
        let c = &self.control;
        p.positive("control.k_rho", c.k_rho);
        p.positive("control.k_beta", c.k_beta);
        p.positive("control.k_gamma", c.k_gamma);
        p.positive("control.v_min", c.v_min);
        p.positive("control.v_nom", c.v_nom);
        p.positive("control.v_max", c.v_max);
        p.positive("control.dt", c.dt);
        if c.v_min.is_finite() && c.v_max.is_finite() && c.v_min > c.v_max {
            p.push(
                "control.v_min",
                format!("v_min = {} is above v_max = {}", c.v_min, c.v_max),
            );
        }
        if c.v_nom < c.v_min || c.v_nom > c.v_max {
            p.push(
                "control.v_nom",
                format!(
                    "v_nom = {} is outside [v_min, v_max] = [{}, {}]",
                    c.v_nom, c.v_min, c.v_max
                ),
            );
        }
        if self.duration.is_finite() && c.dt.is_finite() && c.dt > 0.0 {
            let steps = self.duration / c.dt;
            if steps > MAX_STEPS {
                p.push(
                    "duration",
                    format!(
                        "duration / dt = {steps:.0} steps is more than the {MAX_STEPS:.0} allowed"
                    ),
                );
            }
        }

        let f = &self.formation;
        p.positive("formation.radius", f.radius);
        p.positive("formation.rho_o", f.rho_o);
        if f.rho_o.is_finite() && f.radius.is_finite() && f.rho_o >= f.radius {
            p.push(
                "formation.rho_o",
                format!(
                    "rho_o = {} must be below formation.radius = {} (sec. 2.2: rho <= rho_o < R_des)",
                    f.rho_o, f.radius
                ),
            );
        }
        if let Some(offset) = f.phase_offset {
            if !(offset.is_finite() && offset > 0.0 && offset <= 2.0 * PI) {
                p.push(
                    "formation.phase_offset",
                    format!("phase_offset = {offset} must be in (0, 2 pi]"),
                );
            }
        }
        p.positive("formation.wait_timeout", f.wait_timeout);
        if let Some(v) = f.transit_speed {
            p.positive("formation.transit_speed", v);
        }
        if let Some(w) = f.omega_max {
            p.positive("formation.omega_max", w);
        }
        if let Some(d) = f.min_standoff {
            p.positive("formation.min_standoff", d);
            if d.is_finite() && f.radius.is_finite() && d >= f.radius {
                p.push(
                    "formation.min_standoff",
                    format!(
                        "min_standoff = {d} must be below formation.radius = {}",
                        f.radius
                    ),
                );
            }
        }

        p.positive("tolerances.rho", self.tolerances.rho);
        p.positive("tolerances.beta", self.tolerances.beta);
        p.positive("tolerances.e", self.tolerances.e);

        if self.vehicles.is_empty() {
            p.push("vehicles", "at least one vehicle is needed".into());
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            if let Some(j) = self.vehicles[..i].iter().position(|w| w.id == v.id) {
                p.push(
                    format!("vehicles[{i}].id"),
                    format!("id {} is already used by vehicles[{j}]", v.id),
                );
            }
            if let Some(pose) = v.pose {
                p.finite(format!("vehicles[{i}].pose.x"), pose.x);
                p.finite(format!("vehicles[{i}].pose.y"), pose.y);
                p.finite(format!("vehicles[{i}].pose.theta"), pose.theta);
            }
            if let Some(r) = v.radius {
                p.positive(format!("vehicles[{i}].radius"), r);
                if r.is_finite() && f.rho_o.is_finite() && r <= f.rho_o {
                    p.push(
                        format!("vehicles[{i}].radius"),
                        format!("radius = {r} must be above formation.rho_o = {}", f.rho_o),
                    );
                }
            }
        }

        if self.targets.is_empty() {
            p.push("targets", "at least one target group is needed".into());
        }
        for (i, g) in self.targets.iter().enumerate() {
            g.problems(&format!("targets[{i}]"), self.duration, &mut p);
        }
        p.0
    }

    /// The initial target points of every group, in order (seeded by `seed` and the group index).
    pub fn initial_target_points(&self) -> Vec<Vec<[f64; 2]>> {
        self.targets
            .iter()
            .enumerate()
            .map(|(i, g)| g.initial_points(self.seed, i as u64))
            .collect()
    }
}

impl TargetGroupConfig {
    fn problems(&self, key: &str, duration: f64, p: &mut Problems) {
        match (&self.points, &self.distribution) {
            (Some(_), Some(_)) => p.push(
                key,
                "give either `points` or `distribution`, not both".into(),
            ),
            (None, None) => p.push(
                key,
                "give `points = [[x, y], ...]` or a `distribution`".into(),
            ),
            _ => {}
        }
        if let Some(points) = &self.points {
            if points.is_empty() {
                p.push(format!("{key}.points"), "the list is empty".into());
            }
            for (j, q) in points.iter().enumerate() {
                if !(q[0].is_finite() && q[1].is_finite()) {
                    p.push(
                        format!("{key}.points[{j}]"),
                        format!("[{}, {}] is not a finite point", q[0], q[1]),
                    );
                }
            }
        }
        if let Some(d) = &self.distribution {
            let dk = format!("{key}.distribution");
            let count = match d {
                DistributionConfig::Gaussian {
                    center,
                    sigma,
                    count,
                } => {
                    p.point(format!("{dk}.center"), *center);
                    if !(sigma[0] >= 0.0
                        && sigma[1] >= 0.0
                        && sigma[0].is_finite()
                        && sigma[1].is_finite())
                    {
                        p.push(
                            format!("{dk}.sigma"),
                            format!(
                                "sigma = [{}, {}] must be finite and >= 0",
                                sigma[0], sigma[1]
                            ),
                        );
                    }
                    *count
                }
                DistributionConfig::Disc {
                    center,
                    radius,
                    count,
                } => {
                    p.point(format!("{dk}.center"), *center);
                    p.positive(format!("{dk}.radius"), *radius);
                    *count
                }
                DistributionConfig::Ring {
                    center,
                    radius,
                    width,
                    count,
                } => {
                    p.point(format!("{dk}.center"), *center);
                    p.positive(format!("{dk}.radius"), *radius);
                    if !(width.is_finite() && *width >= 0.0 && *width <= 2.0 * radius) {
                        p.push(
                            format!("{dk}.width"),
                            format!(
                                "width = {width} must be in [0, 2 radius = {}]",
                                2.0 * radius
                            ),
                        );
                    }
                    *count
                }
                DistributionConfig::Line {
                    from,
                    to,
                    jitter,
                    count,
                } => {
                    p.point(format!("{dk}.from"), *from);
                    p.point(format!("{dk}.to"), *to);
                    if !(jitter.is_finite() && *jitter >= 0.0) {
                        p.push(
                            format!("{dk}.jitter"),
                            format!("jitter = {jitter} must be >= 0"),
                        );
                    }
                    *count
                }
            };
            if count == 0 || count > MAX_GROUP_POINTS {
                p.push(
                    format!("{dk}.count"),
                    format!("count = {count} must be in 1..={MAX_GROUP_POINTS}"),
                );
            }
        }
        if let Some(m) = self.motion {
            p.finite(format!("{key}.motion.v"), m.v);
            p.finite(format!("{key}.motion.theta"), m.theta);
            p.finite(format!("{key}.motion.omega"), m.omega);
        }
        let mut last = 0.0;
        for (j, jump) in self.jumps.iter().enumerate() {
            let jk = format!("{key}.jumps[{j}]");
            if !(jump.t.is_finite() && jump.t > last && jump.t <= duration) {
                p.push(
                    format!("{jk}.t"),
                    format!(
                        "t = {} must be after {last} (the previous jump or the start) and not after duration = {duration}",
                        jump.t
                    ),
                );
            }
            if jump.t.is_finite() {
                last = jump.t.max(last);
            }
            p.point(format!("{jk}.to"), jump.to);
        }
    }

    /// The group's points at time 0; distributions are drawn from ChaCha8(seed), stream = group index.
    pub fn initial_points(&self, seed: u64, group: u64) -> Vec<[f64; 2]> {
        if let Some(points) = &self.points {
            return points.clone();
        }
        let Some(d) = &self.distribution else {
            return Vec::new();
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(group);
        d.sample(&mut rng)
    }
}

impl DistributionConfig {
    /// Number of points drawn.
    pub fn count(&self) -> usize {
        match self {
            DistributionConfig::Gaussian { count, .. }
            | DistributionConfig::Disc { count, .. }
            | DistributionConfig::Ring { count, .. }
            | DistributionConfig::Line { count, .. } => *count,
        }
    }

    /// Draws the points (values must have passed validation; bad ones give an empty list).
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<[f64; 2]> {
        let n = self.count().min(MAX_GROUP_POINTS);
        let mut out = Vec::with_capacity(n);
        match *self {
            DistributionConfig::Gaussian { center, sigma, .. } => {
                let (Ok(nx), Ok(ny)) = (Normal::new(0.0, sigma[0]), Normal::new(0.0, sigma[1]))
                else {
                    return out;
                };
                for _ in 0..n {
                    out.push([center[0] + nx.sample(rng), center[1] + ny.sample(rng)]);
                }
            }
            DistributionConfig::Disc { center, radius, .. } => {
                for _ in 0..n {
                    // sqrt makes the density uniform over the area.
                    let r = radius * rng.random::<f64>().sqrt();
                    let a = 2.0 * PI * rng.random::<f64>();
                    out.push([center[0] + r * a.cos(), center[1] + r * a.sin()]);
                }
            }
            DistributionConfig::Ring {
                center,
                radius,
                width,
                ..
            } => {
                for _ in 0..n {
                    let r = radius + width * (rng.random::<f64>() - 0.5);
                    let a = 2.0 * PI * rng.random::<f64>();
                    out.push([center[0] + r * a.cos(), center[1] + r * a.sin()]);
                }
            }
            DistributionConfig::Line {
                from, to, jitter, ..
            } => {
                let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
                let len = dx.hypot(dy);
                let (nx, ny) = if len > 0.0 {
                    (-dy / len, dx / len)
                } else {
                    (0.0, 0.0)
                };
                let Ok(side) = Normal::new(0.0, jitter) else {
                    return out;
                };
                for _ in 0..n {
                    let s = rng.random::<f64>();
                    let o = side.sample(rng);
                    out.push([from[0] + s * dx + o * nx, from[1] + s * dy + o * ny]);
                }
            }
        }
        out
    }
}

/// Collects problems with small helpers for the common checks.
#[derive(Default)]
struct Problems(Vec<Problem>);

impl Problems {
    fn push(&mut self, key: impl Into<String>, message: String) {
        self.0.push(Problem {
            key: key.into(),
            message,
        });
    }

    fn positive(&mut self, key: impl Into<String>, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            self.push(key, format!("{name} = {value} must be a finite number > 0"));
        }
    }

    fn finite(&mut self, key: impl Into<String>, value: f64) {
        if !value.is_finite() {
            let key = key.into();
            let name = key.rsplit('.').next().unwrap_or(&key).to_string();
            self.push(key, format!("{name} = {value} must be finite"));
        }
    }

    fn point(&mut self, key: impl Into<String>, q: [f64; 2]) {
        if !(q[0].is_finite() && q[1].is_finite()) {
            self.push(key, format!("[{}, {}] is not a finite point", q[0], q[1]));
        }
    }
}

/// What `check` derives from a valid mission: allocation, stability margins, warnings, agents.
#[derive(Debug, Clone)]
pub struct Facts {
    /// Number of vehicles n.
    pub n: usize,
    /// Every target at time 0 (groups concatenated in file order), with its motion.
    pub targets: Vec<Target>,
    /// For each target, the index of its `[[targets]]` group in the file.
    pub target_group: Vec<usize>,
    /// The initial pose of every vehicle (given, or placed with the seed).
    pub initial_poses: Vec<Pose>,
    /// Which vehicles were placed with the seed (no `pose` in the file).
    pub placed: Vec<bool>,
    /// Clusters and the Alg. 1 assignment of every vehicle (fixed for the mission).
    pub allocation: Allocation,
    /// The (rho, beta) loop's margins over [v_min, v_max].
    pub loop_report: LoopReport,
    /// The phase chain's margins for each cluster size in use.
    pub chains: Vec<ChainReport>,
    /// Things that are allowed but worth knowing (eq. 21, clusters without vehicles, ...).
    pub warnings: Vec<String>,
    /// One agent configuration per vehicle.
    pub agent_configs: Vec<AgentConfig>,
}

impl Facts {
    /// The agents, one per vehicle, in file order.
    pub fn agents(&self, config: &MissionConfig) -> Vec<VehicleAgent> {
        config
            .vehicles
            .iter()
            .zip(&self.agent_configs)
            .zip(&self.allocation.assignments)
            .map(|((v, c), a)| VehicleAgent::new(v.id, *c, *a))
            .collect()
    }
}

/// Seed stream for placing vehicles without a pose (distinct from every target group's stream).
const PLACEMENT_STREAM: u64 = u64::MAX;

impl MissionConfig {
    /// Parses, checks values and stability, and derives the facts, in one call.
    pub fn load(text: &str) -> Result<(Self, Facts), ConfigError> {
        let config = Self::from_toml_str(text)?;
        let facts = config.check()?;
        Ok((config, facts))
    }

    /// Every target at time 0 with its group's motion, and the group index of each.
    pub fn initial_targets(&self) -> (Vec<Target>, Vec<usize>) {
        let mut targets = Vec::new();
        let mut group = Vec::new();
        for (i, (g, points)) in self
            .targets
            .iter()
            .zip(self.initial_target_points())
            .enumerate()
        {
            let m = g.motion.unwrap_or(MotionConfig {
                v: 0.0,
                theta: 0.0,
                omega: 0.0,
            });
            for [x, y] in points {
                targets.push(Target {
                    x,
                    y,
                    theta: m.theta,
                    v: m.v,
                    omega: m.omega,
                });
                group.push(i);
            }
        }
        (targets, group)
    }

    /// Initial poses: as given, or drawn with the seed in the annulus between r_max + R_des and
    /// r_max + 3 R_des around the centroid of all targets (r_max = spread + R_des, as Alg. 1),
    /// heading uniform. Returns the poses and which were drawn.
    pub fn initial_poses(&self, targets: &[Target]) -> (Vec<Pose>, Vec<bool>) {
        let r_des = self.formation.radius;
        let n = targets.len().max(1) as f64;
        let cx = targets.iter().map(|t| t.x).sum::<f64>() / n;
        let cy = targets.iter().map(|t| t.y).sum::<f64>() / n;
        let spread = targets
            .iter()
            .map(|t| (t.x - cx).hypot(t.y - cy))
            .fold(0.0, f64::max);
        let r_max = spread + r_des;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(PLACEMENT_STREAM);
        self.vehicles
            .iter()
            .map(|v| match v.pose {
                Some(p) => (Pose::new(p.x, p.y, p.theta), false),
                None => {
                    let r = r_max + r_des + 2.0 * r_des * rng.random::<f64>();
                    let a = 2.0 * PI * rng.random::<f64>();
                    let th = 2.0 * PI * rng.random::<f64>() - PI;
                    (Pose::new(cx + r * a.cos(), cy + r * a.sin(), th), true)
                }
            })
            .unzip()
    }

    /// Validates stability and derives allocation, margins, warnings and agent configurations.
    /// Assumes `value_problems()` is empty (as after `from_toml_str`).
    pub fn check(&self) -> Result<Facts, ConfigError> {
        let problems = self.value_problems();
        if !problems.is_empty() {
            return Err(ConfigError::Invalid(problems));
        }
        let f = &self.formation;
        let (targets, target_group) = self.initial_targets();
        let (initial_poses, placed) = self.initial_poses(&targets);
        let positions: Vec<(f64, f64)> = initial_poses.iter().map(|p| (p.x, p.y)).collect();
        let allocation = allocate(&positions, &targets, f.radius, f.direction);

        let mut sizes: Vec<usize> = allocation
            .assignments
            .iter()
            .flatten()
            .map(|a| a.cluster_size)
            .collect();
        sizes.sort_unstable();
        sizes.dedup();
        let (loop_report, chains) = stability::check(&self.control, &sizes)?;

        let mut warnings: Vec<String> =
            loop_report.warnings.iter().map(|w| w.to_string()).collect();
        let mut served = vec![false; allocation.clusters.len()];
        for a in allocation.assignments.iter().flatten() {
            if let Some(s) = served.get_mut(a.cluster) {
                *s = true;
            }
        }
        for (c, cl) in allocation.clusters.iter().enumerate() {
            if !served[c] {
                warnings.push(format!(
                    "cluster {c} ({} targets around ({:.1}, {:.1})) gets no vehicle: {} clusters, {} vehicles",
                    cl.members.len(),
                    cl.centroid.0,
                    cl.centroid.1,
                    allocation.clusters.len(),
                    self.n()
                ));
            }
        }
        for (i, a) in allocation.assignments.iter().enumerate() {
            if a.is_none() {
                warnings.push(format!(
                    "vehicles[{i}] (id {}) has no cluster and will hold where it starts",
                    self.vehicles[i].id
                ));
            }
        }
        if let Some(offset) = f.phase_offset {
            for &n_c in &sizes {
                if offset * n_c as f64 > 2.0 * PI + 1e-9 {
                    warnings.push(format!(
                        "formation.phase_offset = {offset:.4} times {n_c} vehicles of a cluster exceeds 2 pi: the chain cannot close evenly"
                    ));
                }
            }
        }
        let c = &self.control;
        let alias_rate = PI / c.dt;
        if f.omega_max.is_none_or(|w| w >= alias_rate) {
            // Eq. 16's K_rho rho / dt term alone reaches pi / dt at |rho| = pi / K_rho; beyond it
            // the Euler step turns by more than half a revolution and can lock into a spurious
            // orbit (omega dt near -2 pi) far outside the circle.
            warnings.push(format!(
                "formation.omega_max is not set below pi / dt = {alias_rate:.2} rad/s: eq. 16 exceeds it once |rho| > pi / K_rho = {:.2} m, and the Euler model then aliases the turn",
                PI / c.k_rho
            ));
        }
        if f.tau == 0 && targets.len() > 1 {
            warnings.push(format!(
                "formation.tau = 0 with {} targets: the tracked target may switch abruptly (sec. 2.4 predicts tau steps ahead)",
                targets.len()
            ));
        }

        let agent_configs = self
            .vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let n_c = allocation.assignments[i].map_or(1, |a| a.cluster_size);
                let r_des = self.vehicle_radius(i);
                let mut c = AgentConfig::new(self.control, r_des, n_c);
                if let Some(offset) = f.phase_offset {
                    c.delta_gamma = offset;
                }
                c.direction = f.direction;
                c.tau = f.tau;
                c.rho_o = f.rho_o;
                c.start_timeout = f.wait_timeout;
                c.wait_mode = f.wait_mode;
                if let Some(s) = f.transit_speed {
                    c.transit_speed = s;
                }
                c.omega_max = f.omega_max;
                if let Some(d) = f.min_standoff {
                    c.min_standoff = d;
                }
                c.start = v.start;
                c
            })
            .collect();

        Ok(Facts {
            n: self.n(),
            targets,
            target_group,
            initial_poses,
            placed,
            allocation,
            loop_report,
            chains,
            warnings,
            agent_configs,
        })
    }
}
