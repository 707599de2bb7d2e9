//! The weighing: each moved particle's likelihood of the detection, its new weight, and the
//! cloud's sums gathered on the way (total, ESS, inlier ESS, each state's spread) in
//! [`LANES`] independent partial sums.

use std::f64::consts::PI;

use super::cloud::{Run, BLOCK};
use super::detection::Likelihood;
use super::fast;

/// The result of weighing the cloud with one detection.
pub(crate) enum Weighed {
    /// Weights updated and normalised (or left to the resampler); ESS of the new weights, the
    /// spread of each state, and the bearing the cloud predicted for the detection.
    Ok {
        ess: f64,
        spread: Spread,
        bearing: PredictedBearing,
    },
    /// No particle within the gate (or no weight left): the inlier ESS, weights untouched.
    Collapse { ess: f64 },
}

/// The prior-weighted mean and variance of the particles' unsigned relative bearings (rad,
/// rad^2) seen from the detection's observer, before its weighing: the cloud's prediction of
/// the measured bearing, bar the sensor's noise.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PredictedBearing {
    pub mean: f64,
    pub var: f64,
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

/// What the prediction pass derives for one run of particles (up to [`BLOCK`]), in arrays of
/// their own (short loops over arrays in L1, which vectorise).
#[derive(Debug, Clone)]
pub(super) struct Block {
    /// Of the moved heading.
    pub(super) sin: [f64; BLOCK],
    pub(super) cos: [f64; BLOCK],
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
    /// Each particle's signed relative bearing (rad), and its weight before the weighing.
    phi: [f64; BLOCK],
    prior: [f64; BLOCK],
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
            phi: [0.0; BLOCK],
            prior: [0.0; BLOCK],
        }
    }
}

impl Block {
    /// Weighs the moved run `to` by `lik`: each of its weights becomes its prior weight (in
    /// `prior`, as long) times its likelihood, and the sums go into `lanes`; returns how many
    /// particles are within the gate.
    pub(super) fn weigh(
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
            &mut self.phi[..len],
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
            self.prior[j] = prior[j];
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
        for k in (0..full).step_by(LANES) {
            for lane in 0..LANES {
                lanes.add_bearing(lane, self, k + lane);
            }
        }
        for j in full..len {
            lanes.add_bearing(j - full, self, j);
        }
        within
    }
}

/// Independent partial sums, added together at the end: they break the chain of dependent
/// additions so consecutive particles overlap (a reassociation: the same result to round-off,
/// and the same bits for the same inputs on every machine).
pub(super) const LANES: usize = 4;

/// Running sums of one weighing, each in [`LANES`] partial sums: particle k of the cloud adds
/// to lane k % LANES (every block but the last holds a multiple of LANES).
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Lanes {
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
    // prior-weighted moments of the unsigned relative bearing
    prior: [f64; LANES],
    bearing: [f64; LANES],
    bearing_sq: [f64; LANES],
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

    /// The prior-weighted moments of particle `j`'s unsigned bearing into lane `lane`: a loop of
    /// their own, as with the sums above the registers would not hold them all.
    #[inline(always)]
    fn add_bearing(&mut self, lane: usize, b: &Block, j: usize) {
        let (p, a) = (b.prior[j], b.phi[j].abs());
        self.prior[lane] += p;
        self.bearing[lane] += p * a;
        self.bearing_sq[lane] += p * a * a;
    }

    /// The lanes added up, in lane order; `consistent` when a particle was within the gate.
    pub(super) fn sums(&self, consistent: bool) -> Sums {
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
            prior: add(&self.prior),
            bearing: add(&self.bearing),
            bearing_sq: add(&self.bearing_sq),
        }
    }
}

/// The sums of one weighing.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Sums {
    pub total: f64,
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
    prior: f64,
    bearing: f64,
    bearing_sq: f64,
}

impl Sums {
    pub(super) fn finish(&self) -> Weighed {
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
        let (mean, var) = if self.prior > 0.0 {
            let m = self.bearing / self.prior;
            (m, (self.bearing_sq / self.prior - m * m).max(0.0))
        } else {
            (0.0, 0.0)
        };
        Weighed::Ok {
            bearing: PredictedBearing { mean, var },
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

#[cfg(test)]
mod tests {
    use super::super::cloud::testing::{bits, random_cloud, run};
    use super::*;

    #[test]
    fn the_dispatched_weighing_gives_the_baseline_bits() {
        for range in [None, Some(40.0)] {
            let lik = super::super::detection::one_sigma_gate(range);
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
}
