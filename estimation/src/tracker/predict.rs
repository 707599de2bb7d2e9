//! The prediction: the animal's motion model, stepped over the gap to the next detection in
//! equal substeps, a run of particles at a time ([`Motion::advance`]), with the generator's words
//! drawn ahead for the run.
//!
//! Every particle moves by the correlated random walk of its regime ([`super::regime`]): the
//! heading turns by the particle's turn rate and takes a random step, the speed reverts toward
//! the regime's speed with a random step, clamped to the model's bounds. Under the multiple-model
//! motion each particle first switches regime (and turn rate) once for the gap, by the chain
//! over the gap; the single random walk is one regime that every particle is in, and draws no
//! word for a switch (so its stream, and its cloud, are those of the filter before regimes).
//! Every sigma is multiplied by the state's process-noise factor ([`super::InflationConfig`]).

use std::f64::consts::PI;

use super::cloud::{Run, BLOCK, MULTISTEP_BLOCK, WORDS_PER_BLOCK};
use super::fast;
use super::noise::{noise2_of, wrap_near, wrap_once, wrap_twice, NOISE_BOUND};
use super::regime::{select, Switching, REGIMES};
use super::weigh::{Block, LANES};
use super::{MotionModel, RegimeMotion, TrackerConfig};

/// The slowest and fastest speed of the model (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SpeedBounds {
    pub lo: f64,
    pub hi: f64,
}

impl SpeedBounds {
    pub fn of(c: &TrackerConfig) -> SpeedBounds {
        match c.motion {
            MotionModel::RandomWalk => SpeedBounds {
                lo: c.min_speed,
                hi: c.max_speed,
            },
            MotionModel::Regimes => SpeedBounds {
                lo: 0.0,
                hi: c.regimes.max_speed,
            },
        }
    }

    #[inline(always)]
    pub fn clamp(&self, v: f64) -> f64 {
        // NaN cannot reach here (inputs are checked), but clamp keeps it NaN; max/min do not.
        v.max(self.lo).min(self.hi)
    }
}

/// Each regime's random walk, in the order of [`Regime::ALL`]: the single walk's four times for
/// the random-walk model.
pub(super) fn regime_walks(c: &TrackerConfig) -> [RegimeMotion; REGIMES] {
    match c.motion {
        MotionModel::RandomWalk => {
            [RegimeMotion {
                speed: c.cruise_speed,
                speed_sigma: c.speed_sigma,
                speed_reversion_s: c.speed_reversion_s,
                heading_sigma: c.turn_rate_sigma,
            }; REGIMES]
        }
        MotionModel::Regimes => {
            let r = &c.regimes;
            [r.resting, r.cruising, r.fast, r.turning]
        }
    }
}

/// What each particle of a run moves by over the gap, looked up once from its regime.
#[derive(Debug, Clone)]
pub(super) struct Walks {
    /// The speed it reverts to, the fraction of the way a substep goes, and the substep's
    /// speed and heading step sigmas.
    mean: [f64; BLOCK],
    revert: [f64; BLOCK],
    jitter: [f64; BLOCK],
    turn: [f64; BLOCK],
    /// Its turn rate times the substep.
    omega_h: [f64; BLOCK],
}

impl Default for Walks {
    fn default() -> Walks {
        Walks {
            mean: [0.0; BLOCK],
            revert: [0.0; BLOCK],
            jitter: [0.0; BLOCK],
            turn: [0.0; BLOCK],
            omega_h: [0.0; BLOCK],
        }
    }
}

/// [`Walks`] of a run of `len`: its arrays cut to the run, so the loops over them check no
/// bounds (and vectorise).
struct WalksOf<'w> {
    mean: &'w [f64],
    revert: &'w [f64],
    jitter: &'w [f64],
    turn: &'w [f64],
    omega_h: &'w [f64],
}

impl Walks {
    #[inline(always)]
    fn of(&self, len: usize) -> WalksOf<'_> {
        WalksOf {
            mean: &self.mean[..len],
            revert: &self.revert[..len],
            jitter: &self.jitter[..len],
            turn: &self.turn[..len],
            omega_h: &self.omega_h[..len],
        }
    }
}

/// The motion over one gap, cut into equal substeps.
#[derive(Debug, Clone, Copy)]
pub(super) struct Motion {
    pub(super) steps: usize,
    h: f64,
    /// Per regime: the speed reverted to, the reversion per substep, and the speed and heading
    /// step sigmas of a substep (times the inflation).
    mean: [f64; REGIMES],
    revert: [f64; REGIMES],
    jitter: [f64; REGIMES],
    turn: [f64; REGIMES],
    bounds: SpeedBounds,
    /// The switch over the gap (the multiple-model motion over some time).
    switching: Option<Switching>,
    /// How many wraps the largest heading step (turn and noise) needs at most: 1 under pi,
    /// 2 under 3 pi (no branch either way), otherwise [`wrap_near`].
    wraps: u8,
}

impl Motion {
    /// The motion of `c` over `dt` s, its sigmas times `inflation`.
    pub(super) fn new(c: &TrackerConfig, dt: f64, inflation: f64) -> Motion {
        let (steps, h) = if dt > 0.0 {
            let steps = (dt / c.substep_s).ceil().max(1.0);
            (steps as usize, dt / steps)
        } else {
            (0, 0.0)
        };
        let sqrt_h = h.sqrt();
        let walks = regime_walks(c);
        let turn = walks.map(|w| w.heading_sigma * sqrt_h * inflation);
        let regimes = c.motion == MotionModel::Regimes;
        let max_turn_h = if regimes {
            c.regimes.max_turn_rate * h
        } else {
            0.0
        };
        let largest = turn.iter().fold(0.0f64, |m, &t| m.max(t));
        Motion {
            steps,
            h,
            mean: walks.map(|w| w.speed),
            revert: walks.map(|w| (h / w.speed_reversion_s).min(1.0)),
            jitter: walks.map(|w| w.speed_sigma * sqrt_h * inflation),
            turn,
            bounds: SpeedBounds::of(c),
            switching: (regimes && steps > 0)
                .then(|| Switching::new(&c.regimes, steps, h, inflation)),
            wraps: match largest * NOISE_BOUND + max_turn_h {
                step if step < PI => 1,
                step if step < 3.0 * PI => 2,
                _ => 3,
            },
        }
    }

    /// Words each particle takes: one a substep, and one for the switch.
    pub(super) fn words_per_particle(&self) -> usize {
        self.steps + usize::from(self.switching.is_some())
    }

    /// Particles per block: [`BLOCK`] for one substep (or none), whose words are in particle
    /// order whatever the block; over more, as many as [`MULTISTEP_BLOCK`] whose words (one per
    /// substep, and the switch's) fit 4096, in whole groups of [`LANES`] (at least one).
    pub(super) fn block_len(&self) -> usize {
        if self.steps <= 1 {
            return BLOCK;
        }
        let words = self.words_per_particle();
        (WORDS_PER_BLOCK / words / LANES * LANES).clamp(LANES, MULTISTEP_BLOCK)
    }

    /// Every particle of the run `from` over the gap, written into `to` (as long): its switch
    /// (by the words `words[..len]`, under the multiple-model motion; the regime and turn rate
    /// copied otherwise), then each substep: the heading turns and takes a random step, the
    /// speed reverts toward its regime's with a random step (clamped to the bounds), then the
    /// particle moves by its new heading and speed; `block.sin`, `block.cos` end as the final
    /// heading's. The words for substep s of particle j follow, at `s * len + j`. Substep by
    /// substep over the run, so particles overlap (and vectorise) instead of waiting on their
    /// own chains; the first substep reads `from`, the others `to` in place, so the run is
    /// never copied. Weights are not touched.
    pub(super) fn advance(
        &self,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        walks: &mut Walks,
        words: &[u64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if fast::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.advance_avx2(from, to, block, walks, words) };
        }
        self.advance_baseline(from, to, block, walks, words)
    }

    /// [`Motion::advance_baseline`] compiled for AVX2.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn advance_avx2(
        &self,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        walks: &mut Walks,
        words: &[u64],
    ) {
        self.advance_baseline(from, to, block, walks, words)
    }

    /// [`Motion::advance`] for the baseline target.
    #[inline(always)]
    fn advance_baseline(
        &self,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        block: &mut Block,
        walks: &mut Walks,
        words: &[u64],
    ) {
        let len = to.x.len();
        let words = match &self.switching {
            Some(s) => {
                self.switch_and_look_up(s, from, to, walks, &words[..len]);
                &words[len..]
            }
            None => {
                to.regime.copy_from_slice(&from.regime[..len]);
                to.turn.copy_from_slice(&from.turn[..len]);
                self.look_up_uniform(to, walks);
                words
            }
        };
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
        for s in 0..self.steps {
            let words = &words[s * len..(s + 1) * len];
            match (s, self.wraps) {
                (0, 1) => self.first_substep(from, to, block, walks, words, wrap_once),
                (0, 2) => self.first_substep(from, to, block, walks, words, wrap_twice),
                (0, _) => self.first_substep(from, to, block, walks, words, wrap_near),
                (_, 1) => self.substep(to, block, walks, words, wrap_once),
                (_, 2) => self.substep(to, block, walks, words, wrap_twice),
                (_, _) => self.substep(to, block, walks, words, wrap_near),
            }
        }
    }

    /// Each particle of the run switched (by its word) into `to`, with its walk for the gap from
    /// its new regime and turn rate: one loop of selects on constants, copied into locals so
    /// that it reads no memory its outputs might alias and vectorises (a loop a parameter
    /// after the switch's, reading the regimes back, cost 10k more instructions an update of
    /// 2000 under callgrind; with the tables read through `self`, the loops did not vectorise,
    /// 60k more).
    #[inline(always)]
    fn switch_and_look_up(
        &self,
        switching: &Switching,
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        w: &mut Walks,
        words: &[u64],
    ) {
        let len = to.x.len();
        let (regime, turn, words) = (&from.regime[..len], &from.turn[..len], &words[..len]);
        let (to_regime, to_turn) = (&mut to.regime[..len], &mut to.turn[..len]);
        let (mean, revert) = (&mut w.mean[..len], &mut w.revert[..len]);
        let (jitter, steps) = (&mut w.jitter[..len], &mut w.turn[..len]);
        let omega_h = &mut w.omega_h[..len];
        let (s, h) = (*switching, self.h);
        let (tables, walk) = ((self.mean, self.revert), (self.jitter, self.turn));
        for j in 0..len {
            let (r, rate) = s.switched(words[j], regime[j], turn[j]);
            (to_regime[j], to_turn[j]) = (r, rate);
            (mean[j], revert[j]) = (select(&tables.0, r), select(&tables.1, r));
            (jitter[j], steps[j]) = (select(&walk.0, r), select(&walk.1, r));
            omega_h[j] = rate * h;
        }
    }

    /// Each particle's walk for the gap without a switch: under the random walk, the same for
    /// every particle (under the regimes there is no switch only over no time, when nothing
    /// moves and the walks are not read).
    #[inline(always)]
    fn look_up_uniform(&self, to: &Run<&mut [f64]>, w: &mut Walks) {
        let len = to.x.len();
        w.mean[..len].fill(self.mean[0]);
        w.revert[..len].fill(self.revert[0]);
        w.jitter[..len].fill(self.jitter[0]);
        w.turn[..len].fill(self.turn[0]);
        for (o, &t) in w.omega_h[..len].iter_mut().zip(&to.turn[..len]) {
            *o = t * self.h;
        }
    }

    /// One substep's steps of particle `j` of a run of `len` (its `heading` and `speed`), by its
    /// word: the new heading and speed.
    #[inline(always)]
    fn turned(
        &self,
        w: &WalksOf,
        j: usize,
        word: u64,
        wrap: &impl Fn(f64) -> f64,
        heading: f64,
        speed: f64,
    ) -> (f64, f64) {
        let (n1, n2) = noise2_of(word);
        let heading = wrap(heading + w.omega_h[j] + w.turn[j] * n1);
        let v = speed + (w.mean[j] - speed) * w.revert[j];
        (heading, self.bounds.clamp(v + w.jitter[j] * n2))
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
        from: &Run<&[f64]>,
        to: &mut Run<&mut [f64]>,
        b: &mut Block,
        w: &Walks,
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
        let w = w.of(len);
        for j in 0..len {
            (heading[j], speed[j]) = self.turned(&w, j, words[j], &wrap, fheading[j], fspeed[j]);
        }
        for j in 0..len {
            (x[j], y[j], sin[j], cos[j]) = self.moved(heading[j], speed[j], fx[j], fy[j]);
        }
    }

    /// A later substep: `to` in place, as [`Motion::first_substep`].
    #[inline(always)]
    fn substep(
        &self,
        to: &mut Run<&mut [f64]>,
        b: &mut Block,
        w: &Walks,
        words: &[u64],
        wrap: impl Fn(f64) -> f64,
    ) {
        let len = to.x.len();
        let (x, y) = (&mut to.x[..len], &mut to.y[..len]);
        let (heading, speed) = (&mut to.heading[..len], &mut to.speed[..len]);
        let (sin, cos) = (&mut b.sin[..len], &mut b.cos[..len]);
        let words = &words[..len];
        let w = w.of(len);
        for j in 0..len {
            (heading[j], speed[j]) = self.turned(&w, j, words[j], &wrap, heading[j], speed[j]);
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
        let walk = TrackerConfig {
            motion: MotionModel::RandomWalk,
            turn_rate_sigma: 0.5,
            speed_sigma: 0.3,
            ..TrackerConfig::default()
        };
        let regimes = TrackerConfig::default();
        // no time, one substep, ten, and heading steps large enough for two wraps and for the
        // general wrap; the random walk and the regimes (inflated)
        let cases = [(0.0, 0.5), (1.0, 0.5), (10.0, 0.5), (4.0, 1.5), (4.0, 3.0)];
        let configs = cases
            .iter()
            .map(|&(dt, turn)| {
                (
                    dt,
                    TrackerConfig {
                        turn_rate_sigma: turn,
                        ..walk.clone()
                    },
                    1.0,
                )
            })
            .chain([(1.0, regimes.clone(), 1.0), (10.0, regimes.clone(), 2.5)]);
        for (dt, c, inflation) in configs {
            let motion = Motion::new(&c, dt, inflation);
            let (from, words) = random_cloud(7, motion.words_per_particle());
            let source = from.runs(BLOCK).next().expect("a run");
            // destinations holding another cloud: every entry must be written
            let (mut a, mut b) = (random_cloud(70, 1).0, random_cloud(70, 1).0);
            let (mut block_a, mut block_b) = (Block::default(), Block::default());
            let mut walks = Walks::default();
            motion.advance(&source, &mut run(&mut a), &mut block_a, &mut walks, &words);
            motion.advance_baseline(&source, &mut run(&mut b), &mut block_b, &mut walks, &words);
            a.weight.clone_from(&from.weight);
            b.weight.clone_from(&from.weight);
            let moved = bits(&a, &block_a);
            let case = format!("dt {dt}, {:?}, turn {}", c.motion, c.turn_rate_sigma);
            assert_eq!(moved, bits(&b, &block_b), "{case}");
            assert_ne!(moved, bits(&from, &Block::default()), "{case}");
        }
    }
}
