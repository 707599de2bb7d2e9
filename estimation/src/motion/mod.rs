//! Motion estimation: the [`MotionEstimator`] trait, its inputs and output, and the config that
//! picks one of the two implementations (the paper's decaying weights, or an EKF).

mod decaying;
mod kalman;

pub use decaying::{DecayingWeights, DecayingWeightsConfig};
pub use kalman::{CommandResponse, Kalman, KalmanConfig};

use message_text::Num;
use serde::{Deserialize, Serialize};

/// A position fix in the local ENU frame (m); `t` is its time of validity (s, mission time).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionFix {
    pub t: f64,
    pub x: f64,
    pub y: f64,
}

/// A heading sample: yaw (rad, counter-clockwise from east, true) valid at time `t` (s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HeadingSample {
    pub t: f64,
    pub yaw: f64,
}

/// The estimated unicycle state at time `t`.
///
/// `covariance` (when the estimator has one) is over (x, y, yaw, v, omega) in that order, SI units.
/// `v` is the speed through the water along `yaw` (the heading); `current` the water's velocity
/// [east, north] (m/s; zero when not estimated), so the velocity over ground is their sum.
/// `last_fix_t` / `last_heading_t` are the validity times of the newest fix and heading used, so
/// the caller can apply its staleness limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionEstimate {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
    pub covariance: Option<[[f64; 5]; 5]>,
    pub current: [f64; 2],
    pub last_fix_t: f64,
    pub last_heading_t: f64,
}

impl MotionEstimate {
    /// The direction (rad, CCW from east) and speed (m/s) of the motion over ground: exactly the
    /// heading and v when there is no current.
    pub fn course_over_ground(&self) -> (f64, f64) {
        if self.current == [0.0, 0.0] {
            return (self.yaw, self.v);
        }
        let (s, c) = self.yaw.sin_cos();
        let east = self.v * c + self.current[0];
        let north = self.v * s + self.current[1];
        let speed = east.hypot(north);
        if speed > 1e-9 {
            (north.atan2(east), speed)
        } else {
            (self.yaw, speed)
        }
    }
}

/// Why a sample was not used. Every rejection is also counted ([`MotionEstimator::rejected`]).
/// Serialises as `{"reason": "too_fast", "t": .., ..}` for the log.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Rejected {
    #[error("sample at t = {} s has a non-finite value", Num(*.t))]
    NonFinite { t: f64 },
    #[error("fix at t = {} s implies {speed_mps:.2} m/s over {dt_s:.2} s, above max_speed_mps = {}", Num(*.t), Num(*.max_speed_mps))]
    TooFast {
        t: f64,
        speed_mps: f64,
        dt_s: f64,
        max_speed_mps: f64,
    },
    #[error("heading at t = {} s implies a turn rate of {rate_rps:.2} rad/s, above max_turn_rate_rps = {}", Num(*.t), Num(*.max_turn_rate_rps))]
    TurnTooFast {
        t: f64,
        rate_rps: f64,
        max_turn_rate_rps: f64,
    },
    #[error("sample at t = {} s is not newer than the last one used at t = {} s", Num(*.t), Num(*.last_t))]
    OutOfOrder { t: f64, last_t: f64 },
    #[error(
        "sample at t = {} s is older than the filter's history, which starts at t = {} s",
        Num(*.t), Num(*.oldest_t)
    )]
    TooOld { t: f64, oldest_t: f64 },
    #[error("sample at t = {} s is {mahalanobis:.1} sigma from the prediction, beyond gate_sigma = {}", Num(*.t), Num(*.gate_sigma))]
    Gated {
        t: f64,
        mahalanobis: f64,
        gate_sigma: f64,
    },
}

/// One estimator of the vehicle's motion from fixes, headings and the commands sent.
pub trait MotionEstimator: Send {
    /// Fuses a position fix (its `t` is the time of validity).
    fn on_fix(&mut self, fix: PositionFix) -> Result<(), Rejected>;
    /// Fuses a heading sample.
    fn on_heading(&mut self, h: HeadingSample) -> Result<(), Rejected>;
    /// Records a command (v in m/s, omega in rad/s) sent at time `t`. A non-finite v or omega
    /// means commanding stopped (the frontseat drives): no command acts from `t` on.
    fn on_command(&mut self, t: f64, v: f64, omega: f64);
    /// The state at time `t` (usually now) as the estimator believes it; `None` until it has enough data.
    fn estimate(&self, t: f64) -> Option<MotionEstimate>;
    /// The state at a future time, taking into account the commands already issued.
    fn predict(&self, t_future: f64) -> Option<MotionEstimate>;
    /// How many samples have been rejected so far.
    fn rejected(&self) -> u64;
}

/// A config value out of its range, named by its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("estimator setting `{key}` = {} is out of range: {expected}", Num(*.value))]
pub struct ConfigError {
    pub key: &'static str,
    pub value: f64,
    pub expected: &'static str,
}

/// Checks `value` is finite and > 0.
pub(crate) fn positive(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            key,
            value,
            expected: "a finite number > 0",
        })
    }
}

/// Checks `value` is finite and >= 0.
pub(crate) fn non_negative(key: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError {
            key,
            value,
            expected: "a finite number >= 0",
        })
    }
}

/// Which estimator to run, and its settings.
///
/// TOML: `kind = "decaying_weights"` or `kind = "kalman"`, then that kind's keys (all optional,
/// defaults in [`DecayingWeightsConfig`] and [`KalmanConfig`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EstimatorConfig {
    DecayingWeights(DecayingWeightsConfig),
    Kalman(KalmanConfig),
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        EstimatorConfig::Kalman(KalmanConfig::default())
    }
}

impl EstimatorConfig {
    /// Checks every setting is in range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        match self {
            EstimatorConfig::DecayingWeights(c) => c.validate(),
            EstimatorConfig::Kalman(c) => c.validate(),
        }
    }

    /// Builds the configured estimator (after validating the settings).
    pub fn build(&self) -> Result<Box<dyn MotionEstimator>, ConfigError> {
        Ok(match self {
            EstimatorConfig::DecayingWeights(c) => Box::new(DecayingWeights::new(c.clone())?),
            EstimatorConfig::Kalman(c) => Box::new(Kalman::new(c.clone())?),
        })
    }
}

/// Pose after moving at constant v, omega for `dt` from (x, y, yaw): the exact unicycle arc.
pub fn arc(x: f64, y: f64, yaw: f64, v: f64, omega: f64, dt: f64) -> (f64, f64, f64) {
    let dyaw = omega * dt;
    // chord length over arc length, sin(d/2)/(d/2), evaluated stably near d = 0
    let half = 0.5 * dyaw;
    let ratio = if half.abs() < 1e-6 {
        1.0 - half * half / 6.0
    } else {
        half.sin() / half
    };
    let mid = yaw + half;
    let dist = v * dt * ratio;
    (
        x + dist * mid.cos(),
        y + dist * mid.sin(),
        crate::heading::wrap_pi(yaw + dyaw),
    )
}
