//! Compass headings (degrees clockwise from north, magnetic) <-> yaw (radians counter-clockwise from
//! east, true), and the angle wrapping every angle difference goes through.
//!
//! True heading = magnetic heading + declination (east positive, as `$OSI` reports it);
//! yaw = pi/2 - true heading.

use std::f64::consts::{PI, TAU};

/// Wraps an angle (rad) to (-pi, pi]. Non-finite input gives NaN.
pub fn wrap_pi(a: f64) -> f64 {
    let r = (a + PI).rem_euclid(TAU) - PI;
    // rem_euclid gives [-pi, pi) up to round-off; move the -pi end to +pi
    if r <= -PI {
        r + TAU
    } else {
        r
    }
}

/// Wraps an angle (rad) to [0, 2 pi).
pub fn wrap_two_pi(a: f64) -> f64 {
    let r = a.rem_euclid(TAU);
    // rem_euclid of a tiny negative number rounds to exactly TAU
    if r >= TAU {
        0.0
    } else {
        r
    }
}

/// Wraps an angle (deg) to [0, 360).
pub fn wrap_360(a: f64) -> f64 {
    let r = a.rem_euclid(360.0);
    if r >= 360.0 {
        0.0
    } else {
        r
    }
}

/// The signed smallest rotation from `from` to `to` (rad), in (-pi, pi].
pub fn angle_diff(to: f64, from: f64) -> f64 {
    wrap_pi(to - from)
}

/// Compass heading (deg clockwise from magnetic north) and declination (deg, east positive)
/// -> yaw (rad counter-clockwise from east, true), wrapped to (-pi, pi].
pub fn compass_to_yaw(compass_deg: f64, declination_deg: f64) -> f64 {
    wrap_pi(PI / 2.0 - (compass_deg + declination_deg).to_radians())
}

/// Yaw (rad counter-clockwise from east, true) and declination (deg, east positive) -> compass
/// heading (deg clockwise from magnetic north) in [0, 360): what a commanded yaw becomes in `$OMS`.
pub fn yaw_to_compass(yaw_rad: f64, declination_deg: f64) -> f64 {
    wrap_360(90.0 - yaw_rad.to_degrees() - declination_deg)
}

/// True heading (deg clockwise from true north, [0, 360)) from a compass heading and declination.
pub fn true_heading_deg(compass_deg: f64, declination_deg: f64) -> f64 {
    wrap_360(compass_deg + declination_deg)
}
