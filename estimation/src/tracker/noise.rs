//! The filter's cheap random draws and angle wraps: bell-shaped noise from the bytes of one
//! generator word ([`noise2`]), uniforms, and the wraps of a heading after a bounded step.

use std::f64::consts::PI;

use rand::{Rng, RngCore};

use super::stream::TrackerRng;
use crate::heading::wrap_pi;

/// Wraps an angle within (-3 pi, 3 pi] to (-pi, pi] without a division; others go to `wrap_pi`.
#[inline]
pub(super) fn wrap_near(a: f64) -> f64 {
    if a > PI {
        if a <= 3.0 * PI {
            a - 2.0 * PI
        } else {
            wrap_pi(a)
        }
    } else if a <= -PI {
        if a > -3.0 * PI {
            a + 2.0 * PI
        } else {
            wrap_pi(a)
        }
    } else {
        a
    }
}

/// [`wrap_near`] for an angle known to be within (-3 pi, 3 pi]: selects, no branch.
#[inline(always)]
pub(super) fn wrap_once(a: f64) -> f64 {
    let a = if a > PI { a - 2.0 * PI } else { a };
    if a <= -PI {
        a + 2.0 * PI
    } else {
        a
    }
}

/// [`wrap_near`] for an angle known to be within (-5 pi, 5 pi]: [`wrap_once`] twice, selects, no
/// branch (the heading steps of an inflated motion noise: with branches to libm's fmod, the
/// loops did not vectorise).
#[inline(always)]
pub(super) fn wrap_twice(a: f64) -> f64 {
    wrap_once(wrap_once(a))
}

/// Largest |draw| of [`noise2`]: 510 * its scale.
pub(super) const NOISE_BOUND: f64 = 3.451;

/// Two zero-mean, unit-variance draws from one 64-bit word: each the Irwin-Hall sum of four of
/// its bytes, centred and scaled. Bell-shaped (excess kurtosis -0.3), bounded at about
/// +-sqrt(12) = 3.46 sigma, in steps of 0.007 sigma; a random walk of many such steps is
/// Gaussian, and as a regularisation kernel its shape barely matters. A fraction of the cost of
/// a ziggurat Gaussian (the tests pin its moments).
#[inline(always)]
pub(super) fn noise2(rng: &mut TrackerRng) -> (f64, f64) {
    noise2_of(rng.next_u64())
}

/// [`noise2`] of the generator's word `u`.
#[inline(always)]
pub(super) fn noise2_of(u: u64) -> (f64, f64) {
    const BYTES: u64 = 0x00ff_00ff_00ff_00ff;
    const PAIRS: u64 = 0x0000_ffff_0000_ffff;
    // 4 bytes uniform on 0..=255: mean 4 * 127.5, variance 4 * (256^2 - 1) / 12
    const MEAN: f64 = 510.0;
    const SCALE: f64 = 6.766_003_292_373_751e-3; // sqrt(3 / (256^2 - 1))
    let t = (u & BYTES) + ((u >> 8) & BYTES);
    let t = (t & PAIRS) + ((t >> 16) & PAIRS);
    // each half h is at most 1020: as the mantissa of 2^52 it makes the float 2^52 + h, and
    // (2^52 + h) - (2^52 + MEAN) is h - MEAN exactly, the bits of a conversion to f64 and a
    // subtraction without the conversion's cross-lane shuffles once vectorised
    const TWO_52: u64 = 0x4330_0000_0000_0000;
    const OFFSET: f64 = 4_503_599_627_370_496.0 + MEAN;
    let lo = f64::from_bits(TWO_52 | (t & 0xffff_ffff)) - OFFSET;
    let hi = f64::from_bits(TWO_52 | (t >> 32)) - OFFSET;
    (lo * SCALE, hi * SCALE)
}

/// One draw of [`noise2`] (the other half of the word is dropped).
#[inline]
pub(super) fn noise(rng: &mut TrackerRng) -> f64 {
    noise2(rng).0
}

pub(super) fn uniform(rng: &mut TrackerRng) -> f64 {
    rng.random::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_noise_has_zero_mean_unit_variance_and_a_bell_shape() {
        let mut rng = TrackerRng::seed_from_u64(3);
        let n = 400_000;
        let (mut s1, mut s2, mut s4, mut within1, mut max) = (0.0, 0.0, 0.0, 0, 0.0f64);
        for _ in 0..n {
            let (a, b) = noise2(&mut rng);
            for z in [a, b] {
                s1 += z;
                s2 += z * z;
                s4 += z * z * z * z;
                within1 += usize::from(z.abs() <= 1.0);
                max = max.max(z.abs());
            }
        }
        let draws = 2.0 * n as f64;
        let (m, var) = (s1 / draws, s2 / draws);
        let kurtosis = s4 / draws / (var * var) - 3.0;
        let within1 = within1 as f64 / draws;
        assert!(m.abs() < 0.005, "mean {m}");
        assert!((var - 1.0).abs() < 0.01, "variance {var}");
        // Irwin-Hall(4): excess kurtosis -0.3, 66.5 % within 1 sigma (Gaussian: 0, 68.3 %)
        assert!((kurtosis + 0.3).abs() < 0.03, "excess kurtosis {kurtosis}");
        assert!((within1 - 0.665).abs() < 0.005, "within 1 sigma {within1}");
        assert!(max <= 12f64.sqrt(), "max {max}");
    }

    #[test]
    fn the_noise_is_the_centred_byte_sums_to_the_bit() {
        // the sum of the four bytes of each half, converted and centred
        let reference = |u: u64| {
            let half = |h: u64| (0..4).map(|k| (h >> (8 * k)) & 0xff).sum::<u64>() as f64;
            let (lo, hi) = (half(u & 0xffff_ffff), half(u >> 32));
            const SCALE: f64 = 6.766_003_292_373_751e-3;
            ((lo - 510.0) * SCALE, (hi - 510.0) * SCALE)
        };
        let mut rng = TrackerRng::seed_from_u64(4);
        let words = (0..100_000).map(|_| rng.next_u64());
        for u in words.chain([0, u64::MAX, 0xff00_ff00_00ff_00ff]) {
            let ((a, b), (c, d)) = (noise2_of(u), reference(u));
            assert_eq!(
                (a.to_bits(), b.to_bits()),
                (c.to_bits(), d.to_bits()),
                "{u:x}"
            );
        }
    }

    #[test]
    fn wrap_near_matches_wrap_pi() {
        for i in -2000..=2000 {
            let a = i as f64 * 0.01;
            assert!((wrap_near(a) - wrap_pi(a)).abs() < 1e-12, "{a}");
            if a.abs() < 5.0 * PI {
                assert!((wrap_twice(a) - wrap_pi(a)).abs() < 1e-12, "{a}");
            }
        }
    }
}
