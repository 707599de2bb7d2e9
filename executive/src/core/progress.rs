//! How far a run got: whether the vehicle was ever commanded and ever circled, and, when it was
//! not, what held it. A run that never circled is an error its caller reports, not "0 samples".

use std::collections::BTreeMap;
use std::fmt;

use mission::agent::MissionState;
use serde::{Deserialize, Serialize};

/// Why a period did not command the vehicle.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum HoldReason {
    /// A safety breach of this kind (`fix`, `frontseat_mode`, ...).
    Breach(String),
    /// No position estimate yet (no fix, or the estimator refused every one).
    NoEstimate,
    /// The tracker lost the animal.
    TrackLost,
    /// The helm is calibrating or otherwise not the controller's.
    Other,
}

impl fmt::Display for HoldReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Breach(kind) => write!(f, "the {kind} breach"),
            Self::NoEstimate => f.write_str("no position estimate"),
            Self::TrackLost => f.write_str("the lost track"),
            Self::Other => f.write_str("the helm not the controller's"),
        }
    }
}

/// Periods held by one reason, with the latest words the reason was given in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Held {
    pub periods: u64,
    /// The latest text of the breach (`fix stale: 6.2 s > 5.0 s`), or the reason's name.
    pub latest: String,
}

/// What one period was, for the tally.
pub struct PeriodProgress<'a> {
    pub commanded: bool,
    pub state: MissionState,
    /// Why it was not commanded (empty when it was), every reason at once.
    pub held_by: &'a [(HoldReason, String)],
}

/// The tally of a run's periods.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    pub periods: u64,
    /// Periods whose helm action was a command.
    pub commanded: u64,
    /// Periods in which the agent was circling (eq. 16, 22).
    pub circling: u64,
    /// The last mission state seen.
    pub last_state: Option<MissionState>,
    /// Periods not commanded, per reason.
    pub held: BTreeMap<HoldReason, Held>,
}

/// A run that fell short: never commanded, or never circled.
#[derive(Debug, Clone, PartialEq)]
pub enum Shortfall {
    NeverCommanded {
        periods: u64,
        held_by: Option<(HoldReason, Held)>,
    },
    NeverCircled {
        periods: u64,
        commanded: u64,
        last_state: Option<MissionState>,
        held_by: Option<(HoldReason, Held)>,
    },
}

impl Progress {
    pub fn tally(&mut self, period: &PeriodProgress) {
        self.periods += 1;
        self.commanded += u64::from(period.commanded);
        self.circling += u64::from(period.state == MissionState::Circumnavigate);
        self.last_state = Some(period.state);
        for (reason, text) in period.held_by {
            let held = self.held.entry(reason.clone()).or_insert(Held {
                periods: 0,
                latest: String::new(),
            });
            held.periods += 1;
            held.latest.clone_from(text);
        }
    }

    /// The reason that held the most periods (the first in order among equals).
    pub fn main_hold(&self) -> Option<(HoldReason, Held)> {
        self.held
            .iter()
            .rev()
            .max_by_key(|(_, h)| h.periods)
            .map(|(r, h)| (r.clone(), h.clone()))
    }

    /// Why the run fell short, if it did; `circle` false for a run not meant to circle (a
    /// calibration run), which only has to command.
    pub fn shortfall(&self, circle: bool) -> Option<Shortfall> {
        if self.commanded == 0 {
            return Some(Shortfall::NeverCommanded {
                periods: self.periods,
                held_by: self.main_hold(),
            });
        }
        if circle && self.circling == 0 {
            return Some(Shortfall::NeverCircled {
                periods: self.periods,
                commanded: self.commanded,
                last_state: self.last_state,
                held_by: self.main_hold(),
            });
        }
        None
    }
}

impl Shortfall {
    /// Its stable name: "never_commanded" or "never_circled".
    pub fn kind(&self) -> &'static str {
        match self {
            Self::NeverCommanded { .. } => "never_commanded",
            Self::NeverCircled { .. } => "never_circled",
        }
    }

    /// Its numbers by name: the periods run, commanded, and held by the main reason.
    pub fn numbers(&self) -> Vec<(&'static str, f64)> {
        let (periods, commanded, held_by) = match self {
            Self::NeverCommanded { periods, held_by } => (*periods, 0, held_by),
            Self::NeverCircled {
                periods,
                commanded,
                held_by,
                ..
            } => (*periods, *commanded, held_by),
        };
        let mut out = vec![("periods", periods as f64), ("commanded", commanded as f64)];
        if let Some((_, held)) = held_by {
            out.push(("held_periods", held.periods as f64));
        }
        out
    }
}

fn held_text(held_by: &Option<(HoldReason, Held)>) -> String {
    match held_by {
        Some((reason, held)) => format!(
            "; held {} period(s) by {reason} (last: {})",
            held.periods, held.latest
        ),
        None => String::new(),
    }
}

impl fmt::Display for Shortfall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NeverCommanded { periods, held_by } => write!(
                f,
                "never commanded in {periods} control period(s){}",
                held_text(held_by)
            ),
            Self::NeverCircled {
                periods,
                commanded,
                last_state,
                held_by,
            } => write!(
                f,
                "never reached circumnavigation: commanded {commanded} of {periods} period(s), \
                 last state {}{}",
                last_state.map_or("none", MissionState::as_str),
                held_text(held_by)
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fix_stale() -> Vec<(HoldReason, String)> {
        vec![(
            HoldReason::Breach("fix".into()),
            "fix stale: 5.5 s > 5.0 s".into(),
        )]
    }

    #[test]
    fn a_run_held_by_a_breach_never_commanded_and_says_which() {
        let mut p = Progress::default();
        let held = fix_stale();
        for _ in 0..3 {
            p.tally(&PeriodProgress {
                commanded: false,
                state: MissionState::Transit,
                held_by: &held,
            });
        }
        let s = p.shortfall(true).expect("a shortfall");
        assert_eq!(
            s.to_string(),
            "never commanded in 3 control period(s); held 3 period(s) by the fix breach \
             (last: fix stale: 5.5 s > 5.0 s)"
        );
    }

    #[test]
    fn commanding_without_circling_falls_short_only_when_it_should_circle() {
        let mut p = Progress::default();
        p.tally(&PeriodProgress {
            commanded: true,
            state: MissionState::Transit,
            held_by: &[],
        });
        assert!(p.shortfall(false).is_none());
        let s = p.shortfall(true).expect("never circled");
        assert!(matches!(s, Shortfall::NeverCircled { commanded: 1, .. }));
        assert!(s.to_string().contains("last state transit"), "{s}");
        p.tally(&PeriodProgress {
            commanded: true,
            state: MissionState::Circumnavigate,
            held_by: &[],
        });
        assert!(p.shortfall(true).is_none());
    }

    #[test]
    fn the_main_hold_is_the_reason_that_held_longest() {
        let mut p = Progress::default();
        let both = vec![
            (HoldReason::NoEstimate, "no position estimate".to_string()),
            (
                HoldReason::Breach("heading".into()),
                "no heading yet".into(),
            ),
        ];
        p.tally(&PeriodProgress {
            commanded: false,
            state: MissionState::Transit,
            held_by: &both,
        });
        p.tally(&PeriodProgress {
            commanded: false,
            state: MissionState::Transit,
            held_by: &both[1..],
        });
        let (reason, held) = p.main_hold().expect("a hold");
        assert_eq!(reason, HoldReason::Breach("heading".into()));
        assert_eq!(held.periods, 2);
    }
}
