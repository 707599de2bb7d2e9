//! Whether the filter's prediction is honest: each bearing's normalised innovation squared (NIS)
//! against the bearing distribution the cloud predicted for it, their mean over a sliding
//! window with the chi-square bounds of that mean ([`Consistency`]), and the process-noise
//! inflation the innovations drive ([`super::InflationConfig`]).
//!
//! The predicted distribution of an unsigned bearing is taken as the prior-weighted mean and
//! variance of the particles' unsigned relative bearings |phi| (in [0, pi], so no wrapping),
//! plus the bearing noise: NIS = (b - mean)^2 / (var + sigma^2). For a consistent filter it is
//! about chi-square with 1 degree of freedom, mean 1, and the mean of n independent ones is
//! chi-square(n) / n. Folding at 0 and pi only shrinks an innovation (||x| - |m|| <= |x - m|),
//! so the fold can hide an inconsistency but not invent one.

use serde::{Deserialize, Serialize};

use super::{ConsistencyConfig, InflationConfig};

/// Most bearings a window holds.
pub const NIS_WINDOW_MAX: usize = 64;

/// The bearing check as of the last detection: the window's mean NIS, its chi-square bounds,
/// and the verdict; with the process-noise factor it drove.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Consistency {
    /// Mean NIS of the bearings in the window (about 1 when consistent; 0 with none).
    pub nis_mean: f64,
    /// Bearings in the window.
    pub window: usize,
    /// Time from the window's oldest bearing to its newest (s).
    pub window_s: f64,
    /// Bounds of a consistent filter's mean over `window` bearings, at the configured
    /// two-sided confidence (chi-square(window) / window, Wilson-Hilferty).
    pub lower: f64,
    pub upper: f64,
    /// The mean is within the bounds, or the window holds fewer than `min_bearings`.
    pub consistent: bool,
    /// The factor on the motion noise now (1: none).
    pub inflation: f64,
}

/// The NIS of unsigned bearing `bearing` against a predicted mean and variance of the unsigned
/// bearing (rad, rad^2) and the bearing noise `sigma`.
pub(crate) fn bearing_nis(bearing: f64, mean: f64, var: f64, sigma: f64) -> f64 {
    let e = bearing - mean;
    e * e / (var.max(0.0) + sigma * sigma)
}

/// The inverse of the standard normal distribution function (Acklam's rational approximation,
/// relative error under 1.2e-9), for p in (0, 1).
pub fn normal_quantile(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    let poly = |c: &[f64], x: f64| c.iter().fold(0.0, |acc, &k| acc * x + k);
    let tail = |q: f64| poly(&C, q) / (poly(&D, q) * q + 1.0);
    const LOW: f64 = 0.024_25;
    if p < LOW {
        tail((-2.0 * p.ln()).sqrt())
    } else if p > 1.0 - LOW {
        -tail((-2.0 * (1.0 - p).ln()).sqrt())
    } else {
        let q = p - 0.5;
        let r = q * q;
        q * poly(&A, r) / (poly(&B, r) * r + 1.0)
    }
}

/// The p-quantile of chi-square with `k` degrees of freedom, by the Wilson-Hilferty cube-root
/// approximation k (1 - 2 / 9k + z_p sqrt(2 / 9k))^3, 0 where the cube goes negative. Against
/// the tables (2.5 % and 97.5 % points): the upper within 2 % from k = 1 (0.3 % from k = 3),
/// the lower within 4.1 % from k = 5 and 1 % from k = 10, always low (k = 3: 0.18 for
/// 0.216), which only makes "too wide" rarer.
pub fn chi_square_quantile(p: f64, k: usize) -> f64 {
    let k = k.max(1) as f64;
    let a = 2.0 / (9.0 * k);
    let c = 1.0 - a + normal_quantile(p) * a.sqrt();
    k * c.max(0.0).powi(3)
}

/// The bearings of the window: time and NIS, oldest first, in a ring.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NisWindow {
    t: [f64; NIS_WINDOW_MAX],
    nis: [f64; NIS_WINDOW_MAX],
    /// Index of the oldest.
    head: usize,
    len: usize,
}

impl Default for NisWindow {
    fn default() -> NisWindow {
        NisWindow {
            t: [0.0; NIS_WINDOW_MAX],
            nis: [0.0; NIS_WINDOW_MAX],
            head: 0,
            len: 0,
        }
    }
}

impl NisWindow {
    pub fn clear(&mut self) {
        self.len = 0;
    }

    fn at(&self, k: usize) -> (f64, f64) {
        let i = (self.head + k) % NIS_WINDOW_MAX;
        (self.t[i], self.nis[i])
    }

    fn drop_oldest(&mut self) {
        self.head = (self.head + 1) % NIS_WINDOW_MAX;
        self.len -= 1;
    }

    /// Adds the bearing of time `t` (not before the newest), clipped, and drops what falls out
    /// of the window (by count, then by age).
    pub fn push(&mut self, c: &ConsistencyConfig, t: f64, nis: f64) {
        if self.len == NIS_WINDOW_MAX {
            self.drop_oldest();
        }
        let i = (self.head + self.len) % NIS_WINDOW_MAX;
        (self.t[i], self.nis[i]) = (t, nis.min(c.nis_clip));
        self.len += 1;
        while self.len > c.window.max(1) || (self.len > 1 && self.at(0).0 < t - c.window_s) {
            self.drop_oldest();
        }
    }

    /// The verdict on the window, with the process-noise factor `inflation`.
    pub fn consistency(&self, c: &ConsistencyConfig, inflation: f64) -> Consistency {
        let n = self.len;
        let sum: f64 = (0..n).map(|k| self.at(k).1).sum();
        let nis_mean = if n > 0 { sum / n as f64 } else { 0.0 };
        let window_s = if n > 0 {
            self.at(n - 1).0 - self.at(0).0
        } else {
            0.0
        };
        let tail = (1.0 - c.confidence) / 2.0;
        let k = n.max(1);
        let lower = chi_square_quantile(tail, k) / k as f64;
        let upper = chi_square_quantile(1.0 - tail, k) / k as f64;
        let consistent = n < c.min_bearings || (lower..=upper).contains(&nis_mean);
        Consistency {
            nis_mean,
            window: n,
            window_s,
            lower,
            upper,
            consistent,
            inflation,
        }
    }
}

/// The logarithm of the process-noise factor after a bearing of NIS `nis`: a one-sided CUSUM
/// of the clipped NIS over the reference, within [0, ln `max`].
pub(crate) fn inflated(log_factor: f64, nis: f64, c: &InflationConfig) -> f64 {
    let step = c.gain * (nis.min(c.nis_clip) - c.reference_nis);
    (log_factor + step).clamp(0.0, c.max.ln())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_normal_quantile_matches_the_tables() {
        for (p, z) in [
            (0.5, 0.0),
            (0.975, 1.959_963_984_540_054),
            (0.025, -1.959_963_984_540_054),
            (0.001, -3.090_232_306_167_813),
            (0.9999, 3.719_016_485_455_68),
            (0.7, 0.524_400_512_708_041),
        ] {
            assert!(
                (normal_quantile(p) - z).abs() < 1e-8,
                "{p}: {}",
                normal_quantile(p)
            );
        }
    }

    #[test]
    fn wilson_hilferty_is_near_the_chi_square_tables_and_errs_low_in_the_lower_tail() {
        // (k, 2.5 % point, 97.5 % point) from the tables
        let table = [
            (1, 0.000_982, 5.024),
            (2, 0.0506, 7.378),
            (3, 0.2158, 9.348),
            (5, 0.8312, 12.833),
            (10, 3.247, 20.483),
            (20, 9.591, 34.170),
            (60, 40.482, 83.298),
        ];
        for (k, lo, hi) in table {
            let (wl, wh) = (chi_square_quantile(0.025, k), chi_square_quantile(0.975, k));
            assert!((wh / hi - 1.0).abs() < 0.02, "k {k}: {wh} vs {hi}");
            let lower_error = match k {
                10.. => 0.01,
                5.. => 0.045,
                _ => 1.0,
            };
            assert!((wl / lo - 1.0).abs() <= lower_error, "k {k}: {wl} vs {lo}");
            assert!(wl <= lo, "k {k}: {wl} vs {lo}");
        }
    }

    #[test]
    fn the_window_keeps_the_newest_by_count_and_age_and_bounds_its_mean() {
        let c = ConsistencyConfig {
            window: 4,
            window_s: 35.0,
            min_bearings: 3,
            ..ConsistencyConfig::default()
        };
        let mut w = NisWindow::default();
        assert_eq!(w.consistency(&c, 1.0).window, 0);
        assert!(w.consistency(&c, 1.0).consistent);
        for (k, nis) in [1.0, 2.0, 30.0, 4.0, 5.0].iter().enumerate() {
            w.push(&c, 10.0 * k as f64, *nis);
        }
        // by count: 2, 10.83 (clipped), 4, 5 (t 10..40)
        let v = w.consistency(&c, 1.5);
        assert_eq!((v.window, v.window_s), (4, 30.0));
        assert!((v.nis_mean - (2.0 + 10.83 + 4.0 + 5.0) / 4.0).abs() < 1e-12);
        assert!((v.upper - chi_square_quantile(0.975, 4) / 4.0).abs() < 1e-12);
        assert!(!v.consistent && v.inflation == 1.5);
        // by age: at t 60, 30 40 60 are within 35 s; at 80 only 60 and 80, fewer than
        // min_bearings
        w.push(&c, 60.0, 1.0);
        let v = w.consistency(&c, 1.0);
        assert_eq!((v.window, v.nis_mean), (3, 10.0 / 3.0));
        assert!(!v.consistent && v.nis_mean > v.upper);
        w.push(&c, 80.0, 1.0);
        let v = w.consistency(&c, 1.0);
        assert_eq!((v.window, v.nis_mean), (2, 1.0));
        assert!(v.consistent);
        // far more than the ring holds
        let c = ConsistencyConfig {
            window: NIS_WINDOW_MAX,
            window_s: 1e6,
            ..ConsistencyConfig::default()
        };
        for k in 0..200 {
            w.push(&c, 100.0 + k as f64, 1.0);
        }
        let v = w.consistency(&c, 1.0);
        assert_eq!(
            (v.window, v.window_s, v.nis_mean),
            (NIS_WINDOW_MAX, 63.0, 1.0)
        );
        assert!(v.consistent && v.lower < 1.0 && v.upper > 1.0);
    }

    #[test]
    fn the_factor_grows_on_large_innovations_within_its_bound_and_decays_on_small_ones() {
        let c = InflationConfig::default();
        let mut g = 0.0;
        for _ in 0..100 {
            g = inflated(g, 50.0, &c);
        }
        assert!((g.exp() - c.max).abs() < 1e-12);
        g = inflated(0.0, 50.0, &c);
        assert!((g - c.gain * (c.nis_clip - c.reference_nis)).abs() < 1e-12);
        for _ in 0..100 {
            g = inflated(g, 1.0, &c);
        }
        assert_eq!(g, 0.0);
    }
}
