//! Stats over synthetic logs written with the real writer, whose answers are known in closed form.

mod stats_support;

use std::f64::consts::FRAC_PI_2;

use replay::stats::{stats_from_logs, Convention, StatsOptions, Window};
use stats_support::*;

const R_DES: f64 = 8.0;

#[test]
fn a_circle_inside_by_a_known_error_gives_that_rho_and_zero_beta() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_toml(R_DES, FRAC_PI_2);
    let run = CircleRun {
        vehicle: "iver-1",
        order: 0,
        radius: R_DES - 1.25,
        phi0: 0.4,
        w: 0.08,
        seconds: 300,
        leader: None,
    };
    let log = run.write(dir.path(), &config, 64 * 1024, fix_at);
    let found = stats_from_logs(
        &[&log],
        &["single target".into()],
        StatsOptions::default(),
        false,
    )
    .unwrap();
    let (name, s) = &found.tests[0];
    assert_eq!(name, "single target");
    assert_eq!(s.name, "iver-1");
    assert_eq!(s.rho.count, 300);
    // lat/lon round trip through the stored origin costs well under a micrometre
    assert!((s.rho.mean().unwrap() - 1.25).abs() < 1e-6, "{:?}", s.rho);
    assert!(s.rho.std_population().unwrap() < 1e-6);
    // headings at 4 Hz interpolated to the fix times: linear in yaw at a constant turn rate
    assert!(s.beta.mean().unwrap().abs() < 1e-6, "{:?}", s.beta);
    assert!(s.beta.std_population().unwrap() < 1e-6);
    assert_eq!(s.gamma.count, 0, "order 0 has no predecessor");
    assert!(found.reports[0].is_clean());
}

#[test]
fn a_fixed_phase_offset_to_the_predecessor_gives_that_gamma() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_toml(R_DES, FRAC_PI_2);
    let lag = 1.3; // rad: the follower is 1.3 rad behind the leader along the motion
                   // one log with the leader's peer reports (the paper's Table 3 virtual peer)
    let follower = CircleRun {
        vehicle: "iver-2",
        order: 1,
        radius: R_DES,
        phi0: 1.0,
        w: 0.06,
        seconds: 200,
        leader: Some((1, lag)),
    }
    .write(dir.path(), &config, 64 * 1024, fix_at);
    let found = stats_from_logs(&[&follower], &[], StatsOptions::default(), false).unwrap();
    let s = &found.tests[0].1;
    assert_eq!(s.gamma.count, s.rho.count);
    // gamma = Delta gamma_des - e = the phase gap gamma_i - gamma_(i-1) (clockwise)
    assert!(
        (s.gamma.mean().unwrap() - lag).abs() < 1e-6,
        "{:?}",
        s.gamma
    );
    assert!(s.gamma.std_population().unwrap() < 1e-6);
    assert!(s.rho.mean().unwrap().abs() < 1e-6);

    // two logs, one per vehicle: the leader's own fixes are interpolated to the follower's times
    let dir2 = tempfile::tempdir().unwrap();
    let leader = CircleRun {
        vehicle: "iver-1",
        order: 0,
        radius: R_DES,
        phi0: 1.0 - lag,
        w: 0.06,
        seconds: 200,
        leader: None,
    }
    .write(dir2.path(), &config, 64 * 1024, fix_at);
    let follower = CircleRun {
        vehicle: "iver-2",
        order: 1,
        radius: R_DES,
        phi0: 1.0,
        w: 0.06,
        seconds: 200,
        leader: None,
    }
    .write(dir2.path(), &config, 64 * 1024, fix_at);
    let found = stats_from_logs(
        &[&leader, &follower],
        &["two".into()],
        StatsOptions::default(),
        false,
    )
    .unwrap();
    assert_eq!(found.tests.len(), 2);
    let s = &found.tests[1].1;
    assert_eq!(s.name, "iver-2");
    assert!(s.gamma.count >= 198, "{:?} {:?}", s.gamma, s.skipped);
    assert!(
        (s.gamma.mean().unwrap() - lag).abs() < 1e-6,
        "{:?}",
        s.gamma
    );
    assert_eq!(found.tests[0].1.gamma.count, 0);
}

#[test]
fn windows_choose_the_samples() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_toml(R_DES, FRAC_PI_2);
    let log = CircleRun {
        vehicle: "iver-1",
        order: 0,
        radius: R_DES - 2.0,
        phi0: 0.0,
        w: 0.08,
        seconds: 100,
        leader: None,
    }
    .write(dir.path(), &config, 64 * 1024, fix_at);
    let window = |w| StatsOptions {
        window: w,
        ..StatsOptions::default()
    };
    // fixes valid at 0.5, 1.5, ...: [10, 20] s from the start holds 10 of them
    let found = stats_from_logs(
        &[&log],
        &[],
        window(Window::Range {
            from: 10.0,
            to: 20.0,
        }),
        false,
    )
    .unwrap();
    assert_eq!(found.tests[0].1.rho.count, 10);
    let found = stats_from_logs(&[&log], &[], window(Window::All), false).unwrap();
    assert_eq!(found.tests[0].1.rho.count, 100);
    let abs = StatsOptions {
        convention: Convention::Absolute,
        window: Window::All,
        ..StatsOptions::default()
    };
    let found = stats_from_logs(&[&log], &[], abs, false).unwrap();
    assert!((found.tests[0].1.rho.mean().unwrap() - 2.0).abs() < 1e-6);
}

/// 100 s 1.5 m outside the circle with beta +0.3 and the leader 0.2 rad further ahead than pi/2,
/// then 100 s 0.5 m inside with beta -0.1 and the leader 0.1 rad nearer. Each convention's
/// answer in closed form (lat/lon round trips cost under a micrometre):
/// signed rho -0.5 (sigma 1.0), |rho| 1.0 (0.5); signed beta 0.1 (0.2), |beta| 0.2 (0.1);
/// our gamma pi/2 + 0.05 (0.15), the paper's -(pi/2 + 0.05) (0.15).
#[test]
fn the_paper_convention_averages_rho_and_beta_absolute_and_flips_gamma() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_toml(R_DES, FRAC_PI_2);
    let log = SteppedCircleRun {
        vehicle: "iver-2",
        order: 1,
        leader: 1,
        phi0: 0.7,
        w: 0.06,
        seconds: 200,
        switch_s: 100.0,
        radius: [R_DES + 1.5, R_DES - 0.5],
        beta: [0.3, -0.1],
        lead: [FRAC_PI_2 + 0.2, FRAC_PI_2 - 0.1],
    }
    .write(dir.path(), &config, fix_at);
    let stats = |convention| {
        let options = StatsOptions {
            convention,
            ..StatsOptions::default()
        };
        stats_from_logs(&[&log], &[], options, false).unwrap().tests[0]
            .1
            .clone()
    };
    let close = |got: Option<f64>, want: f64| {
        assert!(
            got.is_some_and(|g| (g - want).abs() < 1e-6),
            "{got:?} against {want}"
        )
    };
    let gamma = FRAC_PI_2 + 0.05;
    // (convention, rho mean and sigma, beta mean and sigma, gamma mean)
    let cases = [
        (Convention::Signed, -0.5, 1.0, 0.1, 0.2, gamma),
        (Convention::Absolute, 1.0, 0.5, 0.2, 0.1, gamma),
        (Convention::Paper, 1.0, 0.5, 0.2, 0.1, -gamma),
    ];
    for (convention, rho, sigma_rho, beta, sigma_beta, gamma) in cases {
        let s = stats(convention);
        assert_eq!((s.rho.count, s.gamma.count), (200, 200), "{convention:?}");
        close(s.rho.mean(), rho);
        close(s.rho.std_population(), sigma_rho);
        close(s.beta.mean(), beta);
        close(s.beta.std_population(), sigma_beta);
        close(s.gamma.mean(), gamma);
        close(s.gamma.std_population(), 0.15);
    }
}
