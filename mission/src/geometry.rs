//! Poses, angle wrapping and the circle errors of the paper (eq. 5-11), clockwise or counter-clockwise.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, TAU};

/// A planar pose in the local ENU frame: metres, yaw counter-clockwise from east (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

impl Pose {
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// One Euler step of the paper's kinematics (eq. 2-4).
    pub fn step(&self, v: f64, omega: f64, dt: f64) -> Pose {
        Pose {
            x: self.x + v * self.theta.cos() * dt,
            y: self.y + v * self.theta.sin() * dt,
            theta: self.theta + omega * dt,
        }
    }

    /// The pose after `steps` Euler steps at constant (v, omega) (the tau look-ahead of sec. 2.4).
    pub fn predict(&self, v: f64, omega: f64, dt: f64, steps: u32) -> Pose {
        (0..steps).fold(*self, |p, _| p.step(v, omega, dt))
    }

    /// Distance to a point.
    pub fn distance_to(&self, x: f64, y: f64) -> f64 {
        (self.x - x).hypot(self.y - y)
    }
}

/// The circling direction. The paper circles clockwise (theta_des = gamma - pi/2, eq. 7).
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    #[default]
    Clockwise,
    CounterClockwise,
}

impl Direction {
    /// +1 for clockwise (the paper's signs), -1 for counter-clockwise (mirrored signs).
    pub fn sign(self) -> f64 {
        match self {
            Direction::Clockwise => 1.0,
            Direction::CounterClockwise => -1.0,
        }
    }
}

/// Wraps an angle to (-pi, pi]: the estimators' one, so the controller and the estimators
/// cannot disagree on the seam.
pub use estimation::heading::wrap_pi;

/// Wraps an angle to [0, 2pi).
pub fn wrap_two_pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    // rem_euclid can round up to exactly TAU for tiny negative inputs.
    if w >= TAU {
        0.0
    } else {
        w
    }
}

/// The errors of one vehicle about one centre (eq. 5-9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct CircleErrors {
    /// Distance to the centre (eq. 5).
    pub r: f64,
    /// Bearing of the vehicle seen from the centre, atan2 (eq. 6), in (-pi, pi].
    pub gamma: f64,
    /// R_des - r (eq. 8): positive inside the circle.
    pub rho: f64,
    /// Heading error (eq. 9) wrapped to (-pi, pi]. Clockwise: theta_des - theta with
    /// theta_des = gamma - pi/2. Counter-clockwise (mirrored): theta - theta_des with
    /// theta_des = gamma + pi/2, so that in both directions rho' = v sin(beta) (eq. 12)
    /// and positive beta points the vehicle inwards.
    pub beta: f64,
}

/// Bearing of (x, y) seen from (cx, cy), atan2, in (-pi, pi] (eq. 6).
pub fn bearing(cx: f64, cy: f64, x: f64, y: f64) -> f64 {
    (y - cy).atan2(x - cx)
}

/// The desired yaw on the circle at bearing gamma (eq. 7 clockwise; +pi/2 counter-clockwise).
pub fn desired_heading(gamma: f64, direction: Direction) -> f64 {
    wrap_pi(gamma - direction.sign() * FRAC_PI_2)
}

/// Circle errors (eq. 5-9) of `pose` about the centre (cx, cy) for a desired radius `r_des`.
pub fn circle_errors(
    pose: &Pose,
    cx: f64,
    cy: f64,
    r_des: f64,
    direction: Direction,
) -> CircleErrors {
    let r = pose.distance_to(cx, cy);
    let gamma = bearing(cx, cy, pose.x, pose.y);
    let theta_des = desired_heading(gamma, direction);
    let beta = wrap_pi(direction.sign() * (theta_des - pose.theta));
    CircleErrors {
        r,
        gamma,
        rho: r_des - r,
        beta,
    }
}

/// The phase gap from the predecessor to this vehicle, in [0, 2pi). Clockwise (the paper):
/// gamma_i - gamma_{i-1}; counter-clockwise (mirrored): gamma_{i-1} - gamma_i. In both
/// directions the predecessor is ahead of this vehicle by the gap along the motion.
pub fn phase_gap(gamma: f64, gamma_prev: f64, direction: Direction) -> f64 {
    wrap_two_pi(direction.sign() * (gamma - gamma_prev))
}

/// The phase error e_i (eq. 10): Delta gamma_des - gap, the gap wrapped to [0, 2pi) first,
/// then e_i wrapped to (-pi, pi] (paper-notes), so robots near the +-pi seam get no 2 pi kicks.
pub fn phase_error(gamma: f64, gamma_prev: f64, delta_gamma: f64, direction: Direction) -> f64 {
    wrap_pi(delta_gamma - phase_gap(gamma, gamma_prev, direction))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_pi_range_and_seam() {
        assert_eq!(wrap_pi(PI), PI);
        assert_eq!(wrap_pi(-PI), PI);
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(-3.0 * PI / 2.0) - PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(7.0 * TAU + 0.25) - 0.25).abs() < 1e-9);
    }

    #[test]
    fn wrap_two_pi_range() {
        assert_eq!(wrap_two_pi(0.0), 0.0);
        assert!((wrap_two_pi(-0.5) - (TAU - 0.5)).abs() < 1e-12);
        let tiny = wrap_two_pi(-1e-300);
        assert!((0.0..TAU).contains(&tiny));
    }
}
