//! The `[safety]` table: its keys, their defaults, and the checks that refuse a bad one.

use std::collections::BTreeSet;

use message_text::Num;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{BreachKind, OperatingRegion};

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
