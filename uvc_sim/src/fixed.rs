//! Fixed-decimal text of an f64, the same bytes as `format!("{:.N}")`, without std's exact
//! big-number path: the simulator writes a truth row of twelve such numbers every step, and std's
//! fixed formatting was a tenth of a virtual-time mission's wall time.
//!
//! The fast path scales by 10^N in f64 and rounds. That can differ from the exact decimal rounding
//! only when the scaled value lies within the product's rounding error of a half-way point (or is
//! too large to hold as an integer); those numbers, about one in 10^6, go to std.

/// 10^N for the decimals the fast path takes.
const POWERS: [f64; 10] = [1.0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];

/// Scaled values at or above this go to std (2^50: far inside u64, and an ulp of 1/4).
const FAST_LIMIT: f64 = 1_125_899_906_842_624.0;

/// Appends `value` with `decimals` digits after the point, exactly as `{:.decimals$}` would.
pub fn push_fixed(out: &mut String, value: f64, decimals: usize) {
    use std::fmt::Write;
    if let Some(digits) = fast_digits(value, decimals) {
        if value.is_sign_negative() {
            out.push('-');
        }
        push_scaled(out, digits, decimals);
    } else {
        let _ = write!(out, "{value:.decimals$}");
    }
}

/// round(|value| * 10^decimals) when that is surely the exact decimal rounding std gives.
fn fast_digits(value: f64, decimals: usize) -> Option<u64> {
    let power = *POWERS.get(decimals)?;
    let scaled = value.abs() * power;
    // NaN and infinities go to std too
    if !scaled.is_finite() || scaled >= FAST_LIMIT {
        return None;
    }
    let floor = scaled.floor();
    // the product is within half an ulp of the exact |value| * 10^N; keep 8 ulps from a tie
    let margin = scaled * f64::EPSILON * 8.0;
    if ((scaled - floor) - 0.5).abs() <= margin {
        return None;
    }
    let digits = if scaled - floor > 0.5 {
        floor + 1.0
    } else {
        floor
    };
    Some(digits as u64)
}

/// Writes `digits` / 10^decimals with exactly `decimals` (at most 9) digits after the point.
fn push_scaled(out: &mut String, digits: u64, decimals: usize) {
    use std::fmt::Write;
    let unit = 10u64.pow(decimals as u32);
    let _ = write!(out, "{}", digits / unit);
    if decimals > 0 {
        let mut fraction = [b'0'; 9];
        let mut rest = digits % unit;
        for d in fraction[..decimals].iter_mut().rev() {
            *d = b'0' + (rest % 10) as u8;
            rest /= 10;
        }
        out.push('.');
        // ASCII digits only
        out.push_str(std::str::from_utf8(&fraction[..decimals]).unwrap_or_default());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn fixed(value: f64, decimals: usize) -> String {
        let mut s = String::new();
        push_fixed(&mut s, value, decimals);
        s
    }

    #[test]
    fn matches_std_on_edges() {
        let values = [
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            2.5,
            0.125,
            0.0005,
            -0.0004,
            0.9999996,
            9.9999995,
            1e-12,
            -1e-12,
            123.456,
            40.33788105103744,
            -74.63364707461876,
            1e15,
            1e300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MIN_POSITIVE,
            0.1 + 0.2,
        ];
        for v in values {
            for d in 0..12 {
                assert_eq!(fixed(v, d), format!("{v:.d$}"), "{v:e} with {d} decimals");
            }
        }
    }

    #[test]
    fn matches_std_on_every_half_way_point_of_three_decimals() {
        for k in -20_000..20_000 {
            let v = k as f64 / 2000.0;
            assert_eq!(fixed(v, 3), format!("{v:.3}"), "{v}");
        }
    }

    proptest! {
        #[test]
        fn matches_std(v in -1e7f64..1e7, d in 0usize..10) {
            prop_assert_eq!(fixed(v, d), format!("{v:.d$}"));
        }

        #[test]
        fn matches_std_on_any_bits(bits in any::<u64>(), d in 0usize..10) {
            let v = f64::from_bits(bits);
            prop_assert_eq!(fixed(v, d), format!("{v:.d$}"));
        }
    }
}
