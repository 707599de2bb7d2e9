//! Cost of one estimator update and of one geodesy conversion each way.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use estimation::geodesy::{ecef_to_geodetic, geodetic_to_ecef, Enu, Geodetic, LocalFrame};
use estimation::motion::{
    DecayingWeights, DecayingWeightsConfig, HeadingSample, Kalman, KalmanConfig, MotionEstimator,
    PositionFix,
};

/// An estimator warmed up on 60 s of a circle (R = 8 m, 0.56 m/s): fixes at 1 Hz, headings at 2 Hz.
fn warmed<E: MotionEstimator>(mut est: E) -> E {
    for k in 0..120 {
        let t = 0.5 * k as f64;
        let a = -0.07 * t;
        let yaw = a - std::f64::consts::FRAC_PI_2;
        let _ = est.on_heading(HeadingSample { t, yaw });
        if k % 2 == 0 {
            let _ = est.on_fix(PositionFix {
                t,
                x: 8.0 * a.cos(),
                y: 8.0 * a.sin(),
            });
        }
    }
    est
}

fn circle_fix(t: f64) -> PositionFix {
    let a = -0.07 * t;
    PositionFix {
        t,
        x: 8.0 * a.cos(),
        y: 8.0 * a.sin(),
    }
}

fn estimators(c: &mut Criterion) {
    let dw = warmed(DecayingWeights::new(DecayingWeightsConfig::default()).unwrap());
    let ekf = warmed(Kalman::new(KalmanConfig::default()).unwrap());

    // each iteration clones the warmed estimator so every update sees the same history
    c.bench_function("decaying_weights fix update", |b| {
        b.iter_batched_ref(
            || dw.clone(),
            |e| e.on_fix(black_box(circle_fix(60.0))),
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("decaying_weights heading update", |b| {
        b.iter_batched_ref(
            || dw.clone(),
            |e| {
                e.on_heading(black_box(HeadingSample {
                    t: 60.0,
                    yaw: -5.77,
                }))
            },
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("kalman fix update (in order, 1 s after the last)", |b| {
        b.iter_batched_ref(
            || ekf.clone(),
            |e| e.on_fix(black_box(circle_fix(60.0))),
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function("kalman heading update", |b| {
        b.iter_batched_ref(
            || ekf.clone(),
            |e| {
                e.on_heading(black_box(HeadingSample {
                    t: 59.75,
                    yaw: -5.75,
                }))
            },
            criterion::BatchSize::SmallInput,
        )
    });
    c.bench_function(
        "kalman late fix (1 s old: roll back, re-fuse 2 headings)",
        |b| {
            b.iter_batched_ref(
                || {
                    let mut e = ekf.clone();
                    let _ = e.on_heading(HeadingSample {
                        t: 60.0,
                        yaw: -5.77,
                    });
                    let _ = e.on_heading(HeadingSample {
                        t: 60.5,
                        yaw: -5.80,
                    });
                    e
                },
                |e| e.on_fix(black_box(circle_fix(59.5))),
                criterion::BatchSize::SmallInput,
            )
        },
    );
    c.bench_function("kalman estimate 0.5 s ahead", |b| {
        b.iter(|| ekf.estimate(black_box(60.0)))
    });
    c.bench_function("kalman predict 3 s ahead", |b| {
        b.iter(|| ekf.predict(black_box(62.0)))
    });
}

fn geodesy(c: &mut Criterion) {
    let frame = LocalFrame::new(Geodetic::new(34.1054, -118.1382, 0.0)).unwrap();
    let p = Geodetic::new(34.2, -118.0, 3.0);
    let enu = frame.to_enu(&p);
    let ecef = geodetic_to_ecef(&p);
    c.bench_function("geodetic -> ENU", |b| {
        b.iter(|| frame.to_enu(black_box(&p)))
    });
    c.bench_function("ENU -> geodetic", |b| {
        b.iter(|| frame.to_geodetic(black_box(&enu)))
    });
    c.bench_function("geodetic -> ECEF", |b| {
        b.iter(|| geodetic_to_ecef(black_box(&p)))
    });
    c.bench_function("ECEF -> geodetic", |b| {
        b.iter(|| ecef_to_geodetic(black_box(&ecef)))
    });
    let _: Enu = enu;
}

criterion_group!(benches, estimators, geodesy);
criterion_main!(benches);
