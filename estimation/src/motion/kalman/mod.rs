//! An extended Kalman filter on the unicycle state (x, y, yaw, v, omega), optionally with the
//! water current (east, north) that carries the vehicle, that fuses fixes and headings at their own
//! times of validity (late samples roll the filter back and re-propagate) and predicts ahead from
//! the commands already issued.
//!
//! Current model: the vehicle moves at v along its heading through the water, and the water moves
//! at a slowly varying (random-walk) current; fixes see the sum, the compass only the heading, so
//! circling makes the current observable. With `max_current_mps = 0` (the default) the current
//! states stay exactly zero and the filter is the plain unicycle one.
//!
//! Compass model: the compass reads the yaw less a constant deviation (a heading error fixed to
//! the vehicle, clockwise positive as compass degrees are). With `max_compass_deviation_deg > 0`
//! the deviation is a state: fixes see the course over ground, the compass the heading less the
//! deviation, and a current adds a part that turns with the heading while the deviation does not,
//! so circling tells the two apart. With 0 (the default) it stays exactly zero.
//!
//! Gain model: the map from command to response may be off (a speed map 20 % slow, fins that turn
//! less than calibrated). With `max_gain_error > 0`, v and omega approach the commanded values
//! times a speed gain and a turn gain, both states (nominally 1) that the fixes and the compass
//! correct whenever a command acts; `predict` then reaches where the vehicle will truly be. With
//! 0 (the default) both stay exactly 1.
//!
//! Command model: after a delay `delay_s`, v and omega approach the commanded values as a first
//! order lag with time constant `time_constant_s` (dv/dt = (v_cmd(t - delay) - v) / tau). With
//! `delay_s = 0` it is a pure first-order lag; with a small tau it is a delayed step. The filter's own
//! propagation uses it when `fuse_commands` is set (the default), `predict` always. With no command
//! acting (none yet, or released by `on_command(t, NAN, NAN)` when the frontseat takes over) v and
//! omega are random walks; process noise lets the fixes and headings correct an imperfect actuator map.

mod config;
mod model;

use std::collections::VecDeque;

use nalgebra::{SMatrix, SVector};

pub use config::{CommandResponse, KalmanConfig};

use super::{ConfigError, HeadingSample, MotionEstimate, MotionEstimator, PositionFix, Rejected};
use crate::heading::wrap_pi;

/// Longest propagation step (s); longer intervals are split.
const MAX_STEP_S: f64 = 0.25;
/// Headings seen before the first fix that are kept to be fused once the filter starts.
const MAX_PENDING_HEADINGS: usize = 32;
/// Commands kept at most (a long fix outage stops the history trimming them).
const MAX_COMMANDS: usize = 4096;

const X: usize = 0;
const Y: usize = 1;
const YAW: usize = 2;
const V: usize = 3;
const OMEGA: usize = 4;
const CURRENT_E: usize = 5;
const CURRENT_N: usize = 6;
/// The compass's deviation (rad): it reads YAW - DEVIATION.
const DEVIATION: usize = 7;
/// What v approaches is this times the commanded speed.
const SPEED_GAIN: usize = 8;
/// What omega approaches is this times the commanded turn rate.
const TURN_GAIN: usize = 9;
/// The state's size: the unicycle's five, the current's two, the compass deviation and the two
/// command gains.
const N: usize = 10;

type State = SVector<f64, N>;
type Covariance = SMatrix<f64, N, N>;

/// The filter's mean and covariance at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Snapshot {
    t: f64,
    x: State,
    p: Covariance,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Measurement {
    Fix { x: f64, y: f64 },
    Heading { yaw: f64 },
}

/// A fused measurement (at its validity time) and the filter state just after it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    t: f64,
    m: Measurement,
    /// The prior was widened before this update (a forced acceptance); replays must do the same.
    widened: bool,
    post: Snapshot,
}

/// A command sent at `t`; `None` when commanding stopped (the vehicle is on its own).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Command {
    t: f64,
    target: Option<(f64, f64)>,
}

/// The EKF (see the module doc).
#[derive(Debug, Clone)]
pub struct Kalman {
    config: KalmanConfig,
    /// The state before the oldest entry; `None` until the first fix.
    base: Option<Snapshot>,
    entries: VecDeque<Entry>,
    commands: VecDeque<Command>,
    pending_headings: Vec<HeadingSample>,
    rejected: u64,
    forced: u64,
    fix_rejections_in_row: u32,
    heading_rejections_in_row: u32,
    last_fix_t: f64,
    last_heading_t: f64,
}

impl Kalman {
    pub fn new(config: KalmanConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            base: None,
            entries: VecDeque::new(),
            commands: VecDeque::new(),
            pending_headings: Vec::new(),
            rejected: 0,
            forced: 0,
            fix_rejections_in_row: 0,
            heading_rejections_in_row: 0,
            last_fix_t: f64::NEG_INFINITY,
            last_heading_t: f64::NEG_INFINITY,
        })
    }

    pub fn config(&self) -> &KalmanConfig {
        &self.config
    }

    /// The compass deviation the filter holds now (rad, clockwise: the compass reads the yaw less
    /// it); exactly 0 unless `max_compass_deviation_deg > 0`.
    pub fn compass_deviation(&self) -> f64 {
        self.entries
            .back()
            .map(|e| e.post)
            .or(self.base)
            .map_or(0.0, |s| s.x[DEVIATION])
    }

    /// The speed and turn gains the filter holds now (what v and omega approach, per commanded
    /// unit); exactly 1 unless `max_gain_error > 0`.
    pub fn command_gains(&self) -> (f64, f64) {
        self.entries
            .back()
            .map(|e| e.post)
            .or(self.base)
            .map_or((1.0, 1.0), |s| (s.x[SPEED_GAIN], s.x[TURN_GAIN]))
    }

    /// How many samples were taken despite the gate to recover from a run of rejections.
    pub fn forced_acceptances(&self) -> u64 {
        self.forced
    }

    /// The (v, omega) commanded at time `t` (before the response delay), if any.
    fn command_at(&self, t: f64) -> Option<(f64, f64)> {
        let i = self.commands.partition_point(|c| c.t <= t);
        if i == 0 {
            None
        } else {
            self.commands[i - 1].target
        }
    }

    /// The initial state at the first fix; the yaw from the newest heading seen before it, if any.
    fn initial(&self, t: f64, x: f64, y: f64) -> Snapshot {
        let c = &self.config;
        let (yaw, yaw_var) = match self.pending_headings.last() {
            Some(h) => {
                let drift = c.max_turn_rate_rps * (t - h.t).abs();
                (
                    wrap_pi(h.yaw),
                    (c.heading_sigma_rad.powi(2) + drift * drift).min(std::f64::consts::PI.powi(2)),
                )
            }
            None => (0.0, std::f64::consts::PI.powi(2)),
        };
        let mut p = Covariance::zeros();
        p[(X, X)] = c.fix_sigma_m.powi(2);
        p[(Y, Y)] = c.fix_sigma_m.powi(2);
        p[(YAW, YAW)] = yaw_var;
        p[(V, V)] = (0.5 * c.max_speed_mps).powi(2);
        p[(OMEGA, OMEGA)] = (0.5 * c.max_turn_rate_rps).powi(2);
        // zero variance keeps an unestimated current at exactly zero
        p[(CURRENT_E, CURRENT_E)] = (0.5 * c.max_current_mps).powi(2);
        p[(CURRENT_N, CURRENT_N)] = (0.5 * c.max_current_mps).powi(2);
        p[(DEVIATION, DEVIATION)] = (0.5 * c.max_compass_deviation_deg.to_radians()).powi(2);
        p[(SPEED_GAIN, SPEED_GAIN)] = (0.5 * c.max_gain_error).powi(2);
        p[(TURN_GAIN, TURN_GAIN)] = (0.5 * c.max_gain_error).powi(2);
        Snapshot {
            t,
            x: State::from([x, y, yaw, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]),
            p,
        }
    }

    /// Fuses `m`, valid at `t`, wherever it falls in the history, then re-fuses the later entries.
    fn fuse(&mut self, t: f64, m: Measurement) -> Result<(), Rejected> {
        let Some(base) = self.base else {
            return Ok(());
        };
        if t < base.t {
            if let Measurement::Fix { x, y } = m {
                if self.fix_rejections_in_row >= self.config.reset_after_rejections {
                    // a run of fixes all older than the history: the clock stepped back, restart
                    self.restart(t, x, y);
                    return Ok(());
                }
                self.fix_rejections_in_row += 1;
            }
            self.rejected += 1;
            return Err(Rejected::TooOld {
                t,
                oldest_t: base.t,
            });
        }
        let idx = self.entries.partition_point(|e| e.t <= t);
        let before = if idx == 0 {
            base
        } else {
            self.entries[idx - 1].post
        };
        let mut prior = self.propagate(&before, t, self.config.fuse_commands);
        let (mut post, d) = self.update(&prior, &m);
        let mut widened = false;
        let gate = self.config.gate_sigma;
        let in_row = match m {
            Measurement::Fix { .. } => &mut self.fix_rejections_in_row,
            Measurement::Heading { .. } => &mut self.heading_rejections_in_row,
        };
        if gate > 0.0 && (d.is_nan() || d > gate) {
            if *in_row < self.config.reset_after_rejections {
                *in_row += 1;
                self.rejected += 1;
                return Err(Rejected::Gated {
                    t,
                    mahalanobis: d,
                    gate_sigma: gate,
                });
            }
            *in_row = 0;
            self.forced += 1;
            widened = true;
            self.widen(&mut prior, &m);
            post = self.update(&prior, &m).0;
        } else {
            *in_row = 0;
        }
        self.entries.insert(
            idx,
            Entry {
                t,
                m,
                widened,
                post,
            },
        );
        for i in idx + 1..self.entries.len() {
            let e = self.entries[i];
            let mut prior =
                self.propagate(&self.entries[i - 1].post, e.t, self.config.fuse_commands);
            if e.widened {
                self.widen(&mut prior, &e.m);
            }
            self.entries[i].post = self.update(&prior, &e.m).0;
        }
        self.trim();
        Ok(())
    }

    /// Starts again from a fix, keeping the yaw of the newest state as the heading hint.
    fn restart(&mut self, t: f64, x: f64, y: f64) {
        self.forced += 1;
        self.fix_rejections_in_row = 0;
        self.pending_headings.clear();
        if let Some(s) = self.entries.back().map(|e| e.post).or(self.base) {
            self.pending_headings
                .push(HeadingSample { t, yaw: s.x[YAW] });
        }
        self.entries.clear();
        self.base = Some(self.initial(t, x, y));
        self.pending_headings.clear();
        self.last_fix_t = t;
        self.last_heading_t = f64::NEG_INFINITY;
    }

    /// Forgets entries (and commands) older than the history window.
    fn trim(&mut self) {
        let Some(newest_t) = self.entries.back().map(|e| e.t) else {
            return;
        };
        let horizon = newest_t - self.config.history_s;
        while self.entries.len() > 1 && self.entries[0].t < horizon {
            if let Some(e) = self.entries.pop_front() {
                self.base = Some(e.post);
            }
        }
        if let Some(base) = &self.base {
            // keep the command acting at the base time (minus the delay) and all later ones
            let keep_from = base.t - self.config.command.delay_s;
            while self.commands.len() > 1 && self.commands[1].t <= keep_from {
                self.commands.pop_front();
            }
        }
    }

    fn snapshot_at(&self, t: f64, use_commands: bool) -> Option<Snapshot> {
        let base = self.base.as_ref()?;
        let idx = self.entries.partition_point(|e| e.t <= t);
        let from = if idx == 0 {
            if t < base.t {
                return None;
            }
            base
        } else {
            &self.entries[idx - 1].post
        };
        Some(self.propagate(from, t, use_commands))
    }

    fn to_estimate(&self, s: &Snapshot) -> MotionEstimate {
        let mut covariance = [[0.0; 5]; 5];
        for (i, row) in covariance.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = 0.5 * (s.p[(i, j)] + s.p[(j, i)]);
            }
        }
        MotionEstimate {
            t: s.t,
            x: s.x[X],
            y: s.x[Y],
            yaw: s.x[YAW],
            v: s.x[V],
            omega: s.x[OMEGA],
            covariance: Some(covariance),
            current: [s.x[CURRENT_E], s.x[CURRENT_N]],
            last_fix_t: self.last_fix_t,
            last_heading_t: self.last_heading_t,
        }
    }
}

impl MotionEstimator for Kalman {
    fn on_fix(&mut self, fix: PositionFix) -> Result<(), Rejected> {
        if !(fix.t.is_finite() && fix.x.is_finite() && fix.y.is_finite()) {
            self.rejected += 1;
            return Err(Rejected::NonFinite { t: fix.t });
        }
        let t = fix.t - self.config.fix_latency_s;
        if self.base.is_none() {
            self.base = Some(self.initial(t, fix.x, fix.y));
            self.last_fix_t = t;
            let pending = std::mem::take(&mut self.pending_headings);
            for h in pending.into_iter().filter(|h| h.t >= t) {
                // a heading that fails the gate here is counted like any other
                if self.fuse(h.t, Measurement::Heading { yaw: h.yaw }).is_ok() {
                    self.last_heading_t = self.last_heading_t.max(h.t);
                }
            }
            return Ok(());
        }
        self.fuse(t, Measurement::Fix { x: fix.x, y: fix.y })?;
        self.last_fix_t = self.last_fix_t.max(t);
        Ok(())
    }

    fn on_heading(&mut self, h: HeadingSample) -> Result<(), Rejected> {
        if !(h.t.is_finite() && h.yaw.is_finite()) {
            self.rejected += 1;
            return Err(Rejected::NonFinite { t: h.t });
        }
        let t = h.t - self.config.heading_latency_s;
        if self.base.is_none() {
            if self.pending_headings.len() >= MAX_PENDING_HEADINGS {
                self.pending_headings.remove(0);
            }
            self.pending_headings.push(HeadingSample { t, yaw: h.yaw });
            return Ok(());
        }
        self.fuse(t, Measurement::Heading { yaw: h.yaw })?;
        self.last_heading_t = self.last_heading_t.max(t);
        Ok(())
    }

    /// A non-finite v or omega releases the commands: from `t` on, v and omega are random walks.
    fn on_command(&mut self, t: f64, v: f64, omega: f64) {
        if !t.is_finite() {
            return;
        }
        let target = (v.is_finite() && omega.is_finite()).then_some((v, omega));
        let i = self.commands.partition_point(|c| c.t <= t);
        self.commands.insert(i, Command { t, target });
        // without fixes nothing trims the history, so bound it here
        if self.base.is_none() {
            let newest = self.commands.len() - 1;
            self.commands.drain(..newest);
        }
        while self.commands.len() > MAX_COMMANDS {
            self.commands.pop_front();
        }
    }

    fn estimate(&self, t: f64) -> Option<MotionEstimate> {
        if !self.last_heading_t.is_finite() {
            return None;
        }
        let s = self.snapshot_at(t, self.config.fuse_commands)?;
        Some(self.to_estimate(&s))
    }

    fn predict(&self, t_future: f64) -> Option<MotionEstimate> {
        if !self.last_heading_t.is_finite() {
            return None;
        }
        let s = self.snapshot_at(t_future, true)?;
        Some(self.to_estimate(&s))
    }

    fn rejected(&self) -> u64 {
        self.rejected
    }
}
