//! Resampling: the systematic draw of N copies by weight ([`systematic_starts`]), gathered a
//! block at a time, each copy jittered by the regularisation kernel ([`Jitter`]).

use std::f64::consts::PI;

use super::cloud::{Cloud, Run, Scratch, State, BLOCK};
use super::fast;
use super::noise::{noise2_of, uniform, wrap_near, wrap_once, wrap_twice, NOISE_BOUND};
use super::predict::SpeedBounds;
use super::weigh::Spread;
use super::TrackerConfig;

impl State {
    /// Systematic resampling of the (unnormalised, summing to `total`) weights to the same N
    /// with equal weights, into `scratch`'s cloud (written in place), which then becomes the
    /// cloud. Each copy gets the regularisation jitter: a zero-mean step of sigma
    /// `roughening` * `spread` (times the state's inflation) in position, heading and speed
    /// (Musso, Oudjane and Le Gland 2001), so copies of one particle part at once; a copy keeps
    /// its regime and turn rate.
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
        let h = c.roughening * self.inflation();
        let jitter = Jitter {
            sigma: [
                spread.x * h,
                spread.y * h,
                spread.heading * h,
                spread.speed * h,
            ],
            bounds: SpeedBounds::of(c),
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
                jitter.apply(copies, &scratch.words[..words], &mut to);
            } else {
                copies.put(&mut to);
            }
        }
        std::mem::swap(&mut self.particles, out);
    }
}

/// The resampler's copies of up to [`BLOCK`] chosen particles (weights aside), gathered into
/// arrays of their own before the jitter. (Gathered straight into the destination's slices
/// and jittered there, the resampling pass took 25 % of the update's perf samples, 19 % so.)
#[derive(Debug, Clone)]
pub(super) struct Copies {
    x: [f64; BLOCK],
    y: [f64; BLOCK],
    heading: [f64; BLOCK],
    speed: [f64; BLOCK],
    regime: [f64; BLOCK],
    turn: [f64; BLOCK],
}

impl Default for Copies {
    fn default() -> Copies {
        Copies {
            x: [0.0; BLOCK],
            y: [0.0; BLOCK],
            heading: [0.0; BLOCK],
            speed: [0.0; BLOCK],
            regime: [0.0; BLOCK],
            turn: [0.0; BLOCK],
        }
    }
}

impl Copies {
    /// Takes the particles of `cloud` that the next (at most [`BLOCK`]) of
    /// [`systematic_starts`]'s marks choose: each copy is of the largest mark so far, starting
    /// from `last` (that of the copies before); returns the largest. (The running maximum here
    /// rather than a pass of its own over the marks: its chain overlaps the loads.)
    pub(super) fn gather(&mut self, cloud: &Cloud, starts: &[usize], last: usize) -> usize {
        let n = cloud.len();
        // one bounds check a copy instead of four
        let (x, y) = (&cloud.x[..n], &cloud.y[..n]);
        let (heading, speed) = (&cloud.heading[..n], &cloud.speed[..n]);
        let (regime, turn) = (&cloud.regime[..n], &cloud.turn[..n]);
        let mut last = last;
        let position = self.x.iter_mut().zip(&mut self.y);
        let motion = self.heading.iter_mut().zip(&mut self.speed);
        let regimes = self.regime.iter_mut().zip(&mut self.turn);
        for ((((cx, cy), (ch, cv)), (cr, ct)), &start) in
            position.zip(motion).zip(regimes).zip(starts)
        {
            last = last.max(start);
            let i = last;
            (*cx, *cy, *ch, *cv) = (x[i], y[i], heading[i], speed[i]);
            (*cr, *ct) = (regime[i], turn[i]);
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
        to.regime.copy_from_slice(&self.regime[..len]);
        to.turn.copy_from_slice(&self.turn[..len]);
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
    bounds: SpeedBounds,
}

impl Jitter {
    /// Writes into `to` the first of `copies` (as many as it is long), each stepped by the
    /// noise of its two words (`words[2 j]`, `words[2 j + 1]`); weights aside.
    fn apply(&self, copies: &Copies, words: &[u64], to: &mut Run<&mut [f64]>) {
        #[cfg(target_arch = "x86_64")]
        if fast::has_avx2() {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { self.apply_avx2(copies, words, to) };
        }
        self.apply_baseline(copies, words, to)
    }

    /// [`Jitter::apply_baseline`] compiled for AVX2.
    ///
    /// # Safety
    /// The processor must have AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn apply_avx2(&self, copies: &Copies, words: &[u64], to: &mut Run<&mut [f64]>) {
        self.apply_baseline(copies, words, to)
    }

    #[inline(always)]
    fn apply_baseline(&self, copies: &Copies, words: &[u64], to: &mut Run<&mut [f64]>) {
        // a heading in (-pi, pi] plus a step under 2 pi needs one wrap, under 4 pi two: no branch
        match self.sigma[2] * NOISE_BOUND {
            step if step < PI => self.apply_with(copies, words, to, wrap_once),
            step if step < 3.0 * PI => self.apply_with(copies, words, to, wrap_twice),
            _ => self.apply_with(copies, words, to, wrap_near),
        }
    }

    #[inline(always)]
    fn apply_with(
        &self,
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
            speed[j] = self.bounds.clamp(cspeed[j] + sv * n4);
        }
        to.regime.copy_from_slice(&copies.regime[..len]);
        to.turn.copy_from_slice(&copies.turn[..len]);
    }
}

#[cfg(test)]
mod tests {
    use super::super::cloud::testing::{bits, random_cloud, run};
    use super::super::noise::uniform;
    use super::super::stream::TrackerRng;
    use super::super::weigh::Block;
    use super::*;
    use rand::RngCore;

    #[test]
    fn the_dispatched_jitter_gives_the_baseline_bits() {
        let bounds = SpeedBounds::of(&TrackerConfig::default());
        for sigma in [
            [1.0, 2.0, 0.3, 0.1],
            [1.0, 2.0, 2.5, 0.1],
            [1.0, 2.0, 5.0, 0.1],
        ] {
            let jitter = Jitter { sigma, bounds };
            let (from, words) = random_cloud(8, 2);
            let mut copies = Copies::default();
            // each particle starts its own copy: a copy of each
            copies.gather(&from, &(0..from.len()).collect::<Vec<_>>(), 0);
            let (mut a, mut b) = (random_cloud(80, 1).0, random_cloud(80, 1).0);
            jitter.apply(&copies, &words, &mut run(&mut a));
            jitter.apply_baseline(&copies, &words, &mut run(&mut b));
            a.weight.clone_from(&from.weight);
            b.weight.clone_from(&from.weight);
            let none = Block::default();
            assert_eq!(bits(&a, &none), bits(&b, &none), "sigma {sigma:?}");
            assert_ne!(bits(&a, &none), bits(&from, &none), "sigma {sigma:?}");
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
}
