//! Polynomial atan2, sin/cos and exp for the filter's inner loops, where libm's full-precision
//! versions cost most of an update. Errors (pinned by the tests below): atan2 within 1.2e-5 rad,
//! sin and cos within 4e-6 for angles in [-pi, pi], exp of a non-positive number within 3.5e-6
//! relative; far below the sensor's 10 degree resolution and the motion model's noise. Pure
//! arithmetic, so bit-identical wherever IEEE f64 is, and written with selects rather than
//! branches so that loops of them vectorise.

use std::f64::consts::{FRAC_PI_2, PI};

/// Whether the processor runs the AVX2 builds of the inner loops (std caches the check). Those
/// are the same code compiled for 4 lanes instead of 2: the same IEEE operations lane by lane
/// (Rust never fuses a multiply and an add), so the same bits.
#[inline]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// atan(z) for z in [-1, 1] (Hastings' 11th-order minimax polynomial).
#[inline(always)]
fn atan_unit(z: f64) -> f64 {
    let z2 = z * z;
    z * (0.999_977_26
        + z2 * (-0.332_623_47
            + z2 * (0.193_543_46
                + z2 * (-0.116_432_87 + z2 * (0.052_653_32 + z2 * -0.011_721_20)))))
}

/// atan2(y, x) in [-pi, pi]; 0 for (0, 0); NaN in, NaN out. Selects, no branches, so a loop of
/// it vectorises.
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ax, ay) = (x.abs(), y.abs());
    let below = ay <= ax;
    // (ay, ax) below the diagonal, else (ax, ay): the min and max of their bits, as
    // non-negative floats (NaN above infinity) order as their bits do; two selects on one
    // condition were compiled as both sides' divisions and polynomials, then a select
    let (bx, by) = (ax.to_bits() as i64, ay.to_bits() as i64);
    let (lo, hi) = (
        f64::from_bits(bx.min(by) as u64),
        f64::from_bits(bx.max(by) as u64),
    );
    let t = atan_unit(lo / hi);
    let a = if below { t } else { FRAC_PI_2 - t };
    let a = if x < 0.0 { PI - a } else { a };
    let a = if y < 0.0 { -a } else { a };
    // 0 / 0 above: the origin
    if hi == 0.0 {
        0.0
    } else {
        a
    }
}

/// (sin a, cos a) for a in [-pi, pi] (Taylor to degree 9 / 10 after folding to [-pi/2, pi/2]);
/// other angles go to libm.
#[inline]
pub(crate) fn sin_cos(a: f64) -> (f64, f64) {
    if !(-PI..=PI).contains(&a) {
        return a.sin_cos();
    }
    sin_cos_within_pi(a)
}

/// [`sin_cos`] for a in [-pi, pi] only (wrong outside): selects, no branch and no libm call, so
/// a loop of it vectorises.
#[inline(always)]
pub(crate) fn sin_cos_within_pi(a: f64) -> (f64, f64) {
    // fold: sin(pi - a) = sin a, cos(pi - a) = -cos a; selects, as a cloud's headings fall on
    // either side at random
    let (above, below) = (a > FRAC_PI_2, a < -FRAC_PI_2);
    let x = if above { PI - a } else { a };
    let x = if below { -PI - a } else { x };
    let sign = if above || below { -1.0 } else { 1.0 };
    // Taylor to degree 9 / 10, Estrin's form (short dependency chains)
    let x2 = x * x;
    let x4 = x2 * x2;
    let s = x
        * ((1.0 - x2 * (1.0 / 6.0))
            + x4 * ((1.0 / 120.0 - x2 * (1.0 / 5040.0)) + x4 * (1.0 / 362_880.0)));
    let c = (1.0 - x2 * 0.5)
        + x4 * ((1.0 / 24.0 - x2 * (1.0 / 720.0))
            + x4 * (1.0 / 40_320.0 - x2 * (1.0 / 3_628_800.0)));
    (s, sign * c)
}

/// exp(x) for x <= 0 or NaN (0 below -700, NaN in, NaN out; wrong for x > 0): exp(r) * 2^k with
/// x = k ln 2 + r, |r| <= ln 2 / 2, k rounded by the 1.5 * 2^52 shift (no conversion), exp(r) by
/// its Taylor series to degree 5 in Estrin's form (short dependency chains). Selects, no
/// branches, so a loop of it vectorises.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let underflow = x < -700.0;
    // clamped so that 2^k below stays a normal number; the select at the end gives the 0
    let x = if underflow { -700.0 } else { x };
    let shifted = x * std::f64::consts::LOG2_E + SHIFT;
    // k in [-1010, 0] sits in the low bits of the shifted sum
    let k = shifted.to_bits() as i64 - SHIFT.to_bits() as i64;
    let r = x - (shifted - SHIFT) * std::f64::consts::LN_2;
    let r2 = r * r;
    let p = (1.0 + r) + r2 * (0.5 + r * (1.0 / 6.0)) + r2 * r2 * (1.0 / 24.0 + r * (1.0 / 120.0));
    let e = p * f64::from_bits(((k + 1023) as u64) << 52);
    if underflow {
        0.0
    } else {
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atan2_is_within_its_bound_all_round() {
        let mut worst: f64 = 0.0;
        for i in 0..20_000 {
            let a = -PI + 2.0 * PI * i as f64 / 20_000.0;
            for r in [1e-9, 0.5, 3.0, 1e6] {
                let (y, x) = (r * a.sin(), r * a.cos());
                let e = (atan2(y, x) - y.atan2(x)).abs();
                // +-pi are the same direction
                worst = worst.max(e.min((e - 2.0 * PI).abs()));
            }
        }
        assert!(worst < 1.2e-5, "worst atan2 error {worst:e}");
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert!(atan2(f64::NAN, 1.0).is_nan());
    }

    /// [`atan2`] as it was written before, with the pair ordered by two selects.
    fn atan2_by_selects(y: f64, x: f64) -> f64 {
        let (ax, ay) = (x.abs(), y.abs());
        let below = ay <= ax;
        let (lo, hi) = if below { (ay, ax) } else { (ax, ay) };
        let t = atan_unit(lo / hi);
        let a = if below { t } else { FRAC_PI_2 - t };
        let a = if x < 0.0 { PI - a } else { a };
        let a = if y < 0.0 { -a } else { a };
        if hi == 0.0 {
            0.0
        } else {
            a
        }
    }

    #[test]
    fn atan2_orders_the_pair_by_bits_as_the_selects_did() {
        let special = [
            0.0,
            -0.0,
            1e-310,
            -1e-310,
            1.0,
            -1.0,
            3.5,
            f64::INFINITY,
            f64::MIN,
        ];
        let grid = (-40..=40).map(|i| i as f64 * 0.37);
        let values: Vec<f64> = special.into_iter().chain(grid).collect();
        for &y in &values {
            for &x in &values {
                let (a, b) = (atan2(y, x), atan2_by_selects(y, x));
                assert!(
                    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                    "{y}, {x}"
                );
            }
        }
        // the one difference: NaN in x over a zero y is now NaN too (the selects gave 0)
        assert!(atan2(0.0, f64::NAN).is_nan());
    }

    #[test]
    fn exp_nonpositive_is_within_its_bound() {
        let mut worst: f64 = 0.0;
        for i in 0..=70_000 {
            let x = -(i as f64) / 100.0;
            let (a, b) = (exp_nonpositive(x), x.exp());
            if b > 0.0 {
                worst = worst.max(((a - b) / b).abs());
            }
        }
        assert!(worst < 3.5e-6, "worst relative exp error {worst:e}");
        assert_eq!(exp_nonpositive(-800.0), 0.0);
        assert_eq!(exp_nonpositive(0.0), 1.0);
        assert!(exp_nonpositive(f64::NAN).is_nan());
    }

    #[test]
    fn sin_cos_is_within_its_bound_on_the_circle() {
        let mut worst: f64 = 0.0;
        for i in 0..=20_000 {
            let a = -PI + 2.0 * PI * i as f64 / 20_000.0;
            let (s, c) = sin_cos(a);
            worst = worst.max((s - a.sin()).abs()).max((c - a.cos()).abs());
        }
        assert!(worst < 4e-6, "worst sin/cos error {worst:e}");
        let (s, c) = sin_cos(10.0);
        assert_eq!((s, c), 10f64.sin_cos());
    }
}
