//! The paper's Fig. 2: ten robots from scattered starts converge onto one target's circle, evenly
//! spaced, and stay there; the steady offset is the one the Euler model predicts.

use mission::agent::MissionState;
use mission::config::MissionConfig;
use mission::sim;

fn fig2() -> MissionConfig {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/fig2-ten-robots.toml"
    );
    let text = std::fs::read_to_string(path).expect("configs/fig2-ten-robots.toml");
    MissionConfig::from_toml_str(&text).expect("fig2 config")
}

// Tolerances, and why. The Euler step (eq. 2-4) moves each robot along chords of its circle, not
// the circle: with speed v, period dt and radius R the heading along a chord leads the tangent by
// half the turn per step, so beta settles near v dt / (2 R) = 2.5 * 0.1 / 16 = 0.0156 rad, and
// eq. 16 then balances K_beta beta + K_rho rho = 0, so rho settles near
// -K_beta beta / K_rho = -0.078 m (outside the circle). The bounds below are about three times
// those offsets; e has no such offset (all robots share it), 0.02 rad is about 1.1 degrees.
const RHO_TOL: f64 = 0.2;
const BETA_TOL: f64 = 0.05;
const E_TOL: f64 = 0.02;
/// Fig. 2b converges within tens of seconds; we require it by 60 s of the 300 s run.
const CONVERGED_BY: f64 = 60.0;

#[test]
fn ten_robots_converge_and_stay_converged() {
    let config = fig2();
    assert_eq!(config.n(), 10);
    assert_eq!(
        config.tolerances.rho, RHO_TOL,
        "config and test tolerances agree"
    );
    assert_eq!(config.tolerances.beta, BETA_TOL);
    assert_eq!(config.tolerances.e, E_TOL);
    let out = sim::run(&config, 0, |_, _| {}).unwrap();
    assert_eq!(out.rows.len(), 3000 * 10);

    // Scattered starts: the errors really start large.
    let first: Vec<_> = out.rows[..10].iter().collect();
    assert!(
        first.iter().any(|r| r.rho.unwrap().abs() > 4.0),
        "starts are scattered"
    );

    // From the rows themselves, not the summary: every robot circles within the bounds from
    // CONVERGED_BY to the end.
    for r in out.rows.iter().filter(|r| r.t >= CONVERGED_BY) {
        assert_eq!(r.state, MissionState::Circumnavigate, "{r:?}");
        let (rho, beta) = (r.rho.unwrap(), r.beta.unwrap());
        assert!(
            rho.abs() < RHO_TOL,
            "rho {rho} at t {} vehicle {}",
            r.t,
            r.vehicle
        );
        assert!(
            beta.abs() < BETA_TOL,
            "beta {beta} at t {} vehicle {}",
            r.t,
            r.vehicle
        );
        if let Some(e) = r.e {
            assert!(e.abs() < E_TOL, "e {e} at t {} vehicle {}", r.t, r.vehicle);
        }
    }
    // The summary agrees.
    let settled = out.output.summary.all_settled_at.expect("all settled");
    assert!(settled < CONVERGED_BY, "settled at {settled}");

    // The steady offset is the Euler one, not zero and not more (within 25 %).
    let last = &out.rows[out.rows.len() - 10..];
    for r in last {
        let v = r.v;
        let beta_expected = v * config.control.dt / (2.0 * 8.0);
        let rho_expected = -config.control.k_beta * beta_expected / config.control.k_rho;
        let (rho, beta) = (r.rho.unwrap(), r.beta.unwrap());
        assert!(
            (beta - beta_expected).abs() < 0.25 * beta_expected,
            "beta {beta}, Euler predicts {beta_expected}"
        );
        assert!(
            (rho - rho_expected).abs() < 0.25 * rho_expected.abs(),
            "rho {rho}, Euler predicts {rho_expected}"
        );
    }
}

#[test]
fn robots_end_evenly_spaced_in_alg1_order() {
    let config = fig2();
    let out = sim::run(&config, 0, |_, _| {}).unwrap();
    // Recompute the phases from the final positions (the target is at the origin).
    let last = &out.rows[out.rows.len() - 10..];
    let mut by_order: Vec<(usize, f64)> = last
        .iter()
        .zip(&out.output.allocation.assignments)
        .map(|(r, a)| (a.unwrap().order, r.y.atan2(r.x)))
        .collect();
    by_order.sort_by_key(|&(o, _)| o);
    let spacing = std::f64::consts::TAU / 10.0;
    for w in by_order.windows(2) {
        // Clockwise motion lowers gamma, so the predecessor is ahead: gamma_i - gamma_{i-1}
        // (eq. 10) is one spacing.
        let gap = (w[1].1 - w[0].1).rem_euclid(std::f64::consts::TAU);
        assert!(
            (gap - spacing).abs() < E_TOL,
            "orders {} -> {}: gap {gap}, want {spacing}",
            w[0].0,
            w[1].0
        );
    }
    // And on the circle: radius 8 m within the bound.
    for r in last {
        let radius = r.x.hypot(r.y);
        assert!((radius - 8.0).abs() < RHO_TOL, "radius {radius}");
    }
}

#[test]
fn same_seed_gives_identical_csv_and_other_seed_does_not() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/fig3-two-clusters.toml"
    ))
    .unwrap();
    let mut config = MissionConfig::from_toml_str(&text).unwrap();
    config.duration = 40.0;
    let csv = |c: &MissionConfig| {
        let out = sim::run(c, 0, |_, _| {}).unwrap();
        let mut buf = Vec::new();
        sim::write_csv(&mut buf, &out.rows).unwrap();
        String::from_utf8(buf).unwrap()
    };
    let a = csv(&config);
    let b = csv(&config);
    assert_eq!(a, b, "same config and seed must give byte-identical CSV");
    assert!(a.starts_with("t,vehicle,x,y,theta,v,omega,rho,beta,e,target,state\n"));
    assert_eq!(a.lines().count(), 1 + 400 * 6);
    config.seed += 1;
    assert_ne!(
        a,
        csv(&config),
        "another seed places targets and vehicles elsewhere"
    );
}
