//! The safety envelope: each control period, decides from plain inputs (time is an argument)
//! whether the backseat may command, and names every breached condition with its numbers.
//!
//! Conditions: the latest fix outside the operating region (a lat/lon polygon), closer than
//! `min_standoff_m` to any target, mission time over `max_mission_time_s`, fix or heading older than
//! its limit (or none yet), a fix whose latency is over `max_fix_latency_s`, the frontseat's link
//! down, data stale, mode refusing commands or a safety error, and a power fault (`$OPI` battery
//! state `F` or leak flag 1). A stale peer is no breach: it is listed so the controller drops it
//! from the chain.
//!
//! Verdict: `Command` when nothing is breached. A breach of a kind in `abort_on` (default: leaving
//! the region and running over the maximum mission time) gives `Abort`: the frontseat's mission is
//! stopped (`$OMSTOP` until acknowledged), then the helm stays released, for good. Any other breach
//! goes by `on_breach` (`Release`: stop commanding so the frontseat's own mission takes over; or
//! `SafeCommand`). A frontseat condition always gives `Release` and delays an abort until it clears
//! (the frontseat's safety rules win, a stale or down link cannot carry an `$OMSTOP`, and a command
//! could not be obeyed anyway); so staleness only releases by default: a fix or heading gap is
//! usually the link's or the sensor's, and releasing hands the vehicle back to its own mission. The envelope is *armed* by the first period with every condition clear; before
//! that it releases (nothing has been commanded yet) and `resume = "never"` does not latch, so the
//! wait for the first fix does not end the mission. Once armed, `resume = "auto"` commands again as
//! soon as every condition has cleared; `resume = "never"` latches the breach action for good. An
//! abort also waits for the envelope to be armed: a vehicle never commanded is the frontseat's.
//!
//! A power fault goes by `on_power_fault`: `"abort"` (the default, as PeRL ends on a fault) aborts
//! at once, armed or not and whatever frontseat condition holds (the link keeps the `$OMSTOP`
//! pending across reconnects until acknowledged); `"release"` treats it as a frontseat condition.
//!
//! ```toml
//! [safety]
//! region = [[41.50, -70.70], [41.50, -70.60], [41.60, -70.60], [41.60, -70.70]]  # [lat, lon]
//! min_standoff_m = 10.0
//! max_mission_time_s = 3600.0
//! fix_stale_s = 5.0             # since the fix arrived: its latency does not count against it
//! max_fix_latency_s = 15.0       # from its time of validity to its arrival
//! heading_stale_s = 2.0
//! peer_stale_s = 10.0
//! on_breach = "safe_command"      # or "release" (default)
//! safe_command = { kind = "heading_speed", heading_deg = 90.0, depth_ft = 0.0, max_pitch_deg = 20.0, speed_kn = 1.0 }
//! # or { kind = "actuators", yaw_top = 128, yaw_bottom = 128, pitch_left = 128, pitch_right = 128, motor = 128 }
//! resume = "auto"                 # or "never"
//! abort_on = ["region", "mission_time"]   # the default; [] never aborts; also "fix", "heading", "standoff"
//! on_power_fault = "abort"        # the default; or "release"
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;

use geo::{Area, BoundingRect, Contains, LineString, Point, Polygon, Validation};
use message_text::Num;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The `[safety]` table of the mission config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// Operating region, vertices as [lat_deg, lon_deg] in order (either winding; not repeated at
    /// the end). Edges are straight in lat/lon; an edge spans less than 180 degrees of longitude,
    /// so a region may cross the 180th meridian but not wind around a pole. Empty (the
    /// default): no region (`circum check` warns).
    #[serde(default)]
    pub region: Vec<[f64; 2]>,
    /// Least allowed distance from our ENU position to any target, metres (default 0).
    #[serde(default)]
    pub min_standoff_m: f64,
    /// Longest allowed mission, seconds from mission start (default: none, `circum check`
    /// warns; the run's duration still ends it).
    #[serde(default)]
    pub max_mission_time_s: Option<f64>,
    /// Oldest usable fix, seconds since it arrived. Always on: a mission may change it, never
    /// switch it off. A fix's latency (validity to arrival) is budgeted by `max_fix_latency_s`, so
    /// a known GPS latency never makes every fix stale.
    #[serde(default = "default_fix_stale")]
    pub fix_stale_s: f64,
    /// Largest usable fix latency, seconds from its time of validity to its arrival (always on).
    #[serde(default = "default_max_fix_latency")]
    pub max_fix_latency_s: f64,
    /// Oldest usable heading, seconds (always on).
    #[serde(default = "default_heading_stale")]
    pub heading_stale_s: f64,
    /// A peer silent for longer than this is dropped from the chain (not a breach), seconds
    /// (always on).
    #[serde(default = "default_peer_stale")]
    pub peer_stale_s: f64,
    /// What a breach does (default "release").
    #[serde(default)]
    pub on_breach: OnBreach,
    /// The command sent while breached when `on_breach = "safe_command"`.
    #[serde(default)]
    pub safe_command: Option<SafeCommand>,
    /// Whether commanding resumes once every condition has cleared (default "auto").
    #[serde(default)]
    pub resume: Resume,
    /// The breaches that abort: `$OMSTOP` until acknowledged, then released for good. Default
    /// `["region", "mission_time"]`: a vehicle out of its area or its time must stop, not carry on
    /// with the frontseat's mission. A frontseat kind is refused (it always releases).
    #[serde(default = "default_abort_on")]
    pub abort_on: BTreeSet<BreachKind>,
    /// What a power fault (`$OPI` battery state `F` or leak flag 1) does (default "abort").
    #[serde(default)]
    pub on_power_fault: OnPowerFault,
}

/// What a power fault does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum OnPowerFault {
    /// Abort at once: `$OMSTOP` until acknowledged, then released for good.
    #[default]
    Abort,
    /// Release, as for a frontseat condition: the frontseat's own mission and rules take over.
    Release,
}

/// The staleness limits a mission without them gets (s): a fix at 1 Hz may miss four, a compass
/// at 10 Hz may pause for two seconds, a peer at 2 Hz may miss twenty reports.
pub const DEFAULT_FIX_STALE_S: f64 = 5.0;
pub const DEFAULT_HEADING_STALE_S: f64 = 2.0;
pub const DEFAULT_PEER_STALE_S: f64 = 10.0;
/// The latency budget a mission without one gets (s): above the online estimate's default search
/// bound (12 s), and twice the 5.5-6 s a fix needed to place the paper's Table 2 band.
pub const DEFAULT_MAX_FIX_LATENCY_S: f64 = 15.0;

fn default_max_fix_latency() -> f64 {
    DEFAULT_MAX_FIX_LATENCY_S
}

fn default_fix_stale() -> f64 {
    DEFAULT_FIX_STALE_S
}

fn default_heading_stale() -> f64 {
    DEFAULT_HEADING_STALE_S
}

fn default_peer_stale() -> f64 {
    DEFAULT_PEER_STALE_S
}

/// The breaches that abort in a mission that does not say: leaving the region, over time.
pub fn default_abort_on() -> BTreeSet<BreachKind> {
    BTreeSet::from([BreachKind::Region, BreachKind::MissionTime])
}

impl Default for SafetyConfig {
    /// The envelope of a mission with no `[safety]` table: the staleness limits only.
    fn default() -> Self {
        SafetyConfig {
            region: Vec::new(),
            min_standoff_m: 0.0,
            max_mission_time_s: None,
            fix_stale_s: DEFAULT_FIX_STALE_S,
            max_fix_latency_s: DEFAULT_MAX_FIX_LATENCY_S,
            heading_stale_s: DEFAULT_HEADING_STALE_S,
            peer_stale_s: DEFAULT_PEER_STALE_S,
            on_breach: OnBreach::default(),
            safe_command: None,
            resume: Resume::default(),
            abort_on: default_abort_on(),
            on_power_fault: OnPowerFault::default(),
        }
    }
}

/// What a breach does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum OnBreach {
    /// Stop commanding; the frontseat's own mission takes over.
    #[default]
    Release,
    /// Keep sending `safe_command`.
    SafeCommand,
}

/// Whether commanding resumes after a breach has cleared.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Resume {
    /// As soon as every condition has cleared.
    #[default]
    Auto,
    /// Never, once armed: the breach action stays until restart.
    Never,
}

/// A fixed command to hold while breached, in the frontseat's own terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SafeCommand {
    /// `$OMS`: the frontseat's autopilot holds heading, depth and speed.
    HeadingSpeed {
        heading_deg: f64,
        depth_ft: f64,
        max_pitch_deg: f64,
        speed_kn: f64,
    },
    /// `$OMP`: raw fin and motor bytes (0x80 neutral).
    Actuators {
        yaw_top: u8,
        yaw_bottom: u8,
        pitch_left: u8,
        pitch_right: u8,
        motor: u8,
    },
}

/// A `[safety]` table the envelope refuses; each names the key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyConfigError {
    #[error("safety.region has {count} vertices; a polygon needs at least 3")]
    RegionTooFew { count: usize },
    #[error("safety.region[{index}] = [{}, {}]: {reason}", Num(*.lat_deg), Num(*.lon_deg))]
    RegionVertex {
        index: usize,
        lat_deg: f64,
        lon_deg: f64,
        reason: &'static str,
    },
    #[error(
        "safety.region winds {turns:+} times around a pole (longitudes do not close); \
         split it or move its vertices"
    )]
    RegionAroundPole { turns: i64 },
    #[error("safety.region is not a simple polygon: {reason}")]
    RegionInvalid { reason: String },
    #[error("safety.{key} = {}: must be finite and {bound}", Num(*.value))]
    Limit {
        key: &'static str,
        value: f64,
        bound: &'static str,
    },
    #[error("safety.on_breach = \"safe_command\" needs a safety.safe_command table")]
    SafeCommandMissing,
    #[error("safety.safe_command is set but safety.on_breach = \"release\" never uses it")]
    SafeCommandUnused,
    #[error(
        "safety.abort_on lists \"{kind}\": a frontseat condition always releases (its rules win, \
         and a down or stale link cannot carry an $OMSTOP)"
    )]
    AbortOnFrontseat { kind: BreachKind },
    #[error(
        "safety.abort_on lists \"power_fault\": a power fault goes by safety.on_power_fault \
         (\"abort\", the default, or \"release\")"
    )]
    AbortOnPowerFault,
    #[error("safety.safe_command.{key} = {}: must be in {range}", Num(*.value))]
    SafeCommandValue {
        key: &'static str,
        value: f64,
        range: &'static str,
    },
}

impl SafetyConfig {
    /// Checks every key (the region included) without building anything else.
    pub fn validate(&self) -> Result<(), SafetyConfigError> {
        if !self.region.is_empty() {
            OperatingRegion::new(&self.region)?;
        }
        let limits = [
            ("min_standoff_m", self.min_standoff_m, true),
            (
                "max_mission_time_s",
                self.max_mission_time_s.unwrap_or(1.0),
                false,
            ),
            ("fix_stale_s", self.fix_stale_s, false),
            ("max_fix_latency_s", self.max_fix_latency_s, false),
            ("heading_stale_s", self.heading_stale_s, false),
            ("peer_stale_s", self.peer_stale_s, false),
        ];
        for (key, value, zero_ok) in limits {
            let ok = value.is_finite() && (value > 0.0 || (zero_ok && value == 0.0));
            if !ok {
                let bound = if zero_ok { ">= 0" } else { "> 0" };
                return Err(SafetyConfigError::Limit { key, value, bound });
            }
        }
        if self.abort_on.contains(&BreachKind::PowerFault) {
            return Err(SafetyConfigError::AbortOnPowerFault);
        }
        if let Some(&kind) = self.abort_on.iter().find(|k| k.is_frontseat()) {
            return Err(SafetyConfigError::AbortOnFrontseat { kind });
        }
        match (self.on_breach, &self.safe_command) {
            (OnBreach::SafeCommand, None) => Err(SafetyConfigError::SafeCommandMissing),
            (OnBreach::Release, Some(_)) => Err(SafetyConfigError::SafeCommandUnused),
            (_, Some(command)) => command.validate(),
            (OnBreach::Release, None) => Ok(()),
        }
    }
}

impl SafeCommand {
    fn validate(&self) -> Result<(), SafetyConfigError> {
        let SafeCommand::HeadingSpeed {
            heading_deg,
            depth_ft,
            max_pitch_deg,
            speed_kn,
        } = *self
        else {
            // Any byte is a valid fin or motor value.
            return Ok(());
        };
        let checks = [
            (
                "heading_deg",
                heading_deg,
                (0.0..360.0).contains(&heading_deg),
                "[0, 360)",
            ),
            ("depth_ft", depth_ft, depth_ft >= 0.0, "[0, inf)"),
            (
                "max_pitch_deg",
                max_pitch_deg,
                max_pitch_deg > 0.0 && max_pitch_deg <= 90.0,
                "(0, 90]",
            ),
            ("speed_kn", speed_kn, speed_kn >= 0.0, "[0, inf)"),
        ];
        for (key, value, ok, range) in checks {
            if !(ok && value.is_finite()) {
                return Err(SafetyConfigError::SafeCommandValue { key, value, range });
            }
        }
        Ok(())
    }
}

/// The operating region as a polygon in (longitude, latitude), longitudes unwrapped so that a
/// region across the 180th meridian is one polygon.
#[derive(Debug, Clone, PartialEq)]
pub struct OperatingRegion {
    polygon: Polygon<f64>,
}

impl OperatingRegion {
    /// From [lat_deg, lon_deg] vertices (see [`SafetyConfig::region`]).
    pub fn new(vertices: &[[f64; 2]]) -> Result<Self, SafetyConfigError> {
        if vertices.len() < 3 {
            return Err(SafetyConfigError::RegionTooFew {
                count: vertices.len(),
            });
        }
        let mut coords: Vec<(f64, f64)> = Vec::with_capacity(vertices.len() + 1);
        for (index, &[lat_deg, lon_deg]) in vertices.iter().enumerate() {
            let vertex_error = |reason| SafetyConfigError::RegionVertex {
                index,
                lat_deg,
                lon_deg,
                reason,
            };
            if !(lat_deg.is_finite() && (-90.0..=90.0).contains(&lat_deg)) {
                return Err(vertex_error("latitude outside [-90, 90]"));
            }
            if !(lon_deg.is_finite() && (-180.0..=180.0).contains(&lon_deg)) {
                return Err(vertex_error("longitude outside [-180, 180]"));
            }
            // Each edge takes the short way round: continue from the previous vertex.
            let lon = match coords.last() {
                Some(&(previous, _)) => previous + wrap_180(lon_deg - previous),
                None => lon_deg,
            };
            coords.push((lon, lat_deg));
        }
        let (first_lon, _) = coords[0];
        let (last_lon, _) = coords[coords.len() - 1];
        let closing = last_lon + wrap_180(first_lon - last_lon);
        let turns = ((closing - first_lon) / 360.0).round() as i64;
        if turns != 0 {
            return Err(SafetyConfigError::RegionAroundPole { turns });
        }
        let polygon = Polygon::new(LineString::from(coords), vec![]);
        polygon
            .check_validation()
            .map_err(|e| SafetyConfigError::RegionInvalid {
                reason: e.to_string(),
            })?;
        // Collinear vertices pass the validation above yet enclose nothing: every fix would
        // be outside. Against the extent squared, so the test does not depend on the size.
        let rect = polygon.bounding_rect();
        let extent = rect.map_or(0.0, |r| r.width().max(r.height()));
        if polygon.unsigned_area() <= 1e-9 * extent * extent {
            return Err(SafetyConfigError::RegionInvalid {
                reason: "it encloses no area (its vertices lie on one line)".to_string(),
            });
        }
        Ok(Self { polygon })
    }

    /// Whether the point is strictly inside (a point on the boundary is outside).
    pub fn contains(&self, lat_deg: f64, lon_deg: f64) -> bool {
        // The polygon's longitudes may run past +-180; try the point's equivalents.
        [lon_deg, lon_deg + 360.0, lon_deg - 360.0]
            .iter()
            .any(|&lon| self.polygon.contains(&Point::new(lon, lat_deg)))
    }
}

/// `value` above `limit`, or NaN (unknown counts as breached).
fn over(value: f64, limit: f64) -> bool {
    value.is_nan() || value > limit
}

/// `value` below `limit`, or NaN.
fn under(value: f64, limit: f64) -> bool {
    value.is_nan() || value < limit
}

/// `degrees` wrapped to [-180, 180).
fn wrap_180(degrees: f64) -> f64 {
    (degrees + 180.0).rem_euclid(360.0) - 180.0
}

/// The latest position fix.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FixInput {
    /// Time of validity, seconds.
    pub t: f64,
    /// When it arrived, seconds (staleness counts from here).
    pub received_t: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// When a peer was last heard from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PeerSeen {
    pub id: u32,
    /// Time of its latest report, seconds.
    pub last_report_t: f64,
}

/// The frontseat's state as the link sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrontseatStatus {
    pub link_up: bool,
    pub data_fresh: bool,
    pub mode_allows_commands: bool,
    /// The mode's name, for the report (e.g. "Park").
    pub mode: String,
    /// The frontseat's safety error, if it reports one (e.g. "Sle leak").
    pub safety_error: Option<String>,
    /// A power fault `$OPI` reports, in words (e.g. "leak ($OPI leak flag 1)").
    #[serde(default)]
    pub power_fault: Option<String>,
}

/// Everything one check looks at.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyInputs<'a> {
    /// Now, seconds (same clock as every time below).
    pub now: f64,
    /// Seconds since the mission started.
    pub mission_elapsed_s: f64,
    pub fix: Option<FixInput>,
    /// Time of the latest heading, seconds.
    pub heading_t: Option<f64>,
    /// Our ENU position [e, n], metres.
    pub own_enu: Option<[f64; 2]>,
    /// Target ENU positions [e, n], metres.
    pub targets: &'a [[f64; 2]],
    pub peers: &'a [PeerSeen],
    pub frontseat: FrontseatStatus,
}

/// A breached condition with the numbers that explain it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "condition", rename_all = "snake_case")]
pub enum Breach {
    OutsideRegion {
        lat_deg: f64,
        lon_deg: f64,
    },
    NoFix,
    FixStale {
        age_s: f64,
        limit_s: f64,
    },
    /// The latest fix arrived this long after its time of validity.
    FixLate {
        latency_s: f64,
        limit_s: f64,
    },
    NoHeading,
    HeadingStale {
        age_s: f64,
        limit_s: f64,
    },
    /// The nearest target inside the standoff.
    Standoff {
        target: usize,
        distance_m: f64,
        min_m: f64,
    },
    MissionTime {
        elapsed_s: f64,
        max_s: f64,
    },
    FrontseatLinkDown,
    FrontseatDataStale,
    FrontseatMode {
        mode: String,
    },
    FrontseatError {
        error: String,
    },
    /// `$OPI` battery state `F` or leak flag 1.
    PowerFault {
        fault: String,
    },
}

/// Which condition a [`Breach`] is, without its numbers (a missing and a stale fix are one kind).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum BreachKind {
    Region,
    Fix,
    Heading,
    Standoff,
    MissionTime,
    FrontseatLink,
    FrontseatData,
    FrontseatMode,
    FrontseatError,
    PowerFault,
}

/// The kind as `abort_on` spells it (`frontseat_link`).
impl fmt::Display for BreachKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Region => "region",
            Self::Fix => "fix",
            Self::Heading => "heading",
            Self::Standoff => "standoff",
            Self::MissionTime => "mission_time",
            Self::FrontseatLink => "frontseat_link",
            Self::FrontseatData => "frontseat_data",
            Self::FrontseatMode => "frontseat_mode",
            Self::FrontseatError => "frontseat_error",
            Self::PowerFault => "power_fault",
        })
    }
}

impl BreachKind {
    /// The frontseat's own conditions, which always release (a power fault with
    /// `on_power_fault = "release"` is released as one of them; with "abort" it aborts first).
    pub fn is_frontseat(self) -> bool {
        matches!(
            self,
            Self::FrontseatLink
                | Self::FrontseatData
                | Self::FrontseatMode
                | Self::FrontseatError
                | Self::PowerFault
        )
    }
}

impl Breach {
    pub fn kind(&self) -> BreachKind {
        match self {
            Self::OutsideRegion { .. } => BreachKind::Region,
            Self::NoFix | Self::FixStale { .. } | Self::FixLate { .. } => BreachKind::Fix,
            Self::NoHeading | Self::HeadingStale { .. } => BreachKind::Heading,
            Self::Standoff { .. } => BreachKind::Standoff,
            Self::MissionTime { .. } => BreachKind::MissionTime,
            Self::FrontseatLinkDown => BreachKind::FrontseatLink,
            Self::FrontseatDataStale => BreachKind::FrontseatData,
            Self::FrontseatMode { .. } => BreachKind::FrontseatMode,
            Self::FrontseatError { .. } => BreachKind::FrontseatError,
            Self::PowerFault { .. } => BreachKind::PowerFault,
        }
    }
}

/// `name` or `name: numbers`; the name is the same while the breach holds, the numbers are not
/// (the live view keys a condition by the text before its first ':').
impl fmt::Display for Breach {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::OutsideRegion { lat_deg, lon_deg } => write!(
                f,
                "outside operating region: fix at {lat_deg:.6}, {lon_deg:.6}"
            ),
            Self::NoFix => write!(f, "no fix yet"),
            Self::FixStale { age_s, limit_s } => {
                write!(f, "fix stale: {age_s:.1} s > {limit_s:.1} s")
            }
            Self::FixLate { latency_s, limit_s } => {
                write!(f, "fix late: it arrived {latency_s:.1} s after its time of validity > max_fix_latency_s {limit_s:.1} s")
            }
            Self::NoHeading => write!(f, "no heading yet"),
            Self::HeadingStale { age_s, limit_s } => {
                write!(f, "heading stale: {age_s:.1} s > {limit_s:.1} s")
            }
            Self::Standoff {
                target,
                distance_m,
                min_m,
            } => write!(
                f,
                "standoff: {distance_m:.1} m from target {target} < {} m",
                Num(*min_m)
            ),
            Self::MissionTime { elapsed_s, max_s } => {
                write!(f, "mission time: {elapsed_s:.1} s > {max_s:.1} s")
            }
            Self::FrontseatLinkDown => write!(f, "frontseat link down"),
            Self::FrontseatDataStale => write!(f, "frontseat data stale"),
            Self::FrontseatMode { mode } => {
                write!(f, "frontseat mode: {mode} does not take commands")
            }
            Self::FrontseatError { error } => write!(f, "frontseat safety error: {error}"),
            Self::PowerFault { fault } => write!(f, "power fault: {fault}"),
        }
    }
}

/// A change in the breached set since the previous check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "transition", content = "breach", rename_all = "snake_case")]
pub enum Transition {
    Raised(Breach),
    /// Cleared, with the numbers it had when last breached.
    Cleared(Breach),
}

/// A peer going stale or coming back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "peer", rename_all = "snake_case")]
pub enum PeerTransition {
    Stale { id: u32, age_s: f64, limit_s: f64 },
    Back { id: u32, age_s: f64 },
}

/// `peer 1 stale: silent for 10.4 s > 10 s` or `peer 1 back: last report 0.4 s ago`.
impl fmt::Display for PeerTransition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Stale { id, age_s, limit_s } => write!(
                f,
                "peer {id} stale: silent for {:.1} s > {} s",
                age_s,
                Num(*limit_s)
            ),
            Self::Back { id, age_s } => {
                write!(f, "peer {id} back: last report {age_s:.1} s ago")
            }
        }
    }
}

/// What the backseat does this period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "verdict", content = "command", rename_all = "snake_case")]
pub enum Verdict {
    /// Command as the controller says.
    Command,
    /// Send nothing; the frontseat's own mission takes over.
    Release,
    /// Send this instead of the controller's command.
    SafeCommand(SafeCommand),
    /// Stop the frontseat's mission (`$OMSTOP` until acknowledged) and command nothing more.
    Abort,
}

/// One check's result, for the executive to act on and log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SafetyReport {
    pub verdict: Verdict,
    /// Every condition breached now, in [`BreachKind`] order.
    pub breaches: Vec<Breach>,
    /// Raised and cleared since the previous check, in [`BreachKind`] order.
    pub transitions: Vec<Transition>,
    /// Whether the first all-clear period has happened.
    pub armed: bool,
    /// When `resume = "never"` latched the breach action (then it holds until restart).
    pub latched_since: Option<f64>,
    /// When a breach in `abort_on` aborted the mission (then the verdict is `Abort` for good).
    pub aborted_since: Option<f64>,
    /// The breaches that aborted, when this check is the one that did.
    pub abort_cause: Vec<Breach>,
    /// Peers (of those given) silent for longer than `peer_stale_s`, ascending id.
    pub stale_peers: Vec<u32>,
    pub peer_transitions: Vec<PeerTransition>,
}

/// The envelope's state between checks: what is breached, armed, latched, and which peers are stale.
#[derive(Debug, Clone)]
pub struct SafetyEnvelope {
    config: SafetyConfig,
    /// None: the mission has no region.
    region: Option<OperatingRegion>,
    active: BTreeMap<BreachKind, Breach>,
    armed: bool,
    latched_since: Option<f64>,
    aborted_since: Option<f64>,
    stale_peers: BTreeSet<u32>,
}

impl SafetyEnvelope {
    pub fn new(config: SafetyConfig) -> Result<Self, SafetyConfigError> {
        config.validate()?;
        let region = if config.region.is_empty() {
            None
        } else {
            Some(OperatingRegion::new(&config.region)?)
        };
        Ok(Self {
            config,
            region,
            active: BTreeMap::new(),
            armed: false,
            latched_since: None,
            aborted_since: None,
            stale_peers: BTreeSet::new(),
        })
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    pub fn region(&self) -> Option<&OperatingRegion> {
        self.region.as_ref()
    }

    /// The conditions breached by `inputs`, in [`BreachKind`] order, without changing any state.
    pub fn breaches(&self, inputs: &SafetyInputs) -> Vec<Breach> {
        let c = &self.config;
        let mut found = Vec::new();
        match inputs.fix {
            Some(fix) => {
                let outside = self
                    .region
                    .as_ref()
                    .is_some_and(|r| !r.contains(fix.lat_deg, fix.lon_deg));
                if outside {
                    found.push(Breach::OutsideRegion {
                        lat_deg: fix.lat_deg,
                        lon_deg: fix.lon_deg,
                    });
                }
                let age_s = inputs.now - fix.received_t;
                if over(age_s, c.fix_stale_s) {
                    found.push(Breach::FixStale {
                        age_s,
                        limit_s: c.fix_stale_s,
                    });
                }
                let latency_s = fix.received_t - fix.t;
                if over(latency_s, c.max_fix_latency_s) {
                    found.push(Breach::FixLate {
                        latency_s,
                        limit_s: c.max_fix_latency_s,
                    });
                }
            }
            None => found.push(Breach::NoFix),
        }
        match inputs.heading_t {
            Some(t) => {
                let age_s = inputs.now - t;
                if over(age_s, c.heading_stale_s) {
                    found.push(Breach::HeadingStale {
                        age_s,
                        limit_s: c.heading_stale_s,
                    });
                }
            }
            None => found.push(Breach::NoHeading),
        }
        if let Some([e, n]) = inputs.own_enu {
            let nearest = inputs
                .targets
                .iter()
                .map(|&[te, tn]| (e - te).hypot(n - tn))
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((target, distance_m)) = nearest {
                if under(distance_m, c.min_standoff_m) {
                    found.push(Breach::Standoff {
                        target,
                        distance_m,
                        min_m: c.min_standoff_m,
                    });
                }
            }
        }
        if let Some(max_s) = c.max_mission_time_s {
            if over(inputs.mission_elapsed_s, max_s) {
                found.push(Breach::MissionTime {
                    elapsed_s: inputs.mission_elapsed_s,
                    max_s,
                });
            }
        }
        let frontseat = &inputs.frontseat;
        if !frontseat.link_up {
            found.push(Breach::FrontseatLinkDown);
        }
        if !frontseat.data_fresh {
            found.push(Breach::FrontseatDataStale);
        }
        if !frontseat.mode_allows_commands {
            found.push(Breach::FrontseatMode {
                mode: frontseat.mode.clone(),
            });
        }
        if let Some(error) = &frontseat.safety_error {
            found.push(Breach::FrontseatError {
                error: error.clone(),
            });
        }
        if let Some(fault) = &frontseat.power_fault {
            found.push(Breach::PowerFault {
                fault: fault.clone(),
            });
        }
        found
    }

    /// One period's check: the verdict, what is breached, and what changed since the last call.
    pub fn check(&mut self, inputs: &SafetyInputs) -> SafetyReport {
        let now_active: BTreeMap<BreachKind, Breach> = self
            .breaches(inputs)
            .into_iter()
            .map(|b| (b.kind(), b))
            .collect();
        let mut transitions = Vec::new();
        for kind in self
            .active
            .keys()
            .chain(now_active.keys())
            .collect::<BTreeSet<_>>()
        {
            match (self.active.get(kind), now_active.get(kind)) {
                (None, Some(raised)) => transitions.push(Transition::Raised(raised.clone())),
                (Some(was), None) => transitions.push(Transition::Cleared(was.clone())),
                _ => {}
            }
        }
        self.active = now_active;

        if self.active.is_empty() && self.latched_since.is_none() {
            self.armed = true;
        }
        if !self.active.is_empty() && self.armed && self.config.resume == Resume::Never {
            self.latched_since.get_or_insert(inputs.now);
        }
        let abort_cause = self.abort_cause(inputs.now);
        let verdict = self.verdict();
        let (stale_peers, peer_transitions) = self.update_peers(inputs);
        SafetyReport {
            verdict,
            breaches: self.active.values().cloned().collect(),
            transitions,
            armed: self.armed,
            latched_since: self.latched_since,
            aborted_since: self.aborted_since,
            abort_cause,
            stale_peers,
            peer_transitions,
        }
    }

    /// Aborts (once) on a power fault under `on_power_fault = "abort"`, or when armed, no
    /// frontseat condition holds and a breach in `abort_on` does; the breaches that did it, when
    /// this call did.
    fn abort_cause(&mut self, now: f64) -> Vec<Breach> {
        if self.aborted_since.is_some() {
            return Vec::new();
        }
        if let Some(fault) = self.active.get(&BreachKind::PowerFault) {
            if self.config.on_power_fault == OnPowerFault::Abort {
                self.aborted_since = Some(now);
                return vec![fault.clone()];
            }
        }
        let frontseat = self.active.keys().any(|k| k.is_frontseat());
        if !self.armed || frontseat {
            return Vec::new();
        }
        let cause: Vec<Breach> = self
            .active
            .iter()
            .filter(|(k, _)| self.config.abort_on.contains(k))
            .map(|(_, b)| b.clone())
            .collect();
        if !cause.is_empty() {
            self.aborted_since = Some(now);
        }
        cause
    }

    fn verdict(&self) -> Verdict {
        if self.aborted_since.is_some() {
            return Verdict::Abort;
        }
        if self.active.is_empty() && self.latched_since.is_none() {
            return Verdict::Command;
        }
        let frontseat = self.active.keys().any(|k| k.is_frontseat());
        if !self.armed || frontseat {
            return Verdict::Release;
        }
        match (self.config.on_breach, &self.config.safe_command) {
            (OnBreach::SafeCommand, Some(command)) => Verdict::SafeCommand(command.clone()),
            _ => Verdict::Release,
        }
    }

    fn update_peers(&mut self, inputs: &SafetyInputs) -> (Vec<u32>, Vec<PeerTransition>) {
        let limit_s = self.config.peer_stale_s;
        let mut stale_now = BTreeSet::new();
        let mut transitions = Vec::new();
        for peer in inputs.peers {
            let age_s = inputs.now - peer.last_report_t;
            let stale = over(age_s, limit_s);
            let was_stale = self.stale_peers.contains(&peer.id);
            if stale {
                stale_now.insert(peer.id);
                if !was_stale {
                    transitions.push(PeerTransition::Stale {
                        id: peer.id,
                        age_s,
                        limit_s,
                    });
                }
            } else if was_stale {
                transitions.push(PeerTransition::Back { id: peer.id, age_s });
            }
        }
        // Peers no longer given are forgotten.
        self.stale_peers = stale_now;
        (self.stale_peers.iter().copied().collect(), transitions)
    }
}
