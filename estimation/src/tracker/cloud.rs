//! The particle cloud and the filter's steps on it: initialisation, prediction with the animal's
//! motion model, weighting, systematic resampling and roughening. Every random draw comes from the
//! state's own ChaCha8 generator, in a fixed order, so a state and a detection give one result.

use std::f64::consts::PI;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::detection::{Detection, Likelihood};
use super::fast;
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

/// Everything a snapshot holds: the cloud, its time, the generator, and what the last detection
/// did to it.
#[derive(Debug)]
pub(crate) struct State {
    /// Empty before the first detection.
    pub particles: Vec<Particle>,
    /// Time of the cloud: that of the last detection applied.
    pub t: f64,
    pub rng: ChaCha8Rng,
    /// ESS of the last update's weights, before any resampling.
    pub ess: f64,
    /// Set when the last detection applied collapsed the filter: the inlier ESS it left.
    pub collapse: Option<f64>,
}

impl Clone for State {
    fn clone(&self) -> Self {
        State {
            particles: self.particles.clone(),
            t: self.t,
            rng: self.rng.clone(),
            ess: self.ess,
            collapse: self.collapse,
        }
    }
    /// Reuses the particle buffer (snapshots are taken on every detection).
    fn clone_from(&mut self, source: &Self) {
        self.particles.clone_from(&source.particles);
        self.t = source.t;
        self.rng.clone_from(&source.rng);
        self.ess = source.ess;
        self.collapse = source.collapse;
    }
}

/// Wraps the difference of two angles in (-pi, pi] (so within (-2 pi, 2 pi)) to (-pi, pi].
fn wrap_diff(a: f64) -> f64 {
    if a > PI {
        a - 2.0 * PI
    } else if a <= -PI {
        a + 2.0 * PI
    } else {
        a
    }
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    rng.random::<f64>()
}

fn clamp_speed(v: f64, c: &TrackerConfig) -> f64 {
    // NaN cannot reach here (inputs are checked), but clamp keeps it NaN; max/min do not.
    v.max(c.min_speed).min(c.max_speed)
}

/// The result of weighing the cloud with one detection.
pub(crate) enum Weighed {
    /// Weights updated and normalised; ESS of the new weights.
    Ok { ess: f64 },
    /// No particle within the gate (or no weight left): the inlier ESS, weights untouched.
    Collapse { ess: f64 },
}

impl State {
    pub fn new(rng: ChaCha8Rng) -> State {
        State {
            particles: Vec::new(),
            t: f64::NEG_INFINITY,
            rng,
            ess: 0.0,
            collapse: None,
        }
    }

    fn random_motion(&mut self, c: &TrackerConfig) -> (f64, f64) {
        let heading = PI - 2.0 * PI * uniform(&mut self.rng);
        let speed = clamp_speed(
            c.cruise_speed + c.init_speed_sigma * normal(&mut self.rng),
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
                    let bearing = det.bearing + c.bearing_sigma * normal(&mut self.rng);
                    let angle = o.yaw + side * bearing;
                    let r = match det.range {
                        Some(r) => (r + c.range_sigma * normal(&mut self.rng)).max(0.0),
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
                match self.weigh(c, det) {
                    Weighed::Ok { ess } => {
                        self.ess = ess;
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

    /// Moves the cloud from its time to `t` with the correlated random walk, in equal substeps of
    /// at most `substep_s`: each particle moves by its heading and speed, then its heading takes a
    /// random step and its speed reverts toward cruise with a random step, clamped to the bounds.
    pub fn predict(&mut self, c: &TrackerConfig, t: f64) {
        let dt = t - self.t;
        if dt > 0.0 {
            let steps = (dt / c.substep_s).ceil().max(1.0);
            let h = dt / steps;
            let sqrt_h = h.sqrt();
            let turn = c.turn_rate_sigma * sqrt_h;
            let jitter = c.speed_sigma * sqrt_h;
            let revert = (h / c.speed_reversion_s).min(1.0);
            let steps = steps as usize;
            for p in &mut self.particles {
                for _ in 0..steps {
                    let (s, co) = fast::sin_cos(p.heading);
                    p.x += p.speed * co * h;
                    p.y += p.speed * s * h;
                    let mut heading = p.heading + turn * normal(&mut self.rng);
                    if !(-PI..=PI).contains(&heading) {
                        heading = wrap_pi(heading);
                    }
                    p.heading = heading;
                    let v = p.speed + (c.cruise_speed - p.speed) * revert;
                    p.speed = clamp_speed(v + jitter * normal(&mut self.rng), c);
                }
            }
        }
        if t > self.t {
            self.t = t;
        }
    }

    /// Multiplies the weights by the detection's likelihood and normalises them; or reports a
    /// collapse (no particle within the gate, or no weight left), after which the weights are
    /// meaningless and the caller re-initialises.
    pub fn weigh(&mut self, c: &TrackerConfig, det: &Detection) -> Weighed {
        let lik = Likelihood::new(
            det,
            c.bearing_sigma,
            c.range_sigma,
            c.outlier_probability,
            c.gate_sigmas,
            c.max_range_m,
        );
        let (mut total, mut total_sq) = (0.0, 0.0);
        let (mut inlier, mut inlier_sq) = (0.0, 0.0);
        let mut consistent = false;
        for p in &mut self.particles {
            let e = lik.eval(p.x, p.y);
            let wi = p.weight * e.inlier;
            inlier += wi;
            inlier_sq += wi * wi;
            consistent |= e.consistent;
            p.weight *= e.likelihood;
            total += p.weight;
            total_sq += p.weight * p.weight;
        }
        if !(consistent && total > 0.0 && total.is_finite() && total_sq > 0.0) {
            let ess = if inlier_sq > 0.0 {
                inlier * inlier / inlier_sq
            } else {
                0.0
            };
            return Weighed::Collapse { ess };
        }
        let inv = 1.0 / total;
        for p in &mut self.particles {
            p.weight *= inv;
        }
        Weighed::Ok {
            ess: total * total / total_sq,
        }
    }

    /// Systematic resampling to the same N, equal weights; `scratch` is reused.
    pub fn resample(&mut self, scratch: &mut Vec<Particle>) {
        let n = self.particles.len();
        if n == 0 {
            return;
        }
        let step = 1.0 / n as f64;
        let mut u = uniform(&mut self.rng) * step;
        scratch.clear();
        let mut cumulative = 0.0;
        let mut i = 0;
        for _ in 0..n {
            while i + 1 < n && cumulative + self.particles[i].weight < u {
                cumulative += self.particles[i].weight;
                i += 1;
            }
            scratch.push(Particle {
                weight: step,
                ..self.particles[i]
            });
            u += step;
        }
        std::mem::swap(&mut self.particles, scratch);
    }

    /// Roughening (Gordon, Salmond and Smith 1993): each state gets Gaussian jitter with sigma
    /// K * E * N^(-1/4), E the cloud's extent in that state (max - min; heading measured around
    /// the first particle's), so a resampled cloud does not collapse onto a few copies.
    pub fn roughen(&mut self, c: &TrackerConfig) {
        let n = self.particles.len();
        if n == 0 || c.roughening == 0.0 {
            return;
        }
        let first = self.particles[0];
        let mut lo = [f64::INFINITY; 4];
        let mut hi = [f64::NEG_INFINITY; 4];
        for p in &self.particles {
            let v = [p.x, p.y, wrap_diff(p.heading - first.heading), p.speed];
            for k in 0..4 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let scale = c.roughening * (n as f64).powf(-0.25);
        let sigma: [f64; 4] = std::array::from_fn(|k| scale * (hi[k] - lo[k]));
        for p in &mut self.particles {
            p.x += sigma[0] * normal(&mut self.rng);
            p.y += sigma[1] * normal(&mut self.rng);
            let heading = p.heading + sigma[2] * normal(&mut self.rng);
            p.heading = if (-PI..=PI).contains(&heading) {
                heading
            } else {
                wrap_pi(heading)
            };
            p.speed = clamp_speed(p.speed + sigma[3] * normal(&mut self.rng), c);
        }
    }
}
