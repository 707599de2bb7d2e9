//! The motion estimators on synthetic trajectories (straight, constant turn, the paper's circle)
//! with seeded noise, 10 s dropouts and fixes that arrive 1 s late.
//!
//! Sensors (see `common::Sensors::field_like`): fixes at 1 Hz with sigma = 1 m per axis, stamped
//! with their time of validity but delivered 1 s late; headings at 2 Hz, sigma = 1 deg; a 10 s
//! dropout of everything at t = 100 s and a 10 s dropout of fixes at t = 200 s. Errors are
//! `estimate(now)` against the truth at every arrival after a 30 s warm-up.
//!
//! Bounds, and why:
//! - decaying weights, v: a secant over T = 4 s has noise sqrt(2) sigma / T = 0.35 m/s per axis;
//!   the cross-track part biases |chord| upwards by about (sqrt(2) sigma)^2 / (2 v T^2) = 0.11 m/s
//!   at 0.56 m/s (the paper's circle), 0.08 m/s at 0.8 m/s. Bias plus averaged noise: RMS < 0.2 m/s.
//! - decaying weights, omega: a heading difference over 2 s has noise sqrt(2) 1 deg / 2 s =
//!   0.012 rad/s; the half-life of 5 s at 2 Hz averages about 29 samples, overlapping in fours, so
//!   0.012 / sqrt(29 / 4) = 0.0046: RMS < 0.005 rad/s.
//! - decaying weights, position: the last fix (1 m per axis, so 1.41 m in the plane) extrapolated
//!   over the 1 s latency with the estimated v: RMS < 2 m.
//! - Kalman: its own steady-state standard deviations for this tuning (double integrator with
//!   white-noise acceleration q observed with noise density r: sigma_rate^2 = sqrt(2) q^(3/4) r^(1/4))
//!   are 0.07 m/s for v (q = 5e-4, r = 1 m^2 s) and 0.0014 rad/s for omega (q = 3e-7,
//!   r = (1 deg)^2 x 0.5 s). The truth is steadier than the model assumes, so the RMS errors must
//!   be below those: v < 0.07 m/s, omega < 0.0014 rad/s; position < 1 m (it averages fixes).
//! - And on the same data the Kalman filter's RMS errors in v and omega are below the decaying
//!   weights' (asserted per trajectory and seed).

mod common;

use common::{feed, run, Arc, Delivery, Sample, Sensors};
use estimation::motion::{
    DecayingWeights, DecayingWeightsConfig, EstimatorConfig, HeadingSample, Kalman, KalmanConfig,
    MotionEstimator, PositionFix, Rejected,
};

const WARM_UP_S: f64 = 30.0;
const SEEDS: [u64; 3] = [1, 2, 3];
const TRAJECTORIES: [(&str, Arc); 3] = [
    ("straight", Arc::STRAIGHT),
    ("constant turn", Arc::TURN),
    ("paper circle", Arc::PAPER_CIRCLE),
];

fn ekf_config() -> KalmanConfig {
    KalmanConfig {
        fix_sigma_m: 1.0,
        heading_sigma_rad: 1f64.to_radians(),
        speed_noise: 5e-4,
        turn_rate_noise: 3e-7,
        yaw_noise: 1e-6,
        ..KalmanConfig::default()
    }
}

fn dw() -> DecayingWeights {
    DecayingWeights::new(DecayingWeightsConfig::default()).unwrap()
}

fn ekf() -> Kalman {
    Kalman::new(ekf_config()).unwrap()
}

#[test]
fn both_estimators_stay_within_their_bounds_and_the_kalman_filter_wins() {
    for (name, arc) in TRAJECTORIES {
        for seed in SEEDS {
            let stream = Sensors::field_like(seed).stream(&arc);
            let a = run(&mut dw(), &arc, &stream, WARM_UP_S);
            let b = run(&mut ekf(), &arc, &stream, WARM_UP_S);
            let ctx = format!("{name}, seed {seed}:\n  decaying {a:?}\n  kalman   {b:?}");
            println!("{ctx}");
            assert!(a.samples > 700 && b.samples == a.samples, "{ctx}");
            assert!(a.v_rms < 0.2, "{ctx}");
            assert!(a.omega_rms < 0.005, "{ctx}");
            assert!(a.position_rms < 2.0, "{ctx}");
            assert!(b.v_rms < 0.07, "{ctx}");
            assert!(b.omega_rms < 0.0014, "{ctx}");
            assert!(b.position_rms < 1.0, "{ctx}");
            assert!(b.yaw_rms < 1f64.to_radians(), "{ctx}");
            assert!(b.v_rms < a.v_rms, "kalman v not better: {ctx}");
            assert!(b.omega_rms < a.omega_rms, "kalman omega not better: {ctx}");
            assert_eq!((a.rejected, b.rejected), (0, 0), "{ctx}");
        }
    }
}

#[test]
fn kalman_covariance_is_consistent_with_its_errors() {
    // the reported sigma of v must cover the actual error most of the time (the truth is steadier
    // than the model, so the filter may be conservative but must not be overconfident)
    let arc = Arc::PAPER_CIRCLE;
    let stream = Sensors::field_like(7).stream(&arc);
    let mut f = ekf();
    let (mut inside, mut total) = (0, 0);
    for d in &stream {
        feed(&mut f, d);
        if d.arrival < WARM_UP_S {
            continue;
        }
        let m = f.estimate(d.arrival).unwrap();
        let p = m.covariance.unwrap();
        for (i, row) in p.iter().enumerate() {
            assert!(row[i] > 0.0);
            for (j, cell) in row.iter().enumerate() {
                assert_eq!(*cell, p[j][i]);
            }
        }
        let (x, y, _) = arc.pose(d.arrival);
        let err2 = (m.x - x).powi(2) + (m.y - y).powi(2);
        total += 1;
        // 2-D: the 2-sigma ellipse of a circular Gaussian holds 86 %
        if err2 < 4.0 * 0.5 * (p[0][0] + p[1][1]) {
            inside += 1;
        }
        assert!(
            (m.v - arc.v).abs() < 4.0 * p[3][3].sqrt(),
            "v at {}: {m:?}",
            d.arrival
        );
    }
    let share = inside as f64 / total as f64;
    assert!(
        share > 0.8,
        "only {share} of position errors inside 2 sigma"
    );
}

#[test]
fn a_late_fix_is_fused_at_its_own_time() {
    // the same samples fed in arrival order (fixes 1 s late) and in order of validity must give
    // the same filter: the late fix rolls the filter back and the later headings are re-fused
    let arc = Arc::PAPER_CIRCLE;
    let stream = Sensors::field_like(3).stream(&arc);
    let mut by_validity = stream.clone();
    let valid_at = |d: &Delivery| match d.sample {
        Sample::Fix(f) => f.t,
        Sample::Heading(h) => h.t,
    };
    by_validity.sort_by(|a, b| valid_at(a).total_cmp(&valid_at(b)));
    let (mut late, mut ordered) = (ekf(), ekf());
    for d in &stream {
        feed(&mut late, d);
    }
    for d in &by_validity {
        feed(&mut ordered, d);
    }
    let (a, b) = (
        late.estimate(301.0).unwrap(),
        ordered.estimate(301.0).unwrap(),
    );
    for (u, w) in [
        (a.x, b.x),
        (a.y, b.y),
        (a.yaw, b.yaw),
        (a.v, b.v),
        (a.omega, b.omega),
    ] {
        assert!((u - w).abs() < 1e-9, "{a:?}\n{b:?}");
    }
    // the decaying-weight estimator uses the fix's own time in its secants, so latency does not
    // bias its speed; it would only bias a position that was not extrapolated
    assert_eq!(late.rejected(), 0);
}

#[test]
fn configured_fix_latency_moves_arrival_stamps_to_validity() {
    // fixes stamped with their arrival time, and the filter told they are 1 s late, give the
    // same result as fixes stamped with their validity time
    let arc = Arc::TURN;
    let stream = Sensors::field_like(4).stream(&arc);
    let arrival_stamped: Vec<Delivery> = stream
        .iter()
        .map(|d| match d.sample {
            Sample::Fix(f) => Delivery {
                arrival: d.arrival,
                sample: Sample::Fix(PositionFix { t: d.arrival, ..f }),
            },
            _ => *d,
        })
        .collect();
    let mut told = Kalman::new(KalmanConfig {
        fix_latency_s: 1.0,
        ..ekf_config()
    })
    .unwrap();
    let mut plain = ekf();
    let mut naive = ekf();
    for (d, s) in arrival_stamped.iter().zip(&stream) {
        feed(&mut told, d);
        feed(&mut naive, d);
        feed(&mut plain, s);
    }
    let t = 300.5;
    let (a, b, c) = (
        told.estimate(t).unwrap(),
        plain.estimate(t).unwrap(),
        naive.estimate(t).unwrap(),
    );
    assert!(
        (a.x - b.x).abs() < 1e-9 && (a.y - b.y).abs() < 1e-9,
        "{a:?}\n{b:?}"
    );
    // ignoring the latency puts the vehicle about v x 1 s behind
    let (x, y, _) = arc.pose(t);
    let naive_err = (c.x - x).hypot(c.y - y);
    let told_err = (a.x - x).hypot(a.y - y);
    assert!(
        naive_err > told_err + 0.4,
        "naive {naive_err} m, told {told_err} m"
    );
}

/// The circle stream with five fixes moved 40 m away, at t = 50, 80, 130, 170, 250 s.
fn with_outliers(seed: u64) -> Vec<Delivery> {
    let mut stream = Sensors::field_like(seed).stream(&Arc::PAPER_CIRCLE);
    for d in stream.iter_mut() {
        if let Sample::Fix(f) = &mut d.sample {
            if [50.0, 80.0, 130.0, 170.0, 250.0].contains(&f.t) {
                f.x += 40.0;
            }
        }
    }
    stream
}

#[test]
fn outliers_are_rejected_and_counted() {
    let arc = Arc::PAPER_CIRCLE;
    let stream = with_outliers(5);
    let (mut a, mut b) = (dw(), ekf());
    let ea = run(&mut a, &arc, &stream, WARM_UP_S);
    let eb = run(&mut b, &arc, &stream, WARM_UP_S);
    assert_eq!(ea.rejected, 5, "{ea:?}");
    assert_eq!(eb.rejected, 5, "{eb:?}");
    assert_eq!(b.forced_acceptances(), 0);
    // and the estimates are as good as without them
    assert!(ea.v_rms < 0.2 && ea.position_rms < 2.0, "{ea:?}");
    assert!(eb.v_rms < 0.07 && eb.position_rms < 1.0, "{eb:?}");

    let mut fresh = dw();
    fresh
        .on_fix(PositionFix {
            t: 0.0,
            x: 0.0,
            y: 0.0,
        })
        .unwrap();
    let why = fresh
        .on_fix(PositionFix {
            t: 1.0,
            x: 30.0,
            y: 0.0,
        })
        .unwrap_err();
    assert!(matches!(why, Rejected::TooFast { speed_mps, .. } if (speed_mps - 30.0).abs() < 1e-9));
    assert!(why.to_string().contains("max_speed_mps = 3"), "{why}");
    let json = serde_json::to_value(&why).unwrap();
    assert_eq!(json["reason"], "too_fast");
    assert_eq!(json["speed_mps"], 30.0);
    let why = fresh
        .on_fix(PositionFix {
            t: 0.0,
            x: 0.0,
            y: 0.0,
        })
        .unwrap_err();
    assert!(matches!(why, Rejected::OutOfOrder { .. }));
    let why = fresh
        .on_fix(PositionFix {
            t: 2.0,
            x: f64::NAN,
            y: 0.0,
        })
        .unwrap_err();
    assert!(matches!(why, Rejected::NonFinite { .. }));
    let why = fresh
        .on_heading(HeadingSample {
            t: 2.0,
            yaw: f64::INFINITY,
        })
        .unwrap_err();
    assert!(matches!(why, Rejected::NonFinite { .. }));
    assert_eq!(fresh.rejected(), 4);
}

/// A straight run whose fixes are all 60 m east from t = 150 s on (say the GPS switched datum).
fn jumped_stream() -> (Arc, Vec<Delivery>) {
    let arc = Arc::STRAIGHT;
    let mut stream = Sensors::field_like(6).stream(&arc);
    for d in stream.iter_mut() {
        if let Sample::Fix(f) = &mut d.sample {
            if f.t >= 150.0 {
                f.x += 60.0;
            }
        }
    }
    (arc, stream)
}

#[test]
fn kalman_recovers_from_a_lasting_jump() {
    // from t = 150 s every fix is 60 m east (say the GPS switched datum): after five rejections
    // the filter takes a fix with its position widened, and follows the new positions
    let (arc, stream) = jumped_stream();
    let mut f = ekf();
    for d in stream.iter().filter(|d| d.arrival <= 180.0) {
        feed(&mut f, d);
    }
    assert_eq!(f.rejected(), 5);
    assert_eq!(f.forced_acceptances(), 1);
    let m = f.estimate(180.0).unwrap();
    let (x, y, _) = arc.pose(180.0);
    assert!((m.x - (x + 60.0)).hypot(m.y - y) < 3.0, "{m:?}");
    assert!((m.v - arc.v).abs() < 0.3, "{m:?}");
}

#[test]
fn decaying_weights_restart_after_a_lasting_jump() {
    let (arc, stream) = jumped_stream();
    let mut e = dw();
    for d in stream.iter().filter(|d| d.arrival <= 180.0) {
        feed(&mut e, d);
    }
    // fixes 150..154 rejected, 155 restarts the secants
    assert_eq!((e.rejected(), e.restarts()), (5, 1));
    let m = e.estimate(180.0).unwrap();
    let (x, y, _) = arc.pose(180.0);
    assert!((m.x - (x + 60.0)).hypot(m.y - y) < 3.0, "{m:?}");
    assert!((m.v - arc.v).abs() < 0.3, "{m:?}");
}

#[test]
fn a_clock_stepping_back_restarts_both() {
    // samples up to t = 1000 s, then the clock restarts at 0: after five rejections each
    // estimator starts again from the new times
    let arc = Arc::STRAIGHT;
    let first = Sensors::field_like(8).stream(&arc);
    let mut ests: Vec<Box<dyn MotionEstimator>> = vec![Box::new(dw()), Box::new(ekf())];
    for e in ests.iter_mut() {
        for d in first.iter().filter(|d| d.arrival < 60.0) {
            let shifted = match d.sample {
                Sample::Fix(f) => Sample::Fix(PositionFix {
                    t: f.t + 1000.0,
                    ..f
                }),
                Sample::Heading(h) => Sample::Heading(HeadingSample {
                    t: h.t + 1000.0,
                    ..h
                }),
            };
            feed(
                e.as_mut(),
                &Delivery {
                    arrival: d.arrival + 1000.0,
                    sample: shifted,
                },
            );
        }
        for d in first.iter().filter(|d| (60.0..120.0).contains(&d.arrival)) {
            feed(e.as_mut(), d);
        }
        let m = e.estimate(119.0).expect("restarted");
        let (x, y, _) = arc.pose(119.0);
        assert!((m.x - x).hypot(m.y - y) < 3.0, "{m:?}");
        assert!(m.last_fix_t < 200.0, "{m:?}");
        assert!(e.rejected() >= 5);
    }
}

/// A unicycle from the origin at `yaw0` and speed `v0`, integrated in `steps` steps of `dt`:
/// (t, x, y, yaw) at each. While `target(t)` gives (v, omega), both approach it as a first-order
/// lag of `tau`; while it gives `None`, they hold.
fn lagged_truth(
    dt: f64,
    steps: usize,
    tau: f64,
    (yaw0, v0): (f64, f64),
    target: impl Fn(f64) -> Option<(f64, f64)>,
) -> Vec<(f64, f64, f64, f64)> {
    let mut truth = vec![(0.0, 0.0, 0.0, yaw0)];
    let (mut v, mut w) = (v0, 0.0);
    for k in 1..=steps {
        let t = k as f64 * dt;
        if let Some((v_target, w_target)) = target(t) {
            let lag = (-dt / tau).exp();
            v = v_target + (v - v_target) * lag;
            w = w_target + (w - w_target) * lag;
        }
        let &(_, x, y, yaw) = truth.last().unwrap();
        truth.push((
            t,
            x + v * dt * yaw.cos(),
            y + v * dt * yaw.sin(),
            yaw + w * dt,
        ));
    }
    truth
}

#[test]
fn predict_uses_the_commands_already_issued() {
    // The vehicle runs straight at 0.5 m/s; at t = 100 s it is commanded 1.5 m/s and 0.1 rad/s and
    // responds as a first-order lag with tau = 3 s (the filter's configured response). Sensors are
    // noise free. At t = 100.5 s, predict(103.5) must land where the vehicle will be; the estimate
    // at constant v and omega (what the decaying weights give) misses by metres.
    let tau: f64 = 3.0;
    let (t_cmd, v0, v1, w1) = (100.0, 0.5, 1.5, 0.1);
    // the truth, integrated finely
    let dt = 0.001;
    let truth = lagged_truth(dt, 110_000, tau, (0.3, v0), |t| {
        (t > t_cmd).then_some((v1, w1))
    });
    let at = |t: f64| truth[(t / dt).round() as usize];
    let mut f = Kalman::new(KalmanConfig {
        command: estimation::motion::CommandResponse {
            delay_s: 0.0,
            time_constant_s: tau,
        },
        ..ekf_config()
    })
    .unwrap();
    let mut d = dw();
    f.on_command(0.0, v0, 0.0);
    f.on_command(t_cmd, v1, w1);
    for k in 0..=201 {
        let t = k as f64 * 0.5;
        let (_, x, y, yaw) = at(t);
        let h = HeadingSample { t, yaw };
        let _ = f.on_heading(h);
        let _ = d.on_heading(h);
        if k % 2 == 0 {
            let fix = PositionFix { t, x, y };
            let _ = f.on_fix(fix);
            let _ = d.on_fix(fix);
        }
    }
    let (now, ahead) = (100.5, 103.5);
    let (_, x, y, yaw) = at(ahead);
    let p = f.predict(ahead).unwrap();
    let c = d.predict(ahead).unwrap();
    let e_pred = (p.x - x).hypot(p.y - y);
    let e_const = (c.x - x).hypot(c.y - y);
    assert!(
        e_pred < 0.15,
        "predicted {p:?}, truth ({x}, {y}), error {e_pred}"
    );
    assert!((p.yaw - yaw).abs() < 0.02, "{p:?} yaw {yaw}");
    assert!(e_const > 1.0, "constant-velocity error {e_const}");
    // predict's v follows the lag: 1.5 - 1.0 exp(-3.5 / 3) = 1.19 m/s at 103.5 s
    let v_expected = v1 + (v0 - v1) * (-(ahead - t_cmd) / tau).exp();
    assert!((p.v - v_expected).abs() < 0.05, "{p:?} v {v_expected}");
    // the filter anticipated the response before any fix could show it: v at 100.5 s is
    // 1.5 - exp(-0.5 / 3) = 0.65 m/s
    let e = f.estimate(now).unwrap();
    assert!(
        (e.v - (v1 + (v0 - v1) * (-(now - t_cmd) / tau).exp())).abs() < 0.02,
        "{e:?}"
    );
    // with fuse_commands off, only predict() applies the commands (from a state that has not seen
    // the response yet): worse, but still much better than constant velocity
    let e_unfused = {
        let mut g = Kalman::new(KalmanConfig {
            fuse_commands: false,
            ..f.config().clone()
        })
        .unwrap();
        g.on_command(0.0, v0, 0.0);
        g.on_command(t_cmd, v1, w1);
        for k in 0..=201 {
            let t = k as f64 * 0.5;
            let (_, x, y, yaw) = at(t);
            let _ = g.on_heading(HeadingSample { t, yaw });
            if k % 2 == 0 {
                let _ = g.on_fix(PositionFix { t, x, y });
            }
        }
        let q = g.predict(ahead).unwrap();
        (q.x - x).hypot(q.y - y)
    };
    assert!(
        e_unfused < 0.5 * e_const,
        "unfused {e_unfused}, constant {e_const}"
    );
    // releasing the commands (NaN) returns estimate() to constant v and omega
    f.on_command(now, f64::NAN, f64::NAN);
    let released = f.predict(ahead).unwrap();
    assert!((released.v - e.v).abs() < 1e-9, "{released:?}");
}

#[test]
fn nothing_is_estimated_before_enough_data() {
    for mut e in [
        Box::new(dw()) as Box<dyn MotionEstimator>,
        Box::new(ekf()) as Box<dyn MotionEstimator>,
    ] {
        assert!(e.estimate(0.0).is_none());
        e.on_fix(PositionFix {
            t: 0.0,
            x: 1.0,
            y: 2.0,
        })
        .unwrap();
        assert!(e.estimate(0.0).is_none(), "a fix alone gives no heading");
        e.on_heading(HeadingSample { t: 0.0, yaw: 1.0 }).unwrap();
        e.on_heading(HeadingSample { t: 2.0, yaw: 1.2 }).unwrap();
        e.on_fix(PositionFix {
            t: 4.0,
            x: 3.0,
            y: 2.0,
        })
        .unwrap();
        let m = e.estimate(4.0).expect("enough data now");
        assert_eq!((m.last_fix_t, m.last_heading_t), (4.0, 2.0));
    }
}

#[test]
fn decaying_weights_hand_worked() {
    // Headings at 0, 2, 4 s: 0, 0.2, 0.8 rad, so turn-rate samples (span 2 s) of 0.1 rad/s at 2 s
    // and 0.3 rad/s at 4 s; with a 4 s half-life the first weighs 0.5^(1/2) at 4 s:
    // omega = (0.5^(1/2) x 0.1 + 0.3) / (0.5^(1/2) + 1).
    // Fixes at 0, 4, 8 s moving 4 m then 8 m: secants of 1 and 2 m/s (span 4 s), each lengthened
    // from chord to arc by (d/2) / sin(d/2), d = omega x 4 s; the first weighs 0.5 at 8 s:
    // v = (0.5 x 1 + 2) / 1.5 x (d/2) / sin(d/2).
    let mut e = DecayingWeights::new(DecayingWeightsConfig {
        half_life_s: 4.0,
        ..DecayingWeightsConfig::default()
    })
    .unwrap();
    for (t, yaw) in [(0.0, 0.0), (2.0, 0.2), (4.0, 0.8)] {
        e.on_heading(HeadingSample { t, yaw }).unwrap();
    }
    for (t, x) in [(0.0, 0.0), (4.0, 4.0), (8.0, 12.0)] {
        e.on_fix(PositionFix { t, x, y: 0.0 }).unwrap();
    }
    let m = e.estimate(8.0).unwrap();
    let w = 0.5f64.sqrt();
    let omega = (w * 0.1 + 0.3) / (w + 1.0);
    assert!((m.omega - omega).abs() < 1e-12, "{m:?}");
    let half = 0.5 * omega * 4.0;
    let v = (0.5 * 1.0 + 2.0) / 1.5 * half / half.sin();
    assert!((m.v - v).abs() < 1e-12, "{m:?} vs {v}");
    // the yaw at the last fix (8 s): the last heading (0.8 at 4 s) advanced by omega x 4 s
    assert!((m.yaw - (0.8 + omega * 4.0)).abs() < 1e-12, "{m:?}");
    assert_eq!((m.x, m.y), (12.0, 0.0));
    // 2 s later: along the arc at (v, omega)
    let later = e.estimate(10.0).unwrap();
    let yaw_mid = m.yaw + omega;
    let chord = v * 2.0 * omega.sin() / omega;
    assert!(
        (later.x - (12.0 + chord * yaw_mid.cos())).abs() < 1e-9,
        "{later:?}"
    );
    assert!((later.y - chord * yaw_mid.sin()).abs() < 1e-9, "{later:?}");
}

#[test]
fn config_from_toml() {
    #[derive(serde::Deserialize)]
    struct Mission {
        estimator: EstimatorConfig,
    }
    let m: Mission = toml::from_str(
        r#"
        [estimator]
        kind = "decaying_weights"
        half_life_s = 8.0
        max_speed_mps = 2.5
        "#,
    )
    .unwrap();
    match &m.estimator {
        EstimatorConfig::DecayingWeights(c) => {
            assert_eq!(c.half_life_s, 8.0);
            assert_eq!(c.max_speed_mps, 2.5);
            assert_eq!(
                c.secant_span_s,
                DecayingWeightsConfig::default().secant_span_s
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(m.estimator.build().is_ok());

    let k: Mission = toml::from_str(
        r#"
        [estimator]
        kind = "kalman"
        fix_sigma_m = 2.0
        fix_latency_s = 1.0
        [estimator.command]
        delay_s = 1.0
        time_constant_s = 2.0
        "#,
    )
    .unwrap();
    let EstimatorConfig::Kalman(c) = &k.estimator else {
        panic!("not kalman");
    };
    assert_eq!((c.fix_sigma_m, c.fix_latency_s), (2.0, 1.0));
    assert_eq!((c.command.delay_s, c.command.time_constant_s), (1.0, 2.0));
    assert!(k.estimator.build().is_ok());

    let unknown = toml::from_str::<Mission>("[estimator]\nkind = \"kalman\"\nfix_sigma = 2.0\n")
        .err()
        .unwrap()
        .to_string();
    assert!(unknown.contains("fix_sigma"), "{unknown}");
    let bad_kind = toml::from_str::<Mission>("[estimator]\nkind = \"particle\"\n")
        .err()
        .unwrap()
        .to_string();
    assert!(bad_kind.contains("particle"), "{bad_kind}");

    let out_of_range = EstimatorConfig::Kalman(KalmanConfig {
        history_s: 0.5,
        fix_latency_s: 1.0,
        ..KalmanConfig::default()
    });
    let err = out_of_range.build().err().unwrap().to_string();
    assert!(err.contains("history_s") && err.contains("0.5"), "{err}");
    let negative = EstimatorConfig::DecayingWeights(DecayingWeightsConfig {
        half_life_s: -1.0,
        ..DecayingWeightsConfig::default()
    });
    let err = negative.validate().unwrap_err().to_string();
    assert!(err.contains("half_life_s") && err.contains("-1"), "{err}");
}

/// The paper's circle until t = 100 s, then speed 0.56 -> 1.0 m/s and turn rate -0.07 -> -0.12
/// rad/s as a first-order lag (tau = 3 s), with field-like noise; returns the truth (t, x, y, yaw,
/// v, omega) every 1 ms.
fn manoeuvre_truth() -> Vec<[f64; 6]> {
    let (tau, dt) = (3.0f64, 0.001);
    let mut s = [0.0, 8.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.56, -0.07];
    let mut out = vec![s];
    for k in 1..=200_000 {
        let t = k as f64 * dt;
        let [_, x, y, yaw, v, w] = s;
        let (v, w) = if t > 100.0 {
            let lag = (-dt / tau).exp();
            (1.0 + (v - 1.0) * lag, -0.12 + (w + 0.12) * lag)
        } else {
            (v, w)
        };
        s = [
            t,
            x + v * dt * yaw.cos(),
            y + v * dt * yaw.sin(),
            yaw + w * dt,
            v,
            w,
        ];
        out.push(s);
    }
    out
}

#[test]
fn both_follow_a_change_of_speed_and_turn_rate() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let truth = manoeuvre_truth();
    let at = |t: f64| truth[(t / 0.001).round() as usize];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let fix_noise = Normal::new(0.0, 1.0).unwrap();
    let heading_noise = Normal::new(0.0, 1f64.to_radians()).unwrap();
    // the executive commands the change at 100 s; the filter that knows it anticipates
    // the default process noise (tuned for a vehicle that manoeuvres, unlike the steady test above)
    let tuned = || {
        Kalman::new(KalmanConfig {
            fix_sigma_m: 1.0,
            heading_sigma_rad: 1f64.to_radians(),
            ..KalmanConfig::default()
        })
        .unwrap()
    };
    let mut informed = tuned();
    informed.on_command(0.0, 0.56, -0.07);
    informed.on_command(100.0, 1.0, -0.12);
    let mut ests: Vec<Box<dyn MotionEstimator>> =
        vec![Box::new(dw()), Box::new(tuned()), Box::new(informed)];
    let mut worst_after = [[0.0f64; 2]; 3];
    let mut err_at_105 = [0.0f64; 3];
    for k in 0..=399 {
        let t = k as f64 * 0.5;
        let [_, x, y, yaw, _, _] = at(t);
        let h = HeadingSample {
            t,
            yaw: estimation::heading::wrap_pi(yaw + heading_noise.sample(&mut rng)),
        };
        let fix = PositionFix {
            t,
            x: x + fix_noise.sample(&mut rng),
            y: y + fix_noise.sample(&mut rng),
        };
        for (i, e) in ests.iter_mut().enumerate() {
            let _ = e.on_heading(h);
            if k % 2 == 0 {
                let _ = e.on_fix(fix);
            }
            let Some(m) = e.estimate(t) else {
                assert!(t < 10.0, "no estimate at {t} s");
                continue;
            };
            let [_, _, _, _, v, w] = at(t);
            if t == 105.0 {
                err_at_105[i] = (m.v - v).abs();
            }
            // 30 s after the change (10 time constants of the vehicle) each has settled
            if t >= 130.0 {
                worst_after[i][0] = worst_after[i][0].max((m.v - v).abs());
                worst_after[i][1] = worst_after[i][1].max((m.omega - w).abs());
            }
        }
    }
    // settled bounds: the steady-state ones of the main test, at the new speed, with margin for
    // the max over 70 s rather than the RMS
    assert!(
        worst_after[0][0] < 0.4 && worst_after[0][1] < 0.01,
        "{worst_after:?}"
    );
    assert!(
        worst_after[1][0] < 0.2 && worst_after[1][1] < 0.01,
        "{worst_after:?}"
    );
    assert!(
        worst_after[2][0] < 0.2 && worst_after[2][1] < 0.01,
        "{worst_after:?}"
    );
    // 5 s after the command the truth is at 1 - 0.44 exp(-5/3) = 0.92 m/s: the filter told of the
    // command is within 0.1 m/s, the others still lag
    assert!(err_at_105[2] < 0.1, "{err_at_105:?}");
    assert!(
        err_at_105[2] < err_at_105[1] && err_at_105[2] < err_at_105[0],
        "{err_at_105:?}"
    );
    let rejected: Vec<u64> = ests.iter().map(|e| e.rejected()).collect();
    // the uninformed filter may gate a heading or two while its model lags the turn; the
    // informed one must not
    assert!(
        rejected[0] == 0 && rejected[1] <= 2 && rejected[2] == 0,
        "{rejected:?}"
    );
    println!(
        "max |error| (v, omega) after 130 s {worst_after:?}; |v error| at 105 s {err_at_105:?}"
    );
}

/// The paper's circle as `field_like` sensors without dropouts see it in a water `current`
/// (m/s; fixes see the drift c t) with a compass reading `deviation` (rad) clockwise of the yaw.
fn circle_in_current(seed: u64, current: [f64; 2], deviation: f64) -> (Sensors, Vec<Delivery>) {
    let sensors = Sensors {
        full_dropouts: Vec::new(),
        fix_dropouts: Vec::new(),
        ..Sensors::field_like(seed)
    };
    let stream = sensors
        .stream(&Arc::PAPER_CIRCLE)
        .into_iter()
        .map(|mut d| {
            match &mut d.sample {
                Sample::Fix(f) => {
                    f.x += current[0] * f.t;
                    f.y += current[1] * f.t;
                }
                Sample::Heading(h) => h.yaw = estimation::heading::wrap_pi(h.yaw - deviation),
            }
            d
        })
        .collect();
    (sensors, stream)
}

/// A water current carries the paper's circle: fixes see the circle through the water plus
/// the drift c t, the compass only the heading. Sensors as `field_like` without dropouts.
/// With `max_current_mps` set the EKF finds the current (measured errors at most 0.02 m/s after
/// 150 s over three seeds; bound 0.03 m/s, under a third of the 0.1 m/s current) and its course
/// over ground follows the true one (measured RMS 0.019-0.022 rad, bound 0.035, against up to
/// 0.18 rad between heading and course); without it the current stays exactly zero, and the
/// position 3 s ahead (what lag compensation acts on) is worse (measured 1.0-1.1 m against
/// 0.5-0.7 m with it). The streams are seeded, so the run is deterministic.
#[test]
fn the_kalman_filter_estimates_a_water_current() {
    let current = [0.08, 0.06];
    let truth = Arc::PAPER_CIRCLE;
    let ground = |t: f64| {
        let (x, y, yaw) = truth.pose(t);
        let velocity = (
            truth.v * yaw.cos() + current[0],
            truth.v * yaw.sin() + current[1],
        );
        (x + current[0] * t, y + current[1] * t, velocity)
    };
    let with_current = KalmanConfig {
        max_current_mps: 0.5,
        current_noise: 1e-6,
        ..ekf_config()
    };
    for seed in SEEDS {
        let (sensors, stream) = circle_in_current(seed, current, 0.0);
        let mut plain = ekf();
        let mut drifting = Kalman::new(with_current.clone()).unwrap();
        let (mut course_sq, mut ahead_plain_sq, mut ahead_drifting_sq, mut n) =
            (0.0, 0.0, 0.0, 0usize);
        for d in &stream {
            feed(&mut plain, d);
            feed(&mut drifting, d);
            if d.arrival < 150.0 || d.arrival > sensors.duration_s - 3.0 {
                continue;
            }
            let (Some(p), Some(m)) = (plain.estimate(d.arrival), drifting.estimate(d.arrival))
            else {
                continue;
            };
            assert_eq!(
                p.current,
                [0.0, 0.0],
                "seed {seed}: unestimated current moved"
            );
            let error =
                ((m.current[0] - current[0]).powi(2) + (m.current[1] - current[1]).powi(2)).sqrt();
            assert!(
                error < 0.03,
                "seed {seed}, t = {:.1}: current {:?} against {current:?}",
                d.arrival,
                m.current
            );
            let (_, _, (ve, vn)) = ground(d.arrival);
            let (course, _) = m.course_over_ground();
            course_sq += estimation::heading::angle_diff(course, vn.atan2(ve)).powi(2);
            let (x3, y3, _) = ground(d.arrival + 3.0);
            let miss = |e: estimation::motion::MotionEstimate| (e.x - x3).hypot(e.y - y3);
            ahead_plain_sq += miss(plain.predict(d.arrival + 3.0).unwrap()).powi(2);
            ahead_drifting_sq += miss(drifting.predict(d.arrival + 3.0).unwrap()).powi(2);
            n += 1;
        }
        assert!(n > 100, "seed {seed}: only {n} samples");
        let rms = |sq: f64| (sq / n as f64).sqrt();
        eprintln!(
            "seed {seed}: course RMS {:.4} rad; 3 s ahead RMS {:.3} m with the current, {:.3} m without",
            rms(course_sq),
            rms(ahead_drifting_sq),
            rms(ahead_plain_sq)
        );
        assert!(
            rms(course_sq) < 0.035,
            "seed {seed}: course RMS {:.4}",
            rms(course_sq)
        );
        assert!(
            rms(ahead_drifting_sq) < rms(ahead_plain_sq),
            "seed {seed}: 3 s ahead {:.3} m with the current, {:.3} m without",
            rms(ahead_drifting_sq),
            rms(ahead_plain_sq)
        );
    }
}

/// A compass that reads 12 deg clockwise of the heading (a deviation) on the paper's circle in a
/// current: fixes see the course over ground, the compass the heading less the deviation. With
/// `max_compass_deviation_deg` set the EKF finds the deviation beside the current, and its yaw
/// follows the true heading; without it the yaw keeps the compass's error. Measured (seeds 1-3,
/// after 150 s): deviation error at most 0.012-0.024 rad (bound 0.03), yaw RMS 0.008-0.011 rad
/// against 0.208-0.211 without the state (bound: a third of it).
#[test]
fn the_kalman_filter_estimates_a_compass_deviation() {
    let deviation = 12f64.to_radians();
    let current = [0.04, 0.03];
    let truth = Arc::PAPER_CIRCLE;
    let config = |max_compass_deviation_deg| KalmanConfig {
        max_current_mps: 0.5,
        current_noise: 1e-6,
        max_compass_deviation_deg,
        ..ekf_config()
    };
    for seed in SEEDS {
        let (_, stream) = circle_in_current(seed, current, deviation);
        let mut blind = Kalman::new(config(0.0)).unwrap();
        let mut seeing = Kalman::new(config(20.0)).unwrap();
        let (mut yaw_blind_sq, mut yaw_seeing_sq, mut worst, mut n) = (0.0, 0.0, 0.0f64, 0usize);
        for d in &stream {
            feed(&mut blind, d);
            feed(&mut seeing, d);
            if d.arrival < 150.0 {
                continue;
            }
            let (Some(b), Some(s)) = (blind.estimate(d.arrival), seeing.estimate(d.arrival)) else {
                continue;
            };
            let (_, _, yaw) = truth.pose(d.arrival);
            let error = |e: f64| estimation::heading::angle_diff(e, yaw);
            yaw_blind_sq += error(b.yaw).powi(2);
            yaw_seeing_sq += error(s.yaw).powi(2);
            worst = worst.max((seeing.compass_deviation() - deviation).abs());
            n += 1;
        }
        assert!(n > 100, "seed {seed}: only {n} samples");
        let rms = |sq: f64| (sq / n as f64).sqrt();
        eprintln!(
            "seed {seed}: deviation error at most {:.4} rad; yaw RMS {:.4} rad with the state, {:.4} without; blind deviation {}",
            worst,
            rms(yaw_seeing_sq),
            rms(yaw_blind_sq),
            blind.compass_deviation()
        );
        assert_eq!(
            blind.compass_deviation(),
            0.0,
            "seed {seed}: unestimated deviation moved"
        );
        assert!(worst < 0.03, "seed {seed}: deviation off by {worst:.4} rad");
        assert!(
            rms(yaw_seeing_sq) < 0.35 * rms(yaw_blind_sq),
            "seed {seed}: yaw RMS {:.4} with the state, {:.4} without",
            rms(yaw_seeing_sq),
            rms(yaw_blind_sq)
        );
    }
}

/// The map from command to response is off: commanded 0.6 m/s and 0.08 rad/s (then changed
/// every 60 s), the vehicle gives 80 % of the speed and 70 % of the turn rate, through the
/// configured 3 s lag. Fixes at 1 Hz and headings at 2 Hz with seeded noise (a sum of uniforms,
/// 0.3 m and 0.5 deg wide). With
/// `max_gain_error` the EKF learns both gains and predicts 3 s ahead where the vehicle goes;
/// without it the prediction follows the map. Measured (seeds 1-3, from 200 s, every sample): gains
/// within 0.024-0.038 (speed; bound 0.06) and 0.009-0.016 (turn; bound 0.03) of the truth, 3 s-ahead
/// RMS 0.188-0.192 m against 0.641-0.681 m (ratio 0.28-0.30; bound 0.4).
#[test]
fn the_kalman_filter_learns_command_gains_that_are_off() {
    use rand::{Rng, SeedableRng};
    let (speed_gain, turn_gain, tau) = (0.8, 0.7, 3.0);
    let commands = [
        (0.0, 0.6, 0.08),
        (60.0, 0.9, -0.05),
        (120.0, 0.5, 0.1),
        (180.0, 0.7, -0.08),
    ];
    let command_at = |t: f64| {
        let i = commands.iter().rposition(|c| c.0 <= t).unwrap_or(0);
        (commands[i].1, commands[i].2)
    };
    // The truth, integrated finely: (t, x, y, yaw).
    let dt = 0.01;
    let truth = lagged_truth(dt, 40_000, tau, (0.0, 0.0), |t| {
        let (vc, wc) = command_at(t);
        Some((speed_gain * vc, turn_gain * wc))
    });
    let at = |t: f64| truth[(t / dt).round() as usize];
    let config = |max_gain_error| KalmanConfig {
        fix_sigma_m: 0.3,
        heading_sigma_rad: 0.5f64.to_radians(),
        turn_rate_noise: 1e-5,
        max_gain_error,
        ..KalmanConfig::default()
    };
    for seed in SEEDS {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut noise = |sd: f64| {
            sd * (rng.random::<f64>() + rng.random::<f64>() + rng.random::<f64>() - 1.5) * 2.0
        };
        let mut learning = Kalman::new(config(0.5)).unwrap();
        let mut fixed = Kalman::new(config(0.0)).unwrap();
        for c in commands {
            learning.on_command(c.0, c.1, c.2);
            fixed.on_command(c.0, c.1, c.2);
        }
        let (mut sq_learning, mut sq_fixed, mut n) = (0.0, 0.0, 0usize);
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..=790 {
            let t = k as f64 * 0.5;
            let (_, x, y, yaw) = at(t);
            let h = HeadingSample {
                t,
                yaw: yaw + noise(0.5f64.to_radians()),
            };
            let _ = learning.on_heading(h);
            let _ = fixed.on_heading(h);
            if k % 2 == 0 {
                let fix = PositionFix {
                    t,
                    x: x + noise(0.3),
                    y: y + noise(0.3),
                };
                let _ = learning.on_fix(fix);
                let _ = fixed.on_fix(fix);
            }
            if t < 200.0 {
                continue;
            }
            let (gs, gt) = learning.command_gains();
            worst = (
                worst.0.max((gs - speed_gain).abs()),
                worst.1.max((gt - turn_gain).abs()),
            );
            let (_, x3, y3, _) = at(t + 3.0);
            let miss = |e: estimation::motion::MotionEstimate| (e.x - x3).hypot(e.y - y3);
            sq_learning += miss(learning.predict(t + 3.0).unwrap()).powi(2);
            sq_fixed += miss(fixed.predict(t + 3.0).unwrap()).powi(2);
            n += 1;
        }
        let rms = |sq: f64| (sq / n as f64).sqrt();
        eprintln!(
            "seed {seed}: gains off by at most {:.4} (speed), {:.4} (turn); 3 s ahead RMS {:.3} m learning, {:.3} m not",
            worst.0,
            worst.1,
            rms(sq_learning),
            rms(sq_fixed)
        );
        assert_eq!(
            fixed.command_gains(),
            (1.0, 1.0),
            "seed {seed}: fixed gains moved"
        );
        assert!(
            worst.0 < 0.06 && worst.1 < 0.03,
            "seed {seed}: gains off by {worst:?}"
        );
        assert!(
            rms(sq_learning) < 0.4 * rms(sq_fixed),
            "seed {seed}: 3 s ahead {:.3} m learning, {:.3} m not",
            rms(sq_learning),
            rms(sq_fixed)
        );
    }
}
