//! The simulated tagged animal (pure, seeded): a correlated random walk in heading and speed with
//! bounded speed, or a swim through waypoints (then the walk resumes).

use std::f64::consts::PI;

use estimation::heading::wrap_pi;
use message_text::Num;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// One animal. TOML: an `[[animal]]` table; every key is optional. The defaults are a
/// leopard-shark-like 0.3-1.0 m/s cruising at 0.6 m/s.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AnimalConfig {
    /// Start position, ENU (m).
    pub start: [f64; 2],
    /// Initial heading (rad, CCW from east).
    pub heading: f64,
    /// Usual speed (m/s): the speed starts here and reverts to it.
    pub cruise_speed: f64,
    pub min_speed: f64,
    pub max_speed: f64,
    /// Heading random walk (rad per sqrt(s)).
    pub turn_rate_sigma: f64,
    /// Speed random walk (m/s per sqrt(s)).
    pub speed_sigma: f64,
    /// Time constant (s) of the speed's reversion to cruise.
    pub speed_reversion_s: f64,
    /// Points it swims through in order (ENU, m); then it wanders on. Empty: it wanders.
    pub waypoints: Vec<[f64; 2]>,
    /// A waypoint is reached within this distance (m).
    pub waypoint_radius_m: f64,
    /// Fastest turn toward a waypoint (rad/s).
    pub max_turn_rate: f64,
    pub seed: u64,
}

impl Default for AnimalConfig {
    fn default() -> Self {
        AnimalConfig {
            start: [0.0, 0.0],
            heading: 0.0,
            cruise_speed: 0.6,
            min_speed: 0.3,
            max_speed: 1.0,
            turn_rate_sigma: 0.05,
            speed_sigma: 0.02,
            speed_reversion_s: 60.0,
            waypoints: Vec::new(),
            waypoint_radius_m: 3.0,
            max_turn_rate: 0.2,
            seed: 0,
        }
    }
}

/// A setting out of range, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnimalConfigError {
    #[error("animal `{key}` = {} is out of range [{}, {}]", Num(*.value), Num(*.min), Num(*.max))]
    OutOfRange {
        key: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    #[error("animal `min_speed` = {} m/s is above `max_speed` = {} m/s", Num(*.min), Num(*.max))]
    SpeedBounds { min: f64, max: f64 },
    #[error("animal `cruise_speed` = {} m/s is outside [{}, {}] m/s", Num(*.cruise), Num(*.min), Num(*.max))]
    Cruise { cruise: f64, min: f64, max: f64 },
    #[error("animal waypoint {index} {point:?} is not finite")]
    Waypoint { index: usize, point: [f64; 2] },
}

fn in_range(key: &'static str, value: f64, min: f64, max: f64) -> Result<(), AnimalConfigError> {
    if value.is_finite() && (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(AnimalConfigError::OutOfRange {
            key,
            value,
            min,
            max,
        })
    }
}

impl AnimalConfig {
    pub fn validate(&self) -> Result<(), AnimalConfigError> {
        in_range("start[0]", self.start[0], -1e7, 1e7)?;
        in_range("start[1]", self.start[1], -1e7, 1e7)?;
        in_range("heading", self.heading, -10.0 * PI, 10.0 * PI)?;
        in_range("min_speed", self.min_speed, 0.0, 20.0)?;
        in_range("max_speed", self.max_speed, 0.0, 20.0)?;
        if self.min_speed > self.max_speed {
            return Err(AnimalConfigError::SpeedBounds {
                min: self.min_speed,
                max: self.max_speed,
            });
        }
        if !(self.cruise_speed.is_finite()
            && (self.min_speed..=self.max_speed).contains(&self.cruise_speed))
        {
            return Err(AnimalConfigError::Cruise {
                cruise: self.cruise_speed,
                min: self.min_speed,
                max: self.max_speed,
            });
        }
        in_range("turn_rate_sigma", self.turn_rate_sigma, 0.0, 10.0)?;
        in_range("speed_sigma", self.speed_sigma, 0.0, 10.0)?;
        in_range("speed_reversion_s", self.speed_reversion_s, 1e-3, 1e6)?;
        in_range("waypoint_radius_m", self.waypoint_radius_m, 0.1, 1e4)?;
        in_range("max_turn_rate", self.max_turn_rate, 1e-3, 10.0)?;
        if let Some((index, &point)) = self
            .waypoints
            .iter()
            .enumerate()
            .find(|(_, p)| !p.iter().all(|v| v.is_finite()))
        {
            return Err(AnimalConfigError::Waypoint { index, point });
        }
        Ok(())
    }
}

/// The animal's true state at time `t` (s): ENU position (m), heading (rad), speed (m/s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AnimalState {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
}

/// Longest internal integration step (s).
const MAX_STEP_S: f64 = 0.5;

/// The simulated animal.
#[derive(Debug, Clone)]
pub struct Animal {
    config: AnimalConfig,
    state: AnimalState,
    next_waypoint: usize,
    rng: ChaCha8Rng,
}

impl Animal {
    /// The animal at t = 0 at its start (after validating the config).
    pub fn new(config: AnimalConfig) -> Result<Animal, AnimalConfigError> {
        config.validate()?;
        Ok(Animal {
            state: AnimalState {
                t: 0.0,
                x: config.start[0],
                y: config.start[1],
                heading: wrap_pi(config.heading),
                speed: config.cruise_speed,
            },
            next_waypoint: 0,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            config,
        })
    }

    pub fn state(&self) -> AnimalState {
        self.state
    }

    pub fn position(&self) -> [f64; 2] {
        [self.state.x, self.state.y]
    }

    /// Waypoints not reached yet.
    pub fn waypoints_left(&self) -> usize {
        self.config.waypoints.len() - self.next_waypoint
    }

    /// Advances by `dt` seconds (in internal steps of at most 0.5 s); a non-positive or
    /// non-finite `dt` does nothing.
    pub fn step(&mut self, dt: f64) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let steps = (dt / MAX_STEP_S).ceil().min(1e7) as u64;
        let h = dt / steps as f64;
        for _ in 0..steps {
            self.substep(h);
        }
    }

    fn substep(&mut self, h: f64) {
        let c = &self.config;
        let s = &mut self.state;
        let (sin, cos) = s.heading.sin_cos();
        s.x += s.speed * cos * h;
        s.y += s.speed * sin * h;
        s.t += h;
        let n1: f64 = StandardNormal.sample(&mut self.rng);
        let n2: f64 = StandardNormal.sample(&mut self.rng);
        let mut turn = c.turn_rate_sigma * h.sqrt() * n1;
        if let Some(w) = c.waypoints.get(self.next_waypoint) {
            let (dx, dy) = (w[0] - s.x, w[1] - s.y);
            if dx.hypot(dy) <= c.waypoint_radius_m {
                self.next_waypoint += 1;
            } else {
                let error = wrap_pi(dy.atan2(dx) - s.heading);
                let limit = c.max_turn_rate * h;
                turn += error.clamp(-limit, limit);
            }
        }
        s.heading = wrap_pi(s.heading + turn);
        let revert = (h / c.speed_reversion_s).min(1.0);
        let v = s.speed + (c.cruise_speed - s.speed) * revert + c.speed_sigma * h.sqrt() * n2;
        s.speed = v.clamp(c.min_speed, c.max_speed);
    }
}
