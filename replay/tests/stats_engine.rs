//! Stats engine on synthetic inputs with closed-form answers.

use std::f64::consts::{FRAC_PI_2, PI};

use mission::targets::Target;
use replay::stats::{Input, StatsEngine, StatsOptions, VehicleParams, VehicleStats, Window};

const R_DES: f64 = 8.0;

fn params(name: &str, delta: f64) -> VehicleParams {
    VehicleParams {
        name: name.into(),
        r_des: R_DES,
        delta_gamma_des: delta,
        direction: replay_direction(),
    }
}

fn replay_direction() -> replay::stats::Direction {
    replay::stats::Direction::Clockwise
}

/// Clockwise circle of radius `r` about the origin, angular rate `w` (rad/s), starting at phase `phi0`.
fn circle(r: f64, w: f64, phi0: f64, t: f64) -> (f64, f64, f64) {
    let phi = phi0 - w * t;
    (r * phi.cos(), r * phi.sin(), phi - FRAC_PI_2)
}

fn target_at_origin() -> Vec<Target> {
    vec![Target {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        v: 0.0,
        omega: 0.0,
    }]
}

#[test]
fn exact_circle_gives_the_radius_error_and_zero_beta() {
    let r = R_DES - 1.5;
    let mut engine = StatsEngine::new(StatsOptions {
        window: Window::All,
        ..StatsOptions::default()
    });
    let a = engine.add_vehicle(params("a", FRAC_PI_2));
    engine.push(
        a,
        0.0,
        Input::Targets {
            t: 0.0,
            targets: target_at_origin(),
        },
    );
    // fixes at 1 Hz, headings at 4 Hz offset by 0.1 s: the heading is interpolated to the fix time.
    for k in 0..400 {
        let t = k as f64 * 0.25 + 0.1;
        let (_, _, yaw) = circle(r, 0.1, 0.3, t);
        engine.push(
            a,
            t,
            Input::Heading {
                t,
                yaw: replay_wrap(yaw),
            },
        );
        if k % 4 == 0 && k > 0 {
            let tf = k as f64 * 0.25;
            let (x, y, _) = circle(r, 0.1, 0.3, tf);
            engine.push(a, t, Input::Fix { t: tf, x, y });
        }
    }
    let stats = engine.finish();
    let s = &stats[0];
    assert_eq!(s.rho.count, 99);
    assert!((s.rho.mean().unwrap() - 1.5).abs() < 1e-9, "{:?}", s.rho);
    assert!(s.rho.std_population().unwrap() < 1e-9);
    // linear interpolation of yaw over 0.25 s at 0.1 rad/s is exact for a constant turn rate
    assert!(s.beta.mean().unwrap().abs() < 1e-9, "{:?}", s.beta);
    assert!(s.beta.std_population().unwrap() < 1e-9);
    assert_eq!(s.gamma.count, 0);
}

fn replay_wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

#[test]
fn fixed_phase_offset_to_the_predecessor_gives_that_gamma() {
    let offset = 1.2; // rad behind... measured as gamma = Delta gamma_des - e
    let mut engine = StatsEngine::new(StatsOptions {
        window: Window::All,
        ..StatsOptions::default()
    });
    let lead = engine.add_vehicle(params("lead", FRAC_PI_2));
    let follow = engine.add_vehicle(params("follow", FRAC_PI_2));
    for v in [lead, follow] {
        engine.push(
            v,
            0.0,
            Input::Targets {
                t: 0.0,
                targets: target_at_origin(),
            },
        );
    }
    engine.push(
        lead,
        0.0,
        Input::Control {
            t: 0.0,
            circumnavigating: true,
            order: Some(0),
            cluster: None,
        },
    );
    engine.push(
        follow,
        0.0,
        Input::Control {
            t: 0.0,
            circumnavigating: true,
            order: Some(1),
            cluster: None,
        },
    );
    for k in 0..200 {
        let t = k as f64 * 0.5;
        // the follower's fixes come 0.2 s after the leader's: the leader is interpolated.
        let (x, y, yaw) = circle(R_DES, 0.05, 0.0, t);
        engine.push(lead, t, Input::Heading { t, yaw });
        engine.push(lead, t, Input::Fix { t, x, y });
        let tf = t + 0.2;
        let (x, y, yaw) = circle(R_DES, 0.05, offset, tf);
        engine.push(follow, tf, Input::Heading { t: tf, yaw });
        engine.push(follow, tf, Input::Fix { t: tf, x, y });
    }
    let stats = engine.finish();
    let f = &stats[1];
    assert!(f.gamma.count > 190, "{:?} {:?}", f.gamma, f.skipped);
    // chord interpolation over 0.5 s at 0.05 rad/s shifts the bearing by < 1e-3 rad
    assert!(
        (f.gamma.mean().unwrap() - offset).abs() < 1e-3,
        "{:?}",
        f.gamma
    );
    assert!(f.gamma.std_population().unwrap() < 1e-3);
    assert!(f.rho.mean().unwrap().abs() < 1e-9);
    assert_eq!(
        stats[0].gamma.count, 0,
        "the first in the order has no predecessor"
    );
}

/// 40 s of transit at 20 m, then 60 s circling 0.5 m inside R_des, under `window`.
fn transit_then_circle(window: Window) -> VehicleStats {
    let mut engine = StatsEngine::new(StatsOptions {
        window,
        ..StatsOptions::default()
    });
    let a = engine.add_vehicle(params("a", FRAC_PI_2));
    engine.push(
        a,
        0.0,
        Input::Targets {
            t: 0.0,
            targets: target_at_origin(),
        },
    );
    for k in 0..100 {
        let t = k as f64;
        if k == 0 || k == 40 {
            engine.push(
                a,
                t,
                Input::Control {
                    t,
                    circumnavigating: k == 40,
                    order: Some(0),
                    cluster: None,
                },
            );
        }
        let r = if k < 40 { 20.0 } else { R_DES - 0.5 };
        let (x, y, yaw) = circle(r, 0.1, 0.0, t);
        engine.push(a, t, Input::Heading { t, yaw });
        engine.push(a, t, Input::Fix { t, x, y });
    }
    engine.finish().remove(0)
}

/// `replay stats --from/--to` means what `demo --settle` means: circumnavigation only, within
/// the window; `--any-state` counts the transit too.
#[test]
fn a_from_to_window_counts_circumnavigation_unless_any_state() {
    let between = transit_then_circle(Window::CircumnavigatingBetween {
        from: 20.0,
        to: 70.0,
    });
    assert_eq!(between.rho.count, 31, "circling samples 40..=70 s");
    assert!((between.rho.mean().unwrap() - 0.5).abs() < 1e-9);
    let any = transit_then_circle(Window::Range {
        from: 20.0,
        to: 70.0,
    });
    assert_eq!(any.rho.count, 51, "every sample 20..=70 s");
}

#[test]
fn default_window_counts_only_circumnavigation() {
    let mut engine = StatsEngine::new(StatsOptions::default());
    let a = engine.add_vehicle(params("a", FRAC_PI_2));
    engine.push(
        a,
        0.0,
        Input::Targets {
            t: 0.0,
            targets: target_at_origin(),
        },
    );
    engine.push(
        a,
        0.0,
        Input::Control {
            t: 0.0,
            circumnavigating: false,
            order: Some(0),
            cluster: None,
        },
    );
    for k in 0..100 {
        let t = k as f64;
        if k == 40 {
            engine.push(
                a,
                t,
                Input::Control {
                    t,
                    circumnavigating: true,
                    order: Some(0),
                    cluster: None,
                },
            );
        }
        let r = if k < 40 { 20.0 } else { R_DES - 0.5 };
        let (x, y, yaw) = circle(r, 0.1, 0.0, t);
        engine.push(a, t, Input::Heading { t, yaw });
        engine.push(a, t, Input::Fix { t, x, y });
    }
    let s = &engine.finish()[0];
    assert_eq!(s.rho.count, 60);
    assert_eq!(s.skipped.outside_window, 40);
    assert!((s.rho.mean().unwrap() - 0.5).abs() < 1e-9);
}

#[test]
fn json_has_exactly_the_issue_shape_and_nulls_without_a_neighbour() {
    use replay::stats::{rows_to_json, rows_to_table, Convention, TestRow};
    let row = TestRow {
        name: "single target".into(),
        vehicle: "iver-1".into(),
        samples: 3,
        rho_avg: Some(2.5),
        sigma_rho: Some(0.5),
        beta_avg: Some(-0.25),
        sigma_beta: Some(0.125),
        gamma_avg: None,
        sigma_gamma: None,
    };
    assert_eq!(
        rows_to_json(std::slice::from_ref(&row)),
        r#"{"tests":[{"name":"single target","vehicle":"iver-1","samples":3,"rho_avg":2.5,"sigma_rho":0.5,"beta_avg":-0.25,"sigma_beta":0.125,"gamma_avg":null,"sigma_gamma":null}]}"#
    );
    let table = rows_to_table(&[row], Convention::Signed);
    assert!(
        table.contains("rho_avg (m)") && !table.contains("gamma_avg"),
        "{table}"
    );
    assert!(
        table.contains("2.5000") && table.contains("-0.2500"),
        "{table}"
    );
    assert!(table.contains("population standard deviation"));
}

/// Two clusters circling one target set: each has an order 0 and an order 1. The follower of
/// cluster 1 takes gamma against cluster 1's leader (offset 1.2 rad), never cluster 0's (which
/// is pushed first and sits 2.5 rad away).
#[test]
fn the_predecessor_is_taken_from_the_followers_own_cluster() {
    let offset = 1.2;
    let mut engine = StatsEngine::new(StatsOptions {
        window: Window::All,
        ..StatsOptions::default()
    });
    let other_lead = engine.add_vehicle(params("other-lead", FRAC_PI_2));
    let lead = engine.add_vehicle(params("lead", FRAC_PI_2));
    let follow = engine.add_vehicle(params("follow", FRAC_PI_2));
    for (v, order, cluster) in [(other_lead, 0, 0), (lead, 0, 1), (follow, 1, 1)] {
        engine.push(
            v,
            0.0,
            Input::Targets {
                t: 0.0,
                targets: target_at_origin(),
            },
        );
        engine.push(
            v,
            0.0,
            Input::Control {
                t: 0.0,
                circumnavigating: true,
                order: Some(order),
                cluster: Some(cluster),
            },
        );
    }
    for k in 0..200 {
        let t = k as f64 * 0.5;
        for (v, phase) in [(other_lead, -1.3), (lead, 0.0)] {
            let (x, y, yaw) = circle(R_DES, 0.05, phase, t);
            engine.push(v, t, Input::Heading { t, yaw });
            engine.push(v, t, Input::Fix { t, x, y });
        }
        let tf = t + 0.2;
        let (x, y, yaw) = circle(R_DES, 0.05, offset, tf);
        engine.push(follow, tf, Input::Heading { t: tf, yaw });
        engine.push(follow, tf, Input::Fix { t: tf, x, y });
    }
    let stats = engine.finish();
    let f = &stats[2];
    assert!(f.gamma.count > 190, "{:?} {:?}", f.gamma, f.skipped);
    assert!(
        (f.gamma.mean().unwrap() - offset).abs() < 1e-3,
        "gamma {:?}: taken against the other cluster's leader",
        f.gamma
    );
}

/// The follower of cluster 1 alone, its two order-0 candidates known only from their reports:
/// cluster 1's leader 1.2 rad ahead about the follower's target at the origin, cluster 0's
/// circling its own target 100 m east. `clustered` reports carry the sender's cluster; older
/// logs' do not, and then the candidate nearest the follower's cluster centre is taken. Gamma
/// is the phase to the right leader in both, in each of 16 engines (the old code took whichever
/// candidate its hash map gave first: one run in two got cluster 0's leader).
fn follower_alone_with_two_leaders(clustered: bool) -> VehicleStats {
    let offset = 1.2;
    let mut engine = StatsEngine::new(StatsOptions {
        window: Window::All,
        ..StatsOptions::default()
    });
    let follow = engine.add_vehicle(params("follow", FRAC_PI_2));
    let mut targets = target_at_origin();
    targets.push(Target::at(100.0, 0.0));
    engine.push(follow, 0.0, Input::Targets { t: 0.0, targets });
    let control = Input::Control {
        t: 0.0,
        circumnavigating: true,
        order: Some(1),
        cluster: Some(1),
    };
    engine.push(follow, 0.0, control);
    for k in 0..200 {
        let t = k as f64 * 0.5;
        let leaders = [
            ("lead-of-0", 0, (100.0, 0.0), -1.0),
            ("lead-of-1", 1, (0.0, 0.0), 0.0),
        ];
        for (name, cluster, (cx, cy), phase) in leaders {
            let (x, y, _) = circle(R_DES, 0.05, phase, t);
            let report = Input::Peer {
                t,
                name: name.into(),
                x: cx + x,
                y: cy + y,
                order: Some(0),
                cluster: clustered.then_some(cluster),
            };
            engine.push(follow, t, report);
        }
        let tf = t + 0.2;
        let (x, y, yaw) = circle(R_DES, 0.05, offset, tf);
        engine.push(follow, tf, Input::Heading { t: tf, yaw });
        engine.push(follow, tf, Input::Fix { t: tf, x, y });
    }
    engine.finish().remove(0)
}

#[test]
fn a_predecessor_known_from_reports_alone_is_of_the_followers_cluster() {
    for clustered in [true, false] {
        for run in 0..16 {
            let f = follower_alone_with_two_leaders(clustered);
            assert!(f.gamma.count > 190, "{:?} {:?}", f.gamma, f.skipped);
            // chord interpolation over 0.5 s at 0.05 rad/s shifts the bearing by < 1e-3 rad
            assert!(
                (f.gamma.mean().unwrap() - 1.2).abs() < 1e-3,
                "clustered {clustered}, run {run}: gamma {:?} taken against cluster 0's leader",
                f.gamma
            );
        }
    }
}
