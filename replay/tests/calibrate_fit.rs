//! Calibration fits on noiseless synthetic runs: the maps are recovered to rounding.

use replay::calibrate::{calibrate, CalibrationOptions, Fix, Heading, MapAssumptions, Setting};

/// The simulator's shape: v = 0.6 + 0.012 (motor - 139); omega = 0.005 (fin - 128) v.
fn speed(motor: f64) -> f64 {
    0.6 + 0.012 * (motor - 139.0)
}
fn turn(motor: f64, fin: f64) -> f64 {
    0.005 * (fin - 128.0) * speed(motor)
}

/// Holds each (motor, fin) for 60 s: commands at 2 Hz, fixes at 1 Hz, headings at 4 Hz.
fn run(settings: &[(f64, f64)]) -> (Vec<Setting>, Vec<Fix>, Vec<Heading>) {
    let (mut x, mut y, mut yaw) = (0.0, 0.0, 0.3f64);
    let (mut commands, mut fixes, mut headings) = (vec![], vec![], vec![]);
    let dt = 0.05;
    let mut t = 0.0;
    for &(motor, fin) in settings {
        let (v, w) = (speed(motor), turn(motor, fin));
        for step in 0..1200 {
            if step % 10 == 0 {
                commands.push(Setting { t, motor, fin });
            }
            if step % 20 == 0 {
                fixes.push(Fix { t, x, y });
            }
            if step % 5 == 0 {
                let wrapped = (yaw + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                headings.push(Heading { t, yaw: wrapped });
            }
            // exact arc over dt
            let yaw1 = yaw + w * dt;
            if w.abs() > 1e-12 {
                x += v / w * (yaw1.sin() - yaw.sin());
                y -= v / w * (yaw1.cos() - yaw.cos());
            } else {
                x += v * yaw.cos() * dt;
                y += v * yaw.sin() * dt;
            }
            yaw = yaw1;
            t += dt;
        }
    }
    (commands, fixes, headings)
}

#[test]
fn noiseless_runs_give_the_maps_back() {
    let settings: Vec<(f64, f64)> = [150.0, 170.0, 200.0, 230.0]
        .iter()
        .flat_map(|&m| [128.0, 100.0, 150.0].map(move |f| (m, f)))
        .collect();
    let (commands, fixes, headings) = run(&settings);
    let cal = calibrate(
        &commands,
        &fixes,
        &headings,
        &CalibrationOptions {
            settle_s: 0.0,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(cal.stretches, 12);
    // motor = 139 + (v - 0.6) / 0.012
    let c = &cal.motor_from_speed.coefficients;
    assert!((c[1] - 1.0 / 0.012).abs() < 1e-6, "{cal:?}");
    assert!((c[0] - (139.0 - 0.6 / 0.012)).abs() < 1e-6);
    assert!(cal.motor_from_speed.r2 > 1.0 - 1e-12);
    let map = cal.actuator_section(&MapAssumptions::default()).actuator;
    assert!((map.speed.mps_per_count - 0.012).abs() < 1e-9);
    assert!((map.speed.start_mps - 0.6).abs() < 1e-9);
    assert!((map.speed.max_mps - speed(230.0)).abs() < 1e-9);
    assert!(
        (map.turn.rad_per_count_per_mps - 0.005).abs() < 1e-9,
        "{map:?}"
    );
    assert_eq!(map.turn.neutral, 128);
    assert!(cal.fin_from_turn_per_speed.r2 > 1.0 - 1e-12);
    // the literal linear (motor, omega) -> fin cannot be exact for this product-shaped map
    assert!(cal.fin_from_motor_and_turn_rate.r2 < cal.fin_from_turn_per_speed.r2);
}

#[test]
fn one_setting_is_too_few() {
    let (commands, fixes, headings) = run(&[(170.0, 128.0)]);
    let err = calibrate(&commands, &fixes, &headings, &CalibrationOptions::default()).unwrap_err();
    assert!(err.to_string().contains("only 1 usable stretches"), "{err}");
}
