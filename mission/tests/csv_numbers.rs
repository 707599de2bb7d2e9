//! trajectory.csv's numbers are written by zmij (`push_shortest`) in std's `{}` spelling: each
//! reads back to the very f64 (readers and the NumPy cross-check compare the values), has as many
//! digits as std's, and is std's text itself except on an exact tie: when `x` lies exactly half way
//! between the two nearest shortest candidates, the two formatters may round different ways.

use mission::agent::MissionState;
use mission::sim::{push_shortest, Row};
use proptest::prelude::*;

fn shortest(x: f64) -> String {
    let mut out = Vec::new();
    push_shortest(&mut out, &mut zmij::Buffer::new(), x);
    String::from_utf8(out).unwrap()
}

/// `x`'s exact decimal expansion (every f64 has a finite one), without trailing zeros.
fn exact(x: f64) -> String {
    let text = format!("{x:.1100}");
    text.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// What the tests promise, as one check (an error message on failure).
fn check(x: f64) -> Result<(), String> {
    let ours = shortest(x);
    let std = format!("{x}");
    if x.is_nan() {
        return if ours == std {
            Ok(())
        } else {
            Err(format!("NaN as {ours}"))
        };
    }
    let back: f64 = ours
        .parse()
        .map_err(|e| format!("{ours} does not parse: {e}"))?;
    if back.to_bits() != x.to_bits() {
        return Err(format!("{ours} reads back as {back:?}, not {x:?}"));
    }
    if ours.len() != std.len() {
        return Err(format!("{ours} vs std's {std}: different lengths"));
    }
    if ours != std {
        // Only a tie may differ: x is the lower candidate (in magnitude) with a 5 appended.
        let lower = if ours.trim_start_matches('-') < std.trim_start_matches('-') {
            &ours
        } else {
            &std
        };
        if !lower.contains('.') || exact(x) != format!("{lower}5") {
            return Err(format!("{ours} vs std's {std}, and x is {}", exact(x)));
        }
    }
    Ok(())
}

#[test]
fn edge_values_are_written_as_display_writes_them() {
    let values = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.1,
        0.5,
        1e-4,
        9.999e-5,
        1e-5,
        1e15,
        9.999999999999998e15,
        1e16,
        1.5e300,
        5e-324,
        f64::MIN_POSITIVE,
        f64::MAX,
        f64::MIN,
        f64::EPSILON,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        123456789.0,
        0.30000000000000004,
        std::f64::consts::PI,
    ];
    for x in values {
        assert_eq!(check(x), Ok(()), "{x:?}");
    }
    // Where std's choice of two 17-digit strings differs (found by the proptest below).
    assert_eq!(check(-689_464_978_111_316.2), Ok(()));
}

#[test]
fn a_row_is_written_as_the_formatted_fields() {
    let row = Row {
        t: 12.3,
        vehicle: 7,
        x: -0.864_659_213_492_299_5,
        y: 6.420_169_890_714_217_5,
        theta: 1e-7,
        v: 2.0,
        omega: -0.0,
        rho: Some(-0.096),
        beta: None,
        e: Some(1e20),
        target: Some(12),
        state: MissionState::Circumnavigate,
    };
    let expected = format!(
        "{},{},{},{},{},{},{},{},,{},{},{}",
        row.t,
        row.vehicle,
        row.x,
        row.y,
        row.theta,
        row.v,
        row.omega,
        row.rho.unwrap(),
        row.e.unwrap(),
        row.target.unwrap(),
        row.state.as_str()
    );
    assert_eq!(row.csv_line(), expected);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4096))]

    #[test]
    fn any_bits_are_written_as_display_writes_them(bits in any::<u64>()) {
        prop_assert_eq!(check(f64::from_bits(bits)), Ok(()));
    }

    #[test]
    fn values_of_a_simulation_are_written_as_display_writes_them(
        x in -1e4f64..1e4,
        scale in -20i32..20,
    ) {
        prop_assert_eq!(check(x * 10f64.powi(scale)), Ok(()));
    }

    #[test]
    fn times_of_a_step_grid_are_written_as_display_writes_them(k in 0u64..10_000_000) {
        // t accumulates as k * dt: the values a trajectory's first column holds.
        prop_assert_eq!(check(k as f64 * 0.1), Ok(()));
    }
}
