//! The one place replay reaches the controller's geometry (mission::geometry), so the statistics use
//! the same rho, beta and phase-error code as the controller.
//!
//! TEMPORARY: until the `ctrl` branch lands this holds a stand-in with the agreed shape.

use std::f64::consts::PI;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Clockwise,
    CounterClockwise,
}

/// Wraps to (-pi, pi].
pub fn wrap_to_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(2.0 * PI) - PI;
    if w <= -PI {
        w + 2.0 * PI
    } else {
        w
    }
}

/// rho and beta of `pose` about `target` for radius `r_des`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CircleErrors {
    pub rho: f64,
    pub beta: f64,
}

pub fn circle_errors(
    pose: &Pose,
    target: (f64, f64),
    r_des: f64,
    direction: Direction,
) -> CircleErrors {
    let dx = pose.x - target.0;
    let dy = pose.y - target.1;
    let r = dx.hypot(dy);
    let gamma = dy.atan2(dx);
    let theta_des = match direction {
        Direction::Clockwise => gamma - PI / 2.0,
        Direction::CounterClockwise => gamma + PI / 2.0,
    };
    CircleErrors {
        rho: r_des - r,
        beta: wrap_to_pi(theta_des - pose.theta),
    }
}

/// e = Delta gamma_des - gap, gap = gamma_i - gamma_(i-1) wrapped to [0, 2 pi), e wrapped to (-pi, pi].
pub fn phase_error(
    own_bearing: f64,
    prev_bearing: f64,
    delta_gamma_des: f64,
    direction: Direction,
) -> f64 {
    let raw = match direction {
        Direction::Clockwise => own_bearing - prev_bearing,
        Direction::CounterClockwise => prev_bearing - own_bearing,
    };
    let gap = raw.rem_euclid(2.0 * PI);
    wrap_to_pi(delta_gamma_des - gap)
}
