//! The mission file (TOML): gains, formation, vehicles, targets, duration, seed and tolerances, with validation that names the offending key.
//!
//! Parsing is pure (`MissionConfig::from_toml_str`); reading the file is the caller's business.
//! Every section is a plain serde struct with `deny_unknown_fields`, so a misspelt key is an error
//! that names it. New optional sections (executive, safety, ...) can be added as `Option<...>`
//! fields of [`MissionConfig`] without touching the rest.

use std::fmt;

use message_text::shorten_numbers;
use serde::{Deserialize, Serialize};

use crate::agent::{StartMode, StartWhen, WaitMode};
use crate::control::Gains;
use crate::geometry::Direction;
use crate::stability::StabilityError;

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
    /// What only the lab needs (`circum demo`): the simulated world's tagged animal and the
    /// receivers' model, kept whole like `executive`; `lab::demo` parses it.
    #[serde(default)]
    pub lab: Option<toml::Table>,
    /// The text this was parsed from, so that a table parsed later (`executive`) can say at
    /// which line of the file it is wrong.
    #[serde(skip)]
    pub source: SourceText,
}

/// A config's source text ([`MissionConfig::source`]): never compared (two configs of the same
/// values are equal however they were written), never serialized.
#[derive(Clone, Default)]
pub struct SourceText(pub Option<std::sync::Arc<str>>);

impl PartialEq for SourceText {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl fmt::Debug for SourceText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.0 {
            Some(text) => write!(f, "SourceText({} bytes)", text.len()),
            None => f.write_str("SourceText(none)"),
        }
    }
}

impl SourceText {
    /// Where byte `offset` of the text is: `line L, column C in [table]` (the table header
    /// above it, when there is one); None without a text.
    pub fn locate(&self, offset: usize) -> Option<String> {
        let text = self.0.as_deref()?;
        let offset = offset.min(text.len());
        let before = text.get(..offset)?;
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        let header = before
            .lines()
            .rev()
            .map(str::trim)
            // A header, not a row of an array value (`[40.3, -74.6],`).
            .find(|l| {
                l.starts_with('[')
                    && l.trim_start_matches('[')
                        .starts_with(|c: char| c.is_ascii_alphabetic() || c == '_' || c == '"')
            })
            .map(|l| {
                let name = l.trim_start_matches('[');
                let name = name.find(']').map_or(name, |end| &name[..end]);
                format!(" in [{}]", message_text::elide(name.trim()))
            })
            .unwrap_or_default();
        Some(format!("line {line}, column {column}{header}"))
    }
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
    /// Look-ahead tau, in control steps, for choosing the tracked target (sec. 2.4). Absent:
    /// derived from the turning radius (see [`MissionConfig::tau`]).
    #[serde(default)]
    pub tau: Option<u32>,
    /// Arrival distance rho_o to the boundary point, m (must be below the radius).
    pub rho_o: f64,
    /// Seconds a cluster waits for a missing vehicle before starting without it.
    #[serde(default = "default_wait_timeout")]
    pub wait_timeout: f64,
    /// When a cluster starts circling: `all_waiting` (ours: every vehicle waits at its boundary
    /// point) or `all_close_to_centre` (sec. 2.5: every vehicle closer to the cluster's centre
    /// than R_des + rho_o). `wait_timeout` still starts a vehicle that waited that long.
    #[serde(default)]
    pub start_when: StartWhen,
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
/// Largest number of target points of all groups together (each is tracked every step).
pub const MAX_TOTAL_POINTS: usize = 10_000_000;
/// Largest prediction horizon tau, in steps (sec. 2.4 predicts tau steps ahead; the prediction
/// costs tau steps per use, and the derived tau of a real mission is a few tens).
pub const MAX_TAU: u32 = 10_000;
/// Longest mission, seconds (about 116 days; `circum run --duration` has the same bound).
pub const MAX_DURATION_S: f64 = 1e7;
/// Longest control period dt, seconds: the executive steers once a period.
pub const MAX_DT_S: f64 = 60.0;
/// Farthest coordinate from the ENU origin, and largest length (radii, spreads), metres: the
/// local tangent plane maps 1000 km at most, and a point at 1e300 m made a closest approach of
/// 3 m while the target never moved.
pub const MAX_COORD_M: f64 = 1e6;
/// Fastest target (m/s) and turn rate (rad/s) a motion may give.
pub const MAX_TARGET_SPEED: f64 = 100.0;
pub const MAX_TARGET_TURN_RATE: f64 = 10.0;
/// Largest steps x vehicles of one simulation (about a microsecond each: under half an hour).
pub const MAX_STEP_VEHICLES: f64 = 1e9;

impl MissionConfig {
    /// The look-ahead tau in use: the configured one, else the least that makes the predicted
    /// pose run ahead by the minimum turning radius, v / omega_max, at any speed: sec. 2.4's
    /// minimal tau, so a new closest target is seen a turning radius before the robot could
    /// come within R_des of it. That is ceil(1 / (omega_max dt)) steps (omega_max unset: the
    /// fastest turn the Euler model resolves, pi / dt), at least 1.
    pub fn tau(&self) -> u32 {
        self.formation.tau.unwrap_or_else(|| {
            let dt = self.control.dt;
            let omega = self
                .formation
                .omega_max
                .unwrap_or(std::f64::consts::PI / dt);
            let steps = (1.0 / (omega * dt)).ceil();
            if steps.is_finite() {
                (steps as u32).clamp(1, MAX_TAU)
            } else {
                1
            }
        })
    }

    /// Parses a mission file and checks its values (not yet the stability bounds: see `check`).
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let mut config: MissionConfig = toml::from_str(text)
            .map_err(|e| ConfigError::Parse(shorten_numbers(&e.to_string())))?;
        config.source = SourceText(Some(text.into()));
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
}

mod check;
mod facts;

pub use facts::Facts;
