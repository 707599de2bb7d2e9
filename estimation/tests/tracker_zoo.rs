//! The filter against animals that do not swim like its model (issue 25): a fast straight
//! transit, a steady turn, stop-and-go bursts and a resting animal, simulated here and never
//! told to the filter, each seen by three observers circling it; the 95 % ellipse's coverage
//! and the mean error of the default (multiple-model, inflated) filter and of the old single
//! random walk on the same detections; the bearing consistency check on matched and mismatched
//! data; and the process-noise inflation rising on disagreement and decaying back.
//!
//! Run with `--nocapture` for the per-seed numbers.

use std::f64::consts::{FRAC_PI_2, PI};

use estimation::heading::wrap_pi;
use estimation::tracker::{
    relative_bearing, Detection, Estimate, InflationConfig, MotionModel, ObserverPose, Tracker,
    TrackerConfig,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// How the simulated animal swims.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Class {
    /// Straight at 1.0 m/s.
    Transit,
    /// A steady turn at 0.5 m/s and 0.05 rad/s (a 10 m circle).
    Turn,
    /// Rests of 30-90 s (under 0.03 m/s), then bursts of 10-30 s at 1.5 m/s in a new direction.
    StopAndGo,
    /// Under 0.05 m/s, wandering.
    Resting,
    /// The old filter's own correlated random walk (cruise 0.6 m/s, the default noises).
    Walk,
}

/// The animal: position, heading, speed, and for stop-and-go the time its phase ends.
struct Animal {
    class: Class,
    x: f64,
    y: f64,
    heading: f64,
    speed: f64,
    phase_end: f64,
    rng: ChaCha8Rng,
}

impl Animal {
    fn new(class: Class, seed: u64) -> Animal {
        let mut rng = ChaCha8Rng::seed_from_u64(7000 + seed);
        let heading = PI - 2.0 * PI * rng.random::<f64>();
        let speed = match class {
            Class::Transit => 1.0,
            Class::Turn => 0.5,
            Class::StopAndGo => 0.0,
            Class::Resting => 0.02,
            Class::Walk => 0.6,
        };
        let phase_end = rng.random_range(30.0..90.0);
        Animal {
            class,
            x: 0.0,
            y: 0.0,
            heading,
            speed,
            phase_end,
            rng,
        }
    }

    /// One step of `dt` s (0.5 s in the runs).
    fn step(&mut self, t: f64, dt: f64) {
        let n: f64 = self.rng.sample(StandardNormal);
        match self.class {
            Class::Transit => {}
            Class::Turn => self.heading = wrap_pi(self.heading + 0.05 * dt),
            Class::StopAndGo => {
                if t >= self.phase_end {
                    if self.speed > 0.5 {
                        self.speed = 0.03 * self.rng.random::<f64>();
                        self.phase_end = t + self.rng.random_range(30.0..90.0);
                    } else {
                        self.speed = 1.5;
                        self.heading = PI - 2.0 * PI * self.rng.random::<f64>();
                        self.phase_end = t + self.rng.random_range(10.0..30.0);
                    }
                }
            }
            Class::Resting => {
                self.heading = wrap_pi(self.heading + 0.2 * dt.sqrt() * n);
                self.speed = 0.02 + 0.02 * (0.01 * t).sin();
            }
            Class::Walk => {
                let m: f64 = self.rng.sample(StandardNormal);
                self.heading = wrap_pi(self.heading + 0.05 * dt.sqrt() * n);
                let v = self.speed + (0.6 - self.speed) * dt / 60.0 + 0.02 * dt.sqrt() * m;
                self.speed = v.clamp(0.2, 1.2);
            }
        }
        self.x += self.speed * self.heading.cos() * dt;
        self.y += self.speed * self.heading.sin() * dt;
    }
}

/// A receiver like the paper's: Gaussian bearing noise (plus `bias` rad on the signed bearing),
/// unsigned, quantised to 10 degrees.
fn bearing(rng: &mut ChaCha8Rng, o: &ObserverPose, x: f64, y: f64, bias: f64) -> f64 {
    let n: f64 = rng.sample(StandardNormal);
    let b = wrap_pi(relative_bearing(o, x, y) + bias + 0.5 * n).abs();
    let step = 10f64.to_radians();
    ((b / step).round() * step).min(PI)
}

/// A bias (rad) on every signed bearing from `from` to `to` (s).
#[derive(Debug, Clone, Copy)]
struct Bias {
    rad: f64,
    from: f64,
    to: f64,
}

const UNBIASED: Bias = Bias {
    rad: 0.0,
    from: 0.0,
    to: 0.0,
};

/// What one run measured after the first 120 s, at each detection, and the trace of every
/// detection's (time, process-noise factor).
#[derive(Debug, Default, Clone)]
struct Scored {
    mean_error: f64,
    /// Share of detections with the truth inside the estimate's 95 % ellipse.
    coverage: f64,
    /// Share of detections the bearing check called inconsistent.
    inconsistent: f64,
    inflation: Vec<(f64, f64)>,
}

/// Chi-square(2) 95 %: the 95 % ellipse is d^2 <= this.
const ELLIPSE_95: f64 = 5.991;

/// The truth's squared Mahalanobis distance from the estimate, and its distance (m).
fn miss(e: &Estimate, x: f64, y: f64) -> (f64, f64) {
    let (dx, dy) = (x - e.mean[0], y - e.mean[1]);
    let [[a, b], [_, d]] = e.covariance;
    let det = a * d - b * b;
    (
        (d * dx * dx - 2.0 * b * dx * dy + a * dy * dy) / det,
        dx.hypot(dy),
    )
}

/// 600 s of `class` seen by three observers on a 20 m circle about the animal (1.5 m/s), each
/// hearing it every 10 s (+-2 s), tracked by `config` (seed `seed`).
fn run(class: Class, seed: u64, config: &TrackerConfig, bias: Bias) -> Scored {
    let mut tracker = Tracker::new(TrackerConfig {
        seed,
        ..config.clone()
    })
    .unwrap();
    let mut animal = Animal::new(class, seed);
    let mut rng = ChaCha8Rng::seed_from_u64(9000 + seed);
    let (observers, radius) = (3, 20.0);
    let omega = 1.5 / radius;
    let mut next: Vec<f64> = (0..observers)
        .map(|k| 1.0 + 10.0 * k as f64 / observers as f64)
        .collect();
    let (mut t, dt) = (0.0, 0.5);
    let mut s = Scored::default();
    let mut count = 0;
    while t < 600.0 {
        animal.step(t, dt);
        t += dt;
        for (k, next) in next.iter_mut().enumerate() {
            if *next > t {
                continue;
            }
            *next += 10.0 + rng.random_range(-2.0..2.0);
            let phase = omega * t + 2.0 * PI * k as f64 / observers as f64;
            let o = ObserverPose {
                x: animal.x + radius * phase.cos(),
                y: animal.y + radius * phase.sin(),
                yaw: phase + FRAC_PI_2,
            };
            let biased = if (bias.from..bias.to).contains(&t) {
                bias.rad
            } else {
                0.0
            };
            let b = bearing(&mut rng, &o, animal.x, animal.y, biased);
            let det = Detection {
                t,
                vehicle: k as u32,
                observer: o,
                bearing: b,
                range: None,
            };
            tracker.update(det).unwrap();
            s.inflation.push((t, tracker.inflation()));
            if t < 120.0 {
                continue;
            }
            let e = tracker.estimate_at(t).unwrap();
            let (d2, error) = miss(&e, animal.x, animal.y);
            s.mean_error += error;
            s.coverage += f64::from(u8::from(d2 <= ELLIPSE_95));
            s.inconsistent += f64::from(u8::from(!e.consistency.consistent));
            count += 1;
        }
    }
    let n = f64::from(count);
    s.mean_error /= n;
    s.coverage /= n;
    s.inconsistent /= n;
    s
}

/// The filter before issue 25: the single random walk (the old defaults), no inflation.
fn old() -> TrackerConfig {
    TrackerConfig {
        motion: MotionModel::RandomWalk,
        inflation: InflationConfig {
            max: 1.0,
            ..InflationConfig::default()
        },
        ..TrackerConfig::default()
    }
}

/// The old filter told the animal barely moves (speeds up to 0.1 m/s).
fn still() -> TrackerConfig {
    TrackerConfig {
        min_speed: 0.0,
        max_speed: 0.1,
        cruise_speed: 0.0,
        init_speed_sigma: 0.05,
        ..old()
    }
}

const SEEDS: u64 = 8;

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn min(v: &[f64]) -> f64 {
    v.iter().fold(f64::INFINITY, |m, &x| m.min(x))
}

fn max(v: &[f64]) -> f64 {
    v.iter().fold(f64::NEG_INFINITY, |m, &x| m.max(x))
}

/// Every seed's coverage, mean error and inconsistent share, for `class` tracked by `config`
/// with `bias`, printed.
struct Seeds {
    coverage: Vec<f64>,
    error: Vec<f64>,
    inconsistent: Vec<f64>,
}

fn over_seeds(name: &str, class: Class, config: &TrackerConfig, bias: Bias) -> Seeds {
    let runs: Vec<Scored> = (0..SEEDS).map(|s| run(class, s, config, bias)).collect();
    let pick = |f: fn(&Scored) -> f64| runs.iter().map(f).collect::<Vec<f64>>();
    let seeds = Seeds {
        coverage: pick(|r| r.coverage),
        error: pick(|r| r.mean_error),
        inconsistent: pick(|r| r.inconsistent),
    };
    eprintln!(
        "{class:?} {name}: coverage {:.3} ({:.3}-{:.3}), error {:.2} m ({:.2}-{:.2}), \
         inconsistent {:.3} ({:.3}-{:.3})",
        mean(&seeds.coverage),
        min(&seeds.coverage),
        max(&seeds.coverage),
        mean(&seeds.error),
        min(&seeds.error),
        max(&seeds.error),
        mean(&seeds.inconsistent),
        min(&seeds.inconsistent),
        max(&seeds.inconsistent),
    );
    seeds
}

/// The bounds of a class, from the default filter's measured spreads over seeds 0..8.
struct Bounds {
    class: Class,
    /// Least mean coverage, and least of any seed.
    coverage: f64,
    seed_coverage: f64,
    /// Largest mean error (m), and largest of any seed.
    error: f64,
    seed_error: f64,
}

#[test]
fn the_default_filter_covers_animals_unlike_its_model_and_the_old_one_does_not() {
    // measured (default filter; old filter), three observers, seeds 0..8:
    // - transit: coverage 0.992 (0.965-1.000), error 7.88 m (6.5-9.8); old 0.440 (0.091-0.766),
    //   11.64 m (9.6-14.4)
    // - turn: 0.988 (0.972-1.000), 7.16 m (6.5-8.9); old 0.322 (0.130-0.590), 57.2 m (25-109)
    // - stop-and-go: 0.911 (0.841-0.986), 10.83 m (8.0-14.5); old 0.463 (0.226-0.587), 37.9 m
    //   (18-90)
    // - resting: 1.000 (1.000-1.000), 4.22 m (3.1-5.4); old 0.493 (0.140-0.812), 27.1 m (12-102)
    // The bounds leave each mean a tenth of coverage and a fifth of error, each seed a little
    // more; the old filter must trail by more than 0.3 of coverage.
    let bounds = [
        (Class::Transit, 0.90, 0.85, 9.5, 12.0),
        (Class::Turn, 0.90, 0.85, 8.5, 11.0),
        (Class::StopAndGo, 0.85, 0.75, 13.0, 17.5),
        (Class::Resting, 0.90, 0.85, 5.5, 7.0),
    ]
    .map(
        |(class, coverage, seed_coverage, error, seed_error)| Bounds {
            class,
            coverage,
            seed_coverage,
            error,
            seed_error,
        },
    );
    for b in bounds {
        let new = over_seeds("default", b.class, &TrackerConfig::default(), UNBIASED);
        let old = over_seeds("old", b.class, &old(), UNBIASED);
        let class = b.class;
        let (coverage, error) = (mean(&new.coverage), mean(&new.error));
        assert!(coverage >= b.coverage, "{class:?}: coverage {coverage}");
        let least = min(&new.coverage);
        assert!(
            least >= b.seed_coverage,
            "{class:?}: a seed's coverage {least}"
        );
        assert!(error <= b.error, "{class:?}: error {error} m");
        let most = max(&new.error);
        assert!(most <= b.seed_error, "{class:?}: a seed's error {most} m");
        let old_coverage = mean(&old.coverage);
        assert!(
            coverage > old_coverage + 0.3,
            "{class:?}: old {old_coverage}"
        );
        let old_error = mean(&old.error);
        assert!(error < 0.8 * old_error, "{class:?}: old {old_error} m");
    }
}

#[test]
fn on_the_old_filters_own_walk_the_default_filter_is_little_worse() {
    // measured, seeds 0..8: default coverage 0.988 (0.972-1.000), error 6.92 m (5.4-8.5); old
    // 0.951 (0.854-1.000), 6.40 m (4.9-8.2): the price of not knowing the walk, 8 % of error
    let new = over_seeds("default", Class::Walk, &TrackerConfig::default(), UNBIASED);
    let old = over_seeds("old", Class::Walk, &old(), UNBIASED);
    assert!(mean(&new.coverage) > 0.9, "{}", mean(&new.coverage));
    let (e, e_old) = (mean(&new.error), mean(&old.error));
    assert!(e < 1.15 * e_old, "{e} m vs {e_old} m");
}

#[test]
fn the_bearing_check_passes_matched_models_and_flags_mismatched_ones_and_biased_bearings() {
    // share of detections after 120 s called inconsistent, seeds 0..8 (measured):
    // matched: the old filter on its own walk 0.047, the still model on a resting animal
    // 0.019, the default filter on the walk 0.034 and at rest 0.038 (a 95 % two-sided check on
    // overlapping windows: about 5 % expected)
    let matched = [
        ("old", Class::Walk, old()),
        ("still", Class::Resting, still()),
        ("default", Class::Walk, TrackerConfig::default()),
        ("default", Class::Resting, TrackerConfig::default()),
    ];
    for (name, class, config) in matched {
        let s = over_seeds(name, class, &config, UNBIASED);
        let share = mean(&s.inconsistent);
        assert!(share < 0.1, "{name} on {class:?}: {share}");
    }
    // mismatched: the still model on a transit 0.992 and on the walk 0.965, the old walk on a
    // steady turn 0.706 (seeds 0.45-0.93)
    let mismatched = [
        ("still", Class::Transit, still(), 0.8),
        ("still", Class::Walk, still(), 0.8),
        ("old", Class::Turn, old(), 0.5),
    ];
    for (name, class, config, least) in mismatched {
        let s = over_seeds(name, class, &config, UNBIASED);
        let share = mean(&s.inconsistent);
        assert!(share > least, "{name} on {class:?}: {share}");
    }
    // biased bearings (0.6 rad on every signed bearing), the default filter: on the walk 0.736,
    // at rest 0.628; the old filter on its walk 0.820
    let biased = Bias {
        rad: 0.6,
        from: 0.0,
        to: f64::INFINITY,
    };
    let cases = [
        ("default", Class::Walk, TrackerConfig::default()),
        ("default", Class::Resting, TrackerConfig::default()),
        ("old", Class::Walk, old()),
    ];
    for (name, class, config) in cases {
        let s = over_seeds(name, class, &config, biased);
        let share = mean(&s.inconsistent);
        assert!(share > 0.5, "biased, {name} on {class:?}: {share}");
    }
}

/// The trace's factors from `a` to `b` (s).
fn factors(trace: &[(f64, f64)], a: f64, b: f64) -> Vec<f64> {
    let within = trace.iter().filter(|(t, _)| (a..b).contains(t));
    within.map(|&(_, f)| f).collect()
}

#[test]
fn the_inflation_grows_while_the_bearings_disagree_and_decays_once_they_agree() {
    // bearings biased by 0.8 rad from 200 to 300 s, on a resting animal and on the walk.
    // Measured, seeds 0..8 of each: mean factor 1.00-1.16 over 100-200 s (at most 1.71), the
    // bound 3 reached in every run by 300 s, back under 1.3 within 19-60 s of the bias's end,
    // mean 1.02-1.08 over 500-600 s
    let bias = Bias {
        rad: 0.8,
        from: 200.0,
        to: 300.0,
    };
    let bound = InflationConfig::default().max;
    for class in [Class::Resting, Class::Walk] {
        for seed in 0..SEEDS {
            let s = run(class, seed, &TrackerConfig::default(), bias);
            let trace = &s.inflation;
            let before = factors(trace, 100.0, 200.0);
            let during = factors(trace, 200.0, 300.0);
            let after = factors(trace, 500.0, 600.0);
            let back = trace.iter().find(|&&(t, f)| t >= 300.0 && f < 1.3);
            let back_s = back.map_or(f64::INFINITY, |&(t, _)| t - 300.0);
            eprintln!(
                "{class:?} seed {seed}: before {:.2} (max {:.2}), during max {:.2}, \
                 under 1.3 {back_s:.0} s after, after {:.2} (max {:.2})",
                mean(&before),
                max(&before),
                max(&during),
                mean(&after),
                max(&after)
            );
            let case = format!("{class:?} seed {seed}");
            // ln of the factor is clamped to [0, ln 3]: exp of it within round-off of the bound
            assert!(
                trace
                    .iter()
                    .all(|&(_, f)| (1.0..=bound + 1e-12).contains(&f)),
                "{case}"
            );
            assert!(mean(&before) < 1.25, "{case}: before {}", mean(&before));
            assert!(
                max(&during) > 0.95 * bound,
                "{case}: during {}",
                max(&during)
            );
            assert!(back_s < 90.0, "{case}: {back_s} s to decay");
            assert!(mean(&after) < 1.15, "{case}: after {}", mean(&after));
        }
    }
}
