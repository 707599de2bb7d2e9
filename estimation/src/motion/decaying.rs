//! The paper's estimator: v from secant lines between fixes, omega from heading differences, each
//! averaged with weights that decay exponentially with elapsed time (a half-life).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{
    arc, non_negative, positive, ConfigError, HeadingSample, MotionEstimate, MotionEstimator,
    PositionFix, Rejected,
};
use crate::heading::{angle_diff, wrap_pi};

/// Settings of [`DecayingWeights`]. TOML keys are the field names; all have defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecayingWeightsConfig {
    /// Time (s) after which a sample's weight has halved.
    pub half_life_s: f64,
    /// A speed sample is the secant from each new fix back to the newest fix at least this old (s).
    pub secant_span_s: f64,
    /// Fixes older than this (s) are not used for a secant (after a longer dropout v restarts).
    pub max_secant_s: f64,
    /// A turn-rate sample is the heading change back to the newest heading at least this old (s).
    pub heading_span_s: f64,
    /// Fastest believable speed (m/s): a fix jumping further than this allows is rejected.
    pub max_speed_mps: f64,
    /// Slack (m) on the jump test, for the fixes' own noise.
    pub jump_allowance_m: f64,
    /// Fastest believable turn rate (rad/s); also limits the heading span so the difference is unambiguous.
    pub max_turn_rate_rps: f64,
    /// After this many consecutive rejected fixes (or headings), the next one restarts the secants
    /// from itself, so a lasting jump or a clock step cannot lock the estimator out.
    pub reset_after_rejections: u32,
}

impl Default for DecayingWeightsConfig {
    fn default() -> Self {
        Self {
            half_life_s: 5.0,
            secant_span_s: 4.0,
            max_secant_s: 20.0,
            heading_span_s: 2.0,
            max_speed_mps: 3.0,
            jump_allowance_m: 8.0,
            max_turn_rate_rps: 1.0,
            reset_after_rejections: 5,
        }
    }
}

impl DecayingWeightsConfig {
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("half_life_s", self.half_life_s)?;
        positive("secant_span_s", self.secant_span_s)?;
        positive("max_secant_s", self.max_secant_s)?;
        positive("heading_span_s", self.heading_span_s)?;
        positive("max_speed_mps", self.max_speed_mps)?;
        non_negative("jump_allowance_m", self.jump_allowance_m)?;
        positive("max_turn_rate_rps", self.max_turn_rate_rps)?;
        if self.max_secant_s < self.secant_span_s {
            return Err(ConfigError {
                key: "max_secant_s",
                value: self.max_secant_s,
                expected: "at least secant_span_s",
            });
        }
        let heading_limit = std::f64::consts::PI / self.max_turn_rate_rps;
        if self.heading_span_s >= heading_limit {
            return Err(ConfigError {
                key: "heading_span_s",
                value: self.heading_span_s,
                expected: "below pi / max_turn_rate_rps, or heading differences are ambiguous",
            });
        }
        Ok(())
    }
}

/// A mean whose samples' weights halve every `half_life` seconds of elapsed time.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DecayingMean {
    sum: f64,
    weight: f64,
    t_last: f64,
}

impl DecayingMean {
    const EMPTY: DecayingMean = DecayingMean {
        sum: 0.0,
        weight: 0.0,
        t_last: f64::NEG_INFINITY,
    };

    fn add(&mut self, t: f64, value: f64, half_life: f64) {
        let decay = if self.weight > 0.0 && t > self.t_last {
            (-(t - self.t_last) / half_life).exp2()
        } else {
            1.0
        };
        self.sum = self.sum * decay + value;
        self.weight = self.weight * decay + 1.0;
        self.t_last = self.t_last.max(t);
    }

    fn mean(&self) -> Option<f64> {
        (self.weight > 0.0).then(|| self.sum / self.weight)
    }
}

/// The paper's estimator (see the module doc). Ignores commands: its prediction assumes constant
/// v and omega.
#[derive(Debug, Clone)]
pub struct DecayingWeights {
    config: DecayingWeightsConfig,
    fixes: VecDeque<PositionFix>,
    headings: VecDeque<HeadingSample>,
    speed: DecayingMean,
    turn_rate: DecayingMean,
    rejected: u64,
    fix_rejections_in_row: u32,
    heading_rejections_in_row: u32,
    restarts: u64,
}

impl DecayingWeights {
    pub fn new(config: DecayingWeightsConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            fixes: VecDeque::new(),
            headings: VecDeque::new(),
            speed: DecayingMean::EMPTY,
            turn_rate: DecayingMean::EMPTY,
            rejected: 0,
            fix_rejections_in_row: 0,
            heading_rejections_in_row: 0,
            restarts: 0,
        })
    }

    pub fn config(&self) -> &DecayingWeightsConfig {
        &self.config
    }

    /// How many times a run of rejections restarted the secants.
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    fn reject(&mut self, why: Rejected) -> Result<(), Rejected> {
        self.rejected += 1;
        Err(why)
    }

    fn check_fix(&self, fix: &PositionFix) -> Result<(), Rejected> {
        if !(fix.t.is_finite() && fix.x.is_finite() && fix.y.is_finite()) {
            return Err(Rejected::NonFinite { t: fix.t });
        }
        let Some(last) = self.fixes.back() else {
            return Ok(());
        };
        let dt = fix.t - last.t;
        if dt <= 0.0 {
            return Err(Rejected::OutOfOrder {
                t: fix.t,
                last_t: last.t,
            });
        }
        let jump = (fix.x - last.x).hypot(fix.y - last.y);
        if jump > self.config.max_speed_mps * dt + self.config.jump_allowance_m {
            return Err(Rejected::TooFast {
                t: fix.t,
                speed_mps: jump / dt,
                dt_s: dt,
                max_speed_mps: self.config.max_speed_mps,
            });
        }
        Ok(())
    }

    fn max_heading_span(&self) -> f64 {
        self.config
            .max_secant_s
            .min(std::f64::consts::PI / self.config.max_turn_rate_rps)
    }
}

impl MotionEstimator for DecayingWeights {
    fn on_fix(&mut self, fix: PositionFix) -> Result<(), Rejected> {
        if let Err(why) = self.check_fix(&fix) {
            let finite = !matches!(why, Rejected::NonFinite { .. });
            if !finite || self.fix_rejections_in_row < self.config.reset_after_rejections {
                self.fix_rejections_in_row += u32::from(finite);
                return self.reject(why);
            }
            self.restarts += 1;
            self.fixes.clear();
        }
        self.fix_rejections_in_row = 0;
        let c = &self.config;
        while self
            .fixes
            .front()
            .is_some_and(|f| fix.t - f.t > c.max_secant_s)
        {
            self.fixes.pop_front();
        }
        let base = self
            .fixes
            .iter()
            .rev()
            .find(|f| fix.t - f.t >= c.secant_span_s);
        if let Some(base) = base {
            let dt = fix.t - base.t;
            let chord = (fix.x - base.x).hypot(fix.y - base.y) / dt;
            // on a turn the chord is shorter than the arc by sin(d/2)/(d/2), d = omega dt
            let half = 0.5 * self.turn_rate.mean().unwrap_or(0.0) * dt;
            let arc_over_chord = if half.abs() < 1e-6 || half.abs() > 1.5 {
                1.0
            } else {
                half / half.sin()
            };
            self.speed.add(fix.t, chord * arc_over_chord, c.half_life_s);
        }
        self.fixes.push_back(fix);
        Ok(())
    }

    fn on_heading(&mut self, h: HeadingSample) -> Result<(), Rejected> {
        if !(h.t.is_finite() && h.yaw.is_finite()) {
            return self.reject(Rejected::NonFinite { t: h.t });
        }
        let restart = self.heading_rejections_in_row >= self.config.reset_after_rejections;
        if restart {
            self.restarts += 1;
            self.headings.clear();
        }
        if let Some(last) = self.headings.back() {
            if h.t <= last.t {
                let last_t = last.t;
                self.heading_rejections_in_row += 1;
                return self.reject(Rejected::OutOfOrder { t: h.t, last_t });
            }
        }
        let max_span = self.max_heading_span();
        while self.headings.front().is_some_and(|b| h.t - b.t > max_span) {
            self.headings.pop_front();
        }
        let span = self.config.heading_span_s;
        let base = self.headings.iter().rev().find(|b| h.t - b.t >= span);
        if let Some(base) = base {
            let rate = angle_diff(h.yaw, base.yaw) / (h.t - base.t);
            if rate.abs() > self.config.max_turn_rate_rps {
                let max_turn_rate_rps = self.config.max_turn_rate_rps;
                self.heading_rejections_in_row += 1;
                return self.reject(Rejected::TurnTooFast {
                    t: h.t,
                    rate_rps: rate,
                    max_turn_rate_rps,
                });
            }
            self.turn_rate.add(h.t, rate, self.config.half_life_s);
        }
        self.heading_rejections_in_row = 0;
        self.headings.push_back(HeadingSample {
            t: h.t,
            yaw: wrap_pi(h.yaw),
        });
        Ok(())
    }

    fn on_command(&mut self, _t: f64, _v: f64, _omega: f64) {}

    fn estimate(&self, t: f64) -> Option<MotionEstimate> {
        let fix = self.fixes.back()?;
        let heading = self.headings.back()?;
        let v = self.speed.mean()?;
        let omega = self.turn_rate.mean()?;
        // the heading at the fix's time, then along the arc from the fix to t
        let yaw_at_fix = wrap_pi(heading.yaw + omega * (fix.t - heading.t));
        let (x, y, yaw) = arc(fix.x, fix.y, yaw_at_fix, v, omega, t - fix.t);
        Some(MotionEstimate {
            t,
            x,
            y,
            yaw,
            v,
            omega,
            covariance: None,
            // the secants measure speed over ground: any current is already in v
            current: [0.0, 0.0],
            last_fix_t: fix.t,
            last_heading_t: heading.t,
        })
    }

    fn predict(&self, t_future: f64) -> Option<MotionEstimate> {
        self.estimate(t_future)
    }

    fn rejected(&self) -> u64 {
        self.rejected
    }
}
