//! The particle cloud and the filter's steps on it: initialisation, one fused pass that predicts
//! with the animal's motion model and weighs by the detection, and systematic resampling with
//! regularisation jitter. Every random draw comes from the state's own stream (four interleaved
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

use rand::{Rng, RngCore};
use serde::{Deserialize, Serialize};

use super::detection::{Detection, Likelihood};
use super::fast;
pub(crate) use super::stream::TrackerRng;
use super::{TrackerConfig, TrackerInit};
use crate::heading::wrap_pi;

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

    fn clear(&mut self) {
        for v in self.arrays() {
            v.clear();
        }
    }

    fn reserve(&mut self, n: usize) {
        for v in self.arrays() {
            v.reserve(n);
        }
    }

    /// Makes the cloud `n` long for a pass that writes every entry: what it holds is kept (only
    /// new entries are written, as 0), so a buffer already `n` long costs nothing.
    fn resize(&mut self, n: usize) {
        for v in self.arrays() {
            v.resize(n, 0.0);
        }
    }

    /// Its runs of `len` particles (the last may be shorter), in order.
    fn runs(&self, len: usize) -> impl Iterator<Item = Run<&[f64]>> + '_ {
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
    fn runs_mut(&mut self, len: usize) -> impl Iterator<Item = Run<&mut [f64]>> + '_ {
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

    fn arrays(&mut self) -> [&mut Vec<f64>; 5] {
        let Cloud {
            x,
            y,
            heading,
            speed,
            weight,
        } = self;
        [x, y, heading, speed, weight]
    }

    fn push(&mut self, p: Particle) {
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

/// Wraps an angle within (-3 pi, 3 pi] to (-pi, pi] without a division; others go to `wrap_pi`.
#[inline]
fn wrap_near(a: f64) -> f64 {
    if a > PI {
        if a <= 3.0 * PI {
            a - 2.0 * PI
        } else {
            wrap_pi(a)
        }
    } else if a <= -PI {
        if a > -3.0 * PI {
            a + 2.0 * PI
        } else {
            wrap_pi(a)
        }
    } else {
        a
    }
}

/// [`wrap_near`] for an angle known to be within (-3 pi, 3 pi]: selects, no branch.
#[inline(always)]
fn wrap_once(a: f64) -> f64 {
    let a = if a > PI { a - 2.0 * PI } else { a };
    if a <= -PI {
        a + 2.0 * PI
    } else {
        a
    }
}

/// Largest |draw| of [`noise2`]: 510 * its scale.
const NOISE_BOUND: f64 = 3.451;

/// Two zero-mean, unit-variance draws from one 64-bit word: each the Irwin-Hall sum of four of
/// its bytes, centred and scaled. Bell-shaped (excess kurtosis -0.3), bounded at about
/// +-sqrt(12) = 3.46 sigma, in steps of 0.007 sigma; a random walk of many such steps is
/// Gaussian, and as a regularisation kernel its shape barely matters. A fraction of the cost of
/// a ziggurat Gaussian (the tests pin its moments).
#[inline(always)]
pub(crate) fn noise2(rng: &mut TrackerRng) -> (f64, f64) {
    noise2_of(rng.next_u64())
}

/// [`noise2`] of the generator's word `u`.
#[inline(always)]
fn noise2_of(u: u64) -> (f64, f64) {
    const BYTES: u64 = 0x00ff_00ff_00ff_00ff;
    const PAIRS: u64 = 0x0000_ffff_0000_ffff;
    // 4 bytes uniform on 0..=255: mean 4 * 127.5, variance 4 * (256^2 - 1) / 12
    const MEAN: f64 = 510.0;
    const SCALE: f64 = 6.766_003_292_373_751e-3; // sqrt(3 / (256^2 - 1))
    let t = (u & BYTES) + ((u >> 8) & BYTES);
    let t = (t & PAIRS) + ((t >> 16) & PAIRS);
    // each half h is at most 1020: as the mantissa of 2^52 it makes the float 2^52 + h, and
    // (2^52 + h) - (2^52 + MEAN) is h - MEAN exactly, the bits of a conversion to f64 and a
    // subtraction without the conversion's cross-lane shuffles once vectorised
    const TWO_52: u64 = 0x4330_0000_0000_0000;
    const OFFSET: f64 = 4_503_599_627_370_496.0 + MEAN;
    let lo = f64::from_bits(TWO_52 | (t & 0xffff_ffff)) - OFFSET;
    let hi = f64::from_bits(TWO_52 | (t >> 32)) - OFFSET;
    (lo * SCALE, hi * SCALE)
}

/// One draw of [`noise2`] (the other half of the word is dropped).
#[inline]
fn noise(rng: &mut TrackerRng) -> f64 {
    noise2(rng).0
}

fn uniform(rng: &mut TrackerRng) -> f64 {
    rng.random::<f64>()
}

#[inline]
fn clamp_speed(v: f64, c: &TrackerConfig) -> f64 {
    // NaN cannot reach here (inputs are checked), but clamp keeps it NaN; max/min do not.
    v.max(c.min_speed).min(c.max_speed)
}

/// The result of weighing the cloud with one detection.
pub(crate) enum Weighed {
    /// Weights updated and normalised (or left to the resampler); ESS of the new weights.
    Ok { ess: f64, spread: Spread },
    /// No particle within the gate (or no weight left): the inlier ESS, weights untouched.
    Collapse { ess: f64 },
}

/// The weighted standard deviation of each state of the cloud (heading: the circular one, at
/// most pi), from which the regularisation jitter is scaled.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Spread {
    pub x: f64,
    pub y: f64,
    pub heading: f64,
    pub speed: f64,
}

/// The correlated random walk for one gap, cut into equal substeps.
#[derive(Debug, Clone, Copy)]
struct Motion {
    steps: usize,
    h: f64,
    turn: f64,
    jitter: f64,
    revert: f64,
}

impl Motion {
    fn new(c: &TrackerConfig, dt: f64) -> Motion {
        if dt <= 0.0 {
            return Motion {
                steps: 0,
                h: 0.0,
                turn: 0.0,
                jitter: 0.0,
                revert: 0.0,
            };
        }
        let steps = (dt / c.substep_s).ceil().max(1.0);
        let h = dt / steps;
        let sqrt_h = h.sqrt();
        Motion {
            steps: steps as usize,
            h,
            turn: c.turn_rate_sigma * sqrt_h,
            jitter: c.speed_sigma * sqrt_h,
            revert: (h / c.speed_reversion_s).min(1.0),
        }
    }

    /// Particles per block: [`BLOCK`] for one substep (or none), whose words are in particle
    /// order whatever the block; over more, as many as [`MULTISTEP_BLOCK`] whose words (one per
    /// substep) fit 4096, in whole groups of [`LANES`] (at least one).
    fn block_len(&self) -> usize {
        if self.steps <= 1 {
            return BLOCK;
        }
        (WORDS_PER_BLOCK / self.steps / LANES * LANES).clamp(LANES, MULTISTEP_BLOCK)
    }

    /// Each substep of every particle of the run `from`, written into `to` (as long): the
    /// heading takes a random step, the speed reverts toward cruise with a random step (clamped
    /// to the bounds), then the particle moves by its new heading and speed; `block.sin`,
    /// `block.cos` end as the final heading's. The words for substep s of particle j are at
    /// `words[s * len + j]`. Substep by substep over the run, so particles overlap (and
    /// vectorise) instead of waiting on their own chains; the first substep reads `from`, the
    /// others `to` in place, so the run is never copied. Weights are not touched.
    fn advance(
        &self,
        c: &TrackerConfig,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        words: &[u64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if fast::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.advance_avx2(c, from, to, block, words) };
        }
        self.advance_baseline(c, from, to, block, words)
    }

    /// [`Motion::advance_baseline`] compiled for AVX2.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn advance_avx2(
        &self,
        c: &TrackerConfig,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        words: &[u64],
    ) {
        self.advance_baseline(c, from, to, block, words)
    }

    /// [`Motion::advance`] for the baseline target.
    #[inline(always)]
    fn advance_baseline(
        &self,
        c: &TrackerConfig,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        words: &[u64],
    ) {
        let len = to.x.len();
        if self.steps == 0 {
            to.x.copy_from_slice(&from.x[..len]);
            to.y.copy_from_slice(&from.y[..len]);
            to.heading.copy_from_slice(&from.heading[..len]);
            to.speed.copy_from_slice(&from.speed[..len]);
            for j in 0..len {
                (block.sin[j], block.cos[j]) = fast::sin_cos(to.heading[j]);
            }
            return;
        }
        // a heading in (-pi, pi] plus a step under 2 pi needs one wrap: no branch
        let one_wrap = self.turn * NOISE_BOUND < PI;
        for s in 0..self.steps {
            let words = &words[s * len..(s + 1) * len];
            match (s, one_wrap) {
                (0, true) => self.first_substep(c, from, to, block, words, wrap_once),
                (0, false) => self.first_substep(c, from, to, block, words, wrap_near),
                (_, true) => self.substep(c, to, block, words, wrap_once),
                (_, false) => self.substep(c, to, block, words, wrap_near),
            }
        }
    }

    /// One substep's random steps of a particle's `heading` and `speed`, by its word: the new
    /// heading and speed.
    #[inline(always)]
    fn turned(
        &self,
        c: &TrackerConfig,
        word: u64,
        wrap: &impl Fn(f64) -> f64,
        heading: f64,
        speed: f64,
    ) -> (f64, f64) {
        let (n1, n2) = noise2_of(word);
        let heading = wrap(heading + self.turn * n1);
        let v = speed + (c.cruise_speed - speed) * self.revert;
        (heading, clamp_speed(v + self.jitter * n2, c))
    }

    /// A particle at (`x`, `y`) moved one substep by its new `heading` and `speed`: its new
    /// position, and the heading's (sin, cos).
    #[inline(always)]
    fn moved(&self, heading: f64, speed: f64, x: f64, y: f64) -> (f64, f64, f64, f64) {
        // wrapped: within (-pi, pi]
        let (sin, cos) = fast::sin_cos_within_pi(heading);
        (x + speed * cos * self.h, y + speed * sin * self.h, sin, cos)
    }

    /// The first substep: from the run `from` into `to`. Two loops, the steps then the moves:
    /// as one, too many constants and values for the registers (alternating runs on a loaded
    /// machine, 2000 particles, a 10 s gap: 100-102 us an update that way, 90-96 us so; a 1 s
    /// gap the same to the noise).
    #[inline(always)]
    fn first_substep(
        &self,
        c: &TrackerConfig,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        b: &mut Block,
        words: &[u64],
        wrap: impl Fn(f64) -> f64,
    ) {
        let len = to.x.len();
        let (x, y) = (&mut to.x[..len], &mut to.y[..len]);
        let (heading, speed) = (&mut to.heading[..len], &mut to.speed[..len]);
        let (fx, fy) = (&from.x[..len], &from.y[..len]);
        let (fheading, fspeed) = (&from.heading[..len], &from.speed[..len]);
        let (sin, cos) = (&mut b.sin[..len], &mut b.cos[..len]);
        let words = &words[..len];
        for j in 0..len {
            (heading[j], speed[j]) = self.turned(c, words[j], &wrap, fheading[j], fspeed[j]);
        }
        for j in 0..len {
            (x[j], y[j], sin[j], cos[j]) = self.moved(heading[j], speed[j], fx[j], fy[j]);
        }
    }

    /// A later substep: `to` in place, as [`Motion::first_substep`].
    #[inline(always)]
    fn substep(
        &self,
        c: &TrackerConfig,
        to: &mut Run<&mut [f64]>,
        b: &mut Block,
        words: &[u64],
        wrap: impl Fn(f64) -> f64,
    ) {
        let len = to.x.len();
        let (x, y) = (&mut to.x[..len], &mut to.y[..len]);
        let (heading, speed) = (&mut to.heading[..len], &mut to.speed[..len]);
        let (sin, cos) = (&mut b.sin[..len], &mut b.cos[..len]);
        let words = &words[..len];
        for j in 0..len {
            (heading[j], speed[j]) = self.turned(c, words[j], &wrap, heading[j], speed[j]);
        }
        for j in 0..len {
            (x[j], y[j], sin[j], cos[j]) = self.moved(heading[j], speed[j], x[j], y[j]);
        }
    }
}

/// Most particles moved, weighed or resampled together. (128 rather than 64: each block's
/// calls and loop set-up cost, 352k -> 332k instructions an update of 2000 under callgrind.)
const BLOCK: usize = 128;
/// Most particles moved together over more than one substep. Their words are drawn a block at
/// a time, substep by substep, so this fixes which word each particle takes: 64, as before the
/// blocks of one substep grew, keeps every stream.
const MULTISTEP_BLOCK: usize = 64;
/// Most generator words drawn ahead for one block (32 KiB).
const WORDS_PER_BLOCK: usize = 4096;

/// A run of consecutive particles of a cloud (at most [`BLOCK`]), one slice per state: `&[f64]`
/// to read a cloud, `&mut [f64]` for a pass to write its destination in place.
#[derive(Debug)]
struct Run<S> {
    x: S,
    y: S,
    heading: S,
    speed: S,
    weight: S,
}

/// The resampler's copies of up to [`BLOCK`] chosen particles (weights aside), gathered into
/// arrays of their own before the jitter. (Gathered straight into the destination's slices
/// and jittered there, the resampling pass took 25 % of the update's perf samples, 19 % so.)
#[derive(Debug, Clone)]
struct Copies {
    x: [f64; BLOCK],
    y: [f64; BLOCK],
    heading: [f64; BLOCK],
    speed: [f64; BLOCK],
}

impl Default for Copies {
    fn default() -> Copies {
        Copies {
            x: [0.0; BLOCK],
            y: [0.0; BLOCK],
            heading: [0.0; BLOCK],
            speed: [0.0; BLOCK],
        }
    }
}

impl Copies {
    /// Takes the particles of `cloud` that the next (at most [`BLOCK`]) of
    /// [`systematic_starts`]'s marks choose: each copy is of the largest mark so far, starting
    /// from `last` (that of the copies before); returns the largest. (The running maximum here
    /// rather than a pass of its own over the marks: its chain overlaps the loads.)
    fn gather(&mut self, cloud: &Cloud, starts: &[usize], last: usize) -> usize {
        let n = cloud.len();
        // one bounds check a copy instead of four
        let (x, y) = (&cloud.x[..n], &cloud.y[..n]);
        let (heading, speed) = (&cloud.heading[..n], &cloud.speed[..n]);
        let mut last = last;
        let position = self.x.iter_mut().zip(&mut self.y);
        let motion = self.heading.iter_mut().zip(&mut self.speed);
        for (((cx, cy), (ch, cv)), &start) in position.zip(motion).zip(starts) {
            last = last.max(start);
            let i = last;
            (*cx, *cy, *ch, *cv) = (x[i], y[i], heading[i], speed[i]);
        }
        last
    }

    /// Writes the first of them into `to`, as many as it is long (weights aside).
    fn put(&self, to: &mut Run<&mut [f64]>) {
        let len = to.x.len();
        to.x.copy_from_slice(&self.x[..len]);
        to.y.copy_from_slice(&self.y[..len]);
        to.heading.copy_from_slice(&self.heading[..len]);
        to.speed.copy_from_slice(&self.speed[..len]);
    }
}

/// What the prediction pass derives for one run of particles (up to [`BLOCK`]), in arrays of
/// their own (short loops over arrays in L1, which vectorise).
#[derive(Debug, Clone)]
struct Block {
    /// Of the moved heading.
    sin: [f64; BLOCK],
    cos: [f64; BLOCK],
    /// Position east and north of the observer (m).
    dx: [f64; BLOCK],
    dy: [f64; BLOCK],
    /// The detection's mixture likelihood and inlier likelihood.
    likelihood: [f64; BLOCK],
    inlier: [f64; BLOCK],
    /// The new weights (prior times likelihood), and the prior times the inlier likelihood.
    weight: [f64; BLOCK],
    inlier_weight: [f64; BLOCK],
    /// The moved speeds.
    speed: [f64; BLOCK],
}

impl Default for Block {
    fn default() -> Block {
        Block {
            sin: [0.0; BLOCK],
            cos: [0.0; BLOCK],
            dx: [0.0; BLOCK],
            dy: [0.0; BLOCK],
            likelihood: [0.0; BLOCK],
            inlier: [0.0; BLOCK],
            weight: [0.0; BLOCK],
            inlier_weight: [0.0; BLOCK],
            speed: [0.0; BLOCK],
        }
    }
}

impl Block {
    /// Weighs the moved run `to` by `lik`: each of its weights becomes its prior weight (in
    /// `prior`, as long) times its likelihood, and the sums go into `lanes`; returns how many
    /// particles are within the gate.
    fn weigh(
        &mut self,
        lik: &Likelihood,
        prior: &[f64],
        to: &mut Run<&mut [f64]>,
        lanes: &mut Lanes,
    ) -> usize {
        #[cfg(target_arch = "x86_64")]
        if fast::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.weigh_avx2(lik, prior, to, lanes) };
        }
        self.weigh_baseline(lik, prior, to, lanes)
    }

    /// [`Block::weigh_baseline`] compiled for AVX2.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn weigh_avx2(
        &mut self,
        lik: &Likelihood,
        prior: &[f64],
        to: &mut Run<&mut [f64]>,
        lanes: &mut Lanes,
    ) -> usize {
        self.weigh_baseline(lik, prior, to, lanes)
    }

    #[inline(always)]
    fn weigh_baseline(
        &mut self,
        lik: &Likelihood,
        prior: &[f64],
        to: &mut Run<&mut [f64]>,
        lanes: &mut Lanes,
    ) -> usize {
        let len = to.x.len();
        let (ox, oy) = (lik.origin_x(), lik.origin_y());
        let (x, y) = (&to.x[..len], &to.y[..len]);
        for j in 0..len {
            self.dx[j] = x[j] - ox;
            self.dy[j] = y[j] - oy;
        }
        let within = lik.eval_relative_all(
            &self.dx[..len],
            &self.dy[..len],
            &mut self.likelihood[..len],
            &mut self.inlier[..len],
        );
        let (prior, speed) = (&prior[..len], &to.speed[..len]);
        let weight = &mut to.weight[..len];
        // the new weights, into the destination and (with what the sums need) the block
        for j in 0..len {
            weight[j] = prior[j] * self.likelihood[j];
            self.weight[j] = weight[j];
            self.inlier_weight[j] = prior[j] * self.inlier[j];
            self.speed[j] = speed[j];
        }
        // whole groups of LANES, then the rest (only a cloud's last block has one)
        let full = len / LANES * LANES;
        for k in (0..full).step_by(LANES) {
            for lane in 0..LANES {
                lanes.add(lane, self, k + lane);
            }
        }
        for j in full..len {
            lanes.add(j - full, self, j);
        }
        within
    }
}

/// Buffers the passes reuse from one update to the next.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    /// The resampled cloud, swapped in.
    particles: Cloud,
    block: Box<Block>,
    copies: Box<Copies>,
    /// The generator's words for one block.
    words: Vec<u64>,
    /// The resampler's choice: each copy's particle is the running maximum of these.
    starts: Vec<usize>,
}

/// `len` * `steps` words of `rng` into `words`, stored substep by substep: the words of
/// substep s of particle j at `s * len + j`.
fn draw_words<'w>(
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

/// Independent partial sums, added together at the end: they break the chain of dependent
/// additions so consecutive particles overlap (a reassociation: the same result to round-off,
/// and the same bits for the same inputs on every machine).
const LANES: usize = 4;

/// Running sums of one weighing, each in [`LANES`] partial sums: particle k of the cloud adds
/// to lane k % LANES (every block but the last holds a multiple of LANES).
#[derive(Debug, Default, Clone, Copy)]
struct Lanes {
    total: [f64; LANES],
    total_sq: [f64; LANES],
    inlier: [f64; LANES],
    inlier_sq: [f64; LANES],
    // weighted moments, positions about the observer (no cancellation far from the origin)
    x: [f64; LANES],
    xx: [f64; LANES],
    y: [f64; LANES],
    yy: [f64; LANES],
    v: [f64; LANES],
    vv: [f64; LANES],
    cos: [f64; LANES],
    sin: [f64; LANES],
}

impl Lanes {
    /// Particle `j` of the weighed block `b` into lane `lane`. (The sums read the block's
    /// arrays alone: with the cloud's slices among them they were stored after every particle
    /// instead of kept in registers, 4.5 times their instructions under callgrind.)
    #[inline(always)]
    fn add(&mut self, lane: usize, b: &Block, j: usize) {
        let (w, wi, v) = (b.weight[j], b.inlier_weight[j], b.speed[j]);
        let (dx, dy) = (b.dx[j], b.dy[j]);
        self.total[lane] += w;
        self.total_sq[lane] += w * w;
        self.inlier[lane] += wi;
        self.inlier_sq[lane] += wi * wi;
        self.x[lane] += w * dx;
        self.xx[lane] += w * dx * dx;
        self.y[lane] += w * dy;
        self.yy[lane] += w * dy * dy;
        self.v[lane] += w * v;
        self.vv[lane] += w * v * v;
        self.cos[lane] += w * b.cos[j];
        self.sin[lane] += w * b.sin[j];
    }

    /// The lanes added up, in lane order; `consistent` when a particle was within the gate.
    fn sums(&self, consistent: bool) -> Sums {
        let add = |lanes: &[f64; LANES]| lanes.iter().fold(0.0, |sum, l| sum + l);
        Sums {
            total: add(&self.total),
            total_sq: add(&self.total_sq),
            inlier: add(&self.inlier),
            inlier_sq: add(&self.inlier_sq),
            consistent,
            x: add(&self.x),
            xx: add(&self.xx),
            y: add(&self.y),
            yy: add(&self.yy),
            v: add(&self.v),
            vv: add(&self.vv),
            cos: add(&self.cos),
            sin: add(&self.sin),
        }
    }
}

/// The sums of one weighing.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    total: f64,
    total_sq: f64,
    inlier: f64,
    inlier_sq: f64,
    consistent: bool,
    x: f64,
    xx: f64,
    y: f64,
    yy: f64,
    v: f64,
    vv: f64,
    cos: f64,
    sin: f64,
}

impl Sums {
    fn finish(&self) -> Weighed {
        let total = self.total;
        if !(self.consistent && total > 0.0 && total.is_finite() && self.total_sq > 0.0) {
            let ess = if self.inlier_sq > 0.0 {
                self.inlier * self.inlier / self.inlier_sq
            } else {
                0.0
            };
            return Weighed::Collapse { ess };
        }
        let inv = 1.0 / total;
        let sd = |s: f64, ss: f64| {
            let m = s * inv;
            (ss * inv - m * m).max(0.0).sqrt()
        };
        // circular standard deviation sqrt(-2 ln R), R the mean resultant length
        let r = (self.cos.hypot(self.sin) * inv).min(1.0);
        let heading = if r > 0.0 {
            (-2.0 * r.ln()).sqrt().min(PI)
        } else {
            PI
        };
        Weighed::Ok {
            ess: total * total / self.total_sq,
            spread: Spread {
                x: sd(self.x, self.xx),
                y: sd(self.y, self.yy),
                heading,
                speed: sd(self.v, self.vv),
            },
        }
    }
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

    /// Systematic resampling of the (unnormalised, summing to `total`) weights to the same N
    /// with equal weights, into `scratch`'s cloud (written in place), which then becomes the
    /// cloud. Each copy gets the regularisation jitter: a zero-mean step of sigma
    /// `regularisation` * `spread` in every state (Musso, Oudjane and Le Gland 2001), so copies
    /// of one particle part at once.
    pub fn resample(
        &mut self,
        c: &TrackerConfig,
        total: f64,
        spread: &Spread,
        scratch: &mut Scratch,
    ) {
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let h = c.roughening;
        let jitter = Jitter {
            sigma: [
                spread.x * h,
                spread.y * h,
                spread.heading * h,
                spread.speed * h,
            ],
        };
        let step = total / n as f64;
        let u = uniform(&mut self.rng) * step;
        systematic_starts(&self.particles.weight, u, step, &mut scratch.starts);
        let out = &mut scratch.particles;
        out.resize(n);
        out.weight.fill(1.0 / n as f64);
        let copies = &mut scratch.copies;
        let mut last = 0;
        for (starts, mut to) in scratch.starts.chunks(BLOCK).zip(out.runs_mut(BLOCK)) {
            last = copies.gather(&self.particles, starts, last);
            if h > 0.0 {
                // two words per copy, one copy after another
                let words = 2 * starts.len();
                scratch.words.resize(words, 0);
                self.rng.fill(&mut scratch.words[..words]);
                jitter.apply(c, copies, &scratch.words[..words], &mut to);
            } else {
                copies.put(&mut to);
            }
        }
        std::mem::swap(&mut self.particles, out);
    }
}

/// The systematic draw of as many copies as `weights` (summing to `step` * that): for each
/// point u + k step (k = 0, 1, ...) the index of the first particle whose cumulative weight
/// reaches it (the last particle takes what round-off leaves beyond the sum), which is the
/// running maximum of what this writes into `starts` ([`Copies::gather`] takes it as it goes).
/// Branch-free: the copies of particle i are the points up to its cumulative weight C_i,
/// floor((C_i - u) / step) + 1 of them, less those of the particles before it, so i is written
/// where its copies start and the running maximum fills the rest. (The search loop it replaced,
/// of a data-dependent trip count per point, took two fifths of the resampling's time in perf
/// and about 200 simulated mispredicts per update of 2000 under callgrind, now none.)
fn systematic_starts(weights: &[f64], u: f64, step: f64, starts: &mut Vec<usize>) {
    let n = weights.len();
    starts.clear();
    // zeros, and one slot past the end for the particles whose copies would start there
    starts.resize(n + 1, 0);
    let marks = &mut starts[..=n];
    let inv_step = 1.0 / step;
    let mut cumulative = 0.0;
    // the points at or below the cumulative weight of the particles before i
    let mut start = 0;
    for (i, &w) in weights.iter().enumerate() {
        // a particle with no copies is overwritten by the next one (same start)
        marks[start] = i;
        cumulative += w;
        // floor((C_i - u) / step) + 1, clamped to [0, n]: the truncation of a number clamped to
        // at least 0 is its floor (and needs no libm call); monotone, as weights are not negative
        let points = (cumulative - u) * inv_step + 1.0;
        // clamped by selects (NaN to 0, as max(0.0) did): 2k fewer instructions an update of
        // 2000 under callgrind than max and min, which handle NaN on either side
        let points = if points > 0.0 { points } else { 0.0 };
        let points = if points < n as f64 { points } else { n as f64 };
        start = (points as i64 as usize).min(n);
    }
    starts.truncate(n);
}

/// The regularisation jitter: sigma (x, y, heading, speed) of each copy's zero-mean step.
struct Jitter {
    sigma: [f64; 4],
}

impl Jitter {
    /// Writes into `to` the first of `copies` (as many as it is long), each stepped by the
    /// noise of its two words (`words[2 j]`, `words[2 j + 1]`); weights aside.
    fn apply(&self, c: &TrackerConfig, copies: &Copies, words: &[u64], to: &mut Run<&mut [f64]>) {
        #[cfg(target_arch = "x86_64")]
        if fast::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.apply_avx2(c, copies, words, to) };
        }
        self.apply_baseline(c, copies, words, to)
    }

    /// [`Jitter::apply_baseline`] compiled for AVX2.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_avx2(
        &self,
        c: &TrackerConfig,
        copies: &Copies,
        words: &[u64],
        to: &mut Run<&mut [f64]>,
    ) {
        self.apply_baseline(c, copies, words, to)
    }

    #[inline(always)]
    fn apply_baseline(
        &self,
        c: &TrackerConfig,
        copies: &Copies,
        words: &[u64],
        to: &mut Run<&mut [f64]>,
    ) {
        // a heading in (-pi, pi] plus a step under 2 pi needs one wrap: no branch
        if self.sigma[2] * NOISE_BOUND < PI {
            self.apply_with(c, copies, words, to, wrap_once);
        } else {
            self.apply_with(c, copies, words, to, wrap_near);
        }
    }

    #[inline(always)]
    fn apply_with(
        &self,
        c: &TrackerConfig,
        copies: &Copies,
        words: &[u64],
        to: &mut Run<&mut [f64]>,
        wrap: impl Fn(f64) -> f64,
    ) {
        let len = to.x.len();
        let [sx, sy, sh, sv] = self.sigma;
        let (x, y) = (&mut to.x[..len], &mut to.y[..len]);
        let (heading, speed) = (&mut to.heading[..len], &mut to.speed[..len]);
        let (cx, cy) = (&copies.x[..len], &copies.y[..len]);
        let (cheading, cspeed) = (&copies.heading[..len], &copies.speed[..len]);
        let words = &words[..2 * len];
        for j in 0..len {
            let (n1, n2) = noise2_of(words[2 * j]);
            let (n3, n4) = noise2_of(words[2 * j + 1]);
            x[j] = cx[j] + sx * n1;
            y[j] = cy[j] + sy * n2;
            heading[j] = wrap(cheading[j] + sh * n3);
            speed[j] = clamp_speed(cspeed[j] + sv * n4, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_has_zero_mean_unit_variance_and_a_bell_shape() {
        let mut rng = TrackerRng::seed_from_u64(3);
        let n = 400_000;
        let (mut s1, mut s2, mut s4, mut within1, mut max) = (0.0, 0.0, 0.0, 0, 0.0f64);
        for _ in 0..n {
            let (a, b) = noise2(&mut rng);
            for z in [a, b] {
                s1 += z;
                s2 += z * z;
                s4 += z * z * z * z;
                within1 += usize::from(z.abs() <= 1.0);
                max = max.max(z.abs());
            }
        }
        let draws = 2.0 * n as f64;
        let (m, var) = (s1 / draws, s2 / draws);
        let kurtosis = s4 / draws / (var * var) - 3.0;
        let within1 = within1 as f64 / draws;
        assert!(m.abs() < 0.005, "mean {m}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        // Irwin-Hall(4): excess kurtosis -0.3, 66.5 % within 1 sigma (Gaussian: 0, 68.3 %)
        assert!((kurtosis + 0.3).abs() < 0.03, "excess kurtosis {kurtosis}");
        assert!((within1 - 0.665).abs() < 0.005, "within 1 sigma {within1}");
        assert!(max <= 12f64.sqrt(), "max {max}");
    }

    #[test]
    fn the_noise_is_the_centred_byte_sums_to_the_bit() {
        // the sum of the four bytes of each half, converted and centred
        let reference = |u: u64| {
            let half = |h: u64| (0..4).map(|k| (h >> (8 * k)) & 0xff).sum::<u64>() as f64;
            let (lo, hi) = (half(u & 0xffff_ffff), half(u >> 32));
            const SCALE: f64 = 6.766_003_292_373_751e-3;
            ((lo - 510.0) * SCALE, (hi - 510.0) * SCALE)
        };
        let mut rng = TrackerRng::seed_from_u64(4);
        let words = (0..100_000).map(|_| rng.next_u64());
        for u in words.chain([0, u64::MAX, 0xff00_ff00_00ff_00ff]) {
            let ((a, b), (c, d)) = (noise2_of(u), reference(u));
            assert_eq!(
                (a.to_bits(), b.to_bits()),
                (c.to_bits(), d.to_bits()),
                "{u:x}"
            );
        }
    }

    /// A run's worth of particles spread over every heading, with random weights, and words
    /// for `steps` substeps.
    fn random_cloud(seed: u64, steps: usize) -> (Cloud, Vec<u64>) {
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
    fn run(cloud: &mut Cloud) -> Run<&mut [f64]> {
        cloud.runs_mut(BLOCK).next().expect("a run")
    }

    /// The bits of every state of `cloud`, then of the sin and cos `block` holds for it.
    fn bits(cloud: &Cloud, block: &Block) -> Vec<u64> {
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

    #[test]
    fn the_dispatched_motion_and_jitter_give_the_baseline_bits() {
        let c = TrackerConfig {
            turn_rate_sigma: 0.5,
            speed_sigma: 0.3,
            ..TrackerConfig::default()
        };
        // no time, one substep, ten, and a heading step large enough for the general wrap
        for (dt, turn) in [(0.0, 0.5), (1.0, 0.5), (10.0, 0.5), (4.0, 3.0)] {
            let c = TrackerConfig {
                turn_rate_sigma: turn,
                ..c.clone()
            };
            let motion = Motion::new(&c, dt);
            let (from, words) = random_cloud(7, motion.steps);
            let source = from.runs(BLOCK).next().expect("a run");
            // destinations holding another cloud: every entry must be written
            let (mut a, mut b) = (random_cloud(70, 1).0, random_cloud(70, 1).0);
            let (mut block_a, mut block_b) = (Block::default(), Block::default());
            motion.advance(&c, &source, &mut run(&mut a), &mut block_a, &words);
            motion.advance_baseline(&c, &source, &mut run(&mut b), &mut block_b, &words);
            a.weight.clone_from(&from.weight);
            b.weight.clone_from(&from.weight);
            let moved = bits(&a, &block_a);
            assert_eq!(moved, bits(&b, &block_b), "dt {dt}, turn {turn}");
            assert_ne!(
                moved,
                bits(&from, &Block::default()),
                "dt {dt}, turn {turn}"
            );
        }
        for sigma in [[1.0, 2.0, 0.3, 0.1], [1.0, 2.0, 2.5, 0.1]] {
            let jitter = Jitter { sigma };
            let (from, words) = random_cloud(8, 2);
            let mut copies = Copies::default();
            // each particle starts its own copy: a copy of each
            copies.gather(&from, &(0..from.len()).collect::<Vec<_>>(), 0);
            let (mut a, mut b) = (random_cloud(80, 1).0, random_cloud(80, 1).0);
            jitter.apply(&c, &copies, &words, &mut run(&mut a));
            jitter.apply_baseline(&c, &copies, &words, &mut run(&mut b));
            a.weight.clone_from(&from.weight);
            b.weight.clone_from(&from.weight);
            let none = Block::default();
            assert_eq!(bits(&a, &none), bits(&b, &none), "sigma {sigma:?}");
            assert_ne!(bits(&a, &none), bits(&from, &none), "sigma {sigma:?}");
        }
    }

    #[test]
    fn the_dispatched_weighing_gives_the_baseline_bits() {
        for range in [None, Some(40.0)] {
            let det = Detection {
                t: 0.0,
                vehicle: 1,
                observer: super::super::ObserverPose {
                    x: 3.0,
                    y: -2.0,
                    yaw: 2.5,
                },
                bearing: 1.2,
                range,
            };
            // a 1-sigma gate, so that some particles fall outside it
            let lik = Likelihood::new(&det, 0.5, 3.0, 0.05, 1.0, 300.0);
            let (from, _) = random_cloud(9, 1);
            let (mut a, mut b) = (from.clone(), from.clone());
            let (mut block_a, mut block_b) = (Block::default(), Block::default());
            let (mut lanes_a, mut lanes_b) = (Lanes::default(), Lanes::default());
            let within = block_a.weigh(&lik, &from.weight, &mut run(&mut a), &mut lanes_a);
            let within_b =
                block_b.weigh_baseline(&lik, &from.weight, &mut run(&mut b), &mut lanes_b);
            assert_eq!(within, within_b);
            assert!(within > 0 && within < a.len(), "{within} of {}", a.len());
            assert_eq!(bits(&a, &block_a), bits(&b, &block_b));
            assert_eq!(format!("{block_a:?}"), format!("{block_b:?}"));
            assert_eq!(format!("{lanes_a:?}"), format!("{lanes_b:?}"));
            assert_ne!(a.weight, from.weight);
        }
    }

    /// The systematic draw as a loop over the points: the first particle whose cumulative
    /// weight reaches each (the last takes the rest).
    fn systematic_by_search(weights: &[f64], u: f64, step: f64) -> Vec<usize> {
        let cumulative: Vec<f64> = weights
            .iter()
            .scan(0.0, |c, w| {
                *c += w;
                Some(*c)
            })
            .collect();
        let last = weights.len() - 1;
        (0..weights.len())
            .map(|k| {
                let point = u + k as f64 * step;
                cumulative.partition_point(|&c| c < point).min(last)
            })
            .collect()
    }

    #[test]
    fn the_branch_free_systematic_draw_picks_what_a_search_picks() {
        let mut rng = TrackerRng::seed_from_u64(12);
        let mut starts = Vec::new();
        for case in 0..200 {
            let n = 1 + (rng.next_u64() % 300) as usize;
            // spread weights, with runs of zeros and one heavy particle now and then
            let mut weights: Vec<f64> = (0..n)
                .map(|_| {
                    let w = uniform(&mut rng);
                    if w < 0.3 {
                        0.0
                    } else {
                        w * w * w
                    }
                })
                .collect();
            if case % 7 == 0 {
                weights[n / 2] = 50.0;
            }
            let total: f64 = weights.iter().sum();
            if total == 0.0 {
                continue;
            }
            let step = total / n as f64;
            let u = uniform(&mut rng) * step;
            systematic_starts(&weights, u, step, &mut starts);
            let chosen: Vec<usize> = starts
                .iter()
                .scan(0, |last, &start| {
                    *last = start.max(*last);
                    Some(*last)
                })
                .collect();
            assert_eq!(
                chosen,
                systematic_by_search(&weights, u, step),
                "case {case}"
            );
        }
    }

    #[test]
    fn wrap_near_matches_wrap_pi() {
        for i in -2000..=2000 {
            let a = i as f64 * 0.01;
            assert!((wrap_near(a) - wrap_pi(a)).abs() < 1e-12, "{a}");
        }
    }
}
