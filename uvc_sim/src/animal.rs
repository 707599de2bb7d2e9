//! The simulated tagged animal (pure, seeded), in named motion classes the tracker is never told
//! (issue 25): a correlated random walk; a fast straight transit; a steady turn; S-turns;
//! stop-and-go (rests, then bursts); resting; a swim through waypoints. Any class swims through
//! `waypoints` first when given, then moves as its class.
//!
//! The class defaults are of the order reported for tagged elasmobranchs: leopard sharks
//! cruising at a few tenths of a m/s, sharks in transit near 1 m/s, turns of a few hundredths
//! of a rad/s, bursts to about 1.5 m/s of 10-30 s after rests, resting rays and sharks under
//! 0.05 m/s. A key the table gives overrides its class's default.

use std::f64::consts::PI;

use estimation::heading::wrap_pi;
use message_text::Num;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// How the animal swims.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Motion {
    /// A correlated random walk in heading and speed (0.3-1.0 m/s about 0.6).
    #[default]
    RandomWalk,
    /// Fast and straight: 0.8-1.2 m/s, heading nearly constant.
    Transit,
    /// A steady turn at `turn_rate` (0.05 rad/s) and 0.4-0.7 m/s.
    Turning,
    /// Turns that reverse: the turn rate is `turn_rate` times sin(2 pi t / `s_turn_period_s`).
    STurn,
    /// Rests under 0.05 m/s for `rest_s`, then a burst at `burst_speed` (1.5 m/s) for `burst_s`
    /// in a new direction; again.
    StopAndGo,
    /// Under 0.05 m/s, wandering in heading.
    Resting,
    /// Through `waypoints` (at least one) at 0.5-0.9 m/s, then the random walk.
    Waypoints,
}

impl Motion {
    pub const ALL: [Motion; 7] = [
        Motion::RandomWalk,
        Motion::Transit,
        Motion::Turning,
        Motion::STurn,
        Motion::StopAndGo,
        Motion::Resting,
        Motion::Waypoints,
    ];

    /// The TOML spelling.
    pub fn name(self) -> &'static str {
        match self {
            Motion::RandomWalk => "random_walk",
            Motion::Transit => "transit",
            Motion::Turning => "turning",
            Motion::STurn => "s_turn",
            Motion::StopAndGo => "stop_and_go",
            Motion::Resting => "resting",
            Motion::Waypoints => "waypoints",
        }
    }
}

/// One animal. TOML: an `[[animal]]` table; every key is optional, and a key left out takes its
/// class's default ([`AnimalConfig::of`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnimalConfig {
    pub motion: Motion,
    /// Start position, ENU (m).
    pub start: [f64; 2],
    /// Initial heading (rad, CCW from east).
    pub heading: f64,
    /// Usual speed (m/s): the speed starts here and reverts to it (stop-and-go: the rest speed).
    pub cruise_speed: f64,
    pub min_speed: f64,
    pub max_speed: f64,
    /// Heading random walk (rad per sqrt(s)).
    pub turn_rate_sigma: f64,
    /// Speed random walk (m/s per sqrt(s)).
    pub speed_sigma: f64,
    /// Time constant (s) of the speed's reversion to cruise (or to the burst speed).
    pub speed_reversion_s: f64,
    /// Turning and S-turn: the steady turn rate (rad/s, CCW positive), or the S-turn's amplitude.
    pub turn_rate: f64,
    /// S-turn: the period (s) of one left-and-right.
    pub s_turn_period_s: f64,
    /// Stop-and-go: a rest lasts a uniform draw in this span (s).
    pub rest_s: [f64; 2],
    /// Stop-and-go: a burst lasts a uniform draw in this span (s).
    pub burst_s: [f64; 2],
    /// Stop-and-go: the speed of a burst (m/s).
    pub burst_speed: f64,
    /// Points it swims through in order (ENU, m); then it moves as its class. Empty: it does not.
    pub waypoints: Vec<[f64; 2]>,
    /// A waypoint is reached within this distance (m).
    pub waypoint_radius_m: f64,
    /// Fastest turn toward a waypoint (rad/s).
    pub max_turn_rate: f64,
    pub seed: u64,
}

impl Default for AnimalConfig {
    fn default() -> Self {
        AnimalConfig::of(Motion::RandomWalk)
    }
}

impl AnimalConfig {
    /// The defaults of a class.
    pub fn of(motion: Motion) -> AnimalConfig {
        let walk = AnimalConfig {
            motion,
            start: [0.0, 0.0],
            heading: 0.0,
            cruise_speed: 0.6,
            min_speed: 0.3,
            max_speed: 1.0,
            turn_rate_sigma: 0.05,
            speed_sigma: 0.02,
            speed_reversion_s: 60.0,
            turn_rate: 0.0,
            s_turn_period_s: 120.0,
            rest_s: [30.0, 90.0],
            burst_s: [10.0, 30.0],
            burst_speed: 1.5,
            waypoints: Vec::new(),
            waypoint_radius_m: 3.0,
            max_turn_rate: 0.2,
            seed: 0,
        };
        let steady = AnimalConfig {
            turn_rate_sigma: 0.005,
            speed_sigma: 0.01,
            ..walk.clone()
        };
        match motion {
            Motion::RandomWalk => walk,
            Motion::Transit => AnimalConfig {
                cruise_speed: 1.0,
                min_speed: 0.8,
                max_speed: 1.2,
                ..steady
            },
            Motion::Turning | Motion::STurn => AnimalConfig {
                cruise_speed: 0.55,
                min_speed: 0.4,
                max_speed: 0.7,
                turn_rate: 0.05,
                ..steady
            },
            Motion::StopAndGo => AnimalConfig {
                cruise_speed: 0.02,
                min_speed: 0.0,
                max_speed: 1.5,
                turn_rate_sigma: 0.02,
                speed_sigma: 0.005,
                speed_reversion_s: 2.0,
                ..walk
            },
            Motion::Resting => AnimalConfig {
                cruise_speed: 0.02,
                min_speed: 0.0,
                max_speed: 0.05,
                turn_rate_sigma: 0.2,
                speed_sigma: 0.005,
                speed_reversion_s: 30.0,
                ..walk
            },
            Motion::Waypoints => AnimalConfig {
                cruise_speed: 0.7,
                min_speed: 0.5,
                max_speed: 0.9,
                ..walk
            },
        }
    }
}

/// The table as written: every key optional, filled from its class's defaults.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AnimalToml {
    motion: Option<Motion>,
    start: Option<[f64; 2]>,
    heading: Option<f64>,
    cruise_speed: Option<f64>,
    min_speed: Option<f64>,
    max_speed: Option<f64>,
    turn_rate_sigma: Option<f64>,
    speed_sigma: Option<f64>,
    speed_reversion_s: Option<f64>,
    turn_rate: Option<f64>,
    s_turn_period_s: Option<f64>,
    rest_s: Option<[f64; 2]>,
    burst_s: Option<[f64; 2]>,
    burst_speed: Option<f64>,
    waypoints: Option<Vec<[f64; 2]>>,
    waypoint_radius_m: Option<f64>,
    max_turn_rate: Option<f64>,
    seed: Option<u64>,
}

impl<'de> Deserialize<'de> for AnimalConfig {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let t = AnimalToml::deserialize(deserializer)?;
        let d = AnimalConfig::of(t.motion.unwrap_or_default());
        Ok(AnimalConfig {
            motion: d.motion,
            start: t.start.unwrap_or(d.start),
            heading: t.heading.unwrap_or(d.heading),
            cruise_speed: t.cruise_speed.unwrap_or(d.cruise_speed),
            min_speed: t.min_speed.unwrap_or(d.min_speed),
            max_speed: t.max_speed.unwrap_or(d.max_speed),
            turn_rate_sigma: t.turn_rate_sigma.unwrap_or(d.turn_rate_sigma),
            speed_sigma: t.speed_sigma.unwrap_or(d.speed_sigma),
            speed_reversion_s: t.speed_reversion_s.unwrap_or(d.speed_reversion_s),
            turn_rate: t.turn_rate.unwrap_or(d.turn_rate),
            s_turn_period_s: t.s_turn_period_s.unwrap_or(d.s_turn_period_s),
            rest_s: t.rest_s.unwrap_or(d.rest_s),
            burst_s: t.burst_s.unwrap_or(d.burst_s),
            burst_speed: t.burst_speed.unwrap_or(d.burst_speed),
            waypoints: t.waypoints.unwrap_or(d.waypoints),
            waypoint_radius_m: t.waypoint_radius_m.unwrap_or(d.waypoint_radius_m),
            max_turn_rate: t.max_turn_rate.unwrap_or(d.max_turn_rate),
            seed: t.seed.unwrap_or(d.seed),
        })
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
    #[error("animal `burst_speed` = {} m/s is above `max_speed` = {} m/s", Num(*.burst), Num(*.max))]
    Burst { burst: f64, max: f64 },
    #[error("animal `{key}` = [{}, {}] s is not a span of 0.1 s or more (the first no larger)", Num(.span[0]), Num(.span[1]))]
    Span { key: &'static str, span: [f64; 2] },
    #[error("animal waypoint {index} {point:?} is not finite")]
    Waypoint { index: usize, point: [f64; 2] },
    #[error("animal motion = \"waypoints\" has no `waypoints`")]
    NoWaypoints,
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

fn span(key: &'static str, span: [f64; 2]) -> Result<(), AnimalConfigError> {
    let [lo, hi] = span;
    if lo.is_finite() && hi.is_finite() && lo >= 0.1 && lo <= hi && hi <= 1e6 {
        Ok(())
    } else {
        Err(AnimalConfigError::Span { key, span })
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
        in_range("turn_rate", self.turn_rate, -2.0, 2.0)?;
        in_range("s_turn_period_s", self.s_turn_period_s, 1.0, 1e6)?;
        in_range("burst_speed", self.burst_speed, 0.0, 20.0)?;
        if self.motion == Motion::StopAndGo && self.burst_speed > self.max_speed {
            return Err(AnimalConfigError::Burst {
                burst: self.burst_speed,
                max: self.max_speed,
            });
        }
        span("rest_s", self.rest_s)?;
        span("burst_s", self.burst_s)?;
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
        if self.motion == Motion::Waypoints && self.waypoints.is_empty() {
            return Err(AnimalConfigError::NoWaypoints);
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

/// Stop-and-go's phase: resting or bursting, until a time (s).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Phase {
    bursting: bool,
    until: f64,
}

/// The simulated animal.
#[derive(Debug, Clone)]
pub struct Animal {
    config: AnimalConfig,
    state: AnimalState,
    next_waypoint: usize,
    phase: Phase,
    rng: ChaCha8Rng,
}

impl Animal {
    /// The animal at t = 0 at its start (after validating the config).
    pub fn new(config: AnimalConfig) -> Result<Animal, AnimalConfigError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        // Only stop-and-go draws here, so every other class's draws are the walk's of before.
        let phase = Phase {
            bursting: false,
            until: if config.motion == Motion::StopAndGo {
                rng.random_range(config.rest_s[0]..=config.rest_s[1])
            } else {
                f64::INFINITY
            },
        };
        Ok(Animal {
            state: AnimalState {
                t: 0.0,
                x: config.start[0],
                y: config.start[1],
                heading: wrap_pi(config.heading),
                speed: config.cruise_speed,
            },
            next_waypoint: 0,
            phase,
            rng,
            config,
        })
    }

    pub fn state(&self) -> AnimalState {
        self.state
    }

    pub fn position(&self) -> [f64; 2] {
        [self.state.x, self.state.y]
    }

    pub fn motion(&self) -> Motion {
        self.config.motion
    }

    /// Waypoints not reached yet.
    pub fn waypoints_left(&self) -> usize {
        self.config.waypoints.len() - self.next_waypoint
    }

    /// Stop-and-go: whether it is bursting now (false for every other class).
    pub fn bursting(&self) -> bool {
        self.phase.bursting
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
        } else {
            turn += match c.motion {
                Motion::Turning => c.turn_rate * h,
                Motion::STurn => c.turn_rate * (2.0 * PI * s.t / c.s_turn_period_s).sin() * h,
                _ => 0.0,
            };
        }
        if c.motion == Motion::StopAndGo && s.t >= self.phase.until {
            let (bursting, [lo, hi]) = if self.phase.bursting {
                (false, c.rest_s)
            } else {
                (true, c.burst_s)
            };
            if bursting {
                s.heading = self.rng.random_range(-PI..PI);
            }
            self.phase = Phase {
                bursting,
                until: s.t + self.rng.random_range(lo..=hi),
            };
        }
        s.heading = wrap_pi(s.heading + turn);
        let goal = if self.phase.bursting {
            c.burst_speed
        } else {
            c.cruise_speed
        };
        let revert = (h / c.speed_reversion_s).min(1.0);
        let v = s.speed + (goal - s.speed) * revert + c.speed_sigma * h.sqrt() * n2;
        s.speed = v.clamp(c.min_speed, c.max_speed);
    }
}
