//! Cost of one tracker update: 2000 particles, one detection, resampling included (the issue's
//! aim: under 50 us), plus the same with a 10 s gap (ten prediction substeps) and without a
//! forced resample; with the default multiple-model motion, and the first with the single random
//! walk of before issue 25 (`motion = "random_walk"`), so one run compares the two.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use estimation::tracker::{Detection, MotionModel, ObserverPose, Tracker, TrackerConfig};

/// A detection of a tag at (30, 10) from an observer on a 20 m circle around it.
fn detection(t: f64) -> Detection {
    let a = 0.05 * t;
    let (x, y) = (30.0 + 20.0 * a.cos(), 10.0 + 20.0 * a.sin());
    Detection {
        t,
        vehicle: 1,
        observer: ObserverPose {
            x,
            y,
            yaw: a + std::f64::consts::FRAC_PI_2,
        },
        bearing: std::f64::consts::FRAC_PI_2,
        range: None,
    }
}

/// A filter with 2000 particles warmed up on 60 s of detections (every 2 s).
fn warmed(ess_threshold: f64, motion: MotionModel) -> Tracker {
    let config = TrackerConfig {
        particles: 2000,
        ess_threshold,
        motion,
        ..TrackerConfig::default()
    };
    let mut tracker = Tracker::new(config).unwrap();
    for k in 0..30 {
        tracker.update(detection(2.0 * k as f64)).unwrap();
    }
    tracker
}

fn update(c: &mut Criterion) {
    let mut group = c.benchmark_group("tracker_2000");
    let (regimes, walk) = (MotionModel::Regimes, MotionModel::RandomWalk);
    for (name, threshold, gap, motion) in [
        ("update_1s_resample", 1.0, 1.0, regimes),
        ("update_10s_resample", 1.0, 10.0, regimes),
        ("update_1s_no_resample", 0.0, 1.0, regimes),
        ("update_1s_resample_random_walk", 1.0, 1.0, walk),
    ] {
        // steady state: the same filter takes one detection after another, so its snapshot
        // buffers are reused as on the vehicle (history 60 s: 30 snapshots at 2 s)
        let mut tracker = warmed(threshold, motion);
        let mut t = tracker.last_detection_t().unwrap();
        group.bench_function(name, |b| {
            b.iter(|| {
                t += gap;
                black_box(tracker.update(detection(t)).unwrap())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, update);
criterion_main!(benches);
