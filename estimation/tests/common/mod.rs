//! Synthetic trajectories and sensor streams (seeded noise, dropouts, fix latency) for the estimator tests.
#![allow(dead_code)]

use estimation::heading::{angle_diff, wrap_pi};
use estimation::motion::{HeadingSample, MotionEstimator, PositionFix};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A trajectory at constant speed and turn rate (the exact unicycle arc).
#[derive(Debug, Clone, Copy)]
pub struct Arc {
    pub x0: f64,
    pub y0: f64,
    pub yaw0: f64,
    pub v: f64,
    pub omega: f64,
}

impl Arc {
    pub const STRAIGHT: Arc = Arc {
        x0: 0.0,
        y0: 0.0,
        yaw0: 0.6,
        v: 0.8,
        omega: 0.0,
    };
    pub const TURN: Arc = Arc {
        x0: 0.0,
        y0: 0.0,
        yaw0: 2.5,
        v: 1.0,
        omega: 0.05,
    };
    /// The paper's circle: R = 8 m at 0.56 m/s, clockwise (omega = -v / R), starting on the
    /// east side, heading south.
    pub const PAPER_CIRCLE: Arc = Arc {
        x0: 8.0,
        y0: 0.0,
        yaw0: -std::f64::consts::FRAC_PI_2,
        v: 0.56,
        omega: -0.07,
    };

    /// (x, y, yaw) at time t.
    pub fn pose(&self, t: f64) -> (f64, f64, f64) {
        let yaw = self.yaw0 + self.omega * t;
        if self.omega.abs() < 1e-12 {
            (
                self.x0 + self.v * t * self.yaw0.cos(),
                self.y0 + self.v * t * self.yaw0.sin(),
                wrap_pi(yaw),
            )
        } else {
            let r = self.v / self.omega;
            (
                self.x0 + r * (yaw.sin() - self.yaw0.sin()),
                self.y0 - r * (yaw.cos() - self.yaw0.cos()),
                wrap_pi(yaw),
            )
        }
    }
}

/// One sensor sample, with the time the estimator receives it.
#[derive(Debug, Clone, Copy)]
pub enum Sample {
    Fix(PositionFix),
    Heading(HeadingSample),
}

#[derive(Debug, Clone, Copy)]
pub struct Delivery {
    pub arrival: f64,
    pub sample: Sample,
}

/// How the sensors see the trajectory.
#[derive(Debug, Clone)]
pub struct Sensors {
    pub duration_s: f64,
    pub fix_period_s: f64,
    pub heading_period_s: f64,
    pub fix_sigma_m: f64,
    pub heading_sigma_rad: f64,
    /// A fix valid at t arrives at t + this.
    pub fix_latency_s: f64,
    /// Intervals [start, end) with no fixes and no headings.
    pub full_dropouts: Vec<(f64, f64)>,
    /// Intervals [start, end) with no fixes (headings still arrive).
    pub fix_dropouts: Vec<(f64, f64)>,
    pub seed: u64,
}

impl Sensors {
    /// 1 Hz fixes (sigma 1 m, 1 s late), 2 Hz headings (sigma 1 deg), 300 s, a 10 s dropout of
    /// everything at 100 s and a 10 s dropout of fixes at 200 s.
    pub fn field_like(seed: u64) -> Sensors {
        Sensors {
            duration_s: 300.0,
            fix_period_s: 1.0,
            heading_period_s: 0.5,
            fix_sigma_m: 1.0,
            heading_sigma_rad: 1f64.to_radians(),
            fix_latency_s: 1.0,
            full_dropouts: vec![(100.0, 110.0)],
            fix_dropouts: vec![(200.0, 210.0)],
            seed,
        }
    }

    /// The samples, sorted by arrival time (a heading before a fix arriving at the same time).
    pub fn stream(&self, truth: &Arc) -> Vec<Delivery> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let fix_noise = Normal::new(0.0, self.fix_sigma_m.max(1e-300)).unwrap();
        let heading_noise = Normal::new(0.0, self.heading_sigma_rad.max(1e-300)).unwrap();
        let inside = |t: f64, spans: &[(f64, f64)]| spans.iter().any(|&(a, b)| t >= a && t < b);
        let mut out = Vec::new();
        let n_fix = (self.duration_s / self.fix_period_s) as usize;
        for k in 0..=n_fix {
            let t = k as f64 * self.fix_period_s;
            let (ex, ey) = (fix_noise.sample(&mut rng), fix_noise.sample(&mut rng));
            if inside(t, &self.full_dropouts) || inside(t, &self.fix_dropouts) {
                continue;
            }
            let (x, y, _) = truth.pose(t);
            out.push(Delivery {
                arrival: t + self.fix_latency_s,
                sample: Sample::Fix(PositionFix {
                    t,
                    x: x + ex,
                    y: y + ey,
                }),
            });
        }
        let n_heading = (self.duration_s / self.heading_period_s) as usize;
        for k in 0..=n_heading {
            let t = k as f64 * self.heading_period_s;
            let e = heading_noise.sample(&mut rng);
            if inside(t, &self.full_dropouts) {
                continue;
            }
            let (_, _, yaw) = truth.pose(t);
            out.push(Delivery {
                arrival: t,
                sample: Sample::Heading(HeadingSample {
                    t,
                    yaw: wrap_pi(yaw + e),
                }),
            });
        }
        out.sort_by(|a, b| {
            let rank = |d: &Delivery| matches!(d.sample, Sample::Fix(_)) as u8;
            a.arrival.total_cmp(&b.arrival).then(rank(a).cmp(&rank(b)))
        });
        out
    }
}

/// RMS errors of an estimator's `estimate(now)` against the truth, sampled at every arrival after
/// `warm_up_s`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Errors {
    pub v_rms: f64,
    pub omega_rms: f64,
    pub position_rms: f64,
    pub yaw_rms: f64,
    pub v_max: f64,
    pub samples: usize,
    pub rejected: u64,
}

pub fn feed(est: &mut dyn MotionEstimator, d: &Delivery) {
    // rejections are counted by the estimator; the tests look at the count
    let _ = match d.sample {
        Sample::Fix(f) => est.on_fix(f),
        Sample::Heading(h) => est.on_heading(h),
    };
}

pub fn run(
    est: &mut dyn MotionEstimator,
    truth: &Arc,
    stream: &[Delivery],
    warm_up_s: f64,
) -> Errors {
    let mut sums = [0.0; 4];
    let mut e = Errors::default();
    for d in stream {
        feed(est, d);
        if d.arrival < warm_up_s {
            continue;
        }
        let Some(m) = est.estimate(d.arrival) else {
            continue;
        };
        let (x, y, yaw) = truth.pose(d.arrival);
        let dv = m.v - truth.v;
        sums[0] += dv * dv;
        sums[1] += (m.omega - truth.omega).powi(2);
        sums[2] += (m.x - x).powi(2) + (m.y - y).powi(2);
        sums[3] += angle_diff(m.yaw, yaw).powi(2);
        e.v_max = e.v_max.max(dv.abs());
        e.samples += 1;
    }
    let n = e.samples.max(1) as f64;
    e.v_rms = (sums[0] / n).sqrt();
    e.omega_rms = (sums[1] / n).sqrt();
    e.position_rms = (sums[2] / n).sqrt();
    e.yaw_rms = (sums[3] / n).sqrt();
    e.rejected = est.rejected();
    e
}
