//! How a [`TrackerConfig`] is read (from TOML or any serde format): every key optional, and the
//! motion model, when the config does not name it, inferred from the keys it gives. A config
//! that tunes the random walk (`min_speed`, `max_speed`, `cruise_speed`, `init_speed_sigma`,
//! `turn_rate_sigma`, `speed_sigma` or `speed_reversion_s`) was written for that walk before
//! issue 25, and keeps it; any other gets the regimes. Naming `motion` always decides.

use serde::Deserialize;

use super::{
    ConsistencyConfig, InflationConfig, MotionModel, RegimesConfig, TrackerConfig, TrackerInit,
};

/// [`TrackerConfig`] as read: the random walk's keys and `motion` optional, so that the
/// conversion knows which were given.
#[derive(Debug, Clone, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct TrackerConfigRead {
    particles: usize,
    seed: u64,
    bearing_sigma: f64,
    range_sigma: f64,
    outlier_probability: f64,
    gate_sigmas: f64,
    collapse_after: u32,
    min_speed: Option<f64>,
    max_speed: Option<f64>,
    cruise_speed: Option<f64>,
    init_speed_sigma: Option<f64>,
    turn_rate_sigma: Option<f64>,
    speed_sigma: Option<f64>,
    speed_reversion_s: Option<f64>,
    substep_s: f64,
    ess_threshold: f64,
    roughening: f64,
    lost_after_s: f64,
    history_s: f64,
    history_len: usize,
    max_range_m: f64,
    init: TrackerInit,
    motion: Option<MotionModel>,
    regimes: RegimesConfig,
    inflation: InflationConfig,
    consistency: ConsistencyConfig,
}

impl Default for TrackerConfigRead {
    fn default() -> Self {
        let d = TrackerConfig::default();
        TrackerConfigRead {
            particles: d.particles,
            seed: d.seed,
            bearing_sigma: d.bearing_sigma,
            range_sigma: d.range_sigma,
            outlier_probability: d.outlier_probability,
            gate_sigmas: d.gate_sigmas,
            collapse_after: d.collapse_after,
            min_speed: None,
            max_speed: None,
            cruise_speed: None,
            init_speed_sigma: None,
            turn_rate_sigma: None,
            speed_sigma: None,
            speed_reversion_s: None,
            substep_s: d.substep_s,
            ess_threshold: d.ess_threshold,
            roughening: d.roughening,
            lost_after_s: d.lost_after_s,
            history_s: d.history_s,
            history_len: d.history_len,
            max_range_m: d.max_range_m,
            init: d.init,
            motion: None,
            regimes: d.regimes,
            inflation: d.inflation,
            consistency: d.consistency,
        }
    }
}

impl From<TrackerConfigRead> for TrackerConfig {
    fn from(r: TrackerConfigRead) -> TrackerConfig {
        let d = TrackerConfig::default();
        let walk = [
            r.min_speed,
            r.max_speed,
            r.cruise_speed,
            r.init_speed_sigma,
            r.turn_rate_sigma,
            r.speed_sigma,
            r.speed_reversion_s,
        ];
        let tuned_walk = walk.iter().any(Option::is_some);
        let motion = r.motion.unwrap_or(if tuned_walk {
            MotionModel::RandomWalk
        } else {
            MotionModel::Regimes
        });
        TrackerConfig {
            particles: r.particles,
            seed: r.seed,
            bearing_sigma: r.bearing_sigma,
            range_sigma: r.range_sigma,
            outlier_probability: r.outlier_probability,
            gate_sigmas: r.gate_sigmas,
            collapse_after: r.collapse_after,
            min_speed: r.min_speed.unwrap_or(d.min_speed),
            max_speed: r.max_speed.unwrap_or(d.max_speed),
            cruise_speed: r.cruise_speed.unwrap_or(d.cruise_speed),
            init_speed_sigma: r.init_speed_sigma.unwrap_or(d.init_speed_sigma),
            turn_rate_sigma: r.turn_rate_sigma.unwrap_or(d.turn_rate_sigma),
            speed_sigma: r.speed_sigma.unwrap_or(d.speed_sigma),
            speed_reversion_s: r.speed_reversion_s.unwrap_or(d.speed_reversion_s),
            substep_s: r.substep_s,
            ess_threshold: r.ess_threshold,
            roughening: r.roughening,
            lost_after_s: r.lost_after_s,
            history_s: r.history_s,
            history_len: r.history_len,
            max_range_m: r.max_range_m,
            init: r.init,
            motion,
            regimes: r.regimes,
            inflation: r.inflation,
            consistency: r.consistency,
        }
    }
}
