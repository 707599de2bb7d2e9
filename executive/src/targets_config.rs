//! `[executive.targets]`: where the controller's target set comes from. `source = "tracker"`
//! makes it the particle filter's cloud (issue 13), down-sampled to `count` points every
//! `refresh_s`, so the paper's closest-target rule (sec. 2.4) circles the estimate as it circles
//! any cloud. Between draws the set moves with the estimate's mean velocity: a set re-drawn each
//! period made the closest target jump by the cloud's spread every period, and the vehicles
//! never settled on a circle.
//!
//! ```toml
//! [executive.targets]
//! source = "tracker"
//! count = 60                 # points of the cloud the controller sees
//! credible_mass = 1.0        # at most this mass of the cloud in the set (1: the whole cloud)
//! keep_clear_sigmas = 4.0    # the mass follows the spread: min_distance_m from 4 sigmas (0: fixed mass)
//! refresh_s = 5.0            # re-drawn this often (0: every period)
//! min_distance_m = 10.0      # no vehicle closer than this to where the animal may be
//! region_mass = 0.95         # where it may be: this mass of the cloud, plus its reach since the last detection
//! inconsistent_mass = 1.0    # the mass while the bearings disagree with the estimate
//! max_region_m = 100.0       # the region's radius at most (the circle widens no further)
//! on_lost = "release"        # or "circle_last": what the tracker's `Lost` does
//! particles_period_s = 1.0   # /tracker/particles at most this often
//! [executive.targets.tracker] # estimation::tracker::TrackerConfig, every key optional
//! particles = 1000
//! ```

use estimation::tracker::TrackerConfig;
use message_text::Num;
use serde::{Deserialize, Serialize};

/// Which target set the controller steers by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetSourceKind {
    /// The mission's `[[targets]]` (or the shore feed's).
    #[default]
    Config,
    /// The particle filter's cloud; the mission's targets until the first detection.
    Tracker,
}

/// What the tracker's `Lost` condition does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OnLost {
    /// Stop commanding (the frontseat's own mission takes over) until a detection is applied.
    #[default]
    Release,
    /// Keep circling the last cloud the tracker gave.
    CircleLast,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetsSettings {
    pub source: TargetSourceKind,
    pub count: usize,
    /// The set is drawn from the particles in the estimate's credible ellipse of this mass, in
    /// (0, 1]; 1 is the whole cloud (the paper's rule as written).
    pub credible_mass: f64,
    /// The animal is taken to lie within this many sigmas of the estimate: the set's mass is
    /// the least that keeps a vehicle circling it `min_distance_m` from all of them (up to
    /// `credible_mass`; the mean alone once the estimate is sure). 0: always `credible_mass`.
    /// 4 by default: over a 600 s mission the estimate is more than 3 sigmas off long enough to
    /// matter (`bench/tracking`'s 40 draws of chance of each track config: with 3, a vehicle
    /// came within the 10 m standoff of the animal in 4 of 120 draws, to 6.9 m; with 4, in
    /// none, 10.4 m at the closest; three vehicles' mean error 5.00 m with 3, 5.64 m with 4).
    pub keep_clear_sigmas: f64,
    /// Seconds between two draws of the set from the cloud (0: every period).
    pub refresh_s: f64,
    /// No vehicle plans closer than this (m) to where the animal may be: the region about the
    /// estimate's mean holding `region_mass` of the cloud, widened by the animal's reach at the
    /// filter's top speed since the fleet's last detection (see `core::tracking::KeepClear`).
    pub min_distance_m: f64,
    /// The region's mass of the cloud while the bearings agree with the estimate, in (0, 1].
    pub region_mass: f64,
    /// The region's mass while the bearing consistency check fails, in (0, 1]: the whole cloud
    /// by default, since the cloud's own spread is then not to be trusted.
    pub inconsistent_mass: f64,
    /// The region's radius at most (m): a track lost for minutes widens the circle to this and
    /// no further, so the team stays near where it last had the animal.
    pub max_region_m: f64,
    pub on_lost: OnLost,
    pub particles_period_s: f64,
    pub tracker: TrackerConfig,
}

impl Default for TargetsSettings {
    fn default() -> Self {
        TargetsSettings {
            source: TargetSourceKind::Config,
            count: 60,
            credible_mass: 1.0,
            keep_clear_sigmas: 4.0,
            refresh_s: 5.0,
            min_distance_m: 0.0,
            region_mass: 0.95,
            inconsistent_mass: 1.0,
            max_region_m: 100.0,
            on_lost: OnLost::Release,
            particles_period_s: 1.0,
            tracker: TrackerConfig::default(),
        }
    }
}

/// A bad `[executive.targets]`, with its numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetsConfigError {
    #[error("executive.targets.count = {0} must be in 1..=10000")]
    Count(usize),
    #[error("executive.targets.{key} = {} must be in (0, 1]", Num(*.value))]
    Mass { key: &'static str, value: f64 },
    #[error("executive.targets.{key} = {} must be finite and >= 0", Num(*.value))]
    Negative { key: &'static str, value: f64 },
    #[error("executive.targets.min_distance_m = {} m must be below the vehicle's R_des = {} m, or the circle itself breaches it", Num(*.min), Num(*.radius))]
    InsideCircle { min: f64, radius: f64 },
    #[error("executive.targets.tracker: {0}")]
    Tracker(String),
}

impl TargetsSettings {
    /// Checks the table against the vehicle's circling radius R_des.
    pub fn validate(&self, radius: f64) -> Result<(), TargetsConfigError> {
        if !(1..=10_000).contains(&self.count) {
            return Err(TargetsConfigError::Count(self.count));
        }
        for (key, value) in [
            ("credible_mass", self.credible_mass),
            ("region_mass", self.region_mass),
            ("inconsistent_mass", self.inconsistent_mass),
        ] {
            if !(value > 0.0 && value <= 1.0) {
                return Err(TargetsConfigError::Mass { key, value });
            }
        }
        for (key, value) in [
            ("min_distance_m", self.min_distance_m),
            ("keep_clear_sigmas", self.keep_clear_sigmas),
            ("refresh_s", self.refresh_s),
            ("particles_period_s", self.particles_period_s),
            ("max_region_m", self.max_region_m),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(TargetsConfigError::Negative { key, value });
            }
        }
        if self.min_distance_m >= radius {
            return Err(TargetsConfigError::InsideCircle {
                min: self.min_distance_m,
                radius,
            });
        }
        self.tracker
            .validate()
            .map_err(|e| TargetsConfigError::Tracker(e.to_string()))
    }

    pub fn tracks(&self) -> bool {
        self.source == TargetSourceKind::Tracker
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_parse_and_errors_carry_their_numbers() {
        let s: TargetsSettings = toml::from_str("source = \"tracker\"\ncount = 40\n").unwrap();
        assert!(s.tracks());
        assert_eq!(s.tracker.particles, TrackerConfig::default().particles);
        s.validate(20.0).unwrap();
        let close = TargetsSettings {
            min_distance_m: 25.0,
            ..s.clone()
        };
        assert_eq!(
            close.validate(20.0).unwrap_err().to_string(),
            "executive.targets.min_distance_m = 25 m must be below the vehicle's R_des = 20 m, or the circle itself breaches it"
        );
        for mass in [0.0, 1.5, f64::NAN] {
            let bad = TargetsSettings {
                credible_mass: mass,
                ..s.clone()
            };
            assert!(matches!(
                bad.validate(20.0),
                Err(TargetsConfigError::Mass {
                    key: "credible_mass",
                    ..
                })
            ));
            let bad = TargetsSettings {
                region_mass: mass,
                ..s.clone()
            };
            assert!(matches!(
                bad.validate(20.0),
                Err(TargetsConfigError::Mass {
                    key: "region_mass",
                    ..
                })
            ));
        }
        let zero = TargetsSettings { count: 0, ..s };
        assert_eq!(
            zero.validate(20.0).unwrap_err(),
            TargetsConfigError::Count(0)
        );
        assert!(toml::from_str::<TargetsSettings>("sorce = \"tracker\"").is_err());
    }
}
