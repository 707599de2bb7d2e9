//! The filter's settings: how the vehicle responds to a command, and [`KalmanConfig`] with its
//! defaults and its checks.

use serde::{Deserialize, Serialize};

use super::super::{non_negative, positive, ConfigError};

/// How the vehicle responds to a command (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CommandResponse {
    /// Dead time (s) before a command starts to act.
    pub delay_s: f64,
    /// First-order time constant (s) of v and omega approaching the command.
    pub time_constant_s: f64,
}

impl Default for CommandResponse {
    fn default() -> Self {
        Self {
            delay_s: 0.0,
            time_constant_s: 3.0,
        }
    }
}

/// Settings of [`Kalman`](super::Kalman). TOML keys are the field names; all have defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanConfig {
    /// Standard deviation of a fix, each axis (m).
    pub fix_sigma_m: f64,
    /// Standard deviation of a heading (rad).
    pub heading_sigma_rad: f64,
    /// Subtracted from a fix's stamp to get its time of validity (s); 0 when stamps are validity times.
    pub fix_latency_s: f64,
    /// Subtracted from a heading's stamp to get its time of validity (s).
    pub heading_latency_s: f64,
    /// Spectral density of white noise on dv/dt (m^2/s^3).
    pub speed_noise: f64,
    /// Spectral density of white noise on d(omega)/dt (rad^2/s^3).
    pub turn_rate_noise: f64,
    /// Spectral density of white noise on the position (m^2/s): currents, side slip.
    pub position_noise: f64,
    /// Spectral density of white noise on the yaw (rad^2/s).
    pub yaw_noise: f64,
    /// Largest believable speed (m/s); sets the initial uncertainty of v.
    pub max_speed_mps: f64,
    /// Largest believable turn rate (rad/s); sets the initial uncertainty of omega.
    pub max_turn_rate_rps: f64,
    /// A sample further than this many standard deviations from the prediction is rejected (0: no gate).
    pub gate_sigma: f64,
    /// After this many consecutive rejected samples of one kind, the next one is taken anyway
    /// (with the prior widened), so a filter that went wrong recovers.
    pub reset_after_rejections: u32,
    /// How far back (s) late samples can still be fused; must exceed the largest latency.
    pub history_s: f64,
    /// Whether the filter's own propagation uses the commands (predict always does).
    pub fuse_commands: bool,
    pub command: CommandResponse,
    /// Largest believable water current (m/s); sets the current's initial uncertainty. 0: the
    /// current is not estimated (taken as zero).
    pub max_current_mps: f64,
    /// Spectral density of white noise on the current's rate of change (m^2/s^3).
    pub current_noise: f64,
    /// Largest believable compass deviation (deg); sets its initial uncertainty. 0: the
    /// deviation is not estimated (taken as zero).
    pub max_compass_deviation_deg: f64,
    /// Spectral density of white noise on the deviation (rad^2/s): it drifts as the vehicle's
    /// magnetic field does (batteries, payload), slowly.
    pub compass_deviation_noise: f64,
    /// Largest believable error of the command gains (a fraction: 0.5 for 50 %); sets their
    /// initial uncertainty. 0: the commands act as the map says (gains exactly 1).
    pub max_gain_error: f64,
    /// Spectral density of white noise on each gain (1/s).
    pub gain_noise: f64,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self {
            fix_sigma_m: 1.5,
            heading_sigma_rad: 0.03,
            fix_latency_s: 0.0,
            heading_latency_s: 0.0,
            speed_noise: 1e-3,
            turn_rate_noise: 1e-6,
            position_noise: 0.01,
            yaw_noise: 1e-6,
            max_speed_mps: 3.0,
            max_turn_rate_rps: 0.5,
            gate_sigma: 5.0,
            reset_after_rejections: 5,
            history_s: 10.0,
            fuse_commands: true,
            command: CommandResponse::default(),
            max_current_mps: 0.0,
            current_noise: 1e-6,
            max_compass_deviation_deg: 0.0,
            compass_deviation_noise: 1e-8,
            max_gain_error: 0.0,
            gain_noise: 1e-6,
        }
    }
}

impl KalmanConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("fix_sigma_m", self.fix_sigma_m)?;
        positive("heading_sigma_rad", self.heading_sigma_rad)?;
        non_negative("fix_latency_s", self.fix_latency_s)?;
        non_negative("heading_latency_s", self.heading_latency_s)?;
        non_negative("speed_noise", self.speed_noise)?;
        non_negative("turn_rate_noise", self.turn_rate_noise)?;
        non_negative("position_noise", self.position_noise)?;
        non_negative("yaw_noise", self.yaw_noise)?;
        positive("max_speed_mps", self.max_speed_mps)?;
        positive("max_turn_rate_rps", self.max_turn_rate_rps)?;
        non_negative("gate_sigma", self.gate_sigma)?;
        positive("history_s", self.history_s)?;
        non_negative("command.delay_s", self.command.delay_s)?;
        positive("command.time_constant_s", self.command.time_constant_s)?;
        non_negative("max_current_mps", self.max_current_mps)?;
        non_negative("max_compass_deviation_deg", self.max_compass_deviation_deg)?;
        if self.max_compass_deviation_deg > 180.0 {
            return Err(ConfigError {
                key: "max_compass_deviation_deg",
                value: self.max_compass_deviation_deg,
                expected: "at most 180",
            });
        }
        non_negative("compass_deviation_noise", self.compass_deviation_noise)?;
        non_negative("max_gain_error", self.max_gain_error)?;
        if self.max_gain_error >= 1.0 {
            return Err(ConfigError {
                key: "max_gain_error",
                value: self.max_gain_error,
                expected: "below 1 (a gain of 0 would stop the vehicle)",
            });
        }
        non_negative("gain_noise", self.gain_noise)?;
        non_negative("current_noise", self.current_noise)?;
        // Bounded where read: the history holds every sample of `history_s`, and a latency
        // past a minute is a typo whose samples would never be fresh.
        for (key, value, max, expected) in [
            ("fix_latency_s", self.fix_latency_s, 60.0, "at most 60 s"),
            (
                "heading_latency_s",
                self.heading_latency_s,
                60.0,
                "at most 60 s",
            ),
            ("history_s", self.history_s, 600.0, "at most 600 s"),
        ] {
            if value > max {
                return Err(ConfigError {
                    key,
                    value,
                    expected,
                });
            }
        }
        let latency = self.fix_latency_s.max(self.heading_latency_s);
        if self.history_s <= latency {
            return Err(ConfigError {
                key: "history_s",
                value: self.history_s,
                expected: "more than the larger of fix_latency_s and heading_latency_s",
            });
        }
        Ok(())
    }
}
