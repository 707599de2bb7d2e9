//! The prediction: the animal's motion model, stepped over the gap to the next detection in
//! equal substeps, a run of particles at a time ([`Motion::advance`]), with the generator's words
//! drawn ahead for the run.

use std::f64::consts::PI;

use super::cloud::{Run, BLOCK, MULTISTEP_BLOCK, WORDS_PER_BLOCK};
use super::fast;
use super::noise::{noise2_of, wrap_near, wrap_once, NOISE_BOUND};
use super::weigh::{Block, LANES};
use super::TrackerConfig;

#[inline]
pub(super) fn clamp_speed(v: f64, c: &TrackerConfig) -> f64 {
    // NaN cannot reach here (inputs are checked), but clamp keeps it NaN; max/min do not.
    v.max(c.min_speed).min(c.max_speed)
}

/// The correlated random walk for one gap, cut into equal substeps.
#[derive(Debug, Clone, Copy)]
pub(super) struct Motion {
    pub(super) steps: usize,
    h: f64,
    turn: f64,
    jitter: f64,
    revert: f64,
}

impl Motion {
    pub(super) fn new(c: &TrackerConfig, dt: f64) -> Motion {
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
    pub(super) fn block_len(&self) -> usize {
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
    pub(super) fn advance(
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

#[cfg(test)]
mod tests {
    use super::super::cloud::testing::{bits, random_cloud, run};
    use super::*;

    #[test]
    fn the_dispatched_motion_gives_the_baseline_bits() {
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
    }
}
