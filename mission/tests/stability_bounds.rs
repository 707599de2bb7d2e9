//! The stability conditions against nalgebra's eigenvalues, and a refusal for each bound with
//! its numbers in the message.

use mission::control::Gains;
use mission::stability::{
    chain_eigenvalues, check, check_chain, check_loop, loop_spectral_radius, loop_stable_at,
    StabilityError, StabilityWarning,
};
use nalgebra::{DMatrix, Matrix2};

fn nalgebra_loop_radius(k_rho: f64, k_beta: f64, v: f64, dt: f64) -> f64 {
    let m = Matrix2::new(1.0, v * dt, -k_rho, 1.0 - k_beta);
    m.complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max)
}

#[test]
fn jury_condition_matches_nalgebra_over_a_grid() {
    let dt = 0.1;
    let mut stable = 0;
    let mut unstable = 0;
    for ib in 0..=45 {
        let k_beta = -0.5 + 0.1 * ib as f64; // -0.5 .. 4.0
        for ir in 0..=30 {
            let k_rho = -0.5 + 0.5 * ir as f64; // -0.5 .. 14.5
            for iv in 0..=12 {
                let v = 0.25 * iv as f64; // 0 .. 3
                let radius = nalgebra_loop_radius(k_rho, k_beta, v, dt);
                assert!(
                    (loop_spectral_radius(k_rho, k_beta, v, dt) - radius).abs() < 1e-9,
                    "closed-form eigenvalues differ at K_beta {k_beta} K_rho {k_rho} v {v}"
                );
                if (radius - 1.0).abs() < 1e-9 {
                    continue; // on the boundary: either answer is rounding
                }
                let jury = loop_stable_at(k_rho, k_beta, v, dt);
                assert_eq!(
                    jury,
                    radius < 1.0,
                    "K_beta {k_beta} K_rho {k_rho} v {v}: nalgebra radius {radius}"
                );
                if jury {
                    stable += 1;
                } else {
                    unstable += 1;
                }
            }
        }
    }
    // The grid must exercise both sides.
    assert!(stable > 1000 && unstable > 1000, "{stable} / {unstable}");
}

#[test]
fn chain_closed_form_matches_nalgebra_for_n_2_to_50() {
    for n in 2..=50usize {
        for &k_gamma in &[0.05, 0.3, 0.5, 0.6, 0.7, 1.0] {
            let m = n - 1;
            let a = DMatrix::from_fn(m, m, |i, j| {
                if i == j {
                    1.0 - 2.0 * k_gamma
                } else if i.abs_diff(j) == 1 {
                    k_gamma
                } else {
                    0.0
                }
            });
            let mut numeric: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
            let mut closed = chain_eigenvalues(k_gamma, n);
            numeric.sort_by(f64::total_cmp);
            closed.sort_by(f64::total_cmp);
            assert_eq!(numeric.len(), closed.len());
            for (x, y) in numeric.iter().zip(&closed) {
                assert!((x - y).abs() < 1e-9, "n {n} K_gamma {k_gamma}: {x} vs {y}");
            }
            let inside = numeric.iter().all(|l| l.abs() < 1.0 - 1e-12);
            let outside = numeric.iter().any(|l| l.abs() > 1.0 + 1e-12);
            match check_chain(k_gamma, n) {
                Ok(r) => {
                    assert!(inside, "n {n} K_gamma {k_gamma} accepted: {numeric:?}");
                    let max = numeric.iter().map(|l| l.abs()).fold(0.0, f64::max);
                    assert!((r.spectral_radius - max).abs() < 1e-9);
                }
                Err(e) => assert!(!inside || outside, "n {n} K_gamma {k_gamma} refused: {e}"),
            }
        }
    }
}

#[test]
fn chain_n3_is_eq25_26() {
    // Eq. 25: lambda = 1 - 3 K_gamma, 1 - K_gamma; eq. 26: 0 < K_gamma < 2/3.
    let mut l = chain_eigenvalues(0.5, 3);
    l.sort_by(f64::total_cmp);
    assert!(
        (l[0] + 0.5).abs() < 1e-12 && (l[1] - 0.5).abs() < 1e-12,
        "{l:?}"
    );
    assert!(check_chain(0.66, 3).is_ok());
    assert!(check_chain(0.67, 3).is_err());
    assert!(check_chain(0.0, 3).is_err());
    // One vehicle has no phase errors: nothing to bound.
    assert_eq!(check_chain(5.0, 1).map(|r| r.spectral_radius), Ok(0.0));
}

#[test]
fn table1_constants_pass() {
    let (report, chains) =
        check(&Gains::table1_simulation(), &[10, 1, 3]).expect("Table 1 is stable");
    assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    // a = 0.3 v 0.1 over [1, 3]: 0.03 .. 0.09.
    assert!((report.a_min - 0.03).abs() < 1e-12 && (report.a_max - 0.09).abs() < 1e-12);
    assert!(report.spectral_radius < 1.0);
    assert_eq!(
        chains.iter().map(|c| c.n).collect::<Vec<_>>(),
        vec![1, 3, 10]
    );
}

#[test]
fn eq21_warning_for_the_field_constants() {
    // Field: K_beta^2 / (4 K_rho dt) = 0.16 / 0.4 = 0.4 < v_max = 0.8: stable but oscillating.
    let report = check_loop(&Gains::table1_field()).expect("field constants are stable");
    assert_eq!(report.warnings.len(), 1);
    let StabilityWarning::Eq21RealEigenvalues { v_max, bound } = report.warnings[0].clone();
    assert!((bound - 0.4).abs() < 1e-12 && v_max == 0.8);
    let text = report.warnings[0].to_string();
    assert!(
        text.contains("eq. 21") && text.contains("0.8") && text.contains("0.4"),
        "{text}"
    );
}

fn gains(k_rho: f64, k_beta: f64, v_min: f64, v_max: f64) -> Gains {
    Gains {
        k_rho,
        k_beta,
        v_min,
        v_max,
        ..Gains::table1_simulation()
    }
}

#[test]
fn refuses_k_rho_not_positive() {
    let err = check_loop(&gains(0.0, 1.5, 1.0, 3.0)).unwrap_err();
    assert!(matches!(err, StabilityError::LoopPositive { a, v, .. } if a == 0.0 && v == 1.0));
    let text = err.to_string();
    assert!(
        text.contains("K_rho = 0") && text.contains("a = 0 at v = 1"),
        "{text}"
    );
}

#[test]
fn refuses_a_above_k_beta_at_v_max() {
    // K_rho = 3, dt = 0.1, v_max = 6: a = 1.8 >= K_beta = 1.5 (at v_min = 1, a = 0.3 is fine:
    // the top of the speed range breaks it).
    let err = check_loop(&gains(3.0, 1.5, 1.0, 6.0)).unwrap_err();
    let StabilityError::LoopBelowKBeta { a, v, k_beta, .. } = err.clone() else {
        panic!("{err:?}")
    };
    assert!((a - 1.8).abs() < 1e-9 && v == 6.0 && k_beta == 1.5);
    let text = err.to_string();
    assert!(
        text.contains("K_beta = 1.5") && text.contains("at v = 6") && text.contains("a = 1.8"),
        "{text}"
    );
    assert!(!loop_stable_at(3.0, 1.5, 6.0, 0.1) && loop_stable_at(3.0, 1.5, 1.0, 0.1));
}

#[test]
fn refuses_a_below_k_beta_minus_2() {
    // K_beta = 3: a = K_rho v_min dt = 0.5 * 10 * 0.1 = 0.5 <= K_beta - 2 = 1 (determinant -1.5).
    // (This bound is implied by the other two, so the last one breaks as well; the first
    // broken bound is the one named.)
    let err = check_loop(&gains(0.5, 3.0, 10.0, 20.0)).unwrap_err();
    let StabilityError::LoopAboveKBetaMinus2 { a, bound, v, .. } = err.clone() else {
        panic!("{err:?}")
    };
    assert!((a - 0.5).abs() < 1e-12 && bound == 1.0 && v == 10.0);
    let text = err.to_string();
    assert!(
        text.contains("K_beta - 2 = 1") && text.contains("a = 0.5 at v = 10"),
        "{text}"
    );
}

#[test]
fn refuses_a_below_2_k_beta_minus_4() {
    // K_beta = 3: a = 1.5 at v_min = 30 clears K_beta - 2 = 1 but not 2 K_beta - 4 = 2
    // (an eigenvalue at or below -1); v_max = 29.9... keeps a < K_beta at the top.
    let err = check_loop(&gains(0.5, 3.0, 30.0, 40.0)).unwrap_err();
    let StabilityError::LoopAbove2KBetaMinus4 { a, bound, v, .. } = err.clone() else {
        panic!("{err:?}")
    };
    assert!((a - 1.5).abs() < 1e-12 && bound == 2.0 && v == 30.0);
    let text = err.to_string();
    assert!(
        text.contains("2 K_beta - 4 = 2") && text.contains("a = 1.5 at v = 30"),
        "{text}"
    );
    assert!(nalgebra_loop_radius(0.5, 3.0, 30.0, 0.1) > 1.0);
}

#[test]
fn refuses_bad_period_and_speed_limits() {
    let bad_dt = Gains {
        dt: 0.0,
        ..Gains::table1_simulation()
    };
    assert!(check_loop(&bad_dt)
        .unwrap_err()
        .to_string()
        .contains("dt = 0"));
    let err = check_loop(&gains(0.3, 1.5, 3.0, 1.0)).unwrap_err();
    assert!(err.to_string().contains("v_min = 3, v_max = 1"), "{err}");
    assert!(check_loop(&gains(0.3, 1.5, f64::NAN, 1.0)).is_err());
}

#[test]
fn refuses_phase_chain_with_numbers() {
    // n = 4, K_gamma = 0.9: k = 3 gives 1 - 1.8 + 1.8 cos(3 pi / 4) = -2.0728.
    let err = check_chain(0.9, 4).unwrap_err();
    let StabilityError::PhaseChain {
        eigenvalue, k, n, ..
    } = err.clone()
    else {
        panic!("{err:?}")
    };
    assert!(
        (eigenvalue + 2.072_792_206).abs() < 1e-8 && n == 4 && k == 3,
        "{err:?}"
    );
    let text = err.to_string();
    assert!(
        text.contains("K_gamma = 0.9") && text.contains("n = 4") && text.contains("-2.07"),
        "{text}"
    );
    // check() refuses through the cluster sizes.
    let g = Gains {
        k_gamma: 0.7,
        ..Gains::table1_simulation()
    };
    assert!(check(&g, &[2]).is_ok()); // n = 2: lambda = 1 - 2 K_gamma = -0.4
    assert!(matches!(
        check(&g, &[2, 3]),
        Err(StabilityError::PhaseChain { n: 3, .. })
    ));
}
