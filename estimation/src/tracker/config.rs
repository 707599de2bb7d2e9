//! The tracker's settings and their validation.

use message_text::Num;
use serde::{Deserialize, Serialize};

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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    /// Slowest and fastest speed of the animal (m/s).
    pub min_speed: f64,
    pub max_speed: f64,
    /// The animal's usual speed (m/s): initial speeds are drawn around it, and speeds revert to it.
    pub cruise_speed: f64,
    /// Spread of the initial speeds around `cruise_speed` (m/s).
    pub init_speed_sigma: f64,
    /// Heading random walk (rad per sqrt(s)).
    pub turn_rate_sigma: f64,
    /// Speed random walk (m/s per sqrt(s)).
    pub speed_sigma: f64,
    /// Time constant (s) of the speed's reversion to `cruise_speed`.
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
        }
    }
}

/// Most particles * history_len the filter will keep (about 400 MB of snapshots).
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
