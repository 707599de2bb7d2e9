//! The executive's speed: CPU of one control period (`ExecutiveCore::period`, the pure core, with
//! a fix and a heading fed before each) on the lab mission, without and with lag compensation.
//! The end-to-end numbers (answer-to-command latency, resident memory over a long mission) are in
//! the `executive_lab` bench binary.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use drivers::frontseat::FrontseatEvent;
use drivers::sentence::Sentence;
use executive::ExecutiveCore;
use mission::config::MissionConfig;

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// The frontseat's answer for a vehicle on the R = 8 m circle about (20, 10) at time `t`.
fn answer(t: f64) -> [FrontseatEvent; 2] {
    let w = -0.07; // clockwise, 0.56 m/s on 8 m
    let phase = w * t;
    let (x, y) = (20.0 + 8.0 * phase.cos(), 10.0 + 8.0 * phase.sin());
    let yaw = phase - std::f64::consts::FRAC_PI_2;
    let lat = 40.3378 + y / 111_034.0;
    let lon = -74.6336 + x / 84_852.0;
    let compass = (90.0 - yaw.to_degrees()).rem_euclid(360.0);
    let osi =
        format!("OSI,8080808F80,N,0,{lat:.7},{lon:.7},1.09,0.0,N,0.0,P0.0,0.00,backseat,0,{t:.3}");
    let c = format!("C{compass:.1}P0.0R0.0T20.0D0.0");
    let (Ok(Sentence::Osi(osi)), Ok(Sentence::Compass(compass))) =
        (Sentence::parse_body(&osi), Sentence::parse_body(&c))
    else {
        panic!("bench sentences do not parse");
    };
    [
        FrontseatEvent::Compass { t, compass },
        FrontseatEvent::Osi { t, osi },
    ]
}

fn core(lag: f64) -> ExecutiveCore {
    let mission = MissionConfig::from_toml_str(LAB).expect("lab config");
    let facts = mission.check().expect("lab config checks");
    let mut exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    exec.lag_compensation_s = lag;
    let mut core = ExecutiveCore::new(&mission, &facts, &exec, 0, 0.0).expect("core");
    // The frontseat link is up, as the client says on connecting: without it the always-on
    // safety envelope stops commanding.
    let target = "bench".to_string();
    core.on_frontseat(0.0, &FrontseatEvent::Connected { t: 0.0, target });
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
