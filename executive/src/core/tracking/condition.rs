//! The tracker's conditions (the animal lost, a vehicle too close to where it may be, bearings
//! that disagree with the estimate), their kinds and numbers, and the records of their changes.

use std::collections::BTreeMap;

use estimation::tracker::{Consistency, LostReason};
use message_text::Num;
use telemetry::Telemetry;

use super::super::condition_change;

/// A condition of the tracker the verdict acts on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackCondition {
    /// The tracker lost the animal (and `on_lost = "release"`).
    Lost(LostReason),
    /// This vehicle is `distance` m from the estimate, closer than `min` m to the disc of
    /// radius `region` m where the animal may be (logged; the controller's standoff escape acts
    /// on it).
    TooClose {
        distance: f64,
        min: f64,
        region: f64,
    },
    /// The bearings disagree with the estimate: their mean normalised innovation over the
    /// window is outside its bounds (logged; the region takes the whole cloud).
    Inconsistent(Consistency),
}

impl TrackCondition {
    /// The condition's kind, as `/conditions` records it: the same while it holds.
    pub fn kind(&self) -> &'static str {
        match self {
            TrackCondition::Lost(_) => "track_lost",
            TrackCondition::TooClose { .. } => "too_close",
            TrackCondition::Inconsistent(_) => "bearings_inconsistent",
        }
    }

    /// Its numbers by name, for the `/conditions` record.
    pub fn numbers(&self) -> BTreeMap<String, f64> {
        let named: Vec<(&str, f64)> = match *self {
            TrackCondition::Lost(LostReason::NoDetection { since_s }) => vec![("since_s", since_s)],
            TrackCondition::Lost(LostReason::EssCollapse { ess }) => vec![("ess", ess)],
            TrackCondition::TooClose {
                distance,
                min,
                region,
            } => vec![
                ("distance_m", distance),
                ("min_m", min),
                ("region_m", region),
            ],
            TrackCondition::Inconsistent(c) => vec![
                ("nis_mean", c.nis_mean),
                ("window", c.window as f64),
                ("lower", c.lower),
                ("upper", c.upper),
                ("inflation", c.inflation),
            ],
        };
        named.into_iter().map(|(k, v)| (k.to_string(), v)).collect()
    }

    /// The condition's name in words, the same while it holds (its numbers change).
    pub fn name(&self) -> &'static str {
        match self {
            TrackCondition::Lost(_) => "track lost",
            TrackCondition::TooClose { .. } => "too close to the estimate",
            TrackCondition::Inconsistent(_) => "bearings inconsistent",
        }
    }
}

/// `name: numbers`, as the safety envelope words its breaches (for people: readers key on the
/// kind and numbers).
impl std::fmt::Display for TrackCondition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = self.name();
        match self {
            TrackCondition::Lost(LostReason::NoDetection { since_s }) => {
                write!(f, "{name}: no detection for {since_s:.1} s")
            }
            TrackCondition::Lost(LostReason::EssCollapse { ess }) => {
                write!(f, "{name}: cloud collapsed (ESS {ess:.1})")
            }
            TrackCondition::TooClose {
                distance,
                min,
                region,
            } => write!(
                f,
                "{name}: {distance:.1} m < {} m + {region:.1} m where the animal may be",
                Num(*min)
            ),
            TrackCondition::Inconsistent(c) => write!(
                f,
                "{name}: NIS mean {:.2} over {} bearings outside [{:.2}, {:.2}] (motion noise x{:.2})",
                c.nis_mean, c.window, c.lower, c.upper, c.inflation
            ),
        }
    }
}

/// Records as the safety envelope's: `breach: X` and a raised condition when one is raised,
/// `cleared: X` (with its last numbers) and a cleared one when it clears, both when one condition
/// gives way to another; `raised` holds the condition in force.
pub(super) fn transition(
    raised: &mut Option<TrackCondition>,
    now: f64,
    condition: Option<TrackCondition>,
) -> Vec<Telemetry> {
    let change = |c: &TrackCondition, up| {
        condition_change(now, "tracker", c.kind(), up, c.numbers(), c.to_string())
    };
    let records = match (&*raised, &condition) {
        (None, None) => Vec::new(),
        (Some(was), Some(c)) if was.kind() == c.kind() => Vec::new(),
        (None, Some(c)) => change(c, true).to_vec(),
        (Some(was), None) => change(was, false).to_vec(),
        (Some(was), Some(c)) => [change(was, false), change(c, true)].concat(),
    };
    *raised = condition;
    records
}
