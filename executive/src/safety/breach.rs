//! The breached conditions, their kinds, and the changes a check reports.

use std::fmt;

use message_text::Num;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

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
    /// Its numbers by field name (`age_s`, `limit_s`, ...), for the `/conditions` record.
    pub fn numbers(&self) -> std::collections::BTreeMap<String, f64> {
        let Ok(serde_json::Value::Object(fields)) = serde_json::to_value(self) else {
            return Default::default();
        };
        fields
            .into_iter()
            .filter_map(|(k, v)| Some((k, v.as_f64()?)))
            .collect()
    }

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

/// `name` or `name: numbers`, in words for people; readers key on [`Breach::kind`] and
/// [`Breach::numbers`], never on this text.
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

impl PeerTransition {
    /// Its stable name ("peer_stale", "peer_back") and its numbers by name.
    pub fn kind_numbers(&self) -> (&'static str, Vec<(&'static str, f64)>) {
        match *self {
            Self::Stale { id, age_s, limit_s } => (
                "peer_stale",
                vec![
                    ("id", f64::from(id)),
                    ("age_s", age_s),
                    ("limit_s", limit_s),
                ],
            ),
            Self::Back { id, age_s } => {
                ("peer_back", vec![("id", f64::from(id)), ("age_s", age_s)])
            }
        }
    }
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
