//! The GPS latency estimate (estimation::latency) over the simulated Iver2's pure vehicle model
//! (uvc_sim: actuation lags, GPS latency and noise, compass noise, a current), driven as a
//! mission drives it (a transit, then circling a target at a standoff, the heading steered by a
//! proportional law), with latencies the estimator is not told.

use drivers::actuator::ActuatorMap;
use estimation::heading::wrap_pi;
use estimation::latency::{estimate_gps_latency, LatencyOptions};
use estimation::motion::{HeadingSample, PositionFix};
use uvc_sim::{Actuators, ModelParams, Pose, VehicleModel};

/// Fixes at their receive times and compass headings at 4 Hz from `duration_s` of a mission:
/// transit from the origin towards a target 45 m off, then circle it at 8 m, clockwise.
pub fn mission_drive(
    latency: f64,
    current: [f64; 2],
    seed: u64,
    duration_s: f64,
) -> (Vec<PositionFix>, Vec<HeadingSample>) {
    let params = ModelParams {
        gps_latency_s: latency,
        current_mps: current,
        ..ModelParams::default()
    };
    let map = ActuatorMap::default();
    let start = Pose {
        x: 0.0,
        y: 0.0,
        yaw: std::f64::consts::FRAC_PI_2,
    };
    let mut model = VehicleModel::new(params, map.clone(), start, 0.0, seed);
    let (target, radius, v) = ([40.0, 20.0], 8.0, 0.9);
    let dt = 0.05;
    let (mut fixes, mut headings) = (Vec::new(), Vec::new());
    let mut last_valid = f64::NEG_INFINITY;
    for step in 0..(duration_s / dt) as usize {
        let t = step as f64 * dt;
        if step % 10 == 0 {
            // the mission's controller, on the true state: head for the circle, then along it
            let s = model.state();
            let (dx, dy) = (s.x - target[0], s.y - target[1]);
            let d = dx.hypot(dy);
            let radial = dy.atan2(dx);
            let along = radial - std::f64::consts::FRAC_PI_2; // clockwise tangent
            let desired = if d > radius + 10.0 {
                (-dy).atan2(-dx)
            } else {
                along + (0.15 * (d - radius)).clamp(-1.2, 1.2)
            };
            let omega = (0.5 * wrap_pi(desired - s.yaw)).clamp(-0.2, 0.2);
            let motor = map.speed.motor_for(v);
            let fin = map.turn.fin_for(s.v.max(0.3), omega);
            model.set_actuators(Actuators::with_motor_and_fin(motor, fin));
        }
        if step % 5 == 0 {
            let yaw = model.measure_yaw();
            headings.push(HeadingSample { t, yaw });
        }
        model.step(dt);
        if let Some(f) = model.last_fix() {
            if f.t_valid > last_valid {
                last_valid = f.t_valid;
                fixes.push(PositionFix {
                    t: f.t_reported,
                    x: f.x,
                    y: f.y,
                });
            }
        }
    }
    (fixes, headings)
}

/// Latencies the estimator is not told, 0 to 8 s.
pub const LATENCIES: [f64; 6] = [0.0, 0.7, 2.3, 4.1, 6.6, 8.0];

/// The bound, 0.3 s. Measured (6 latencies x 4 seeds, currents of 0.15 m/s in four
/// directions, 600 s each, 8 s secants): errors -0.029..-0.007 s; worst 0.029 s.
#[test]
fn offline_latency_is_within_0_3_s_from_0_to_8_s() {
    let mut worst: f64 = 0.0;
    for &latency in &LATENCIES {
        for seed in 1..=4u64 {
            let current = [0.15 * (seed as f64).cos(), 0.15 * (seed as f64).sin()];
            let (fixes, headings) = mission_drive(latency, current, seed, 600.0);
            let e = estimate_gps_latency(&fixes, &headings, &LatencyOptions::default())
                .unwrap_or_else(|err| panic!("latency {latency}, seed {seed}: {err}"));
            let error = e.latency_s - latency;
            eprintln!(
                "latency {latency:.1} seed {seed}: estimate {:.3} (error {error:+.3}, std error {:.3}), current {:.3},{:.3} (true {:.3},{:.3}), offset {:.4}, rms {:.3}, secants {}",
                e.latency_s, e.std_error_s, e.current_mps[0], e.current_mps[1], current[0], current[1], e.heading_offset_rad, e.rms_mps, e.secants
            );
            worst = worst.max(error.abs());
        }
    }
    eprintln!("worst |error| {worst:.3} s");
    assert!(worst < 0.3, "worst |error| {worst:.3} s");
}
