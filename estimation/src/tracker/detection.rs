//! Detections and the measurement model: the unsigned relative bearing as a two-mode mixture,
//! the optional range, and the outlier floor.

use std::cmp::Ordering;
use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use super::fast::exp_nonpositive;
use crate::heading::wrap_pi;

/// The observer's pose in the local ENU frame: x east and y north (m), yaw (rad, CCW from east).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObserverPose {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// One detection of the tag, stamped with the observer's pose at its time of reception.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// Time of reception (s, mission time).
    pub t: f64,
    /// The vehicle that heard the ping.
    pub vehicle: u32,
    pub observer: ObserverPose,
    /// Unsigned bearing (rad, in [0, pi]) from the vehicle's axis: the stereo pair cannot tell
    /// left from right.
    pub bearing: f64,
    /// Time-of-flight range (m), when the receiver measures one.
    pub range: Option<f64>,
}

impl Detection {
    /// The total order detections are applied in: by time, then by every other field (bit
    /// patterns), so the same set gives the same sequence whatever order it arrived in.
    pub fn apply_order(&self, other: &Detection) -> Ordering {
        let range = |d: &Detection| d.range.map(f64::to_bits);
        self.t
            .total_cmp(&other.t)
            .then(self.vehicle.cmp(&other.vehicle))
            .then(self.bearing.total_cmp(&other.bearing))
            .then(range(self).cmp(&range(other)))
            .then(self.observer.x.total_cmp(&other.observer.x))
            .then(self.observer.y.total_cmp(&other.observer.y))
            .then(self.observer.yaw.total_cmp(&other.observer.yaw))
    }
}

/// The relative bearing (rad, (-pi, pi], positive to the left) of (x, y) seen from `pose`.
pub fn relative_bearing(pose: &ObserverPose, x: f64, y: f64) -> f64 {
    wrap_pi((y - pose.y).atan2(x - pose.x) - pose.yaw)
}

const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// The density of an unsigned bearing `bearing` (in [0, pi]) given the signed relative bearing
/// `predicted` of the tag: N(wrap(predicted - bearing); sigma) + N(wrap(predicted + bearing); sigma).
/// Symmetric in the sign of `predicted` (the mirror ambiguity), and integrates to about 1 over
/// [0, pi] for sigma well below pi.
pub fn unsigned_bearing_density(bearing: f64, predicted: f64, sigma: f64) -> f64 {
    let a = wrap_pi(predicted - bearing) / sigma;
    let b = wrap_pi(predicted + bearing) / sigma;
    ((-0.5 * a * a).exp() + (-0.5 * b * b).exp()) * INV_SQRT_2PI / sigma
}

/// The measurement model of one detection, with its constants computed once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Likelihood {
    pose: ObserverPose,
    bearing: f64,
    range: Option<f64>,
    inv_bearing_sigma: f64,
    inv_range_sigma: f64,
    /// (1 - outlier) * normalisation of the inlier density.
    inlier_scale: f64,
    /// outlier * the uniform density over [0, pi] (and [0, max_range] with a range).
    floor: f64,
    /// Squared gate in units of sigma.
    gate2: f64,
}

/// What one particle makes of a detection.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Evaluated {
    /// The mixture likelihood (inlier + floor).
    pub likelihood: f64,
    /// The inlier part alone.
    pub inlier: f64,
    /// The squared error (in sigmas) that the gate checks: the nearer mirror's bearing error,
    /// or the range error when that is larger.
    pub gate: f64,
}

impl Likelihood {
    pub fn new(
        det: &Detection,
        bearing_sigma: f64,
        range_sigma: f64,
        outlier_probability: f64,
        gate_sigmas: f64,
        max_range: f64,
    ) -> Likelihood {
        let mut norm = INV_SQRT_2PI / bearing_sigma;
        let mut floor = outlier_probability / PI;
        if det.range.is_some() {
            norm *= INV_SQRT_2PI / range_sigma;
            floor /= max_range;
        }
        Likelihood {
            // wrapped once, so every difference below stays within (-3 pi, 3 pi]
            pose: ObserverPose {
                yaw: wrap_pi(det.observer.yaw),
                ..det.observer
            },
            bearing: det.bearing,
            range: det.range,
            inv_bearing_sigma: 1.0 / bearing_sigma,
            inv_range_sigma: 1.0 / range_sigma,
            inlier_scale: (1.0 - outlier_probability) * norm,
            floor,
            gate2: gate_sigmas * gate_sigmas,
        }
    }

    /// The model of `det` with `c`'s sensor settings.
    pub fn from_config(c: &super::TrackerConfig, det: &Detection) -> Likelihood {
        Likelihood::new(
            det,
            c.bearing_sigma,
            c.range_sigma,
            c.outlier_probability,
            c.gate_sigmas,
            c.max_range_m,
        )
    }

    /// The observer's position.
    #[inline]
    pub fn origin_x(&self) -> f64 {
        self.pose.x
    }

    #[inline]
    pub fn origin_y(&self) -> f64 {
        self.pose.y
    }

    /// No division but atan2's, and no branch (the range is a loop-invariant choice).
    #[inline(always)]
    pub fn eval(&self, x: f64, y: f64) -> Evaluated {
        let (dx, dy) = (x - self.pose.x, y - self.pose.y);
        match self.range {
            None => self.eval_relative(dx, dy),
            Some(r) => self.eval_relative_with_range(r, dx, dy),
        }
    }

    /// [`Likelihood::eval`] at (dx, dy) from the observer, bearing only.
    #[inline(always)]
    fn eval_relative(&self, dx: f64, dy: f64) -> Evaluated {
        self.eval_at(self.phi(dx, dy))
    }

    /// [`Likelihood::eval_relative`] at the particle's signed relative bearing `phi`.
    #[inline(always)]
    fn eval_at(&self, phi: f64) -> Evaluated {
        let (density, gate) = self.bearing_term(phi);
        self.mixed(density, gate)
    }

    /// [`Likelihood::eval`] at (dx, dy) from the observer, with a measured range `r`.
    #[inline(always)]
    fn eval_relative_with_range(&self, r: f64, dx: f64, dy: f64) -> Evaluated {
        self.eval_with_range_at(r, self.phi(dx, dy), (dx * dx + dy * dy).sqrt())
    }

    /// [`Likelihood::eval_relative_with_range`] at the particle's signed relative bearing `phi`
    /// and distance `distance`.
    #[inline(always)]
    fn eval_with_range_at(&self, r: f64, phi: f64, distance: f64) -> Evaluated {
        let (density, gate) = self.bearing_term(phi);
        let e = (r - distance) * self.inv_range_sigma;
        let e2 = e * e;
        self.mixed(density * exp_nonpositive(-0.5 * e2), gate.max(e2))
    }

    /// The signed relative bearing (-pi, pi] of (dx, dy) from the observer.
    #[inline(always)]
    fn phi(&self, dx: f64, dy: f64) -> f64 {
        wrap_fast(super::fast::atan2(dy, dx) - self.pose.yaw)
    }

    /// The two mirror modes' unnormalised density at the signed relative bearing `phi`, and the
    /// nearer one's squared error (sigmas).
    #[inline(always)]
    fn bearing_term(&self, phi: f64) -> (f64, f64) {
        let a = wrap_fast(phi - self.bearing) * self.inv_bearing_sigma;
        let b = wrap_fast(phi + self.bearing) * self.inv_bearing_sigma;
        let (a2, b2) = (a * a, b * b);
        (
            exp_nonpositive(-0.5 * a2) + exp_nonpositive(-0.5 * b2),
            a2.min(b2),
        )
    }

    #[inline(always)]
    fn mixed(&self, density: f64, gate: f64) -> Evaluated {
        let inlier = density * self.inlier_scale;
        Evaluated {
            likelihood: inlier + self.floor,
            inlier,
            gate,
        }
    }

    /// [`Likelihood::eval`] of every particle at (dx[i], dy[i]) from the observer, into
    /// `likelihood` and `inlier`, its signed relative bearing into `phi` (each as long as
    /// `dx`); returns how many are within the gate.
    /// Branch-free loops, so the compiler vectorises them (for AVX2 in the block pass that the
    /// processor's features choose): per case, one for the bearings (and distances), then one
    /// for the rest. (As one loop per case, too many constants and values for the registers:
    /// in alternating runs on a loaded machine an update of 2000 took 40-42 us that way,
    /// 34.5-37 us so, for 1 % more instructions.)
    #[inline(always)]
    pub(crate) fn eval_relative_all(
        &self,
        dx: &[f64],
        dy: &[f64],
        phi: &mut [f64],
        likelihood: &mut [f64],
        inlier: &mut [f64],
    ) -> usize {
        let gate2 = self.gate2;
        let mut within = 0;
        let points = || dx.iter().zip(dy);
        // the model inlined in each loop (a closure would not be); the distances are kept in
        // `inlier` until the second loop overwrites them
        match self.range {
            None => {
                for (phi, (&x, &y)) in phi.iter_mut().zip(points()) {
                    *phi = self.phi(x, y);
                }
                let outs = likelihood.iter_mut().zip(inlier.iter_mut());
                for ((l, i), &phi) in outs.zip(phi.iter()) {
                    let e = self.eval_at(phi);
                    (*l, *i) = (e.likelihood, e.inlier);
                    within += usize::from(e.gate <= gate2);
                }
            }
            Some(r) => {
                let outs = phi.iter_mut().zip(inlier.iter_mut());
                for ((phi, distance), (&x, &y)) in outs.zip(points()) {
                    (*phi, *distance) = (self.phi(x, y), (x * x + y * y).sqrt());
                }
                let outs = likelihood.iter_mut().zip(inlier.iter_mut());
                for ((l, i), &phi) in outs.zip(phi.iter()) {
                    let e = self.eval_with_range_at(r, phi, *i);
                    (*l, *i) = (e.likelihood, e.inlier);
                    within += usize::from(e.gate <= gate2);
                }
            }
        }
        within
    }
}

/// Wraps an angle already within (-3 pi, 3 pi] to (-pi, pi] (the sum or difference of two wrapped
/// angles), without a division.
#[inline]
fn wrap_fast(a: f64) -> f64 {
    if a > PI {
        a - 2.0 * PI
    } else if a <= -PI {
        a + 2.0 * PI
    } else {
        a
    }
}

/// The likelihood the filter gives a tag at (x, y) for `det` with `config`'s sensor model
/// (mixture with the outlier floor; times the range term when there is a range).
pub fn detection_likelihood(config: &super::TrackerConfig, det: &Detection, x: f64, y: f64) -> f64 {
    Likelihood::from_config(config, det).eval(x, y).likelihood
}

/// A detection's model with a 1-sigma gate, so that some points fall outside it: the fixture
/// of the tests that check a loop against one point at a time.
#[cfg(test)]
pub(crate) fn one_sigma_gate(range: Option<f64>) -> Likelihood {
    let det = Detection {
        t: 0.0,
        vehicle: 1,
        observer: ObserverPose {
            x: 3.0,
            y: -2.0,
            yaw: 2.5,
        },
        bearing: 1.2,
        range,
    };
    Likelihood::new(&det, 0.5, 3.0, 0.05, 1.0, 300.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_loop_over_the_cloud_gives_the_bits_of_one_particle_at_a_time() {
        for range in [None, Some(40.0)] {
            let lik = one_sigma_gate(range);
            // a grid over every direction, the observer itself included
            let points: Vec<(f64, f64)> = (-20..=20)
                .flat_map(|i| (-20..=20).map(move |j| (i as f64 * 3.1, j as f64 * 2.9)))
                .collect();
            let dx: Vec<f64> = points.iter().map(|p| p.0).collect();
            let dy: Vec<f64> = points.iter().map(|p| p.1).collect();
            let n = points.len();
            let (mut l1, mut i1, mut phi) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            let within = lik.eval_relative_all(&dx, &dy, &mut phi, &mut l1, &mut i1);
            let mut expected_within = 0;
            for (k, &(x, y)) in points.iter().enumerate() {
                let e = match range {
                    None => lik.eval_relative(x, y),
                    Some(r) => lik.eval_relative_with_range(r, x, y),
                };
                assert_eq!(l1[k].to_bits(), e.likelihood.to_bits(), "{x}, {y}");
                assert_eq!(i1[k].to_bits(), e.inlier.to_bits(), "{x}, {y}");
                assert_eq!(phi[k].to_bits(), lik.phi(x, y).to_bits(), "{x}, {y}");
                expected_within += usize::from(e.gate <= lik.gate2);
            }
            assert_eq!(within, expected_within);
            assert!(within > 0 && within < n, "{within} of {n}");
        }
    }
}
