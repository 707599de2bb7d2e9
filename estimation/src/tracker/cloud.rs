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

use super::detection::{Detection, Likelihood};
use super::noise::{noise, uniform};
use super::predict::{clamp_speed, Motion};
use super::resample::Copies;
pub(crate) use super::stream::TrackerRng;
use super::weigh::{Block, Lanes, Weighed};
use super::{TrackerConfig, TrackerInit};

/// One hypothesis of the animal's state: ENU position (m), heading (rad, CCW from east, in
/// (-pi, pi]), speed (m/s), and its normalised weight (the weights of a cloud sum to 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Particle {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
    pub weight: f64,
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

/// The particles of a cloud, one array per state (a structure of arrays).
#[derive(Debug, Clone, Default)]
pub(crate) struct Cloud {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub heading: Vec<f64>,
    pub speed: Vec<f64>,
    pub weight: Vec<f64>,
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
        position.zip(motion).zip(self.weight.chunks(len)).map(
            |(((x, y), (heading, speed)), weight)| Run {
                x,
                y,
                heading,
                speed,
                weight,
            },
        )
    }

    /// [`Cloud::runs`], to be written in place.
    pub(super) fn runs_mut(&mut self, len: usize) -> impl Iterator<Item = Run<&mut [f64]>> + '_ {
        let position = self.x.chunks_mut(len).zip(self.y.chunks_mut(len));
        let motion = self.heading.chunks_mut(len).zip(self.speed.chunks_mut(len));
        position.zip(motion).zip(self.weight.chunks_mut(len)).map(
            |(((x, y), (heading, speed)), weight)| Run {
                x,
                y,
                heading,
                speed,
                weight,
            },
        )
    }

    pub(super) fn arrays(&mut self) -> [&mut Vec<f64>; 5] {
        let Cloud {
            x,
            y,
            heading,
            speed,
            weight,
        } = self;
        [x, y, heading, speed, weight]
    }

    pub(super) fn push(&mut self, p: Particle) {
        self.x.push(p.x);
        self.y.push(p.y);
        self.heading.push(p.heading);
        self.speed.push(p.speed);
        self.weight.push(p.weight);
    }

    /// Each particle, in order.
    pub fn iter(&self) -> impl ExactSizeIterator<Item = Particle> + '_ {
        let position = self.x.iter().zip(&self.y);
        let motion = self.heading.iter().zip(&self.speed);
        position
            .zip(motion)
            .zip(&self.weight)
            .map(|(((&x, &y), (&heading, &speed)), &weight)| Particle {
                x,
                y,
                heading,
                speed,
                weight,
            })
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
}

/// Buffers the passes reuse from one update to the next.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    /// The resampled cloud, swapped in.
    pub(super) particles: Cloud,
    pub(super) block: Box<Block>,
    pub(super) copies: Box<Copies>,
    /// The generator's words for one block.
    pub(super) words: Vec<u64>,
    /// The resampler's choice: each copy's particle is the running maximum of these.
    pub(super) starts: Vec<usize>,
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
            velocity: OnceCell::new(),
        }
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
    }

    /// Puts back the weights of `source` (the cloud this one was predicted from, particle for
    /// particle), undoing a weighing.
    pub fn keep_weights_of(&mut self, source: &Cloud) {
        for (w, v) in self.particles.weight.iter_mut().zip(&source.weight) {
            *w = *v;
        }
    }

    fn random_motion(&mut self, c: &TrackerConfig) -> (f64, f64) {
        let heading = PI - 2.0 * PI * uniform(&mut self.rng);
        let speed = clamp_speed(
            c.cruise_speed + c.init_speed_sigma * noise(&mut self.rng),
            c,
        );
        (heading, speed)
    }

    /// A fresh cloud for `det` at its time: wedges or ring, or the configured box weighed by it.
    /// Returns the collapse ESS when the box holds no particle consistent with the detection.
    pub fn initialise(&mut self, c: &TrackerConfig, det: &Detection) -> Option<f64> {
        let n = c.particles;
        let w = 1.0 / n as f64;
        self.particles.clear();
        self.t = det.t;
        self.ess = n as f64;
        match c.init {
            TrackerInit::Detections => {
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
                    let (heading, speed) = self.random_motion(c);
                    self.particles.push(Particle {
                        x: o.x + r * co,
                        y: o.y + r * s,
                        heading,
                        speed,
                        weight: w,
                    });
                }
                None
            }
            TrackerInit::Box { min, max } => {
                let mut drawn = Cloud::default();
                drawn.reserve(n);
                for _ in 0..n {
                    let x = min[0] + (max[0] - min[0]) * uniform(&mut self.rng);
                    let y = min[1] + (max[1] - min[1]) * uniform(&mut self.rng);
                    let (heading, speed) = self.random_motion(c);
                    drawn.push(Particle {
                        x,
                        y,
                        heading,
                        speed,
                        weight: w,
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
                        // nothing in the box fits: keep the box's uniform prior
                        self.particles.weight.fill(w);
                        Some(ess)
                    }
                }
            }
        }
    }

    /// The fused step: `self` (started from `source`) gets `source`'s cloud moved to `det.t`
    /// with the correlated random walk, in equal substeps of at most `substep_s`, and weighed
    /// by the detection, one block at a time. The weights are left unnormalised for
    /// [`State::normalise`] or [`State::resample`]; on a collapse (no particle within the gate,
    /// or no weight left) they are meaningless and the caller re-initialises.
    pub fn predict_and_weigh(
        &mut self,
        c: &TrackerConfig,
        source: &Cloud,
        det: &Detection,
        scratch: &mut Scratch,
    ) -> (Weighed, f64) {
        let motion = Motion::new(c, det.t - self.t);
        if det.t > self.t {
            self.t = det.t;
        }
        let lik = Likelihood::from_config(c, det);
        self.particles.resize(source.len());
        let mut lanes = Lanes::default();
        let mut within = 0;
        let block = &mut scratch.block;
        let len = motion.block_len();
        for (from, mut to) in source.runs(len).zip(self.particles.runs_mut(len)) {
            let words = draw_words(&mut self.rng, &mut scratch.words, to.x.len(), motion.steps);
            motion.advance(c, &from, &mut to, block, words);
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
        ];
        let trig = [&block.sin[..len], &block.cos[..len]];
        let arrays = states.iter().map(|a| &a[..]).chain(trig);
        arrays.flat_map(|a| a.iter().map(|v| v.to_bits())).collect()
    }
}
