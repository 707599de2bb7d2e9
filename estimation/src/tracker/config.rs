//! The tracker's settings and their validation.

use message_text::Num;
use serde::{Deserialize, Serialize};

use super::regime::REGIMES;

/// Where the particles come from before the first detection.
///
/// TOML: `init = "detections"` (the default), or `init = { box = { min = [x, y], max = [x, y] } }`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum TrackerInit {
    /// From the first detection: both mirror wedges of its unsigned bearing out to `max_range_m`,
    /// or a ring when it has a range.
    #[default]
    Detections,
    /// Uniform in an ENU box (m); the first detection is then applied to it as an update.
    Box { min: [f64; 2], max: [f64; 2] },
}

/// The particle filter's settings. Every key is optional; the defaults follow the issue (the
/// paper's sensor: an unsigned bearing with sigma 0.5 rad; a leopard-shark-like animal).
///
/// The motion model is `motion`: `"regimes"` ([`RegimesConfig`]: resting, cruising, fast and
/// turning with Markov switching, speeds to 1.5 m/s), or `"random_walk"`, the single correlated
/// random walk of `min_speed` .. `speed_reversion_s` (the filter before issue 25; those keys are
/// read only then). Unnamed, it is the regimes, but for a config that gives any of the random
/// walk's keys: that one was tuned to an animal, and keeps the walk it meant
/// ([`super::read`]). [`TrackerConfig::default`] is the regimes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "super::read::TrackerConfigRead")]
pub struct TrackerConfig {
    /// Number of particles N.
    pub particles: usize,
    /// Seed of the filter's random stream (four interleaved xoshiro256++ generators): the same
    /// seed and detections give the same cloud.
    pub seed: u64,
    /// Standard deviation of the measured bearing (rad).
    pub bearing_sigma: f64,
    /// Standard deviation of a measured range (m).
    pub range_sigma: f64,
    /// Probability that a detection is false (the likelihood's uniform floor), in [0, 1).
    pub outlier_probability: f64,
    /// A particle is consistent with a detection when its bearing error (nearer mirror) and range
    /// error are within this many sigmas.
    pub gate_sigmas: f64,
    /// A detection no particle is consistent with is taken as false and only predicts the cloud;
    /// this many in a row collapse the filter, which re-initialises from the last (1: the first).
    pub collapse_after: u32,
    /// Slowest and fastest speed of the animal (m/s) (random walk).
    pub min_speed: f64,
    pub max_speed: f64,
    /// The animal's usual speed (m/s): initial speeds are drawn around it, and speeds revert to it
    /// (random walk).
    pub cruise_speed: f64,
    /// Spread of the initial speeds around `cruise_speed` (m/s) (random walk).
    pub init_speed_sigma: f64,
    /// Heading random walk (rad per sqrt(s)) (random walk).
    pub turn_rate_sigma: f64,
    /// Speed random walk (m/s per sqrt(s)) (random walk).
    pub speed_sigma: f64,
    /// Time constant (s) of the speed's reversion to `cruise_speed` (random walk).
    pub speed_reversion_s: f64,
    /// Longest prediction step (s); a gap between detections is cut into equal substeps.
    pub substep_s: f64,
    /// Resample when ESS < ess_threshold * N.
    pub ess_threshold: f64,
    /// Regularisation bandwidth h: after resampling, each state of each copy gets a zero-mean
    /// jitter of sigma h * the cloud's weighted standard deviation in that state (heading: the
    /// circular one), so copies of one particle part at once (a regularised particle filter).
    pub roughening: f64,
    /// No detection for this long (s): the track is lost, and the next detection re-initialises.
    pub lost_after_s: f64,
    /// How late (s, behind the newest detection) a detection may arrive and still be applied.
    pub history_s: f64,
    /// Most snapshots kept for late detections (memory: history_len * particles * 40 bytes).
    pub history_len: usize,
    /// Farthest a detection can come from (m): the wedges of the initialisation reach this far.
    pub max_range_m: f64,
    pub init: TrackerInit,
    /// Which motion model predicts the particles (see above).
    pub motion: MotionModel,
    /// The multiple-model motion (`motion = "regimes"`).
    pub regimes: RegimesConfig,
    /// How the process noise grows when the bearings disagree with the prediction.
    pub inflation: InflationConfig,
    /// The consistency check of the bearings (normalised innovations over a window).
    pub consistency: ConsistencyConfig,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            particles: 1500,
            seed: 0,
            bearing_sigma: 0.5,
            range_sigma: 3.0,
            outlier_probability: 0.05,
            gate_sigmas: 4.0,
            // ~3 % of the receiver's detections are false (uniform bearings): one alone must not
            // wipe a good cloud, while three in a row (~10 s with three vehicles) mean it is lost
            collapse_after: 3,
            // the simulator's leopard-shark-like animal (0.3-1.0 m/s, cruise 0.6, turn 0.05
            // rad/sqrt(s), speed 0.02 m/s/sqrt(s)), bounds widened by 0.1-0.2 m/s for a real one;
            // twice that noise (the old defaults) blurs the track: the 3-observer error of
            // tests/tracker.rs goes from 5.8 to 6.5 m (mean of 12 seeds)
            min_speed: 0.2,
            max_speed: 1.2,
            cruise_speed: 0.6,
            init_speed_sigma: 0.3,
            turn_rate_sigma: 0.05,
            speed_sigma: 0.02,
            speed_reversion_s: 60.0,
            substep_s: 1.0,
            ess_threshold: 0.5,
            roughening: 0.2,
            lost_after_s: 120.0,
            history_s: 60.0,
            history_len: 256,
            max_range_m: 300.0,
            init: TrackerInit::Detections,
            motion: MotionModel::Regimes,
            regimes: RegimesConfig::default(),
            inflation: InflationConfig::default(),
            consistency: ConsistencyConfig::default(),
        }
    }
}

/// Which motion model predicts the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionModel {
    /// Resting, cruising, fast and turning, with Markov switching ([`RegimesConfig`]).
    #[default]
    Regimes,
    /// One correlated random walk (`min_speed` .. `speed_reversion_s`): the filter before
    /// issue 25, bit for bit when `inflation.max` is 1.
    RandomWalk,
}

/// One regime's correlated random walk: the speed reverts to `speed` (time constant
/// `speed_reversion_s`) with steps of `speed_sigma`, the heading takes steps of
/// `heading_sigma`. A regime's table in TOML gives all four keys.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RegimeMotion {
    /// The speed the regime reverts to (m/s); initial speeds are drawn from its stationary
    /// spread, `speed_sigma` * sqrt(`speed_reversion_s` / 2).
    pub speed: f64,
    /// Speed random walk (m/s per sqrt(s)).
    pub speed_sigma: f64,
    /// Time constant (s) of the reversion to `speed`.
    pub speed_reversion_s: f64,
    /// Heading random walk (rad per sqrt(s)).
    pub heading_sigma: f64,
}

/// The multiple-model motion: each particle is in one regime (resting, cruising, fast or
/// turning), switching by a Markov chain; the turning regime also carries a turn rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RegimesConfig {
    /// Fastest the animal swims (m/s), in every regime: the speeds are clamped to [0, it], and
    /// the animal's reach since the last detection is the time since times it.
    pub max_speed: f64,
    /// Largest turn rate of the turning regime (rad/s).
    pub max_turn_rate: f64,
    /// Random walk of a turning particle's turn rate (rad/s per sqrt(s)).
    pub turn_rate_sigma: f64,
    pub resting: RegimeMotion,
    pub cruising: RegimeMotion,
    pub fast: RegimeMotion,
    pub turning: RegimeMotion,
    /// `switching[i][j]`: probability that a particle in regime i is in regime j one second
    /// later, regimes in the order resting, cruising, fast, turning; each row sums to 1. Over a
    /// substep h <= 1 s the chain takes I + h (P - I), over a gap the product of its substeps.
    pub switching: [[f64; REGIMES]; REGIMES],
}

impl Default for RegimesConfig {
    fn default() -> Self {
        RegimesConfig {
            // bursts of tagged sharks and rays reach 1.5 m/s (the stop-and-go class)
            max_speed: 1.5,
            // turning paths reach about 0.05 rad/s: a little more, so the truth is not the edge
            max_turn_rate: 0.06,
            // a steady turn's rate drifts 0.03 rad/s in a minute: an S-turn reverses within a
            // couple of minutes without leaving the regime
            turn_rate_sigma: 0.004,
            // under 0.05 m/s: stationary spread 0.01 * sqrt(10 / 2) = 0.022 m/s; its heading
            // wanders freely (a resting animal leaves in any direction)
            resting: RegimeMotion {
                speed: 0.0,
                speed_sigma: 0.01,
                speed_reversion_s: 10.0,
                heading_sigma: 0.3,
            },
            // 0.1-0.7 m/s: 0.4 +- 2 * 0.03 * sqrt(60 / 2) = 0.4 +- 0.33; the heading noise of
            // the shipped walk (0.05 rad per sqrt(s))
            cruising: RegimeMotion {
                speed: 0.4,
                speed_sigma: 0.03,
                speed_reversion_s: 60.0,
                heading_sigma: 0.05,
            },
            // transits and bursts, 0.8-1.5 m/s: 1.1 +- 2 * 0.06 * sqrt(20 / 2) = 1.1 +- 0.38,
            // reached within 20 s of a burst's start; straight (0.02 rad per sqrt(s))
            fast: RegimeMotion {
                speed: 1.1,
                speed_sigma: 0.06,
                speed_reversion_s: 20.0,
                heading_sigma: 0.02,
            },
            // turning paths at 0.4-0.7 m/s: 0.55 +- 2 * 0.03 * sqrt(60 / 2) = 0.55 +- 0.33,
            // the turn itself in the turn rate
            turning: RegimeMotion {
                speed: 0.55,
                speed_sigma: 0.03,
                speed_reversion_s: 60.0,
                heading_sigma: 0.03,
            },
            switching: [
                // rests last about a minute (1 / 0.015 s), then mostly cruise, often burst
                [0.985, 0.008, 0.005, 0.002],
                // cruising lasts about 100 s; it turns, bursts or rests about equally
                [0.003, 0.99, 0.003, 0.004],
                // bursts last 10-30 s (1 / 0.03 = 33 s), back to cruising or to rest (stop-and-go);
                // a transit is a fast run that stays
                [0.01, 0.015, 0.97, 0.005],
                // turns last about a minute, and end mostly in cruising
                [0.002, 0.01, 0.003, 0.985],
            ],
        }
    }
}

/// Adaptive process noise: when the bearings disagree with the prediction the motion noise
/// (every random-walk sigma, and the regularisation bandwidth) is multiplied by a factor
/// lambda in [1, `max`]. Its logarithm is a one-sided CUSUM of the bearings' normalised
/// innovations: after each, ln lambda += `gain` * (min(NIS, `nis_clip`) - `reference_nis`),
/// clamped to [0, ln `max`], so it grows while the innovations run above the reference and
/// decays back, `gain` * (`reference_nis` - NIS) a bearing, once they are consistent (mean 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InflationConfig {
    /// Largest factor on the motion noise; 1 turns the inflation off.
    pub max: f64,
    /// The NIS above which a bearing raises the factor (a consistent filter's mean is 1).
    pub reference_nis: f64,
    /// Change of ln lambda per unit of NIS above or below the reference.
    pub gain: f64,
    /// Each NIS counts at most this much, so a false detection moves the factor little.
    pub nis_clip: f64,
}

impl Default for InflationConfig {
    fn default() -> Self {
        InflationConfig {
            // sigmas times 3 (variances 9): the shipped walk's noise covers a 1 m/s transit
            max: 3.0,
            // halfway between a consistent filter's mean NIS (1) and one whose innovations are
            // twice the predicted variance (2)
            reference_nis: 1.5,
            // on consistent data the factor stays within a few percent of 1; a run of NIS 4
            // (clipped) raises it by e^0.25 a bearing, and it decays by e^-0.05 a consistent one
            gain: 0.1,
            // chi-square(1) 92 %: a false detection (uniform bearing) adds at most 0.25
            nis_clip: 4.0,
        }
    }
}

/// The consistency check: each bearing's normalised innovation squared (NIS) against the
/// predicted bearing distribution (the cloud's predicted spread plus the bearing noise), their
/// mean over a sliding window, and the two-sided chi-square bounds of that mean.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConsistencyConfig {
    /// Most bearings in the window (at most [`crate::tracker::NIS_WINDOW_MAX`]).
    pub window: usize,
    /// Oldest bearing in the window (s behind the newest).
    pub window_s: f64,
    /// With fewer bearings in the window the check says consistent (no evidence either way).
    pub min_bearings: usize,
    /// Two-sided probability of the bounds: a consistent filter's mean falls within them this
    /// often.
    pub confidence: f64,
    /// Each NIS counts at most this much (a false detection would otherwise flag a window).
    pub nis_clip: f64,
}

impl Default for ConsistencyConfig {
    fn default() -> Self {
        ConsistencyConfig {
            // 20 bearings: a mean NIS of 1.8 is flagged, and with three vehicles the window is
            // about a minute
            window: 20,
            // five minutes: one vehicle hears the tag every 10-20 s
            window_s: 300.0,
            // 5 bearings: the upper bound is then 2.5 times the mean
            min_bearings: 5,
            confidence: 0.95,
            // chi-square(1) 99.9 %: a consistent filter's NIS exceeds it once in 1000
            nis_clip: 10.83,
        }
    }
}

/// Most particles * history_len the filter will keep (about 560 MB of snapshots, at 7 states of
/// 8 bytes a particle).
pub const MAX_SNAPSHOT_PARTICLES: usize = 10_000_000;

/// A setting out of range, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackerConfigError {
    #[error("tracker `particles` = {value} is out of range {min}..={max}")]
    Particles {
        value: usize,
        min: usize,
        max: usize,
    },
    #[error("tracker `{key}` = {} is out of range [{}, {}]", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        key: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("tracker `min_speed` = {} m/s is above `max_speed` = {} m/s", Num(*.min), Num(*.max))]
    SpeedBounds { min: f64, max: f64 },
    #[error(
        "tracker `cruise_speed` = {} m/s is outside the speed bounds [{}, {}] m/s",
        Num(*.cruise), Num(*.min), Num(*.max)
    )]
    Cruise { cruise: f64, min: f64, max: f64 },
    #[error("tracker `history_len` = {value} is out of range 1..={max} for {particles} particles")]
    HistoryLen {
        value: usize,
        max: usize,
        particles: usize,
    },
    #[error("tracker init box min {min:?} is not below max {max:?} (or not finite)")]
    EmptyBox { min: [f64; 2], max: [f64; 2] },
    #[error(
        "tracker `regimes.switching` row {row} sums to {}, not 1 (entries in [0, 1])",
        Num(*.sum)
    )]
    SwitchingRow { row: usize, sum: f64 },
    #[error(
        "tracker `consistency.window` = {value} is out of range {}..={max}",
        .min_bearings.max(&1)
    )]
    Window {
        value: usize,
        min_bearings: usize,
        max: usize,
    },
}

fn in_range(key: &'static str, value: f64, min: f64, max: f64) -> Result<(), TrackerConfigError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(TrackerConfigError::OutOfRange {
            key,
            value,
            min,
            max,
        })
    }
}

impl TrackerConfig {
    pub const PARTICLES_MIN: usize = 10;
    pub const PARTICLES_MAX: usize = 100_000;

    /// The fastest the model lets the animal swim (m/s): `regimes.max_speed`, or `max_speed`
    /// under the random walk. The reach since the last detection is the time since times it.
    pub fn speed_bound(&self) -> f64 {
        match self.motion {
            MotionModel::Regimes => self.regimes.max_speed,
            MotionModel::RandomWalk => self.max_speed,
        }
    }

    /// Checks every setting is in range; each error carries the value and the bounds.
    pub fn validate(&self) -> Result<(), TrackerConfigError> {
        if !(Self::PARTICLES_MIN..=Self::PARTICLES_MAX).contains(&self.particles) {
            return Err(TrackerConfigError::Particles {
                value: self.particles,
                min: Self::PARTICLES_MIN,
                max: Self::PARTICLES_MAX,
            });
        }
        in_range("bearing_sigma", self.bearing_sigma, 1e-3, 3.0)?;
        in_range("range_sigma", self.range_sigma, 1e-3, 1e4)?;
        in_range("outlier_probability", self.outlier_probability, 0.0, 0.99)?;
        in_range("gate_sigmas", self.gate_sigmas, 1.0, 20.0)?;
        in_range(
            "collapse_after",
            f64::from(self.collapse_after),
            1.0,
            1000.0,
        )?;
        in_range("min_speed", self.min_speed, 0.0, 20.0)?;
        in_range("max_speed", self.max_speed, 0.0, 20.0)?;
        if self.min_speed > self.max_speed {
            return Err(TrackerConfigError::SpeedBounds {
                min: self.min_speed,
                max: self.max_speed,
            });
        }
        if !(self.cruise_speed.is_finite()
            && (self.min_speed..=self.max_speed).contains(&self.cruise_speed))
        {
            return Err(TrackerConfigError::Cruise {
                cruise: self.cruise_speed,
                min: self.min_speed,
                max: self.max_speed,
            });
        }
        in_range("init_speed_sigma", self.init_speed_sigma, 0.0, 20.0)?;
        in_range("turn_rate_sigma", self.turn_rate_sigma, 0.0, 10.0)?;
        in_range("speed_sigma", self.speed_sigma, 0.0, 10.0)?;
        in_range("speed_reversion_s", self.speed_reversion_s, 1e-3, 1e6)?;
        in_range("substep_s", self.substep_s, 0.05, 60.0)?;
        in_range("ess_threshold", self.ess_threshold, 0.0, 1.0)?;
        in_range("roughening", self.roughening, 0.0, 2.0)?;
        in_range("lost_after_s", self.lost_after_s, 1.0, 3600.0)?;
        in_range("history_s", self.history_s, 0.0, 3600.0)?;
        let max_len = (MAX_SNAPSHOT_PARTICLES / self.particles).max(1);
        if !(1..=max_len).contains(&self.history_len) {
            return Err(TrackerConfigError::HistoryLen {
                value: self.history_len,
                max: max_len,
                particles: self.particles,
            });
        }
        in_range("max_range_m", self.max_range_m, 1.0, 1e5)?;
        self.regimes.validate()?;
        self.inflation.validate()?;
        self.consistency.validate()?;
        if let TrackerInit::Box { min, max } = self.init {
            let ok =
                min.iter().chain(&max).all(|v| v.is_finite()) && min[0] < max[0] && min[1] < max[1];
            if !ok {
                return Err(TrackerConfigError::EmptyBox { min, max });
            }
        }
        Ok(())
    }
}

impl RegimesConfig {
    /// Each regime's speed within [0, `max_speed`], every sigma and time constant in range, and
    /// each switching row a probability distribution.
    pub fn validate(&self) -> Result<(), TrackerConfigError> {
        in_range("regimes.max_speed", self.max_speed, 0.01, 20.0)?;
        in_range("regimes.max_turn_rate", self.max_turn_rate, 0.0, 1.0)?;
        in_range("regimes.turn_rate_sigma", self.turn_rate_sigma, 0.0, 1.0)?;
        /// Each regime's keys: speed, speed_sigma, speed_reversion_s, heading_sigma.
        macro_rules! keys {
            ($name:literal) => {
                [
                    concat!("regimes.", $name, ".speed"),
                    concat!("regimes.", $name, ".speed_sigma"),
                    concat!("regimes.", $name, ".speed_reversion_s"),
                    concat!("regimes.", $name, ".heading_sigma"),
                ]
            };
        }
        let regimes = [
            (&self.resting, keys!("resting")),
            (&self.cruising, keys!("cruising")),
            (&self.fast, keys!("fast")),
            (&self.turning, keys!("turning")),
        ];
        for (r, [speed, speed_sigma, reversion, heading]) in regimes {
            in_range(speed, r.speed, 0.0, self.max_speed)?;
            in_range(speed_sigma, r.speed_sigma, 0.0, 10.0)?;
            in_range(reversion, r.speed_reversion_s, 1e-3, 1e6)?;
            in_range(heading, r.heading_sigma, 0.0, 10.0)?;
        }
        for (row, p) in self.switching.iter().enumerate() {
            let sum: f64 = p.iter().sum();
            let entries = p.iter().all(|v| (0.0..=1.0).contains(v));
            if !(entries && (sum - 1.0).abs() <= 1e-9) {
                return Err(TrackerConfigError::SwitchingRow { row, sum });
            }
        }
        Ok(())
    }
}

impl InflationConfig {
    pub fn validate(&self) -> Result<(), TrackerConfigError> {
        in_range("inflation.max", self.max, 1.0, 100.0)?;
        in_range("inflation.reference_nis", self.reference_nis, 1.0, 100.0)?;
        in_range("inflation.gain", self.gain, 0.0, 10.0)?;
        in_range("inflation.nis_clip", self.nis_clip, 1.0, 1e6)
    }
}

impl ConsistencyConfig {
    pub fn validate(&self) -> Result<(), TrackerConfigError> {
        let max = super::consistency::NIS_WINDOW_MAX;
        if !(self.min_bearings.max(1)..=max).contains(&self.window) {
            return Err(TrackerConfigError::Window {
                value: self.window,
                min_bearings: self.min_bearings,
                max,
            });
        }
        in_range("consistency.window_s", self.window_s, 0.0, 1e6)?;
        in_range("consistency.confidence", self.confidence, 0.5, 0.9999)?;
        in_range("consistency.nis_clip", self.nis_clip, 1.0, 1e6)
    }
}
