//! Each controller equation against hand-worked numbers, the wrap seam, the chain ends and the guards.

use mission::control::{
    circle_command, eq16_turn_rate, eq22_speed, heading_law, speed, CircleSettings, Gains, Guard,
    COS_BETA_EPS,
};
use mission::geometry::{
    circle_errors, phase_error, phase_gap, wrap_pi, wrap_two_pi, Direction, Pose,
};
use mission::targets::Target;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn settings(direction: Direction) -> CircleSettings {
    CircleSettings {
        direction,
        r_des: 8.0,
        min_standoff: 2.0,
        heading_gain: 1.0,
        omega_max: None,
        rho_saturation: None,
    }
}

#[test]
fn eq2_4_euler_step() {
    // x += v cos(theta) dt, y += v sin(theta) dt, theta += omega dt; theta = pi/6, v = 2, dt = 0.5.
    let p = Pose::new(1.0, 2.0, PI / 6.0).step(2.0, 0.4, 0.5);
    assert!(close(p.x, 1.0 + 0.866_025_403_8, 1e-9), "{p:?}");
    assert!(close(p.y, 2.5, 1e-12), "{p:?}");
    assert!(close(p.theta, PI / 6.0 + 0.2, 1e-12), "{p:?}");
}

#[test]
fn eq27_target_moves_like_a_vehicle() {
    let mut t = Target {
        x: 0.0,
        y: 0.0,
        theta: FRAC_PI_2,
        v: 1.5,
        omega: -0.1,
    };
    t.step(2.0);
    assert!(close(t.x, 0.0, 1e-12) && close(t.y, 3.0, 1e-12), "{t:?}");
    assert!(close(t.theta, FRAC_PI_2 - 0.2, 1e-12));
    let mut still = Target::at(4.0, -1.0);
    still.step(10.0);
    assert_eq!((still.x, still.y), (4.0, -1.0));
}

#[test]
fn eq5_9_clockwise_errors() {
    // Robot at (3, 4) about a target at the origin: r = 5, gamma = atan2(4, 3) = 0.927295218,
    // theta_des = gamma - pi/2 = -0.643501109, rho = 8 - 5 = 3, beta = theta_des - theta.
    let e = circle_errors(
        &Pose::new(3.0, 4.0, -1.0),
        0.0,
        0.0,
        8.0,
        Direction::Clockwise,
    );
    assert!(close(e.r, 5.0, 1e-12));
    assert!(close(e.gamma, 0.927_295_218, 1e-9));
    assert!(close(e.rho, 3.0, 1e-12));
    assert!(close(e.beta, -0.643_501_109 + 1.0, 1e-9), "{e:?}");
    // About a target at (1, 1): dx = 2, dy = 3, r = sqrt(13) = 3.605551275.
    let e = circle_errors(
        &Pose::new(3.0, 4.0, 0.0),
        1.0,
        1.0,
        10.0,
        Direction::Clockwise,
    );
    assert!(close(e.r, 3.605_551_275, 1e-9));
    assert!(close(e.rho, 10.0 - 3.605_551_275, 1e-9));
    assert!(close(e.gamma, 0.982_793_723, 1e-9));
}

#[test]
fn counter_clockwise_mirrors_beta() {
    // On the circle at (8, 0), heading north is the CCW tangent: beta = 0. Heading north-west
    // (inwards) gives beta = +pi/4 in both directions (rho' = v sin(beta) > 0: moving in).
    let ccw = circle_errors(
        &Pose::new(8.0, 0.0, FRAC_PI_2),
        0.0,
        0.0,
        8.0,
        Direction::CounterClockwise,
    );
    assert!(close(ccw.beta, 0.0, 1e-12) && close(ccw.rho, 0.0, 1e-12));
    let ccw_in = circle_errors(
        &Pose::new(8.0, 0.0, 3.0 * PI / 4.0),
        0.0,
        0.0,
        8.0,
        Direction::CounterClockwise,
    );
    assert!(close(ccw_in.beta, PI / 4.0, 1e-12), "{ccw_in:?}");
    let cw_in = circle_errors(
        &Pose::new(8.0, 0.0, -3.0 * PI / 4.0),
        0.0,
        0.0,
        8.0,
        Direction::Clockwise,
    );
    assert!(close(cw_in.beta, PI / 4.0, 1e-12), "{cw_in:?}");
}

#[test]
fn eq16_hand_worked() {
    // Table 1 gains, dt = 0.1: K_beta/dt = 15, K_rho/dt = 3. v = 2, rho = 1, beta = 0.2, R = 8:
    // -2 cos(0.2)/7 + 15 * 0.2 + 3 * 1 = -0.280019022 + 3 + 3 = 5.719980978.
    let g = Gains::table1_simulation();
    assert!(close(
        eq16_turn_rate(&g, 2.0, 1.0, 0.2, 8.0),
        5.719_980_978,
        1e-8
    ));
    // On the circle with beta = 0 only the feed-forward term is left: -v / R.
    assert!(close(
        eq16_turn_rate(&g, 2.5, 0.0, 0.0, 8.0),
        -0.3125,
        1e-12
    ));
}

#[test]
fn eq22_hand_worked_and_chain_ends() {
    // (R - rho)/(R cos beta) = 7 / (8 * 0.980066578) = 0.892796489.
    let g = Gains::table1_simulation();
    let f = 0.892_796_489;
    // Middle of the chain: e_{i+1} - e_i = 0.01, R K_gamma/dt = 40: 0.89280 * (2.5 + 0.4).
    let mid = eq22_speed(&g, 1.0, 0.2, 8.0, Some(0.04), Some(0.05));
    assert!(close(mid, f * 2.9, 1e-8), "{mid}");
    // Order 0 drops e_i: only e_{i+1} = 0.03 counts: 0.89280 * (2.5 + 1.2).
    let first = eq22_speed(&g, 1.0, 0.2, 8.0, None, Some(0.03));
    assert!(close(first, f * 3.7, 1e-8), "{first}");
    // Order n-1 drops e_{i+1}: only -e_i = -0.03 counts: 0.89280 * (2.5 - 1.2).
    let last = eq22_speed(&g, 1.0, 0.2, 8.0, Some(0.03), None);
    assert!(close(last, f * 1.3, 1e-8), "{last}");
    // Clamping: 0.89280 * 3.7 = 3.303 > v_max = 3; 0.89280 * (2.5 - 2) = 0.446 < v_min = 1.
    assert_eq!(speed(&g, 1.0, 0.2, 8.0, None, Some(0.03)), (3.0, false));
    assert_eq!(speed(&g, 1.0, 0.2, 8.0, Some(0.05), None), (1.0, false));
    // Within limits it is eq. 22 itself.
    let (v, guarded) = speed(&g, 1.0, 0.2, 8.0, Some(0.03), None);
    assert!(close(v, f * 1.3, 1e-8) && !guarded);
}

#[test]
fn eq22_uses_the_vehicles_own_radius() {
    // R = 12, rho = 2: (10 / (12 cos 0)) (2.5 + 12 * 5 * 0.01) = 0.833333 * 3.1 = 2.583333.
    let g = Gains::table1_simulation();
    assert!(close(
        eq22_speed(&g, 2.0, 0.0, 12.0, None, Some(0.01)),
        2.583_333_333,
        1e-8
    ));
}

#[test]
fn cos_beta_guard_holds_v_nom_clamped() {
    let g = Gains::table1_simulation();
    // beta = pi/2 + 0.1: cos < 0 and eq. 22 would go negative; the guard gives v_nom = 2.5.
    let beta = FRAC_PI_2 + 0.1;
    assert!(eq22_speed(&g, 0.0, beta, 8.0, None, None) < 0.0);
    assert_eq!(speed(&g, 0.0, beta, 8.0, None, None), (2.5, true));
    // Just above the threshold eq. 22 is used (and saturates at v_max).
    let beta_ok = (COS_BETA_EPS * 1.01).acos();
    assert_eq!(speed(&g, 0.0, beta_ok, 8.0, None, None), (3.0, false));
    // v_nom outside the limits is clamped too.
    let fast = Gains { v_nom: 5.0, ..g };
    assert_eq!(speed(&fast, 0.0, beta, 8.0, None, None), (3.0, true));
    // And circle_command reports the guard.
    let pose = Pose::new(8.0, 0.0, -FRAC_PI_2 - beta); // beta = theta_des - theta
    let e = circle_errors(&pose, 0.0, 0.0, 8.0, Direction::Clockwise);
    assert!(close(e.beta, beta, 1e-12));
    let cmd = circle_command(
        &g,
        &settings(Direction::Clockwise),
        &e,
        pose.theta,
        None,
        None,
        None,
    );
    assert_eq!((cmd.v, cmd.guard), (2.5, Guard::CosBeta));
}

#[test]
fn standoff_guard_steers_away_and_never_divides_by_zero() {
    let g = Gains::table1_simulation();
    let s = settings(Direction::Clockwise);
    // Exactly on the target: r = 0. No NaN, v_min, guard reported.
    let on = Pose::new(0.0, 0.0, 1.0);
    let e = circle_errors(&on, 0.0, 0.0, 8.0, Direction::Clockwise);
    let cmd = circle_command(&g, &s, &e, on.theta, None, None, None);
    assert!(
        cmd.omega.is_finite() && cmd.v == 1.0 && cmd.guard == Guard::Standoff,
        "{cmd:?}"
    );
    // At (1, 0), 1 m < 2 m standoff, heading south: the way out is east (gamma = 0), so turn
    // left at heading_gain * pi/2.
    let near = Pose::new(1.0, 0.0, -FRAC_PI_2);
    let e = circle_errors(&near, 0.0, 0.0, 8.0, Direction::Clockwise);
    let cmd = circle_command(&g, &s, &e, near.theta, None, None, None);
    assert!(close(cmd.omega, FRAC_PI_2, 1e-12) && cmd.guard == Guard::Standoff);
    // With a turn-rate limit the escape respects it.
    let limited = CircleSettings {
        omega_max: Some(0.3),
        ..s
    };
    let cmd = circle_command(&g, &limited, &e, near.theta, None, None, None);
    assert_eq!(cmd.omega, 0.3);
    // Outside the standoff the normal law applies.
    let out = Pose::new(2.5, 0.0, -FRAC_PI_2);
    let e = circle_errors(&out, 0.0, 0.0, 8.0, Direction::Clockwise);
    let cmd = circle_command(&g, &s, &e, out.theta, None, None, None);
    assert_eq!(cmd.guard, Guard::None);
}

#[test]
fn circle_command_direction_signs() {
    // On the circle, tangent, no phase terms: v = v_nom = 2.5, omega = -v/R clockwise, +v/R CCW.
    let g = Gains::table1_simulation();
    let cw_pose = Pose::new(8.0, 0.0, -FRAC_PI_2);
    let e = circle_errors(&cw_pose, 0.0, 0.0, 8.0, Direction::Clockwise);
    let cmd = circle_command(
        &g,
        &settings(Direction::Clockwise),
        &e,
        cw_pose.theta,
        None,
        None,
        None,
    );
    assert!(
        close(cmd.v, 2.5, 1e-12) && close(cmd.omega, -0.3125, 1e-12),
        "{cmd:?}"
    );
    let ccw_pose = Pose::new(8.0, 0.0, FRAC_PI_2);
    let e = circle_errors(&ccw_pose, 0.0, 0.0, 8.0, Direction::CounterClockwise);
    let cmd = circle_command(
        &g,
        &settings(Direction::CounterClockwise),
        &e,
        ccw_pose.theta,
        None,
        None,
        None,
    );
    assert!(
        close(cmd.v, 2.5, 1e-12) && close(cmd.omega, 0.3125, 1e-12),
        "{cmd:?}"
    );
    // An estimated speed replaces v in eq. 16's feed-forward: -2 / 8.
    let e = circle_errors(&cw_pose, 0.0, 0.0, 8.0, Direction::Clockwise);
    let cmd = circle_command(
        &g,
        &settings(Direction::Clockwise),
        &e,
        cw_pose.theta,
        None,
        None,
        Some(2.0),
    );
    assert!(close(cmd.omega, -0.25, 1e-12) && close(cmd.v, 2.5, 1e-12));
}

#[test]
fn eq10_phase_error_hand_worked() {
    // Clockwise: gap = gamma_i - gamma_{i-1} = 1.0 - 0.2 = 0.8; e = pi/2 - 0.8 = 0.770796327.
    assert!(close(
        phase_error(1.0, 0.2, FRAC_PI_2, Direction::Clockwise),
        0.770_796_327,
        1e-9
    ));
    // Counter-clockwise mirrors the gap: gamma_{i-1} - gamma_i = 0.8 with the inputs swapped.
    assert!(close(
        phase_error(0.2, 1.0, FRAC_PI_2, Direction::CounterClockwise),
        0.770_796_327,
        1e-9
    ));
}

#[test]
fn wrap_seam_phase() {
    // Predecessor just below +pi, this robot a quarter turn further, i.e. past the seam at
    // -pi + (pi/2 - 0.04). Raw gap -3pi/2 -> wrapped pi/2: e = 0, not a 2 pi kick.
    let gp = PI - 0.04;
    let gi = -PI + (FRAC_PI_2 - 0.04);
    assert!(close(
        phase_gap(gi, gp, Direction::Clockwise),
        FRAC_PI_2,
        1e-12
    ));
    assert!(close(
        phase_error(gi, gp, FRAC_PI_2, Direction::Clockwise),
        0.0,
        1e-12
    ));
    // Same seam counter-clockwise: the predecessor sits at -pi + 0.04, this one a quarter turn
    // clockwise of it at pi - (pi/2 - 0.04).
    let gp = -PI + 0.04;
    let gi = PI - (FRAC_PI_2 - 0.04);
    assert!(close(
        phase_error(gi, gp, FRAC_PI_2, Direction::CounterClockwise),
        0.0,
        1e-12
    ));
    // e itself is wrapped to (-pi, pi]: Delta gamma = 2pi/3, gap 6.0 -> 2.0944 - 6 = -3.9056
    // -> +2.3776.
    let e = phase_error(6.0, 0.0, TAU / 3.0, Direction::Clockwise);
    assert!(close(e, TAU / 3.0 - 6.0 + TAU, 1e-12) && e > 0.0 && e <= PI);
    // Gap of exactly 0 (robots on top of each other) is 0, not 2 pi.
    assert!(close(phase_gap(0.3, 0.3, Direction::Clockwise), 0.0, 1e-15));
}

#[test]
fn wrap_seam_beta() {
    // theta just below +pi, theta_des just above -pi: beta is 0.1, not 0.1 - 2 pi.
    // Robot at (0, -8) about the origin: gamma = -pi/2, theta_des = -pi -> wrapped to pi.
    let p = Pose::new(0.0, -8.0, PI - 0.1);
    let e = circle_errors(&p, 0.0, 0.0, 8.0, Direction::Clockwise);
    assert!(close(e.beta, 0.1, 1e-12), "{e:?}");
    let p = Pose::new(0.0, -8.0, -PI + 0.1);
    let e = circle_errors(&p, 0.0, 0.0, 8.0, Direction::Clockwise);
    assert!(close(e.beta, -0.1, 1e-12), "{e:?}");
    // Many turns of accumulated yaw change nothing.
    let p = Pose::new(0.0, -8.0, PI - 0.1 + 6.0 * TAU);
    assert!(close(
        circle_errors(&p, 0.0, 0.0, 8.0, Direction::Clockwise).beta,
        0.1,
        1e-9
    ));
    assert!(close(wrap_pi(-PI), PI, 0.0) && wrap_two_pi(TAU) == 0.0);
}

#[test]
fn heading_law_wraps_and_limits() {
    // From pi - 0.1 to -pi + 0.1 is +0.2 (through the seam), gain 2 -> 0.4.
    assert!(close(
        heading_law(PI - 0.1, -PI + 0.1, 2.0, None),
        0.4,
        1e-12
    ));
    assert_eq!(heading_law(0.0, 2.0, 1.0, Some(0.5)), 0.5);
    assert_eq!(heading_law(0.0, -2.0, 1.0, Some(0.5)), -0.5);
}

#[test]
fn rho_saturation_limits_only_the_feedback_term() {
    use mission::control::{default_rho_saturation, turn_rate};
    let g = Gains::table1_simulation();
    // Default: (pi/3) K_beta / K_rho = 1.047197551 * 5 = 5.235987756 m.
    let s = default_rho_saturation(&g).unwrap();
    assert!(close(s, 5.235_987_756, 1e-8));
    // Inside the band it is eq. 16 exactly.
    assert_eq!(
        turn_rate(&g, 2.0, 1.0, 0.2, 8.0, Some(s)),
        eq16_turn_rate(&g, 2.0, 1.0, 0.2, 8.0)
    );
    // rho = -20 (r = 28), beta = 0.1: -2 cos(0.1)/28 + 15 * 0.1 + 3 * (-5.235987756)
    // = -0.071071 + 1.5 - 15.707963 = -14.279034; the feed-forward keeps the true r = 28.
    assert!(close(
        turn_rate(&g, 2.0, -20.0, 0.1, 8.0, Some(s)),
        -14.279_034_4,
        1e-6
    ));
    assert!(close(
        turn_rate(&g, 2.0, -20.0, 0.1, 8.0, None),
        -58.571_071,
        1e-5
    ));
    // No saturation for a gain set where it is meaningless.
    assert_eq!(default_rho_saturation(&Gains { k_rho: 0.0, ..g }), None);
}
