//! Compass <-> yaw conventions on all four quadrants and the 0/360 seam, and their properties.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use estimation::heading::{
    angle_diff, compass_to_yaw, true_heading_deg, wrap_360, wrap_pi, wrap_two_pi, yaw_to_compass,
};
use proptest::prelude::*;

const EPS: f64 = 1e-12;

#[test]
fn compass_quadrants_without_declination() {
    // (compass deg clockwise from north, yaw rad counter-clockwise from east)
    let cases = [
        (0.0, FRAC_PI_2),
        (45.0, FRAC_PI_4),
        (90.0, 0.0),
        (135.0, -FRAC_PI_4),
        (180.0, -FRAC_PI_2),
        (225.0, -3.0 * FRAC_PI_4),
        (270.0, PI),
        (315.0, 3.0 * FRAC_PI_4),
    ];
    for (compass, yaw) in cases {
        let got = compass_to_yaw(compass, 0.0);
        assert!(
            (got - yaw).abs() < EPS,
            "compass {compass}: yaw {got}, want {yaw}"
        );
        let back = yaw_to_compass(yaw, 0.0);
        assert!(
            (back - compass).abs() < 1e-9,
            "yaw {yaw}: compass {back}, want {compass}"
        );
    }
    // west is +pi, never -pi
    assert_eq!(compass_to_yaw(270.0, 0.0), PI);
}

#[test]
fn declination_is_east_positive() {
    // magnetic 350 with declination 12 E is true 2 deg: yaw 88 deg
    assert!((compass_to_yaw(350.0, 12.0) - 88f64.to_radians()).abs() < EPS);
    assert!((true_heading_deg(350.0, 12.0) - 2.0).abs() < 1e-9);
    // magnetic 10 with declination 14 W is true 356 deg: yaw 94 deg
    assert!((compass_to_yaw(10.0, -14.0) - 94f64.to_radians()).abs() < EPS);
    // commanding true north with 10 deg W declination means a compass heading of 10 deg
    assert!((yaw_to_compass(FRAC_PI_2, -10.0) - 10.0).abs() < 1e-9);
    // and with 10 deg E declination, 350 deg
    assert!((yaw_to_compass(FRAC_PI_2, 10.0) - 350.0).abs() < 1e-9);
}

#[test]
fn the_zero_360_seam() {
    assert!((compass_to_yaw(359.9, 0.0) - 90.1f64.to_radians()).abs() < EPS);
    assert!((compass_to_yaw(0.1, 0.0) - 89.9f64.to_radians()).abs() < EPS);
    assert!((compass_to_yaw(360.0, 0.0) - FRAC_PI_2).abs() < EPS);
    assert!((compass_to_yaw(-0.5, 0.0) - 90.5f64.to_radians()).abs() < EPS);
    assert_eq!(yaw_to_compass(FRAC_PI_2, 0.0), 0.0);
    let just_left_of_north = yaw_to_compass(FRAC_PI_2 + 1e-3, 0.0);
    assert!((just_left_of_north - (360.0 - 1e-3f64.to_degrees())).abs() < 1e-9);
    let just_right = yaw_to_compass(FRAC_PI_2 - 1e-3, 0.0);
    assert!((just_right - 1e-3f64.to_degrees()).abs() < 1e-9);
    // a value that rounds to 360 is reported as 0
    assert_eq!(wrap_360(-1e-15), 0.0);
    assert_eq!(wrap_two_pi(-1e-17), 0.0);
    // across the seam the heading difference is small, not 358 deg
    let d = angle_diff(compass_to_yaw(1.0, 0.0), compass_to_yaw(359.0, 0.0));
    assert!((d + 2f64.to_radians()).abs() < EPS, "{d}");
}

#[test]
fn wrapping_ends() {
    assert_eq!(wrap_pi(PI), PI);
    assert_eq!(wrap_pi(-PI), PI);
    assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
    assert!((wrap_pi(-FRAC_PI_2 - 2.0 * PI) + FRAC_PI_2).abs() < 1e-12);
    assert!(wrap_pi(f64::NAN).is_nan());
    assert!((angle_diff(-3.0, 3.0) - (2.0 * PI - 6.0)).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn compass_yaw_round_trip(compass in -720.0f64..720.0, decl in -30.0f64..30.0) {
        let yaw = compass_to_yaw(compass, decl);
        prop_assert!(yaw > -PI && yaw <= PI);
        let back = yaw_to_compass(yaw, decl);
        prop_assert!((0.0..360.0).contains(&back));
        let diff = wrap_360(back - compass + 180.0) - 180.0;
        prop_assert!(diff.abs() < 1e-9, "{} -> {} -> {}", compass, yaw, back);
    }

    #[test]
    fn yaw_compass_round_trip(yaw in -10.0f64..10.0, decl in -30.0f64..30.0) {
        let c = yaw_to_compass(yaw, decl);
        prop_assert!((0.0..360.0).contains(&c));
        let back = compass_to_yaw(c, decl);
        prop_assert!(angle_diff(back, yaw).abs() < 1e-9);
    }

    /// A clockwise turn on the compass is a negative yaw change, by the same angle.
    #[test]
    fn clockwise_compass_is_negative_yaw(compass in 0.0f64..360.0, turn in -170.0f64..170.0) {
        let d = angle_diff(compass_to_yaw(compass + turn, 3.0), compass_to_yaw(compass, 3.0));
        prop_assert!((d + turn.to_radians()).abs() < 1e-9);
    }

    #[test]
    fn wrap_pi_is_in_range_and_equivalent(a in -100.0f64..100.0) {
        let w = wrap_pi(a);
        prop_assert!(w > -PI && w <= PI);
        let k = (a - w) / (2.0 * PI);
        prop_assert!((k - k.round()).abs() < 1e-9);
    }
}
