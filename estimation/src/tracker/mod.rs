//! The bearing-only particle filter of a tagged animal (issue 13), pure: no clock, no I/O; every
//! time is an argument (f64 seconds of mission time).
//!
//! - State per particle: ENU position (m), heading (rad, CCW from east), speed (m/s), motion
//!   regime and turn rate (rad/s), and a normalised linear weight ([`Particle`]).
//! - Motion (issue 25, [`MotionModel`]): by default multiple-model ([`RegimesConfig`]): each
//!   particle is resting, cruising, fast or turning, switching by a Markov chain over each gap;
//!   in each a correlated random walk: the heading turns by the particle's turn rate and takes
//!   zero-mean steps, the speed reverts to the regime's with zero-mean steps, clamped to
//!   [0, `regimes.max_speed`] (1.5 m/s: bursts). Or the single random walk of before
//!   (`motion = "random_walk"`: `turn_rate_sigma`, `cruise_speed`, ...; what a config that
//!   gives those keys and names no motion keeps, [`TrackerConfig`]). Integrated in equal
//!   substeps of at most `substep_s` between detection times. The steps are Irwin-Hall (a sum
//!   of four uniforms, bell-shaped), a quarter of the cost of a Gaussian draw.
//! - Honesty ([`Consistency`]): each bearing's normalised innovation squared against the
//!   bearing distribution the cloud predicted, averaged over a sliding window and compared with
//!   its chi-square bounds ([`ConsistencyConfig`]); the innovations also drive a bounded
//!   factor on the motion noise that grows while they run large and decays back
//!   ([`InflationConfig`]). [`Tracker::reach_m`] and [`Tracker::credible_radius`] give what a
//!   standoff needs: how far the animal can have gone since the last detection, and the radius
//!   about the estimate holding a given mass of the cloud.
//! - Measurement ([`unsigned_bearing_density`]): the receiver's bearing `b` is unsigned (the
//!   stereo pair cannot tell left from right), so with the particle's signed relative bearing
//!   phi = wrap(atan2(dy, dx) - yaw) its density is N(wrap(phi - b); sigma) + N(wrap(phi + b);
//!   sigma); times N(r - |d|; range_sigma) when the detection has a range. That inlier density is
//!   mixed with a uniform floor (`outlier_probability`) over the whole measurement (bearing and
//!   range together, so a false detection with a wild range cannot wipe the cloud either).
//! - Resampling: systematic, when ESS < `ess_threshold` * N, each copy jittered by
//!   `roughening` times the cloud's weighted spread in each state (regularised resampling).
//! - Cost: one pass predicts, weighs and gathers the cloud's moments, reading the previous
//!   snapshot and writing the next (so a snapshot costs no copy of its own), and one pass
//!   resamples; no allocation once the buffers have grown.
//! - Initialisation ([`TrackerInit`]): from the first detection (both mirror wedges out to
//!   `max_range_m`, or a ring when it has a range), or uniform in a configured box (the
//!   release area: a re-initialisation always starts from the detection).
//! - Lost ([`TrackerStatus::Lost`]): no detection for `lost_after_s` (the next detection
//!   re-initialises), or a collapse: `collapse_after` detections in a row with no particle
//!   within `gate_sigmas` of them (fewer are taken as false detections, [`Outcome::Outlier`]:
//!   the cloud is only predicted); the filter then re-initialises from the last and reports
//!   [`LostReason::EssCollapse`] until a detection is applied normally.
//! - Late detections (from peers): after each detection the filter keeps a snapshot (particles,
//!   generator, time) for `history_s`. A detection that sorts before the newest one rewinds to
//!   the snapshot before it and re-applies the later ones in [`Detection::apply_order`], so the
//!   same set of detections gives bit-identical particles in any arrival order. Older ones are
//!   refused ([`Refused::TooLate`], with how late).
//! - [`PoseHistory`] gives the observer's own pose at a ping's time of reception.

mod cloud;
mod config;
mod consistency;
mod detection;
mod fast;
mod noise;
mod pose_history;
mod predict;
mod read;
mod regime;
mod region;
mod resample;
mod stream;
mod weigh;

use std::cmp::Ordering;
use std::collections::VecDeque;
use std::f64::consts::PI;

use message_text::Num;
use serde::{Deserialize, Serialize};

pub use cloud::Particle;
pub use config::{
    ConsistencyConfig, InflationConfig, MotionModel, RegimeMotion, RegimesConfig, TrackerConfig,
    TrackerConfigError, TrackerInit, MAX_SNAPSHOT_PARTICLES,
};
pub use consistency::{chi_square_quantile, normal_quantile, Consistency, NIS_WINDOW_MAX};
pub use detection::{
    detection_likelihood, relative_bearing, unsigned_bearing_density, Detection, ObserverPose,
};
pub use pose_history::{PoseHistory, PoseRejected, TimedPose};
pub use regime::{Regime, REGIMES};

use cloud::{Scratch, State, TrackerRng};
use consistency::{bearing_nis, inflated};
use weigh::Weighed;

/// Why the track is lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum LostReason {
    /// No particle was consistent with a detection: the filter re-initialised from it. `ess` is
    /// the effective sample size the detection's inlier likelihood alone left.
    EssCollapse { ess: f64 },
    /// No detection for `since_s` seconds (more than `lost_after_s`).
    NoDetection { since_s: f64 },
}

/// What the filter can say about the animal now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
pub enum TrackerStatus {
    /// No detection yet.
    Waiting,
    Tracking,
    Lost {
        reason: LostReason,
    },
}

/// What applying a detection did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "outcome", rename_all = "snake_case")]
pub enum Outcome {
    /// The first detection: the cloud was drawn from it (or from the box, weighed by it).
    Initialised,
    /// Predicted to its time and weighed; `ess` before resampling.
    Updated { ess: f64, resampled: bool },
    /// No particle was consistent with it: taken as a false detection, the cloud only predicted
    /// to its time; `misses` such in a row (below `collapse_after`), `ess` its inlier ESS.
    Outlier { ess: f64, misses: u32 },
    /// The cloud was drawn afresh from this detection.
    Reinitialised { reason: LostReason },
}

/// A detection accepted: what it did, and how many later detections were re-applied after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Applied {
    pub outcome: Outcome,
    pub replayed: usize,
}

/// A field of a [`Detection`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectionField {
    T,
    ObserverX,
    ObserverY,
    ObserverYaw,
    Bearing,
    Range,
}

/// Why a detection was not applied.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error, Serialize, Deserialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Refused {
    #[error("detection has a non-finite {field:?}")]
    NonFinite { field: DetectionField },
    #[error("unsigned bearing {} rad is outside [0, pi]", Num(*.bearing))]
    BearingOutOfRange { bearing: f64 },
    #[error("range {} m is negative", Num(*.range))]
    NegativeRange { range: f64 },
    /// Older than the history reaches: `late_by_s` behind the newest detection, `limit_s` allowed.
    #[error("detection at t = {} s is {late_by_s:.3} s behind the newest (t = {} s); at most {limit_s:.3} s is kept", Num(*.t), Num(*.newest_s))]
    TooLate {
        t: f64,
        newest_s: f64,
        late_by_s: f64,
        limit_s: f64,
    },
    #[error("detection at t = {} s from vehicle {vehicle} was already applied", Num(*.t))]
    Duplicate { t: f64, vehicle: u32 },
}

/// The weighted mean and covariance of the cloud at time `t`, its mean velocity [east, north]
/// (m/s), the ESS of the last update (before resampling) and the number of particles; the time
/// since the last detection and the animal's reach in it (that times the speed bound), and the
/// bearing consistency check as of the last detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    pub t: f64,
    pub mean: [f64; 2],
    pub covariance: [[f64; 2]; 2],
    pub velocity: [f64; 2],
    pub ess: f64,
    pub particles: usize,
    /// `t` less the last detection's time (s, at least 0).
    pub since_detection_s: f64,
    /// `since_detection_s` times [`TrackerConfig::speed_bound`] (m).
    pub reach_m: f64,
    pub consistency: Consistency,
}

/// A detection applied, and the state after it.
#[derive(Debug, Clone)]
struct Entry {
    det: Detection,
    after: State,
}

/// The particle filter. See the module doc.
#[derive(Debug, Clone)]
pub struct Tracker {
    config: TrackerConfig,
    /// The state before the oldest detection kept in `entries`.
    base: State,
    /// The newest detection folded into `base`.
    base_last: Option<Detection>,
    /// Detections applied, in apply order, each with its snapshot; the last one's is the current state.
    entries: VecDeque<Entry>,
    /// Buffers of pruned snapshots, reused by the next snapshot.
    spare: Vec<State>,
    scratch: Scratch,
}

impl Tracker {
    /// A filter waiting for its first detection (after validating the config).
    pub fn new(config: TrackerConfig) -> Result<Tracker, TrackerConfigError> {
        config.validate()?;
        let rng = TrackerRng::seed_from_u64(config.seed);
        Ok(Tracker {
            base: State::new(rng),
            base_last: None,
            entries: VecDeque::new(),
            spare: Vec::new(),
            scratch: Scratch::default(),
            config,
        })
    }

    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    fn current(&self) -> &State {
        self.entries.back().map_or(&self.base, |e| &e.after)
    }

    fn newest(&self) -> Option<&Detection> {
        self.entries
            .back()
            .map(|e| &e.det)
            .or(self.base_last.as_ref())
    }

    /// Time of the newest detection applied.
    pub fn last_detection_t(&self) -> Option<f64> {
        self.newest().map(|d| d.t)
    }

    /// Number of snapshots kept for late detections.
    pub fn snapshots(&self) -> usize {
        self.entries.len()
    }

    /// Applies a detection at its own time (rewinding for a late one). Refuses invalid ones and
    /// those older than the history.
    pub fn update(&mut self, det: Detection) -> Result<Applied, Refused> {
        let det = checked(det)?;
        self.check_not_too_late(&det)?;
        let index = self
            .entries
            .partition_point(|e| e.det.apply_order(&det) == Ordering::Less);
        if self
            .entries
            .get(index)
            .is_some_and(|e| e.det.apply_order(&det) == Ordering::Equal)
        {
            return Err(Refused::Duplicate {
                t: det.t,
                vehicle: det.vehicle,
            });
        }
        let later: Vec<Detection> = self
            .entries
            .drain(index..)
            .map(|e| {
                self.spare.push(e.after);
                e.det
            })
            .collect();
        let outcome = self.push(det);
        for d in &later {
            self.push(*d);
        }
        self.prune();
        Ok(Applied {
            outcome,
            replayed: later.len(),
        })
    }

    fn check_not_too_late(&self, det: &Detection) -> Result<(), Refused> {
        let Some(newest) = self.newest() else {
            return Ok(());
        };
        let newest_s = newest.t;
        let late_by_s = newest_s - det.t;
        let mut limit_s = self.config.history_s;
        let mut refused = late_by_s > limit_s;
        if let Some(base) = &self.base_last {
            match det.apply_order(base) {
                Ordering::Equal => {
                    return Err(Refused::Duplicate {
                        t: det.t,
                        vehicle: det.vehicle,
                    })
                }
                Ordering::Less => {
                    // pruned by count: only what sorts after the base can be applied
                    refused = true;
                    limit_s = limit_s.min(newest_s - base.t);
                }
                Ordering::Greater => {}
            }
        }
        if refused {
            return Err(Refused::TooLate {
                t: det.t,
                newest_s,
                late_by_s,
                limit_s,
            });
        }
        Ok(())
    }

    /// Applies `det` on the current state (it sorts last) and keeps the snapshot: the new state
    /// is written into a spare buffer from the current one, with no copy of its own.
    fn push(&mut self, det: Detection) -> Outcome {
        let mut state = self
            .spare
            .pop()
            .unwrap_or_else(|| State::new(self.base.rng.clone()));
        let current = self.entries.back().map_or(&self.base, |e| &e.after);
        let outcome = apply(&self.config, current, &mut state, &det, &mut self.scratch);
        self.entries.push_back(Entry { det, after: state });
        outcome
    }

    /// Drops the snapshots older than the history (by time behind the newest, and by count).
    fn prune(&mut self) {
        let Some(newest) = self.entries.back().map(|e| e.det.t) else {
            return;
        };
        while let Some(front) = self.entries.front() {
            let too_old = front.det.t < newest - self.config.history_s;
            if !(too_old || self.entries.len() > self.config.history_len) {
                break;
            }
            let Some(e) = self.entries.pop_front() else {
                break;
            };
            let old = std::mem::replace(&mut self.base, e.after);
            self.base_last = Some(e.det);
            self.spare.push(old);
        }
        self.spare.truncate(2);
    }

    /// The filter's state at `now`: waiting, tracking, or lost (and why).
    pub fn status(&self, now: f64) -> TrackerStatus {
        let state = self.current();
        if state.particles.is_empty() {
            return TrackerStatus::Waiting;
        }
        let since_s = now - state.t;
        if since_s > self.config.lost_after_s {
            return TrackerStatus::Lost {
                reason: LostReason::NoDetection { since_s },
            };
        }
        match state.collapse {
            Some(ess) => TrackerStatus::Lost {
                reason: LostReason::EssCollapse { ess },
            },
            None => TrackerStatus::Tracking,
        }
    }

    /// The cloud at the time of the last detection (empty while waiting), copied out of the
    /// filter's arrays.
    pub fn particles(&self) -> Vec<Particle> {
        self.current().particles.iter().collect()
    }

    /// Time of the cloud [`Tracker::particles`] returns (that of the last detection).
    pub fn time(&self) -> Option<f64> {
        let s = self.current();
        (!s.particles.is_empty()).then_some(s.t)
    }

    /// The cloud dead-reckoned to `t`: each particle by its own heading and speed, no noise, so
    /// the controller can use it between detections.
    pub fn particles_at(&self, t: f64) -> Vec<Particle> {
        let s = self.current();
        advanced(s, t - s.t).collect()
    }

    /// The weighted mean, covariance and velocity of the cloud dead-reckoned to `t`; `None` while
    /// waiting.
    pub fn estimate_at(&self, t: f64) -> Option<Estimate> {
        let s = self.current();
        if s.particles.is_empty() {
            return None;
        }
        let dt = t - s.t;
        let (mut mx, mut my, mut vx, mut vy) = (0.0, 0.0, 0.0, 0.0);
        for (p, &[ex, ey]) in s.particles.iter().zip(s.velocities()) {
            mx += p.weight * (p.x + ex * dt);
            my += p.weight * (p.y + ey * dt);
            vx += p.weight * ex;
            vy += p.weight * ey;
        }
        // centred second pass: no cancellation far from the origin
        let (mut cxx, mut cxy, mut cyy) = (0.0, 0.0, 0.0);
        for q in advanced(s, dt) {
            let (ex, ey) = (q.x - mx, q.y - my);
            cxx += q.weight * ex * ex;
            cxy += q.weight * ex * ey;
            cyy += q.weight * ey * ey;
        }
        Some(Estimate {
            t,
            mean: [mx, my],
            covariance: [[cxx, cxy], [cxy, cyy]],
            velocity: [vx, vy],
            ess: s.ess,
            particles: s.particles.len(),
            since_detection_s: (t - s.t).max(0.0),
            reach_m: (t - s.t).max(0.0) * self.config.speed_bound(),
            consistency: s.nis.consistency(&self.config.consistency, s.inflation()),
        })
    }

    /// The bearing consistency check as of the last detection (with the process-noise
    /// factor); `None` while waiting.
    pub fn consistency(&self) -> Option<Consistency> {
        let s = self.current();
        (!s.particles.is_empty())
            .then(|| s.nis.consistency(&self.config.consistency, s.inflation()))
    }

    /// The factor on the motion noise now (1: none; see [`InflationConfig`]).
    pub fn inflation(&self) -> f64 {
        self.current().inflation()
    }

    /// How far the animal can have swum (m) from the last detection to `now`: the time since
    /// (at least 0) times [`TrackerConfig::speed_bound`]; `None` before any detection.
    pub fn reach_m(&self, now: f64) -> Option<f64> {
        let last = self.last_detection_t()?;
        Some((now - last).max(0.0) * self.config.speed_bound())
    }
}

/// The cloud of `s` dead-reckoned by `dt` (either sign): [`Particle::advanced`] by each
/// particle's velocity, computed once per cloud.
fn advanced(s: &State, dt: f64) -> impl Iterator<Item = Particle> + '_ {
    let moves = s.particles.iter().zip(s.velocities());
    moves.map(move |(p, &[vx, vy])| Particle {
        x: p.x + vx * dt,
        y: p.y + vy * dt,
        ..p
    })
}

/// Checks every field is usable; clamps a bearing within round-off of [0, pi].
fn checked(mut det: Detection) -> Result<Detection, Refused> {
    let fields = [
        (det.t, DetectionField::T),
        (det.observer.x, DetectionField::ObserverX),
        (det.observer.y, DetectionField::ObserverY),
        (det.observer.yaw, DetectionField::ObserverYaw),
        (det.bearing, DetectionField::Bearing),
        (det.range.unwrap_or(0.0), DetectionField::Range),
    ];
    if let Some((_, field)) = fields.iter().find(|(v, _)| !v.is_finite()) {
        return Err(Refused::NonFinite { field: *field });
    }
    const SLACK: f64 = 1e-9;
    if !(-SLACK..=PI + SLACK).contains(&det.bearing) {
        return Err(Refused::BearingOutOfRange {
            bearing: det.bearing,
        });
    }
    det.bearing = det.bearing.clamp(0.0, PI);
    if let Some(range) = det.range {
        if range < 0.0 {
            return Err(Refused::NegativeRange { range });
        }
    }
    Ok(det)
}

/// A fresh start from `det` after a long gap or a collapse: from the detection itself, since a
/// configured box is where the animal was at the start (its release), not where it is now.
fn reinitialise(c: &TrackerConfig, to: &mut State, det: &Detection) -> Option<f64> {
    match c.init {
        TrackerInit::Detections => to.initialise(c, det),
        TrackerInit::Box { .. } => {
            let from_detection = TrackerConfig {
                init: TrackerInit::Detections,
                ..c.clone()
            };
            to.initialise(&from_detection, det)
        }
    }
}

/// One detection on `from`, written into `to`: initialise, re-initialise after a long gap or a
/// collapse, or predict and weigh (the bearing's NIS into the consistency window and the
/// inflation; a detection taken as false adds to neither), and resample when the ESS is low.
fn apply(
    c: &TrackerConfig,
    from: &State,
    to: &mut State,
    det: &Detection,
    scratch: &mut Scratch,
) -> Outcome {
    to.start_from(from);
    to.misses = 0;
    if from.particles.is_empty() {
        to.collapse = to.initialise(c, det);
        return Outcome::Initialised;
    }
    let since_s = det.t - from.t;
    if since_s > c.lost_after_s {
        to.collapse = reinitialise(c, to, det);
        return Outcome::Reinitialised {
            reason: LostReason::NoDetection { since_s },
        };
    }
    match to.predict_and_weigh(c, &from.particles, det, scratch) {
        (
            Weighed::Ok {
                ess,
                spread,
                bearing,
            },
            total,
        ) => {
            to.ess = ess;
            to.collapse = None;
            let nis = bearing_nis(det.bearing, bearing.mean, bearing.var, c.bearing_sigma);
            to.nis.push(&c.consistency, det.t, nis);
            to.log_inflation = inflated(to.log_inflation, nis, &c.inflation);
            let resampled = ess < c.ess_threshold * to.particles.len() as f64;
            if resampled {
                to.resample(c, total, &spread, scratch);
            } else {
                to.normalise(total);
            }
            Outcome::Updated { ess, resampled }
        }
        (Weighed::Collapse { ess }, _) if from.misses + 1 < c.collapse_after => {
            to.keep_weights_of(&from.particles);
            to.misses = from.misses + 1;
            Outcome::Outlier {
                ess,
                misses: to.misses,
            }
        }
        (Weighed::Collapse { ess }, _) => {
            reinitialise(c, to, det);
            to.collapse = Some(ess);
            Outcome::Reinitialised {
                reason: LostReason::EssCollapse { ess },
            }
        }
    }
}
