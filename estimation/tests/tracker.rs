//! The bearing-only particle filter: its likelihood, convergence, order independence, the lost
//! conditions, config validation, resampling, the pose history, and the 1 vs 3 observer scenario.

use std::f64::consts::{FRAC_PI_2, PI};

use estimation::heading::wrap_pi;
use estimation::tracker::{
    detection_likelihood, relative_bearing, unsigned_bearing_density, Detection, DetectionField,
    InflationConfig, LostReason, MotionModel, ObserverPose, Outcome, PoseHistory, PoseRejected,
    Refused, RegimesConfig, Tracker, TrackerConfig, TrackerConfigError, TrackerInit, TrackerStatus,
    NIS_WINDOW_MAX,
};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn pose(x: f64, y: f64, yaw: f64) -> ObserverPose {
    ObserverPose { x, y, yaw }
}

/// A receiver like the paper's: Gaussian bearing noise, unsigned, quantised to 10 degrees.
fn noisy_bearing(rng: &mut ChaCha8Rng, observer: &ObserverPose, x: f64, y: f64, sigma: f64) -> f64 {
    let n: f64 = rng.sample(StandardNormal);
    let b = wrap_pi(relative_bearing(observer, x, y) + sigma * n).abs();
    let step = 10f64.to_radians();
    ((b / step).round() * step).min(PI)
}

fn det(
    t: f64,
    vehicle: u32,
    observer: ObserverPose,
    bearing: f64,
    range: Option<f64>,
) -> Detection {
    Detection {
        t,
        vehicle,
        observer,
        bearing,
        range,
    }
}

fn dist(a: [f64; 2], x: f64, y: f64) -> f64 {
    (a[0] - x).hypot(a[1] - y)
}

// ---------------------------------------------------------------------------------------------
// Likelihood

#[test]
fn the_unsigned_bearing_likelihood_cannot_tell_the_mirror_images_apart() {
    let sigma = 0.5;
    for b in [0.0, 0.3, FRAC_PI_2, 2.5, PI] {
        for phi in [-3.0, -1.2, -0.1, 0.0, 0.7, 2.0, PI] {
            let p = unsigned_bearing_density(b, phi, sigma);
            let q = unsigned_bearing_density(b, -phi, sigma);
            assert!(
                (p - q).abs() <= 1e-12 * p.max(1e-300),
                "b {b} phi {phi}: {p} vs {q}"
            );
        }
        // the density peaks at phi = +-b
        let peak = unsigned_bearing_density(b, b, sigma);
        let off = unsigned_bearing_density(b, wrap_pi(b + 1.0), sigma);
        assert!(peak > off, "b {b}");
    }
    // it integrates to about 1 over [0, pi] for any tag direction (sigma well below pi)
    for phi in [0.0, 1.0, 2.0, 3.0] {
        let n = 20_000;
        let h = PI / n as f64;
        let integral: f64 = (0..n)
            .map(|i| unsigned_bearing_density((i as f64 + 0.5) * h, phi, 0.3) * h)
            .sum();
        assert!((integral - 1.0).abs() < 1e-3, "phi {phi}: {integral}");
    }
    // through the filter's model: mirror points across the observer's axis weigh the same
    let config = TrackerConfig::default();
    let o = pose(3.0, -2.0, 0.4);
    let d = det(0.0, 1, o, 1.0, None);
    let (s, c) = o.yaw.sin_cos();
    for (along, across) in [(10.0, 5.0), (-4.0, 20.0), (30.0, 0.5)] {
        let left = (o.x + along * c - across * s, o.y + along * s + across * c);
        let right = (o.x + along * c + across * s, o.y + along * s - across * c);
        let l = detection_likelihood(&config, &d, left.0, left.1);
        let r = detection_likelihood(&config, &d, right.0, right.1);
        assert!((l - r).abs() <= 1e-5 * l, "{l} vs {r}");
    }
}

#[test]
fn the_outlier_floor_keeps_every_likelihood_positive_and_the_range_sharpens_it() {
    let config = TrackerConfig::default();
    let o = pose(0.0, 0.0, 0.0);
    let bearing_only = det(0.0, 1, o, 0.0, None);
    let ranged = det(0.0, 1, o, FRAC_PI_2, Some(50.0));
    // the floor: the outlier probability over the bearing's [0, pi]; straight behind a tag
    // reported dead ahead is 2 pi sigma away from both modes
    let behind = detection_likelihood(&config, &bearing_only, -50.0, 0.0);
    assert!(behind > 0.0);
    let floor = config.outlier_probability / PI;
    assert!(
        behind >= floor && behind < 1.001 * floor,
        "{behind} vs {floor}"
    );
    // the range term: on the ring vs 30 m (10 sigma) off it, on the same bearing
    let on_ring = detection_likelihood(&config, &ranged, 0.0, 50.0);
    let off_ring = detection_likelihood(&config, &ranged, 0.0, 80.0);
    assert!(on_ring > 100.0 * off_ring, "{on_ring} vs {off_ring}");
    assert!(off_ring > 0.0);
}

// ---------------------------------------------------------------------------------------------
// Convergence

/// A stationary tag at (15, 10); one observer on a 40 m circle about the origin at 1.5 m/s; a
/// detection every 10 s for 600 s. The filter is told the tag barely moves (the random walk,
/// speeds up to 0.1 m/s): with the default 0.6 m/s animal one observer cannot pin a tag down,
/// since it may have swum 40 m while the observer moves far enough to triangulate (final errors
/// 20-50 m).
/// Returns the final error (m) and the estimate's RMS radius (m).
fn stationary_run(seed: u64) -> (f64, f64) {
    let (tx, ty) = (15.0, 10.0);
    let config = TrackerConfig {
        seed,
        motion: MotionModel::RandomWalk,
        min_speed: 0.0,
        max_speed: 0.1,
        cruise_speed: 0.0,
        init_speed_sigma: 0.05,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1000 + seed);
    let omega: f64 = 1.5 / 40.0;
    let mut t: f64 = 0.0;
    while t <= 600.0 {
        let a = omega * t;
        let o = pose(40.0 * a.cos(), 40.0 * a.sin(), a + FRAC_PI_2);
        let b = noisy_bearing(&mut rng, &o, tx, ty, 0.5);
        tracker.update(det(t, 1, o, b, None)).unwrap();
        t += 10.0;
    }
    let e = tracker.estimate_at(600.0).unwrap();
    let spread = (e.covariance[0][0] + e.covariance[1][1]).sqrt();
    (dist(e.mean, tx, ty), spread)
}

#[test]
fn a_stationary_tag_seen_by_one_moving_observer_converges() {
    let mut errors = Vec::new();
    for seed in 0..5 {
        let (err, spread) = stationary_run(seed);
        eprintln!("stationary seed {seed}: error {err:.2} m, rms radius {spread:.2} m");
        errors.push(err);
        // measured over seeds 0..5: final errors 1.5-7.6 m, RMS radius 9.5-11.7 m with the
        // interleaved stream (2.2-7.5 m, 9.2-12.0 m with one generator); it starts at about
        // 200 m: the two wedges out to 300 m
        assert!(err < 15.0, "seed {seed}: {err} m");
        assert!(spread < 20.0, "seed {seed}: rms radius {spread} m");
    }
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    // measured: mean 5.5 m (5.3 m with one generator)
    assert!(mean < 10.0, "mean {mean} m");
}

// ---------------------------------------------------------------------------------------------
// The 1 vs 3 observer scenario (closed-loop-free: the observers circle the true animal)

/// The animal: 0.5 m/s along a gentle curve (turning 0.004 rad/s) from the origin.
fn animal(t: f64) -> (f64, f64) {
    let (v, w) = (0.5, 0.004);
    ((v / w) * (w * t).sin(), (v / w) * (1.0 - (w * t).cos()))
}

/// Mean error (m) of the estimate at each detection after the first 120 s, over 600 s, with
/// `observers` vehicles evenly spaced on a 20 m circle about the true animal (1.5 m/s), each
/// with a detection every 10 s (+-2 s jitter).
fn scenario(observers: u32, seed: u64, base: &TrackerConfig) -> f64 {
    let config = TrackerConfig {
        seed,
        ..base.clone()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5000 + seed);
    let radius = 20.0;
    let omega = 1.5 / radius;
    // each observer's next detection time, staggered
    let mut next: Vec<f64> = (0..observers)
        .map(|k| 10.0 * k as f64 / observers as f64)
        .collect();
    let (mut sum, mut count) = (0.0, 0);
    loop {
        let (k, &t) = next
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))
            .unwrap();
        if t > 600.0 {
            break;
        }
        let (ax, ay) = animal(t);
        let phase = omega * t + 2.0 * PI * k as f64 / observers as f64;
        let o = pose(
            ax + radius * phase.cos(),
            ay + radius * phase.sin(),
            phase + FRAC_PI_2,
        );
        let b = noisy_bearing(&mut rng, &o, ax, ay, 0.5);
        tracker.update(det(t, k as u32, o, b, None)).unwrap();
        if t >= 120.0 {
            let e = tracker.estimate_at(t).unwrap();
            sum += dist(e.mean, ax, ay);
            count += 1;
        }
        next[k] = t + 10.0 + rng.random_range(-2.0..2.0);
    }
    sum / count as f64
}

const SCENARIO_SEEDS: u64 = 4;

/// Each seed's mean error with 1 and with 3 observers, printed; their means.
fn one_and_three(name: &str, config: &TrackerConfig) -> (f64, f64) {
    let seeds = 0..SCENARIO_SEEDS;
    let one: Vec<f64> = seeds.clone().map(|s| scenario(1, s, config)).collect();
    let three: Vec<f64> = seeds.map(|s| scenario(3, s, config)).collect();
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let (m1, m3) = (mean(&one), mean(&three));
    eprintln!(
        "{name}: 1 observer {one:.2?}, 3 observers {three:.2?}; mean error: 1 observer {m1:.2} m, \
         3 observers {m3:.2} m, ratio {:.2}",
        m1 / m3
    );
    (m1, m3)
}

#[test]
fn three_observers_track_the_animal_better_than_one() {
    // The old filter (the single random walk, which this animal matches): measured over seeds
    // 0..4 with the interleaved stream: one observer 11.9-31.4 m (mean 22.8), three 4.2-5.9 m
    // (mean 5.09), ratio 4.5. With one generator: seeds 0..4, one 12.1-27.9 m (mean 21.0),
    // three 4.1-6.2 m (mean 5.25), ratio 4.0; over seeds 0..12: one 7.4-53.1 m (mean 24.1),
    // three 4.1-6.9 m (mean 5.8), ratio 4.2 (before the regularised resampling and the
    // animal-matched motion noise: three 5.6-7.6 m, mean 6.6).
    let old = TrackerConfig {
        motion: MotionModel::RandomWalk,
        inflation: InflationConfig {
            max: 1.0,
            ..InflationConfig::default()
        },
        ..TrackerConfig::default()
    };
    let (m1, m3) = one_and_three("old", &old);
    assert!(m3 < m1, "3 observers {m3} m vs 1 observer {m1} m");
    assert!(m1 / m3 > 3.0, "ratio {}", m1 / m3);
    assert!(m3 < 6.5, "3 observers {m3} m");
    // The default filter (regimes, inflation), told nothing of this walk: seeds 0..4, one
    // 15.2-30.8 m (mean 24.1), three 5.7-7.8 m (mean 6.70), ratio 3.6 (over seeds 0..8: three
    // 6.68 m against the old filter's 5.58, one 30.9 m against 26.6: the price of a broader
    // motion prior on the animal the old one was made for).
    let (m1, m3) = one_and_three("default", &TrackerConfig::default());
    assert!(m3 < m1, "3 observers {m3} m vs 1 observer {m1} m");
    assert!(m1 / m3 > 2.5, "ratio {}", m1 / m3);
    assert!(m3 < 7.5, "3 observers {m3} m");
}

// ---------------------------------------------------------------------------------------------
// Late and out-of-order detections

/// 200 s of detections of the curving animal by three observers on a 20 m circle about it, each
/// roughly every 10 s, some with a range.
fn fleet_detections(seed: u64) -> Vec<Detection> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for k in 0..3u32 {
        let mut t = 3.0 * k as f64;
        while t < 200.0 {
            let (ax, ay) = animal(t);
            let phase = 0.075 * t + 2.0 * PI * k as f64 / 3.0;
            let o = pose(
                ax + 20.0 * phase.cos(),
                ay + 20.0 * phase.sin(),
                phase + FRAC_PI_2,
            );
            let b = noisy_bearing(&mut rng, &o, ax, ay, 0.5);
            let range = (rng.random::<f64>() < 0.3).then(|| 20.0 + 3.0 * rng.random::<f64>());
            out.push(det(t, k, o, b, range));
            t += rng.random_range(5.0..15.0);
        }
    }
    out
}

fn bits(tracker: &Tracker) -> Vec<[u64; 7]> {
    tracker
        .particles()
        .iter()
        .map(|p| {
            let regime = p.regime.index() as f64;
            [p.x, p.y, p.heading, p.speed, p.weight, regime, p.turn_rate].map(f64::to_bits)
        })
        .collect()
}

#[test]
fn the_same_detections_give_the_same_particles_in_any_arrival_order() {
    let config = TrackerConfig {
        particles: 500,
        seed: 7,
        ..TrackerConfig::default()
    };
    let mut dets = fleet_detections(3);
    dets.sort_by(|a, b| a.apply_order(b));
    let mut in_order = Tracker::new(config.clone()).unwrap();
    for d in &dets {
        in_order.update(*d).unwrap();
    }
    let reference = bits(&in_order);
    assert_eq!(reference.len(), 500);
    for shuffle in 0..5u64 {
        // each arrives up to 40 s late (the history keeps 60 s): out of order across vehicles
        let mut rng = ChaCha8Rng::seed_from_u64(100 + shuffle);
        let mut arrivals: Vec<(f64, Detection)> = dets
            .iter()
            .map(|d| (d.t + rng.random_range(0.0..40.0), *d))
            .collect();
        arrivals.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut tracker = Tracker::new(config.clone()).unwrap();
        let mut replayed = 0;
        for (_, d) in &arrivals {
            replayed += tracker.update(*d).unwrap().replayed;
        }
        assert!(replayed > 0, "shuffle {shuffle} was in order");
        assert!(bits(&tracker) == reference, "shuffle {shuffle} differs");
        // the estimate, with the consistency window and the inflation
        assert_eq!(tracker.estimate_at(210.0), in_order.estimate_at(210.0));
    }
}

#[test]
fn a_detection_older_than_the_history_is_refused_with_how_late_it_is() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let o = pose(0.0, 0.0, 0.0);
    tracker.update(det(40.0, 1, o, 1.0, None)).unwrap();
    tracker.update(det(100.0, 1, o, 1.0, None)).unwrap();
    // 59 s late is inside the 60 s history
    let ok = tracker.update(det(41.0, 2, o, 1.2, None)).unwrap();
    assert_eq!(ok.replayed, 1);
    let refused = tracker.update(det(30.0, 2, o, 1.0, None)).unwrap_err();
    assert_eq!(
        refused,
        Refused::TooLate {
            t: 30.0,
            newest_s: 100.0,
            late_by_s: 70.0,
            limit_s: 60.0
        }
    );
    let text = refused.to_string();
    assert!(
        text.contains("70.000 s behind") && text.contains("60.000 s"),
        "{text}"
    );
    // the same detection twice (a peer's relayed again) is applied once
    assert_eq!(
        tracker.update(det(100.0, 1, o, 1.0, None)),
        Err(Refused::Duplicate {
            t: 100.0,
            vehicle: 1
        })
    );
}

#[test]
fn the_history_keeps_at_most_history_len_snapshots() {
    let config = TrackerConfig {
        particles: 50,
        history_len: 4,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let o = pose(0.0, 0.0, 0.0);
    for k in 0..10 {
        tracker.update(det(k as f64, 1, o, 1.0, None)).unwrap();
        assert!(tracker.snapshots() <= 4);
    }
    // snapshots after t = 6..=9 are kept, t = 5 was folded into the base: t = 4.5 is refused
    // though within the 60 s history, t = 5.5 is still applied
    match tracker.update(det(4.5, 2, o, 1.0, None)) {
        Err(Refused::TooLate {
            late_by_s, limit_s, ..
        }) => {
            assert_eq!(late_by_s, 4.5);
            assert_eq!(limit_s, 4.0);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        tracker.update(det(5.5, 2, o, 1.0, None)).unwrap().replayed,
        4
    );
}

#[test]
fn invalid_detections_are_refused_with_the_field() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let o = pose(0.0, 0.0, 0.0);
    let cases = [
        (
            det(f64::NAN, 1, o, 1.0, None),
            Refused::NonFinite {
                field: DetectionField::T,
            },
        ),
        (
            det(0.0, 1, pose(f64::INFINITY, 0.0, 0.0), 1.0, None),
            Refused::NonFinite {
                field: DetectionField::ObserverX,
            },
        ),
        (
            det(0.0, 1, pose(0.0, 0.0, f64::NAN), 1.0, None),
            Refused::NonFinite {
                field: DetectionField::ObserverYaw,
            },
        ),
        (
            det(0.0, 1, o, 4.0, None),
            Refused::BearingOutOfRange { bearing: 4.0 },
        ),
        (
            det(0.0, 1, o, -0.5, None),
            Refused::BearingOutOfRange { bearing: -0.5 },
        ),
        (
            det(0.0, 1, o, 1.0, Some(-2.0)),
            Refused::NegativeRange { range: -2.0 },
        ),
        (
            det(0.0, 1, o, 1.0, Some(f64::NAN)),
            Refused::NonFinite {
                field: DetectionField::Range,
            },
        ),
    ];
    for (d, expected) in cases {
        assert_eq!(tracker.update(d), Err(expected));
    }
    assert_eq!(tracker.status(0.0), TrackerStatus::Waiting);
}

// ---------------------------------------------------------------------------------------------
// Lost conditions

#[test]
fn no_detection_for_lost_after_s_is_lost_and_the_next_one_reinitialises() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    assert_eq!(tracker.status(0.0), TrackerStatus::Waiting);
    assert!(tracker.estimate_at(0.0).is_none());
    let o = pose(0.0, 0.0, 0.0);
    assert_eq!(
        tracker.update(det(10.0, 1, o, 1.0, None)).unwrap().outcome,
        Outcome::Initialised
    );
    assert_eq!(tracker.status(129.0), TrackerStatus::Tracking);
    assert_eq!(
        tracker.status(131.0),
        TrackerStatus::Lost {
            reason: LostReason::NoDetection { since_s: 121.0 }
        }
    );
    let applied = tracker.update(det(140.0, 1, o, 1.0, None)).unwrap();
    assert_eq!(
        applied.outcome,
        Outcome::Reinitialised {
            reason: LostReason::NoDetection { since_s: 130.0 }
        }
    );
    assert_eq!(tracker.status(140.0), TrackerStatus::Tracking);
}

#[test]
fn detections_no_particle_fits_collapse_the_filter_which_restarts_from_the_last() {
    let config = TrackerConfig {
        particles: 1000,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    // a tag 50 m east of an observer heading north (relative bearing 90 degrees), with ranges
    for k in 0..5 {
        let o = pose(0.0, k as f64, FRAC_PI_2);
        let applied = tracker
            .update(det(2.0 * k as f64, 1, o, FRAC_PI_2, Some(50.0)))
            .unwrap();
        assert!(
            !matches!(applied.outcome, Outcome::Reinitialised { .. }),
            "{applied:?}"
        );
    }
    assert_eq!(tracker.status(8.0), TrackerStatus::Tracking);
    // then ranges of 250 m: 60 range sigmas from every particle; the first two are taken as
    // false detections (the cloud only predicted), the third collapses the filter
    for (k, t) in [9.0, 9.5].into_iter().enumerate() {
        let far = det(t, 1, pose(0.0, 5.0, FRAC_PI_2), FRAC_PI_2, Some(250.0));
        let weights = |t: &Tracker| t.particles().iter().map(|p| p.weight).collect::<Vec<_>>();
        let before = weights(&tracker);
        let applied = tracker.update(far).unwrap();
        let Outcome::Outlier { misses, .. } = applied.outcome else {
            panic!("{applied:?}");
        };
        assert_eq!(misses, k as u32 + 1);
        assert_eq!(tracker.status(t), TrackerStatus::Tracking);
        // only predicted: the weights are those before it
        assert_eq!(weights(&tracker), before);
    }
    let far = det(10.0, 1, pose(0.0, 5.0, FRAC_PI_2), FRAC_PI_2, Some(250.0));
    let applied = tracker.update(far).unwrap();
    let Outcome::Reinitialised {
        reason: LostReason::EssCollapse { ess },
    } = applied.outcome
    else {
        panic!("{applied:?}");
    };
    assert!(ess < 5.0, "inlier ess {ess}");
    assert_eq!(
        tracker.status(10.0),
        TrackerStatus::Lost {
            reason: LostReason::EssCollapse { ess }
        }
    );
    // the new cloud is the 250 m ring's two mirror arcs
    let e = tracker.estimate_at(10.0).unwrap();
    let r = tracker
        .particles()
        .iter()
        .map(|p| p.x.hypot(p.y - 5.0))
        .sum::<f64>()
        / 1000.0;
    assert!((r - 250.0).abs() < 2.0, "mean range {r}");
    assert!(
        e.mean[0].abs() < 25.0,
        "mirror arcs east and west: mean {:?}",
        e.mean
    );
    // a detection that fits the new cloud: tracking again
    let next = det(12.0, 1, pose(0.0, 6.0, FRAC_PI_2), FRAC_PI_2, Some(250.0));
    assert!(matches!(
        tracker.update(next).unwrap().outcome,
        Outcome::Updated { .. }
    ));
    assert_eq!(tracker.status(12.0), TrackerStatus::Tracking);
}

// ---------------------------------------------------------------------------------------------
// Config

#[test]
fn config_errors_carry_the_numbers() {
    let base = TrackerConfig::default();
    assert_eq!(base.validate(), Ok(()));
    let e = TrackerConfig {
        particles: 5,
        ..base.clone()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        e,
        TrackerConfigError::Particles {
            value: 5,
            min: 10,
            max: 100_000
        }
    );
    assert!(
        e.to_string().contains("5") && e.to_string().contains("10..=100000"),
        "{e}"
    );
    assert!(matches!(
        TrackerConfig {
            particles: 100_001,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::Particles { value: 100_001, .. })
    ));
    let e = TrackerConfig {
        bearing_sigma: -1.0,
        ..base.clone()
    }
    .validate()
    .unwrap_err();
    assert_eq!(
        e,
        TrackerConfigError::OutOfRange {
            key: "bearing_sigma",
            value: -1.0,
            min: 1e-3,
            max: 3.0
        }
    );
    assert!(
        e.to_string().contains("bearing_sigma") && e.to_string().contains("-1"),
        "{e}"
    );
    match (TrackerConfig {
        lost_after_s: f64::NAN,
        ..base.clone()
    })
    .validate()
    {
        Err(TrackerConfigError::OutOfRange {
            key: "lost_after_s",
            value,
            ..
        }) => {
            assert!(value.is_nan())
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        TrackerConfig {
            ess_threshold: 1.5,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::OutOfRange {
            key: "ess_threshold",
            value: 1.5,
            min: 0.0,
            max: 1.0
        })
    );
    assert_eq!(
        TrackerConfig {
            min_speed: 2.0,
            max_speed: 1.0,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::SpeedBounds { min: 2.0, max: 1.0 })
    );
    assert_eq!(
        TrackerConfig {
            cruise_speed: 3.0,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::Cruise {
            cruise: 3.0,
            min: 0.2,
            max: 1.2
        })
    );
    assert_eq!(
        TrackerConfig {
            history_len: 0,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::HistoryLen {
            value: 0,
            max: 6666,
            particles: 1500
        })
    );
    let boxed = TrackerInit::Box {
        min: [10.0, 0.0],
        max: [5.0, 1.0],
    };
    assert_eq!(
        TrackerConfig {
            init: boxed,
            ..base.clone()
        }
        .validate(),
        Err(TrackerConfigError::EmptyBox {
            min: [10.0, 0.0],
            max: [5.0, 1.0]
        })
    );
    assert!(Tracker::new(TrackerConfig {
        particles: 0,
        ..base
    })
    .is_err());
}

#[test]
fn the_config_reads_from_toml_with_defaults_and_refuses_unknown_keys() {
    let c: TrackerConfig = toml::from_str("").unwrap();
    assert_eq!(c, TrackerConfig::default());
    assert_eq!(c.particles, 1500);
    assert_eq!(c.bearing_sigma, 0.5);
    assert_eq!(c.lost_after_s, 120.0);
    assert_eq!(c.history_s, 60.0);
    let c: TrackerConfig = toml::from_str(
        "particles = 900\ninit = { box = { min = [-50.0, -20.0], max = [50.0, 80.0] } }",
    )
    .unwrap();
    assert_eq!(c.particles, 900);
    assert_eq!(
        c.init,
        TrackerInit::Box {
            min: [-50.0, -20.0],
            max: [50.0, 80.0]
        }
    );
    let c: TrackerConfig = toml::from_str("init = \"detections\"").unwrap();
    assert_eq!(c.init, TrackerInit::Detections);
    let e = toml::from_str::<TrackerConfig>("particle = 900").unwrap_err();
    assert!(e.to_string().contains("particle"), "{e}");
    assert!(toml::from_str::<TrackerConfig>(
        "init = { box = { min = [0.0, 0.0], max = [1.0, 1.0], z = 1 } }"
    )
    .is_err());
}

#[test]
fn the_motion_config_reads_from_toml_and_old_random_walk_configs_still_parse() {
    // a config of before issue 25 (configs/track-three-vehicles.toml): it tunes the random walk,
    // names no motion, and keeps the walk it meant
    let old = "particles = 2000\nbearing_sigma = 0.3\ncruise_speed = 0.25\nmin_speed = 0.05\n\
               max_speed = 0.6";
    let c: TrackerConfig = toml::from_str(old).unwrap();
    assert_eq!(c.motion, MotionModel::RandomWalk);
    assert_eq!(
        (c.cruise_speed, c.min_speed, c.max_speed),
        (0.25, 0.05, 0.6)
    );
    assert_eq!((c.speed_bound(), c.speed_sigma), (0.6, 0.02));
    assert_eq!(c.validate(), Ok(()));
    // any one of the walk's keys is enough; naming the motion decides
    let c: TrackerConfig = toml::from_str("speed_reversion_s = 30.0").unwrap();
    assert_eq!(c.motion, MotionModel::RandomWalk);
    let c: TrackerConfig = toml::from_str(&format!("motion = \"regimes\"\n{old}")).unwrap();
    assert_eq!(
        (c.motion, c.cruise_speed, c.speed_bound()),
        (MotionModel::Regimes, 0.25, 1.5)
    );
    let c: TrackerConfig = toml::from_str("particles = 900\nbearing_sigma = 0.3").unwrap();
    assert_eq!(c.motion, MotionModel::Regimes);
    // what a config writes reads back as itself, the motion named
    for motion in [MotionModel::Regimes, MotionModel::RandomWalk] {
        let c = TrackerConfig {
            motion,
            cruise_speed: 0.3,
            ..TrackerConfig::default()
        };
        let text = toml::to_string(&c).unwrap();
        assert_eq!(toml::from_str::<TrackerConfig>(&text).unwrap(), c, "{text}");
    }
    // the regimes, the inflation and the check, each table optional and each key in it
    let c: TrackerConfig = toml::from_str(
        "[regimes]\nmax_speed = 2.0\n\
         [regimes.fast]\nspeed = 1.4\nspeed_sigma = 0.05\nspeed_reversion_s = 20.0\n\
         heading_sigma = 0.02\n\
         [inflation]\nmax = 1.0\n\
         [consistency]\nwindow = 30\nconfidence = 0.99",
    )
    .unwrap();
    assert_eq!(c.regimes.max_speed, 2.0);
    assert_eq!(c.regimes.fast.speed, 1.4);
    assert_eq!(c.regimes.cruising, RegimesConfig::default().cruising);
    assert_eq!(c.regimes.switching, RegimesConfig::default().switching);
    assert_eq!((c.inflation.max, c.inflation.gain), (1.0, 0.1));
    assert_eq!((c.consistency.window, c.consistency.confidence), (30, 0.99));
    assert_eq!(c.validate(), Ok(()));
    // a regime's table gives all four keys; unknown keys are refused at every level
    let e = toml::from_str::<TrackerConfig>("[regimes.fast]\nspeed = 1.4").unwrap_err();
    assert!(e.to_string().contains("speed_sigma"), "{e}");
    for bad in [
        "[regimes]\nmax_sped = 2.0",
        "[inflation]\nmaximum = 2.0",
        "[consistency]\nwindows = 3",
        "motion = \"kalman\"",
    ] {
        assert!(toml::from_str::<TrackerConfig>(bad).is_err(), "{bad}");
    }
}

#[test]
fn motion_config_errors_carry_the_numbers() {
    let base = TrackerConfig::default();
    let mut c = base.clone();
    c.regimes.switching[2] = [0.25, 0.25, 0.5, 0.25];
    let e = c.validate().unwrap_err();
    assert_eq!(e, TrackerConfigError::SwitchingRow { row: 2, sum: 1.25 });
    assert!(
        e.to_string().contains("row 2") && e.to_string().contains("1.2"),
        "{e}"
    );
    let mut c = base.clone();
    c.regimes.fast.speed = 1.6;
    assert_eq!(
        c.validate(),
        Err(TrackerConfigError::OutOfRange {
            key: "regimes.fast.speed",
            value: 1.6,
            min: 0.0,
            max: 1.5
        })
    );
    let mut c = base.clone();
    c.inflation.max = 0.5;
    assert!(matches!(
        c.validate(),
        Err(TrackerConfigError::OutOfRange {
            key: "inflation.max",
            ..
        })
    ));
    for window in [0, 4, NIS_WINDOW_MAX + 1] {
        let mut c = base.clone();
        c.consistency.window = window;
        assert_eq!(
            c.validate(),
            Err(TrackerConfigError::Window {
                value: window,
                min_bearings: 5,
                max: NIS_WINDOW_MAX
            }),
            "{window}"
        );
    }
    let mut c = base;
    c.consistency.confidence = 1.0;
    assert!(matches!(
        c.validate(),
        Err(TrackerConfigError::OutOfRange {
            key: "consistency.confidence",
            ..
        })
    ));
}

#[test]
fn a_box_init_spreads_the_particles_in_the_box_and_weighs_the_first_detection() {
    let config = TrackerConfig {
        particles: 2000,
        init: TrackerInit::Box {
            min: [-100.0, -100.0],
            max: [100.0, 100.0],
        },
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    // observer at the origin heading east, tag dead ahead (bearing 0): the west half loses weight
    let applied = tracker
        .update(det(0.0, 1, pose(0.0, 0.0, 0.0), 0.0, None))
        .unwrap();
    assert_eq!(applied.outcome, Outcome::Initialised);
    let ps = tracker.particles();
    assert!(ps.iter().all(|p| p.x.abs() <= 100.0 && p.y.abs() <= 100.0));
    let east: f64 = ps.iter().filter(|p| p.x > 0.0).map(|p| p.weight).sum();
    assert!(east > 0.8, "weight east {east}");
}

#[test]
fn the_box_is_the_first_prior_only_a_reinitialisation_starts_from_the_detection() {
    // The release area at the origin; 130 s later the tag is heard from an observer 500 m east,
    // whose wedge (out to 300 m) cannot reach the box.
    let config = TrackerConfig {
        particles: 500,
        init: TrackerInit::Box {
            min: [-20.0, -20.0],
            max: [20.0, 20.0],
        },
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let first = tracker.update(det(10.0, 1, pose(30.0, 0.0, PI), 0.0, None));
    assert_eq!(first.unwrap().outcome, Outcome::Initialised);
    assert!(tracker.particles().iter().all(|p| p.x.abs() <= 20.0));
    let far = pose(500.0, 0.0, 0.0);
    let again = tracker.update(det(140.0, 1, far, 1.0, None)).unwrap();
    assert!(
        matches!(again.outcome, Outcome::Reinitialised { .. }),
        "{again:?}"
    );
    let nearest = tracker
        .particles()
        .iter()
        .map(|p| (p.x - 500.0).hypot(p.y))
        .fold(f64::INFINITY, f64::min);
    let farthest = tracker
        .particles()
        .iter()
        .map(|p| (p.x - 500.0).hypot(p.y))
        .fold(0.0, f64::max);
    assert!(
        farthest <= 300.0 + 1e-9,
        "the wedge ends at max_range_m: {farthest}"
    );
    assert!(
        nearest < 50.0,
        "the wedge starts at the observer: {nearest}"
    );
}

// ---------------------------------------------------------------------------------------------
// Resampling and outputs

#[test]
fn resampling_keeps_n_particles_with_equal_weights() {
    let config = TrackerConfig {
        particles: 300,
        ess_threshold: 1.0,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    let dets = fleet_detections(9);
    let mut sorted = dets.clone();
    sorted.sort_by(|a, b| a.apply_order(b));
    let mut resampled = 0;
    for d in sorted {
        if let Outcome::Updated {
            resampled: true, ..
        } = tracker.update(d).unwrap().outcome
        {
            resampled += 1;
            assert!(tracker.particles().iter().all(|p| p.weight == 1.0 / 300.0));
        }
        assert_eq!(tracker.particles().len(), 300);
        let total: f64 = tracker.particles().iter().map(|p| p.weight).sum();
        assert!((total - 1.0).abs() < 1e-9, "{total}");
        // the regimes' speeds are within [0, regimes.max_speed]
        let bound = tracker.config().speed_bound();
        assert!(tracker
            .particles()
            .iter()
            .all(|p| p.speed >= 0.0 && p.speed <= bound && p.heading.abs() <= PI));
    }
    assert!(resampled > 20, "{resampled} resamples");
}

#[test]
fn particles_at_dead_reckons_and_downsample_is_deterministic() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    for d in fleet_detections(4).iter().filter(|d| d.t < 60.0) {
        let _ = tracker.update(*d);
    }
    let t0 = tracker.time().unwrap();
    let now = t0 + 7.5;
    let ahead = tracker.particles_at(now);
    for (p, q) in tracker.particles().iter().zip(&ahead) {
        assert!((q.x - (p.x + p.speed * p.heading.cos() * 7.5)).abs() < 1e-9);
        assert!((q.y - (p.y + p.speed * p.heading.sin() * 7.5)).abs() < 1e-9);
        assert_eq!(
            (q.heading, q.speed, q.weight),
            (p.heading, p.speed, p.weight)
        );
    }
    let e = tracker.estimate_at(now).unwrap();
    let mean_x: f64 = ahead.iter().map(|p| p.weight * p.x).sum();
    assert!((e.mean[0] - mean_x).abs() < 1e-6);
    assert!(e.covariance[0][0] > 0.0 && e.covariance[1][1] > 0.0);
    assert_eq!(e.covariance[0][1], e.covariance[1][0]);
    let a = tracker.downsample(now, 40);
    assert_eq!(a.len(), 40);
    assert_eq!(a, tracker.downsample(now, 40));
    assert!(a
        .iter()
        .all(|p| ahead.iter().any(|q| q.x == p[0] && q.y == p[1])));
    assert!(tracker.downsample(now, 0).is_empty());
    assert!(Tracker::new(TrackerConfig::default())
        .unwrap()
        .downsample(now, 5)
        .is_empty());
}

#[test]
fn the_core_downsample_keeps_the_credible_ellipse_and_all_of_it_is_the_plain_draw() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    for d in fleet_detections(5).iter().filter(|d| d.t < 60.0) {
        let _ = tracker.update(*d);
    }
    let now = tracker.time().unwrap() + 3.0;
    assert_eq!(
        tracker.downsample_within(now, 40, 1.0),
        tracker.downsample(now, 40)
    );
    let e = tracker.estimate_at(now).unwrap();
    let [[a, b], [_, d]] = e.covariance;
    let det = a * d - b * b;
    let m2 = |p: &[f64; 2]| {
        let (x, y) = (p[0] - e.mean[0], p[1] - e.mean[1]);
        (d * x * x - 2.0 * b * x * y + a * y * y) / det
    };
    // the cloud's own Mahalanobis radius of half its weight, from its particles
    let mut all: Vec<(f64, f64)> = tracker
        .particles_at(now)
        .iter()
        .map(|p| (m2(&[p.x, p.y]), p.weight))
        .collect();
    all.sort_by(|l, r| l.0.total_cmp(&r.0));
    let mut held = 0.0;
    let half = all
        .iter()
        .find(|(_, w)| {
            held += w;
            held >= 0.5
        })
        .unwrap()
        .0;
    let core = tracker.downsample_within(now, 40, 0.5);
    assert_eq!(core.len(), 40);
    assert_eq!(core, tracker.downsample_within(now, 40, 0.5));
    assert!(
        core.iter().all(|p| m2(p) <= half + 1e-9),
        "a point outside the half ellipse"
    );
    let spread = |s: &[[f64; 2]]| s.iter().map(m2).sum::<f64>() / s.len() as f64;
    assert!(spread(&core) < 0.5 * spread(&tracker.downsample(now, 40)));
}

#[test]
fn the_standoff_reads_the_reach_since_the_last_detection_and_a_credible_radius() {
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    assert_eq!(tracker.reach_m(10.0), None);
    assert_eq!(tracker.credible_radius(10.0, 0.95), None);
    assert_eq!(tracker.consistency(), None);
    assert_eq!(tracker.inflation(), 1.0);
    for d in fleet_detections(6).iter().filter(|d| d.t < 90.0) {
        let _ = tracker.update(*d);
    }
    let last = tracker.last_detection_t().unwrap();
    // the reach: the time since times the regimes' 1.5 m/s; none before the detection
    assert_eq!(tracker.reach_m(last + 20.0), Some(30.0));
    assert_eq!(tracker.reach_m(last - 5.0), Some(0.0));
    let e = tracker.estimate_at(last + 20.0).unwrap();
    assert_eq!((e.since_detection_s, e.reach_m), (20.0, 30.0));
    assert_eq!(Some(e.consistency), tracker.consistency());
    assert!(e.consistency.window > 0 && e.consistency.consistent);
    assert_eq!(e.consistency.inflation, tracker.inflation());
    // the credible radius: the weight within it reaches the mass, within any smaller does not
    let now = last + 5.0;
    let e = tracker.estimate_at(now).unwrap();
    let cloud = tracker.particles_at(now);
    let within = |r: f64| -> f64 {
        let inside = cloud.iter().filter(|p| dist(e.mean, p.x, p.y) <= r);
        inside.map(|p| p.weight).sum()
    };
    let mut previous = 0.0;
    for mass in [0.1, 0.5, 0.9, 0.95, 0.99] {
        let r = tracker.credible_radius(now, mass).unwrap();
        assert!(
            within(r) >= mass - 1e-12,
            "mass {mass}: {} at {r} m",
            within(r)
        );
        assert!(
            within(r - 1e-9) < mass,
            "mass {mass}: {} below {r} m",
            within(r - 1e-9)
        );
        assert!(r > previous, "mass {mass}: {r} m");
        previous = r;
    }
    let farthest = cloud
        .iter()
        .map(|p| dist(e.mean, p.x, p.y))
        .fold(0.0, f64::max);
    assert_eq!(tracker.credible_radius(now, 1.0), Some(farthest));
    // the random walk's bound is its max_speed
    let walk = Tracker::new(TrackerConfig {
        motion: MotionModel::RandomWalk,
        ..TrackerConfig::default()
    })
    .unwrap();
    assert_eq!(walk.config().speed_bound(), 1.2);
}

// ---------------------------------------------------------------------------------------------
// Pose history

#[test]
fn the_pose_history_interpolates_on_the_circle_and_refuses_times_outside_it() {
    let mut h = PoseHistory::new(10.0, 100);
    assert_eq!(h.at(0.0), None);
    h.push(0.0, pose(0.0, 0.0, 3.0)).unwrap();
    assert_eq!(h.at(0.0), Some(pose(0.0, 0.0, 3.0)));
    h.push(1.0, pose(2.0, -4.0, -3.0)).unwrap();
    let mid = h.at(0.5).unwrap();
    assert_eq!((mid.x, mid.y), (1.0, -2.0));
    // 3.0 to -3.0 rad is 0.28 rad through +-pi, not 6 rad through 0
    assert!((mid.yaw.abs() - PI).abs() < 1e-12, "{}", mid.yaw);
    assert_eq!(h.at(1.0), Some(pose(2.0, -4.0, -3.0)));
    assert_eq!(h.at(-0.01), None);
    assert_eq!(h.at(1.01), None);
    assert_eq!(h.at(f64::NAN), None);
    assert_eq!(
        h.push(1.0, pose(0.0, 0.0, 0.0)),
        Err(PoseRejected::OutOfOrder {
            t: 1.0,
            newest: 1.0
        })
    );
    assert_eq!(
        h.push(2.0, pose(f64::NAN, 0.0, 0.0)),
        Err(PoseRejected::NonFinite { t: 2.0 })
    );
    // bounded by its span
    for k in 2..=30 {
        h.push(k as f64, pose(k as f64, 0.0, 0.0)).unwrap();
    }
    assert_eq!(h.span(), Some((20.0, 30.0)));
    assert_eq!(h.at(19.0), None);
    assert!((h.at(25.25).unwrap().x - 25.25).abs() < 1e-12);
    // and by its capacity
    let mut small = PoseHistory::new(1e6, 3);
    for k in 0..10 {
        small.push(k as f64, pose(0.0, 0.0, 0.0)).unwrap();
    }
    assert_eq!(small.len(), 3);
    assert_eq!(small.span(), Some((7.0, 9.0)));
}

// ---------------------------------------------------------------------------------------------
// Nothing panics

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -1e3..1e3f64,
        1 => prop::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(f64::MAX), Just(f64::INFINITY)],
        1 => 0.0..PI,
    ]
}

fn any_detection() -> impl Strategy<Value = Detection> {
    (
        any_f64(),
        0u32..4,
        (any_f64(), any_f64(), any_f64()),
        prop_oneof![3 => 0.0..=PI, 1 => any_f64()],
        prop::option::of(any_f64()),
    )
        .prop_map(|(t, vehicle, (x, y, yaw), bearing, range)| Detection {
            t,
            vehicle,
            observer: pose(x, y, yaw),
            bearing,
            range,
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn no_detection_sequence_panics(
        dets in prop::collection::vec(any_detection(), 0..30),
        queries in prop::collection::vec(any_f64(), 0..5),
        particles in 10usize..60,
        history_len in 1usize..8,
        boxed in any::<bool>(),
    ) {
        let config = TrackerConfig {
            particles,
            history_len,
            init: if boxed {
                TrackerInit::Box { min: [-100.0, -100.0], max: [100.0, 100.0] }
            } else {
                TrackerInit::Detections
            },
            ..TrackerConfig::default()
        };
        let mut tracker = Tracker::new(config).unwrap();
        for d in dets {
            let _ = tracker.update(d);
            prop_assert!(tracker.snapshots() <= history_len);
        }
        for t in queries {
            let _ = tracker.status(t);
            let _ = tracker.estimate_at(t);
            let _ = tracker.particles_at(t);
            let expected = if tracker.particles().is_empty() { 0 } else { 7 };
            prop_assert_eq!(tracker.downsample(t, 7).len(), expected);
        }
    }

    #[test]
    fn no_pose_history_input_panics(
        pushes in prop::collection::vec((any_f64(), any_f64(), any_f64(), any_f64()), 0..40),
        queries in prop::collection::vec(any_f64(), 0..10),
        span in any_f64(),
        capacity in 0usize..10,
    ) {
        let mut h = PoseHistory::new(span, capacity);
        for (t, x, y, yaw) in pushes {
            let _ = h.push(t, pose(x, y, yaw));
        }
        for t in queries {
            let _ = h.at(t);
        }
    }

    #[test]
    fn validate_never_panics_and_a_valid_config_runs(
        particles in 0usize..200_000,
        values in prop::collection::vec(any_f64(), 8),
    ) {
        let config = TrackerConfig {
            particles,
            bearing_sigma: values[0],
            range_sigma: values[1],
            outlier_probability: values[2],
            min_speed: values[3],
            max_speed: values[4],
            substep_s: values[5],
            lost_after_s: values[6],
            history_s: values[7],
            ..TrackerConfig::default()
        };
        if config.validate().is_ok() && particles <= 500 {
            let mut tracker = Tracker::new(config).unwrap();
            let _ = tracker.update(det(0.0, 1, pose(0.0, 0.0, 0.0), 1.0, Some(10.0)));
            let _ = tracker.update(det(5.0, 1, pose(1.0, 0.0, 0.0), 1.1, None));
        }
    }
}

#[test]
fn reading_the_cloud_between_detections_changes_nothing_later() {
    // the velocities behind estimate_at, particles_at and downsample are computed once per
    // cloud: a filter read after every detection must answer as one read only at the end
    let config = TrackerConfig {
        particles: 300,
        seed: 11,
        ..TrackerConfig::default()
    };
    let mut dets = fleet_detections(4);
    dets.sort_by(|a, b| a.apply_order(b));
    let (mut read, mut unread) = (
        Tracker::new(config.clone()).unwrap(),
        Tracker::new(config).unwrap(),
    );
    for d in &dets {
        read.update(*d).unwrap();
        unread.update(*d).unwrap();
        let t = d.t + 1.5;
        let _ = (
            read.estimate_at(t),
            read.particles_at(t),
            read.downsample(t, 9),
        );
    }
    assert!(bits(&read) == bits(&unread));
    let t = dets.last().unwrap().t + 2.0;
    assert!(read.estimate_at(t).is_some());
    assert_eq!(read.estimate_at(t), unread.estimate_at(t));
    assert_eq!(read.particles_at(t), unread.particles_at(t));
    assert_eq!(read.downsample(t, 9), unread.downsample(t, 9));
}
