//! The executive's speed: CPU of one control period (`ExecutiveCore::period`, the pure core, with
//! a fix and a heading fed before each) on the lab mission, without and with lag compensation.
//! The end-to-end numbers (answer-to-command latency, resident memory over a long mission) are in
//! the `executive_lab` bench binary.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use drivers::frontseat::FrontseatEvent;
use executive::ExecutiveCore;
use mission::config::MissionConfig;

mod support;

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// The frontseat's answer for a vehicle on the R = 8 m circle about (20, 10) at time `t`.
fn answer(t: f64) -> [FrontseatEvent; 2] {
    let w = -0.07; // clockwise, 0.56 m/s on 8 m
    let phase = w * t;
    let (x, y) = (20.0 + 8.0 * phase.cos(), 10.0 + 8.0 * phase.sin());
    let yaw = phase - std::f64::consts::FRAC_PI_2;
    let lat = 40.3378 + y / 111_034.0;
    let lon = -74.6336 + x / 84_852.0;
    support::frontseat_answer(t, lat, lon, yaw, 1.09)
}

fn core(lag: f64) -> ExecutiveCore {
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("lab config checks");
    let mut exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    exec.lag_compensation_s = lag;
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    support::connect(&mut core);
    core
}

fn bench_period(c: &mut Criterion) {
    let mut group = c.benchmark_group("executive_period");
    for (name, lag) in [("lab", 0.0), ("lab_lag3", 3.0)] {
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut core = core(lag);
                let mut t = 0.0;
                // Warm up into circling with a history of fixes and commands.
                for _ in 0..60 {
                    t += 1.0;
                    for ev in answer(t) {
                        core.on_frontseat(t, &ev);
                    }
                    core.period(t);
                }
                // Measure the real work: circling with an estimate, not an early release.
                assert_eq!(core.state(), mission::agent::MissionState::Circumnavigate);
                assert!(core.is_commanding());
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    t += 1.0;
                    for ev in answer(t) {
                        core.on_frontseat(t, &ev);
                    }
                    let started = Instant::now();
                    black_box(core.period(black_box(t)));
                    total += started.elapsed();
                }
                total
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_period);
criterion_main!(benches);
