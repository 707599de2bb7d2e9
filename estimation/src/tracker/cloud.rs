//! The particle cloud and the filter's steps on it: initialisation, one fused pass that predicts
//! with the animal's motion model and weighs by the detection, and systematic resampling with
//! regularisation jitter. Every random draw comes from the state's own xoshiro256++ generator, in
//! a fixed order, so a state and a detection give one result.
//!
//! The passes read the previous snapshot and write the next one, so taking a snapshot costs no
//! copy of its own, and no pass allocates once the buffers have grown to N.

use std::f64::consts::PI;

use rand::{Rng, RngCore};
use rand_xoshiro::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use super::detection::{Detection, Likelihood};
use super::fast;
use super::{TrackerConfig, TrackerInit};
use crate::heading::wrap_pi;

/// The filter's generator: an explicit algorithm, so a seed gives the same cloud on every
/// version of the crate that provides it.
pub(crate) type TrackerRng = Xoshiro256PlusPlus;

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

/// Everything a snapshot holds: the cloud, its time, the generator, and what the last detection
/// did to it.
#[derive(Debug, Clone)]
pub(crate) struct State {
    /// Empty before the first detection.
    pub particles: Vec<Particle>,
    /// Time of the cloud: that of the last detection applied.
    pub t: f64,
    pub rng: TrackerRng,
    /// ESS of the last update's weights, before any resampling.
    pub ess: f64,
    /// Set when the last detection applied collapsed the filter: the inlier ESS it left.
    pub collapse: Option<f64>,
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

/// Two zero-mean, unit-variance draws from one 64-bit word: each the Irwin-Hall sum of four of
/// its bytes, centred and scaled. Bell-shaped (excess kurtosis -0.3), bounded at about
/// +-sqrt(12) = 3.46 sigma, in steps of 0.007 sigma; a random walk of many such steps is
/// Gaussian, and as a regularisation kernel its shape barely matters. A fraction of the cost of
/// a ziggurat Gaussian (the tests pin its moments).
#[inline(always)]
pub(crate) fn noise2(rng: &mut TrackerRng) -> (f64, f64) {
    const BYTES: u64 = 0x00ff_00ff_00ff_00ff;
    const PAIRS: u64 = 0x0000_ffff_0000_ffff;
    // 4 bytes uniform on 0..=255: mean 4 * 127.5, variance 4 * (256^2 - 1) / 12
    const MEAN: f64 = 510.0;
    const SCALE: f64 = 6.766_003_292_373_751e-3; // sqrt(3 / (256^2 - 1))
    let u = rng.next_u64();
    let t = (u & BYTES) + ((u >> 8) & BYTES);
    let t = (t & PAIRS) + ((t >> 16) & PAIRS);
    let lo = (t & 0xffff_ffff) as i64 as f64;
    let hi = (t >> 32) as i64 as f64;
    ((lo - MEAN) * SCALE, (hi - MEAN) * SCALE)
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

    /// Each substep: the heading takes a random step, the speed reverts toward cruise with a
    /// random step (clamped to the bounds), then the particle moves by its new heading and
    /// speed. Returns (sin, cos) of the final heading.
    #[inline(always)]
    fn step(&self, c: &TrackerConfig, p: &mut Particle, rng: &mut TrackerRng) -> (f64, f64) {
        if self.steps == 0 {
            return fast::sin_cos(p.heading);
        }
        let mut sc = (0.0, 1.0);
        for _ in 0..self.steps {
            let (n1, n2) = noise2(rng);
            p.heading = wrap_near(p.heading + self.turn * n1);
            let v = p.speed + (c.cruise_speed - p.speed) * self.revert;
            p.speed = clamp_speed(v + self.jitter * n2, c);
            sc = fast::sin_cos(p.heading);
            p.x += p.speed * sc.1 * self.h;
            p.y += p.speed * sc.0 * self.h;
        }
        sc
    }
}

/// Buffers the passes reuse from one update to the next.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch {
    /// The resampled cloud, swapped in.
    pub particles: Vec<Particle>,
    /// (cos, sin) of each predicted particle's heading.
    cos_sin: Vec<[f64; 2]>,
    /// Each particle's prior weight times its inlier likelihood.
    inlier: Vec<f64>,
}

/// Running sums of one weighing.
#[derive(Debug, Default, Clone, Copy)]
struct Sums {
    total: f64,
    total_sq: f64,
    inlier: f64,
    inlier_sq: f64,
    consistent: bool,
    // weighted moments, positions about the observer (no cancellation far from the origin)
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
    /// Weighs `particles` by `lik` in short passes (each a small loop body, so the processor
    /// overlaps many particles): the likelihoods, then the sums, then the moments.
    fn weigh(
        lik: &Likelihood,
        particles: &mut [Particle],
        cos_sin: &[[f64; 2]],
        inlier: &mut Vec<f64>,
    ) -> Sums {
        inlier.clear();
        let mut gate = f64::INFINITY;
        for p in particles.iter_mut() {
            let e = lik.eval(p.x, p.y);
            inlier.push(p.weight * e.inlier);
            p.weight *= e.likelihood;
            gate = gate.min(e.gate);
        }
        let mut sums = Sums {
            consistent: lik.within_gate(gate),
            ..Sums::default()
        };
        for (p, &wi) in particles.iter().zip(inlier.iter()) {
            sums.total += p.weight;
            sums.total_sq += p.weight * p.weight;
            sums.inlier += wi;
            sums.inlier_sq += wi * wi;
        }
        let (ox, oy) = (lik.origin_x(), lik.origin_y());
        for (p, cs) in particles.iter().zip(cos_sin) {
            let w = p.weight;
            let (dx, dy) = (p.x - ox, p.y - oy);
            sums.x += w * dx;
            sums.xx += w * dx * dx;
            sums.y += w * dy;
            sums.yy += w * dy * dy;
            sums.v += w * p.speed;
            sums.vv += w * p.speed * p.speed;
            sums.cos += w * cs[0];
            sums.sin += w * cs[1];
        }
        sums
    }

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
            particles: Vec::new(),
            t: f64::NEG_INFINITY,
            rng,
            ess: 0.0,
            collapse: None,
        }
    }

    /// Makes `self` the state `source` was before anything is applied to it: its time, its
    /// generator, its flags, and an empty cloud (keeping this buffer's capacity).
    pub fn start_from(&mut self, source: &State) {
        self.particles.clear();
        self.t = source.t;
        self.rng = source.rng.clone();
        self.ess = source.ess;
        self.collapse = source.collapse;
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
                for _ in 0..n {
                    let x = min[0] + (max[0] - min[0]) * uniform(&mut self.rng);
                    let y = min[1] + (max[1] - min[1]) * uniform(&mut self.rng);
                    let (heading, speed) = self.random_motion(c);
                    self.particles.push(Particle {
                        x,
                        y,
                        heading,
                        speed,
                        weight: w,
                    });
                }
                let lik = Likelihood::from_config(c, det);
                let cos_sin: Vec<[f64; 2]> = self
                    .particles
                    .iter()
                    .map(|p| {
                        let (s, co) = fast::sin_cos(p.heading);
                        [co, s]
                    })
                    .collect();
                let mut inlier = Vec::with_capacity(n);
                let sums = Sums::weigh(&lik, &mut self.particles, &cos_sin, &mut inlier);
                match sums.finish() {
                    Weighed::Ok { ess, .. } => {
                        self.ess = ess;
                        self.normalise(sums.total);
                        None
                    }
                    Weighed::Collapse { ess } => {
                        // nothing in the box fits: keep the box's uniform prior
                        for p in &mut self.particles {
                            p.weight = w;
                        }
                        Some(ess)
                    }
                }
            }
        }
    }

    /// The fused step: `self` (started from `source`) gets `source`'s cloud moved to `det.t`
    /// with the correlated random walk, in equal substeps of at most `substep_s`, and weighed
    /// by the detection. The weights are left unnormalised for [`State::normalise`] or
    /// [`State::resample`]; on a collapse (no particle within the gate, or no weight left) they
    /// are meaningless and the caller re-initialises.
    pub fn predict_and_weigh(
        &mut self,
        c: &TrackerConfig,
        source: &[Particle],
        det: &Detection,
        scratch: &mut Scratch,
    ) -> (Weighed, f64) {
        let motion = Motion::new(c, det.t - self.t);
        if det.t > self.t {
            self.t = det.t;
        }
        self.particles.clear();
        self.particles.reserve(source.len());
        scratch.cos_sin.clear();
        for q in source {
            let mut p = *q;
            let (s, co) = motion.step(c, &mut p, &mut self.rng);
            self.particles.push(p);
            scratch.cos_sin.push([co, s]);
        }
        let lik = Likelihood::from_config(c, det);
        let sums = Sums::weigh(
            &lik,
            &mut self.particles,
            &scratch.cos_sin,
            &mut scratch.inlier,
        );
        (sums.finish(), sums.total)
    }

    /// Divides the weights by their `total`.
    pub fn normalise(&mut self, total: f64) {
        let inv = 1.0 / total;
        for p in &mut self.particles {
            p.weight *= inv;
        }
    }

    /// Systematic resampling of the (unnormalised, summing to `total`) weights to the same N
    /// with equal weights, into `scratch`, which then becomes the cloud. Each copy gets the
    /// regularisation jitter: a zero-mean step of sigma `regularisation` * `spread` in every
    /// state (Musso, Oudjane and Le Gland 2001), so copies of one particle part at once.
    pub fn resample(
        &mut self,
        c: &TrackerConfig,
        total: f64,
        spread: &Spread,
        scratch: &mut Scratch,
    ) {
        let scratch = &mut scratch.particles;
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let h = c.roughening;
        let sigma = [
            spread.x * h,
            spread.y * h,
            spread.heading * h,
            spread.speed * h,
        ];
        let step = total / n as f64;
        let weight = 1.0 / n as f64;
        let mut u = uniform(&mut self.rng) * step;
        scratch.clear();
        scratch.reserve(n);
        let mut cumulative = 0.0;
        let mut i = 0;
        let ps = &self.particles;
        for _ in 0..n {
            while i + 1 < n && cumulative + ps[i].weight < u {
                cumulative += ps[i].weight;
                i += 1;
            }
            let p = &ps[i];
            let mut q = Particle { weight, ..*p };
            if h > 0.0 {
                let (n1, n2) = noise2(&mut self.rng);
                let (n3, n4) = noise2(&mut self.rng);
                q.x += sigma[0] * n1;
                q.y += sigma[1] * n2;
                q.heading = wrap_near(q.heading + sigma[2] * n3);
                q.speed = clamp_speed(q.speed + sigma[3] * n4, c);
            }
            scratch.push(q);
            u += step;
        }
        std::mem::swap(&mut self.particles, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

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
    fn wrap_near_matches_wrap_pi() {
        for i in -2000..=2000 {
            let a = i as f64 * 0.01;
            assert!((wrap_near(a) - wrap_pi(a)).abs() < 1e-12, "{a}");
        }
    }
}
