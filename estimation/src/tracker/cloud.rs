//! The particle cloud and the filter's steps on it: initialisation, and one fused pass that
//! predicts with the animal's motion model ([`super::predict`]) and weighs by the detection
//! ([`super::weigh`]); systematic resampling with regularisation jitter is
//! [`super::resample`]'s. Every random draw comes from the state's own stream (four interleaved
//! xoshiro256++ generators, [`super::stream`]), in a fixed order, so a state and a detection give
//! one result.
//!
//! The passes read the previous snapshot and write the next one, so taking a snapshot costs no
//! copy of its own, and no pass allocates once the buffers have grown to N. A cloud is kept as
//! one array per state ([`Cloud`]); the passes go over it in runs of up to 128 particles
//! ([`Run`]), reading the source's slices and writing the destination's in place (no copy in
//! or out), with what they derive on the way in a [`Block`] of short arrays in L1.

use std::cell::OnceCell;
use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::consistency::NisWindow;
use super::detection::{Detection, Likelihood};
use super::noise::{noise, uniform};
use super::predict::{regime_walks, Motion, SpeedBounds, Walks};
use super::regime::{stationary, Regime, REGIMES};
use super::resample::Copies;
pub(crate) use super::stream::TrackerRng;
use super::weigh::{Block, Lanes, Weighed};
use super::{MotionModel, TrackerConfig, TrackerInit};

/// One hypothesis of the animal's state: ENU position (m), heading (rad, CCW from east, in
/// (-pi, pi]), speed (m/s), its motion regime and turn rate (rad/s, CCW; 0 but when turning),
/// and its normalised weight (the weights of a cloud sum to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
    pub weight: f64,
    #[serde(default)]
    pub regime: Regime,
    #[serde(default)]
    pub turn_rate: f64,
}

impl Particle {
    /// Dead-reckoned by its own heading and speed for `dt` seconds (either sign); no noise.
    pub fn advanced(&self, dt: f64) -> Particle {
        let (s, c) = self.heading.sin_cos();
        Particle {
            x: self.x + self.speed * c * dt,
            y: self.y + self.speed * s * dt,
            ..*self
        }
    }
}

/// The particles of a cloud, one array per state (a structure of arrays); the regime as its
/// index ([`Regime::index`]), a float like the rest, so every pass treats the arrays alike.
#[derive(Debug, Clone, Default)]
pub(crate) struct Cloud {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub heading: Vec<f64>,
    pub speed: Vec<f64>,
    pub weight: Vec<f64>,
    pub regime: Vec<f64>,
    pub turn: Vec<f64>,
}

impl Cloud {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    pub(super) fn clear(&mut self) {
        for v in self.arrays() {
            v.clear();
        }
    }

    pub(super) fn reserve(&mut self, n: usize) {
        for v in self.arrays() {
            v.reserve(n);
        }
    }

    /// Makes the cloud `n` long for a pass that writes every entry: what it holds is kept (only
    /// new entries are written, as 0), so a buffer already `n` long costs nothing.
    pub(super) fn resize(&mut self, n: usize) {
        for v in self.arrays() {
            v.resize(n, 0.0);
        }
    }

    /// Its runs of `len` particles (the last may be shorter), in order.
    pub(super) fn runs(&self, len: usize) -> impl Iterator<Item = Run<&[f64]>> + '_ {
        let position = self.x.chunks(len).zip(self.y.chunks(len));
        let motion = self.heading.chunks(len).zip(self.speed.chunks(len));
        let regime = self.regime.chunks(len).zip(self.turn.chunks(len));
        let weight = self.weight.chunks(len);
        position.zip(motion).zip(regime).zip(weight).map(
            |((((x, y), (heading, speed)), (regime, turn)), weight)| Run {
                x,
                y,
                heading,
                speed,
                weight,
                regime,
                turn,
            },
        )
    }

    /// [`Cloud::runs`], to be written in place.
    pub(super) fn runs_mut(&mut self, len: usize) -> impl Iterator<Item = Run<&mut [f64]>> + '_ {
        let position = self.x.chunks_mut(len).zip(self.y.chunks_mut(len));
        let motion = self.heading.chunks_mut(len).zip(self.speed.chunks_mut(len));
        let regime = self.regime.chunks_mut(len).zip(self.turn.chunks_mut(len));
        let weight = self.weight.chunks_mut(len);
        position.zip(motion).zip(regime).zip(weight).map(
            |((((x, y), (heading, speed)), (regime, turn)), weight)| Run {
                x,
                y,
                heading,
                speed,
                weight,
                regime,
                turn,
            },
        )
    }

    pub(super) fn arrays(&mut self) -> [&mut Vec<f64>; 7] {
        let Cloud {
            x,
            y,
            heading,
            speed,
            weight,
            regime,
            turn,
        } = self;
        [x, y, heading, speed, weight, regime, turn]
    }

    pub(super) fn push(&mut self, p: Particle) {
        self.x.push(p.x);
        self.y.push(p.y);
        self.heading.push(p.heading);
        self.speed.push(p.speed);
        self.weight.push(p.weight);
        self.regime.push(p.regime.index() as f64);
        self.turn.push(p.turn_rate);
    }

    /// Each particle, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Particle> + '_ {
        let position = self.x.iter().zip(&self.y);
        let motion = self.heading.iter().zip(&self.speed);
        let regime = self.regime.iter().zip(&self.turn);
        position.zip(motion).zip(regime).zip(&self.weight).map(
            |((((&x, &y), (&heading, &speed)), (&regime, &turn)), &weight)| Particle {
                x,
                y,
                heading,
                speed,
                weight,
                regime: Regime::from_stored(regime),
                turn_rate: turn,
            },
        )
    }
}

/// Everything a snapshot holds: the cloud, its time, the generator, and what the last detection
/// did to it.
#[derive(Debug, Clone)]
pub(crate) struct State {
    /// Empty before the first detection.
    pub particles: Cloud,
    /// Time of the cloud: that of the last detection applied.
    pub t: f64,
    pub rng: TrackerRng,
    /// ESS of the last update's weights, before any resampling.
    pub ess: f64,
    /// Set when the last detection applied collapsed the filter: the inlier ESS it left.
    pub collapse: Option<f64>,
    /// Detections in a row that no particle was consistent with (taken as false so far).
    pub misses: u32,
    /// The bearings' normalised innovations of the consistency window.
    pub nis: NisWindow,
    /// ln of the process-noise factor ([`super::InflationConfig`]).
    pub log_inflation: f64,
    /// Each particle's velocity [east, north] (m/s), computed (libm's sin and cos) the first
    /// time the cloud is read between detections: the executive reads it every period.
    velocity: OnceCell<Vec<[f64; 2]>>,
}

/// Most particles moved, weighed or resampled together. (128 rather than 64: each block's
/// calls and loop set-up cost, 352k -> 332k instructions an update of 2000 under callgrind.)
pub(super) const BLOCK: usize = 128;
/// Most particles moved together over more than one substep. Their words are drawn a block at
/// a time, substep by substep, so this fixes which word each particle takes: 64, as before the
/// blocks of one substep grew, keeps every stream.
pub(super) const MULTISTEP_BLOCK: usize = 64;
/// Most generator words drawn ahead for one block (32 KiB).
pub(super) const WORDS_PER_BLOCK: usize = 4096;

/// A run of consecutive particles of a cloud (at most [`BLOCK`]), one slice per state: `&[f64]`
/// to read a cloud, `&mut [f64]` for a pass to write its destination in place.
#[derive(Debug)]
pub(super) struct Run<S> {
    pub x: S,
    pub y: S,
    pub heading: S,
    pub speed: S,
    pub weight: S,
    pub regime: S,
    pub turn: S,
}

/// Buffers the passes reuse from one update to the next.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    /// The resampled cloud, swapped in.
    pub(super) particles: Cloud,
    pub(super) block: Box<Block>,
    pub(super) copies: Box<Copies>,
    pub(super) walks: Box<Walks>,
    /// The generator's words for one block.
    pub(super) words: Vec<u64>,
    /// The resampler's choice: each copy's particle is the running maximum of these.
    pub(super) starts: Vec<usize>,
}

/// What the initial draws need, computed once a cloud: each regime's walk, the cumulative
/// long-run shares of the regimes, and the speed bounds.
pub(super) struct Prior {
    walks: [super::RegimeMotion; REGIMES],
    cumulative: [f64; REGIMES - 1],
    bounds: SpeedBounds,
}

impl Prior {
    fn of(c: &TrackerConfig) -> Prior {
        let shares = stationary(&c.regimes.switching);
        let mut sum = 0.0;
        Prior {
            walks: regime_walks(c),
            cumulative: std::array::from_fn(|k| {
                sum += shares[k];
                sum
            }),
            bounds: SpeedBounds::of(c),
        }
    }
}

/// `len` * `steps` words of `rng` into `words`, stored substep by substep: the words of
/// substep s of particle j at `s * len + j`.
pub(super) fn draw_words<'w>(
    rng: &mut TrackerRng,
    words: &'w mut Vec<u64>,
    len: usize,
    steps: usize,
) -> &'w [u64] {
    // every entry is written below: grown, never cleared
    if words.len() < len * steps {
        words.resize(len * steps, 0);
    }
    let words = &mut words[..len * steps];
    rng.fill(words);
    words
}

impl State {
    pub fn new(rng: TrackerRng) -> State {
        State {
            particles: Cloud::default(),
            t: f64::NEG_INFINITY,
            rng,
            ess: 0.0,
            collapse: None,
            misses: 0,
            nis: NisWindow::default(),
            log_inflation: 0.0,
            velocity: OnceCell::new(),
        }
    }

    /// The factor on the motion noise (at least 1).
    pub fn inflation(&self) -> f64 {
        self.log_inflation.exp()
    }

    /// [`State::velocity`] of each particle.
    pub fn velocities(&self) -> &[[f64; 2]] {
        self.velocity.get_or_init(|| {
            let motion = self.particles.heading.iter().zip(&self.particles.speed);
            motion
                .map(|(h, v)| {
                    let (s, c) = h.sin_cos();
                    [v * c, v * s]
                })
                .collect()
        })
    }

    /// Makes `self` the state `source` was before anything is applied to it: its time, its
    /// generator and its flags. Its cloud's buffers keep what they held, for the pass that
    /// follows (which writes all of it) to overwrite without clearing first.
    pub fn start_from(&mut self, source: &State) {
        self.velocity = OnceCell::new();
        self.t = source.t;
        self.rng = source.rng.clone();
        self.ess = source.ess;
        self.collapse = source.collapse;
        self.misses = source.misses;
        self.nis = source.nis;
        self.log_inflation = source.log_inflation;
    }

    /// Puts back the weights of `source` (the cloud this one was predicted from, particle for
    /// particle), undoing a weighing.
    pub fn keep_weights_of(&mut self, source: &Cloud) {
        for (w, v) in self.particles.weight.iter_mut().zip(&source.weight) {
            *w = *v;
        }
    }

    /// A heading uniform on the circle, then the motion: under the random walk a speed about
    /// `cruise_speed` (`init_speed_sigma`); under the regimes a regime drawn from the chain's
    /// long-run shares, a speed from that regime's stationary spread, and a turn rate uniform
    /// in +-`max_turn_rate` when turning.
    fn random_motion(&mut self, c: &TrackerConfig, prior: &Prior) -> Particle {
        let heading = PI - 2.0 * PI * uniform(&mut self.rng);
        let (speed, regime, turn_rate) = match c.motion {
            MotionModel::RandomWalk => {
                let v = c.cruise_speed + c.init_speed_sigma * noise(&mut self.rng);
                (v, Regime::Cruising, 0.0)
            }
            MotionModel::Regimes => {
                let u = uniform(&mut self.rng);
                let k = prior.cumulative.iter().filter(|&&t| u >= t).count();
                let regime = Regime::ALL[k.min(REGIMES - 1)];
                let walk = &prior.walks[regime.index()];
                let spread = walk.speed_sigma * (walk.speed_reversion_s / 2.0).sqrt();
                let v = walk.speed + spread * noise(&mut self.rng);
                let turn = (2.0 * uniform(&mut self.rng) - 1.0) * c.regimes.max_turn_rate;
                (
                    v,
                    regime,
                    if regime == Regime::Turning { turn } else { 0.0 },
                )
            }
        };
        Particle {
            x: 0.0,
            y: 0.0,
            heading,
            speed: prior.bounds.clamp(speed),
            weight: 0.0,
            regime,
            turn_rate,
        }
    }

    /// A fresh cloud for `det` at its time: wedges or ring, or the configured box weighed by it.
    /// Returns the collapse ESS when the box holds no particle consistent with the detection.
    /// The consistency window and the inflation start afresh.
    pub fn initialise(&mut self, c: &TrackerConfig, det: &Detection) -> Option<f64> {
        let n = c.particles;
        self.particles.clear();
        self.t = det.t;
        self.ess = n as f64;
        self.nis.clear();
        self.log_inflation = 0.0;
        let prior = Prior::of(c);
        match c.init {
            TrackerInit::Detections => {
                self.draw_wedges(c, &prior, det);
                None
            }
            TrackerInit::Box { min, max } => self.draw_box(c, &prior, det, min, max),
        }
    }

    /// Both mirror wedges of `det`'s bearing out to `max_range_m`, or a ring at its range.
    fn draw_wedges(&mut self, c: &TrackerConfig, prior: &Prior, det: &Detection) {
        let n = c.particles;
        let o = det.observer;
        for i in 0..n {
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            let bearing = det.bearing + c.bearing_sigma * noise(&mut self.rng);
            let angle = o.yaw + side * bearing;
            let r = match det.range {
                Some(r) => (r + c.range_sigma * noise(&mut self.rng)).max(0.0),
                // uniform over the wedge's area
                None => c.max_range_m * uniform(&mut self.rng).sqrt(),
            };
            let (s, co) = angle.sin_cos();
            let p = self.random_motion(c, prior);
            self.particles.push(Particle {
                x: o.x + r * co,
                y: o.y + r * s,
                weight: 1.0 / n as f64,
                ..p
            });
        }
    }

    /// Uniform in the box, weighed by `det` where drawn; the collapse ESS when no particle in
    /// it is consistent with the detection (the box's uniform prior is then kept).
    fn draw_box(
        &mut self,
        c: &TrackerConfig,
        prior: &Prior,
        det: &Detection,
        min: [f64; 2],
        max: [f64; 2],
    ) -> Option<f64> {
        let n = c.particles;
        let w = 1.0 / n as f64;
        let mut drawn = Cloud::default();
        drawn.reserve(n);
        for _ in 0..n {
            let x = min[0] + (max[0] - min[0]) * uniform(&mut self.rng);
            let y = min[1] + (max[1] - min[1]) * uniform(&mut self.rng);
            let p = self.random_motion(c, prior);
            drawn.push(Particle {
                x,
                y,
                weight: w,
                ..p
            });
        }
        // weighed where it was drawn (the motion over no time draws no words)
        match self.predict_and_weigh(c, &drawn, det, &mut Scratch::default()) {
            (Weighed::Ok { ess, .. }, total) => {
                self.ess = ess;
                self.normalise(total);
                None
            }
            (Weighed::Collapse { ess }, _) => {
                self.particles.weight.fill(w);
                Some(ess)
            }
        }
    }

    /// The fused step: `self` (started from `source`) gets `source`'s cloud moved to `det.t`
    /// by the motion model (its noise times the state's inflation), in equal substeps of at
    /// most `substep_s`, and weighed by the detection, one block at a time. The weights are left unnormalised for
    /// [`State::normalise`] or [`State::resample`]; on a collapse (no particle within the gate,
    /// or no weight left) they are meaningless and the caller re-initialises.
    pub fn predict_and_weigh(
        &mut self,
        c: &TrackerConfig,
        source: &Cloud,
        det: &Detection,
        scratch: &mut Scratch,
    ) -> (Weighed, f64) {
        let motion = Motion::new(c, det.t - self.t, self.inflation());
        if det.t > self.t {
            self.t = det.t;
        }
        let lik = Likelihood::from_config(c, det);
        self.particles.resize(source.len());
        let mut lanes = Lanes::default();
        let mut within = 0;
        let (block, walks) = (&mut scratch.block, &mut scratch.walks);
        let len = motion.block_len();
        let per_particle = motion.words_per_particle();
        for (from, mut to) in source.runs(len).zip(self.particles.runs_mut(len)) {
            let words = draw_words(&mut self.rng, &mut scratch.words, to.x.len(), per_particle);
            motion.advance(&from, &mut to, block, walks, words);
            within += block.weigh(&lik, from.weight, &mut to, &mut lanes);
        }
        let sums = lanes.sums(within > 0);
        (sums.finish(), sums.total)
    }

    /// Divides the weights by their `total`.
    pub fn normalise(&mut self, total: f64) {
        let inv = 1.0 / total;
        for w in &mut self.particles.weight {
            *w *= inv;
        }
    }
}

#[cfg(test)]
pub(super) mod testing {
    //! Clouds and runs for the passes' tests.

    use super::*;
    use crate::tracker::noise::uniform;
    use rand::RngCore;

    /// A run's worth of particles spread over every heading, with random weights, and words
    /// for `steps` substeps.
    pub(crate) fn random_cloud(seed: u64, steps: usize) -> (Cloud, Vec<u64>) {
        let mut rng = TrackerRng::seed_from_u64(seed);
        let mut cloud = Cloud::default();
        let particles: Vec<Particle> = (0..BLOCK - 3)
            .map(|_| Particle {
                x: 200.0 * (uniform(&mut rng) - 0.5),
                y: 200.0 * (uniform(&mut rng) - 0.5),
                heading: PI - 2.0 * PI * uniform(&mut rng),
                speed: 1.5 * uniform(&mut rng),
                weight: uniform(&mut rng),
                regime: Regime::ALL[(uniform(&mut rng) * 4.0) as usize],
                turn_rate: 0.1 * (uniform(&mut rng) - 0.5),
            })
            .collect();
        let words = (0..particles.len() * steps.max(2))
            .map(|_| rng.next_u64())
            .collect();
        for p in particles {
            cloud.push(p);
        }
        (cloud, words)
    }

    /// The whole of `cloud` as one run to write.
    pub(crate) fn run(cloud: &mut Cloud) -> Run<&mut [f64]> {
        cloud.runs_mut(BLOCK).next().expect("a run")
    }

    /// The bits of every state of `cloud`, then of the sin and cos `block` holds for it.
    pub(crate) fn bits(cloud: &Cloud, block: &Block) -> Vec<u64> {
        let len = cloud.len();
        let states = [
            &cloud.x,
            &cloud.y,
            &cloud.heading,
            &cloud.speed,
            &cloud.weight,
            &cloud.regime,
            &cloud.turn,
        ];
        let trig = [&block.sin[..len], &block.cos[..len]];
        let arrays = states.iter().map(|a| &a[..]).chain(trig);
        arrays.flat_map(|a| a.iter().map(|v| v.to_bits())).collect()
    }
}
