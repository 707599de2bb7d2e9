//! The GPS latency relative to the compass, estimated from ordinary driving (issue 15): offline over
//! a whole log ([`estimate_gps_latency`]) and online over a sliding window ([`OnlineLatency`]).
//!
//! Method. Fixes are taken at their receive times. For a secant between two fixes about
//! `secant_s` apart, the ground velocity g = (p_b - p_a) / (t_b - t_a) is the vehicle's speed
//! through the water along its heading plus the water current: g = s m + c, where m is the mean
//! heading direction over the secant's true span [t_a - L, t_b - L] (L the latency). Crossed with
//! the unit vector along m, the speed drops out: g x m^ = c x m^ - delta (g . m^), delta a constant
//! compass offset (small-angle). For a candidate L this is linear in (c_e, c_n, delta): least
//! squares gives a residual sum of squares RSS(L), and the estimate is the L that minimises it (a
//! grid, then a golden-section search to a few milliseconds). A wrong L turns the heading by about
//! omega dL against the course, so the estimate needs turning; with the compass offset fitted it
//! needs the turn rate to *vary* (a steady circle cannot tell a latency from an offset), which
//! the curvature of RSS at its minimum measures: its standard error is reported and a flat
//! minimum is an error.

use std::f64::consts::FRAC_PI_2;

use message_text::Num;
use nalgebra::{SMatrix, SVector};
use thiserror::Error;

use crate::heading::wrap_pi;
use crate::motion::{HeadingSample, PositionFix};

mod online;
pub use online::{OnlineLatency, OnlineLatencyOptions};

/// How the latency is searched for.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyOptions {
    /// The search range (s); a negative latency would mean the compass lags the GPS.
    pub min_latency_s: f64,
    pub max_latency_s: f64,
    /// Grid step of the coarse search (s); the fine search narrows it to `tolerance_s`.
    pub grid_step_s: f64,
    pub tolerance_s: f64,
    /// Seconds between the two fixes of a secant: long enough that GPS noise over it is small
    /// against the speed, short enough that the heading over it is nearly one direction.
    pub secant_s: f64,
    /// Secants slower than this over ground (m/s) have no course and are left out.
    pub min_speed_mps: f64,
    /// Fit a constant compass offset too (needs a varying turn rate to separate it from L).
    pub fit_heading_offset: bool,
    /// Fit the offset as a function of heading, its one- and two-cycle terms beside the
    /// constant (a compass swing's curve). Needs every heading driven at more than one speed:
    /// the one-cycle terms turn the course as a current does, but a current's turn shrinks as
    /// the speed grows and a deviation's does not.
    pub fit_deviation_harmonics: bool,
    /// The heading-dependent terms are kept only when their chi-square against their own
    /// covariance (4 degrees of freedom) is at least this; else the fit is redone with the
    /// constant alone. 13.28 is p = 0.01: GPS noise alone fits a curve of a degree or two.
    pub min_harmonics_chi2: f64,
    /// Fewest secants a fit needs.
    pub min_secants: usize,
    /// A fit whose standard error is above this (s) is refused as unidentifiable.
    pub max_std_error_s: f64,
}

impl Default for LatencyOptions {
    fn default() -> Self {
        LatencyOptions {
            min_latency_s: -2.0,
            max_latency_s: 12.0,
            grid_step_s: 0.1,
            tolerance_s: 0.002,
            secant_s: 8.0,
            min_speed_mps: 0.2,
            fit_heading_offset: true,
            fit_deviation_harmonics: false,
            min_harmonics_chi2: 13.28,
            min_secants: 30,
            max_std_error_s: 0.3,
        }
    }
}

/// The fitted latency and what came with it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatencyEstimate {
    /// Receive time minus time of validity of a fix, relative to the compass (s).
    pub latency_s: f64,
    /// From the curvature of RSS at its minimum, the secants taken as independent (s).
    pub std_error_s: f64,
    /// The water current fitted with it (m/s, east and north).
    pub current_mps: [f64; 2],
    /// The constant compass offset fitted with it (rad; 0 unless fitted): the deviation's A.
    pub heading_offset_rad: f64,
    /// The deviation's heading-dependent part fitted with it, B, C, D, E (rad; 0 unless
    /// fitted): the compass reads the true heading h (clockwise from north) plus A + B sin h +
    /// C cos h + D sin 2h + E cos 2h.
    pub deviation_harmonics_rad: [f64; 4],
    /// The standard errors of A, B, C, D, E (rad) from the fit's covariance at the latency
    /// found (0 where not fitted).
    pub deviation_std_error_rad: [f64; 5],
    /// When the heading-dependent terms were fitted: their chi-square (4 degrees of freedom).
    /// Below `min_harmonics_chi2` they are zero here, the fit redone with the constant alone.
    pub harmonics_chi2: Option<f64>,
    /// RMS of the cross-track velocity residual at the minimum (m/s).
    pub rms_mps: f64,
    /// Secants fitted.
    pub secants: usize,
}

/// Why no latency could be estimated; each carries the numbers that explain it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LatencyError {
    #[error("latency options: {key} = {} must be {expected}", Num(*.value))]
    BadOption {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    #[error("only {secants} secants of {} s with way on (>= {} m/s) inside the heading record; the latency fit needs {needed}", Num(*.secant_s), Num(*.min_speed_mps))]
    TooFewSecants {
        secants: usize,
        needed: usize,
        secant_s: f64,
        min_speed_mps: f64,
    },
    #[error("the latency is not identifiable from this driving: the best fit, {} s, has a standard error of {} s (> {} s); drive with more varied turns", Num(*.latency_s), Num(*.std_error_s), Num(*.max_std_error_s))]
    Unidentifiable {
        latency_s: f64,
        std_error_s: f64,
        max_std_error_s: f64,
    },
}

impl LatencyOptions {
    pub fn validate(&self) -> Result<(), LatencyError> {
        let bad = |key, value, expected| {
            Err(LatencyError::BadOption {
                key,
                value,
                expected,
            })
        };
        let span = self.max_latency_s - self.min_latency_s;
        if !(self.min_latency_s.is_finite() && span.is_finite() && span > 0.0) {
            return bad(
                "max_latency_s",
                self.max_latency_s,
                "finite and > min_latency_s",
            );
        }
        if !(self.grid_step_s > 0.0 && self.grid_step_s <= span) {
            return bad("grid_step_s", self.grid_step_s, "in (0, the search span]");
        }
        if !(self.tolerance_s > 0.0 && self.tolerance_s <= self.grid_step_s) {
            return bad("tolerance_s", self.tolerance_s, "in (0, grid_step_s]");
        }
        if !(self.secant_s > 0.0 && self.secant_s.is_finite()) {
            return bad("secant_s", self.secant_s, "finite and > 0");
        }
        if !(self.min_speed_mps >= 0.0 && self.min_speed_mps.is_finite()) {
            return bad("min_speed_mps", self.min_speed_mps, "finite and >= 0");
        }
        if self.max_std_error_s.is_nan() || self.max_std_error_s <= 0.0 {
            return bad("max_std_error_s", self.max_std_error_s, "> 0");
        }
        if !(self.min_harmonics_chi2 >= 0.0 && self.min_harmonics_chi2.is_finite()) {
            return bad(
                "min_harmonics_chi2",
                self.min_harmonics_chi2,
                "finite and >= 0",
            );
        }
        Ok(())
    }
}

/// Headings unwrapped, with the running integral of the heading's direction (cos, sin).
struct HeadingIntegral {
    t: Vec<f64>,
    yaw: Vec<f64>,
    /// Integral of (cos yaw, sin yaw) dt from the first sample to each sample.
    cum: Vec<[f64; 2]>,
}

impl HeadingIntegral {
    fn new<'a>(headings: impl IntoIterator<Item = &'a HeadingSample>) -> Self {
        let (mut t, mut yaw, mut cum): (Vec<f64>, Vec<f64>, Vec<[f64; 2]>) =
            (Vec::new(), Vec::new(), Vec::new());
        for h in headings {
            if !(h.t.is_finite() && h.yaw.is_finite()) {
                continue;
            }
            match (t.last(), yaw.last(), cum.last()) {
                (Some(&t0), Some(&y0), Some(&c0)) => {
                    if h.t <= t0 {
                        continue; // time order only; a repeat adds nothing
                    }
                    let y1 = y0 + wrap_pi(h.yaw - y0);
                    let c: [f64; 2] = c0;
                    let dt = h.t - t0;
                    cum.push([
                        c[0] + 0.5 * dt * (y0.cos() + y1.cos()),
                        c[1] + 0.5 * dt * (y0.sin() + y1.sin()),
                    ]);
                    t.push(h.t);
                    yaw.push(y1);
                }
                _ => {
                    t.push(h.t);
                    yaw.push(h.yaw);
                    cum.push([0.0, 0.0]);
                }
            }
        }
        HeadingIntegral { t, yaw, cum }
    }

    /// The same headings turned to the true heading under the deviation curve `coefficients`.
    fn corrected(&self, coefficients: &[f64; 5]) -> Self {
        let samples: Vec<HeadingSample> = self
            .t
            .iter()
            .zip(&self.yaw)
            .map(|(&t, &yaw)| {
                let psi = heading_under_deviation(coefficients, FRAC_PI_2 - yaw);
                HeadingSample {
                    t,
                    yaw: wrap_pi(FRAC_PI_2 - psi),
                }
            })
            .collect();
        HeadingIntegral::new(&samples)
    }

    fn span(&self) -> Option<(f64, f64)> {
        Some((*self.t.first()?, *self.t.last()?))
    }

    /// The integral of (cos, sin) of the heading from the first sample to `t` (inside the span).
    fn at(&self, t: f64) -> [f64; 2] {
        let i = self
            .t
            .partition_point(|&s| s <= t)
            .clamp(1, self.t.len().max(2) - 1);
        let (t0, t1) = (self.t[i - 1], self.t[i]);
        let (y0, y1) = (self.yaw[i - 1], self.yaw[i]);
        let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        let y = y0 + f * (y1 - y0);
        let dt = t - t0;
        let c = self.cum[i - 1];
        [
            c[0] + 0.5 * dt * (y0.cos() + y.cos()),
            c[1] + 0.5 * dt * (y0.sin() + y.sin()),
        ]
    }
}

/// One secant: its receive-time span and its ground velocity.
#[derive(Debug, Clone, Copy)]
struct Secant {
    ta: f64,
    tb: f64,
    g: [f64; 2],
}

/// The secants whose true span lies inside the headings for every latency searched.
fn secants(
    fixes: &[PositionFix],
    headings: &HeadingIntegral,
    options: &LatencyOptions,
) -> Vec<Secant> {
    let Some((h0, h1)) = headings.span() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    let mut b = 0;
    for (a, fa) in fixes.iter().enumerate() {
        if fa.t - options.max_latency_s < h0 {
            continue;
        }
        b = b.max(a + 1);
        while b < fixes.len() && fixes[b].t - fa.t < options.secant_s {
            b += 1;
        }
        let Some(fb) = fixes.get(b) else {
            break;
        };
        let dt = fb.t - fa.t;
        // a gap in the fixes: not one secant's worth of straight-ish driving
        if dt > 2.0 * options.secant_s || fb.t - options.min_latency_s > h1 {
            continue;
        }
        let g = [(fb.x - fa.x) / dt, (fb.y - fa.y) / dt];
        if g[0].hypot(g[1]) < options.min_speed_mps || !(g[0].is_finite() && g[1].is_finite()) {
            continue;
        }
        out.push(Secant {
            ta: fa.t,
            tb: fb.t,
            g,
        });
    }
    out
}

/// What of the compass's deviation is fitted alongside the current.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Deviation {
    None,
    Constant,
    Harmonics,
}

impl Deviation {
    fn of(options: &LatencyOptions) -> Deviation {
        if options.fit_deviation_harmonics {
            Deviation::Harmonics
        } else if options.fit_heading_offset {
            Deviation::Constant
        } else {
            Deviation::None
        }
    }

    /// The deviation's coefficients fitted, A first.
    fn fitted(self) -> usize {
        match self {
            Deviation::None => 0,
            Deviation::Constant => 1,
            Deviation::Harmonics => 5,
        }
    }

    /// The unknowns fitted: the current's two and the deviation's.
    fn unknowns(self) -> usize {
        2 + self.fitted()
    }
}

/// The current (east, north), then the deviation's A, B, C, D, E (rad).
const UNKNOWNS: usize = 7;
type Row = SVector<f64, UNKNOWNS>;

/// The deviation's harmonics at heading `psi` (rad, clockwise from north): 1, sin, cos, sin 2,
/// cos 2.
fn harmonics(psi: f64) -> [f64; 5] {
    let (s, c) = psi.sin_cos();
    [1.0, s, c, 2.0 * s * c, c * c - s * s]
}

/// A + B sin psi + C cos psi + D sin 2 psi + E cos 2 psi (rad) at heading `psi` (rad).
pub fn harmonic_deviation(coefficients: &[f64; 5], psi: f64) -> f64 {
    harmonics(psi)
        .iter()
        .zip(coefficients)
        .map(|(f, k)| f * k)
        .sum()
}

/// The true heading (rad, clockwise from north) a compass reading `psi_compass` (rad) comes
/// from, when the compass reads the true heading plus the deviation curve `coefficients`.
pub fn heading_under_deviation(coefficients: &[f64; 5], psi_compass: f64) -> f64 {
    // a fixed point: the curve's slope is well under 1 (0.1 for a 5 deg one-cycle term), so
    // each step takes a tenth off the error
    let mut psi = psi_compass - coefficients[0];
    for _ in 0..12 {
        psi = psi_compass - harmonic_deviation(coefficients, psi);
    }
    psi
}

/// The least-squares fit at one latency.
#[derive(Debug, Clone, Copy)]
struct Fit {
    rss: f64,
    current: [f64; 2],
    /// The deviation's A, B, C, D, E (rad); zero where not fitted.
    deviation: [f64; 5],
    /// The last pass's normal matrix A^T A (pinned to 1 on the diagonal where not fitted).
    normal: SMatrix<f64, UNKNOWNS, UNKNOWNS>,
}

fn fit_at(latency: f64, secants: &[Secant], headings: &HeadingIntegral, what: Deviation) -> Fit {
    // With the harmonics, two more Gauss-Newton passes about the deviation found: the first is
    // small-angle about the compass's headings, and a 20 deg deviation is 2 % off in it.
    let passes = if what == Deviation::Harmonics { 3 } else { 1 };
    let mut deviation = [0.0; 5];
    let mut fit = Fit {
        rss: f64::INFINITY,
        current: [0.0, 0.0],
        deviation,
        normal: SMatrix::identity(),
    };
    for pass in 0..passes {
        let (mut ata, mut aty, mut yy) = (
            SMatrix::<f64, UNKNOWNS, UNKNOWNS>::zeros(),
            Row::zeros(),
            0.0,
        );
        // the headings turned by the deviation found so far: the true heading's, sample by sample
        let corrected = (pass > 0).then(|| headings.corrected(&deviation));
        let headings = corrected.as_ref().unwrap_or(headings);
        let mut rows = Vec::with_capacity(secants.len());
        for s in secants {
            let (i0, i1) = (headings.at(s.ta - latency), headings.at(s.tb - latency));
            let m = [i1[0] - i0[0], i1[1] - i0[1]];
            let norm = m[0].hypot(m[1]);
            if norm <= 0.0 {
                continue;
            }
            let u = [m[0] / norm, m[1] / norm];
            let psi = u[0].atan2(u[1]);
            let y = s.g[0] * u[1] - s.g[1] * u[0];
            let along = s.g[0] * u[0] + s.g[1] * u[1];
            let f = harmonics(psi);
            let mut a = Row::zeros();
            a[0] = u[1];
            a[1] = -u[0];
            for j in 0..what.fitted() {
                a[2 + j] = -along * f[j];
            }
            ata += a * a.transpose();
            aty += a * y;
            yy += y * y;
            rows.push((a, y));
        }
        for j in what.unknowns()..UNKNOWNS {
            ata[(j, j)] = 1.0; // a column not fitted is all zero: pin it at 0
        }
        let x = ata.lu().solve(&aty).unwrap_or_else(Row::zeros);
        let rss = rows
            .iter()
            .map(|(a, y)| (y - a.dot(&x)).powi(2))
            .sum::<f64>();
        for (j, k) in deviation.iter_mut().enumerate() {
            *k += x[2 + j];
        }
        fit = Fit {
            rss: if rss.is_finite() { rss } else { yy },
            current: [x[0], x[1]],
            deviation,
            normal: ata,
        };
    }
    fit
}

/// The chi-square of the deviation's heading-dependent terms B..E against their covariance
/// `sigma2 (A^T A)^-1`, and the standard errors of A..E (rad).
fn deviation_significance(fit: &Fit, sigma2: f64) -> (f64, [f64; 5]) {
    let Some(inverse) = fit.normal.try_inverse() else {
        return (0.0, [f64::INFINITY; 5]);
    };
    let covariance = inverse * sigma2;
    let std_error = std::array::from_fn(|j| covariance[(2 + j, 2 + j)].max(0.0).sqrt());
    let block = covariance.fixed_view::<4, 4>(3, 3).into_owned();
    let h = SVector::<f64, 4>::from_column_slice(&fit.deviation[1..]);
    let chi2 = block
        .try_inverse()
        .map_or(0.0, |information| (h.transpose() * information * h)[(0, 0)]);
    (chi2, std_error)
}

/// The latency that minimises `rss` over the options' range: the best point of a grid, then a
/// golden-section search on the bracket around it.
fn least_rss_latency(rss: &impl Fn(f64) -> f64, options: &LatencyOptions) -> f64 {
    let (lo, hi) = (options.min_latency_s, options.max_latency_s);
    let steps = ((hi - lo) / options.grid_step_s).ceil() as usize;
    let grid = |k: usize| (lo + k as f64 * options.grid_step_s).min(hi);
    let best = (0..=steps)
        .map(|k| (k, rss(grid(k))))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map_or(0, |b| b.0);
    let (mut a, mut b) = (grid(best.saturating_sub(1)), grid((best + 1).min(steps)));
    let phi = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut d) = (b - phi * (b - a), a + phi * (b - a));
    let (mut fc, mut fd) = (rss(c), rss(d));
    while b - a > options.tolerance_s {
        if fc < fd {
            (b, d, fd) = (d, c, fc);
            c = b - phi * (b - a);
            fc = rss(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + phi * (b - a);
            fd = rss(d);
        }
    }
    0.5 * (a + b)
}

/// The GPS latency relative to the compass from fixes stamped with their **receive** times and
/// headings at their own times, both in time order (see the module doc).
pub fn estimate_gps_latency(
    fixes: &[PositionFix],
    headings: &[HeadingSample],
    options: &LatencyOptions,
) -> Result<LatencyEstimate, LatencyError> {
    options.validate()?;
    let integral = HeadingIntegral::new(headings);
    let secants = secants(fixes, &integral, options);
    let what = Deviation::of(options);
    let unknowns = what.unknowns();
    if secants.len() < options.min_secants.max(unknowns + 2) {
        return Err(LatencyError::TooFewSecants {
            secants: secants.len(),
            needed: options.min_secants.max(unknowns + 2),
            secant_s: options.secant_s,
            min_speed_mps: options.min_speed_mps,
        });
    }
    let rss = |l: f64| fit_at(l, &secants, &integral, what).rss;
    let latency_s = least_rss_latency(&rss, options);
    let fit = fit_at(latency_s, &secants, &integral, what);
    let n = secants.len();
    let sigma2 = fit.rss / (n - unknowns) as f64;
    // Curvature by a central difference a few grid steps wide: RSS is smooth in L.
    let h = 2.0 * options.grid_step_s;
    let curvature = (rss(latency_s + h) - 2.0 * fit.rss + rss(latency_s - h)) / (h * h);
    // Overlapping secants share no noise but at their ends (each fix ends two of them), so they
    // count as independent: over a smooth signal their shared ends even cancel.
    let std_error_s = if curvature > 0.0 {
        (2.0 * sigma2 / curvature).sqrt()
    } else {
        f64::INFINITY
    };
    if std_error_s.is_nan() || std_error_s > options.max_std_error_s {
        return Err(LatencyError::Unidentifiable {
            latency_s,
            std_error_s,
            max_std_error_s: options.max_std_error_s,
        });
    }
    let (chi2, deviation_std_error_rad) = deviation_significance(&fit, sigma2);
    let harmonics_chi2 = (what == Deviation::Harmonics).then_some(chi2);
    if what == Deviation::Harmonics && chi2 < options.min_harmonics_chi2 {
        // a curve the noise could have drawn: the constant alone, and say what was seen
        let constant = LatencyOptions {
            fit_deviation_harmonics: false,
            fit_heading_offset: true,
            ..options.clone()
        };
        return estimate_gps_latency(fixes, headings, &constant).map(|e| LatencyEstimate {
            harmonics_chi2,
            ..e
        });
    }
    let deviation_std_error_rad = std::array::from_fn(|j| {
        if j < what.fitted() {
            deviation_std_error_rad[j]
        } else {
            0.0
        }
    });
    Ok(LatencyEstimate {
        latency_s,
        std_error_s,
        current_mps: fit.current,
        heading_offset_rad: fit.deviation[0],
        deviation_harmonics_rad: [
            fit.deviation[1],
            fit.deviation[2],
            fit.deviation[3],
            fit.deviation[4],
        ],
        deviation_std_error_rad,
        harmonics_chi2,
        rms_mps: (fit.rss / n as f64).sqrt(),
        secants: n,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Noise-free driving: a weave of varying turn rate at 1 m/s in a current; fixes every
    /// second, received `latency` s after they were valid; headings at 10 Hz.
    fn drive(latency: f64) -> (Vec<PositionFix>, Vec<HeadingSample>) {
        let dt = 0.01;
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.3f64);
        let mut truth = Vec::new();
        let mut headings = Vec::new();
        for k in 0..60_000 {
            let t = k as f64 * dt;
            let omega = 0.15 * (t / 20.0).sin() + 0.05 * (t / 7.0).sin();
            if k % 10 == 0 {
                headings.push(HeadingSample {
                    t,
                    yaw: wrap_pi(yaw),
                });
            }
            if k % 100 == 0 {
                truth.push((t, x, y));
            }
            x += (yaw.cos() + 0.2) * dt;
            y += (yaw.sin() - 0.1) * dt;
            yaw += omega * dt;
        }
        let fixes = truth
            .into_iter()
            .map(|(t, x, y)| PositionFix {
                t: t + latency,
                x,
                y,
            })
            .collect();
        (fixes, headings)
    }

    #[test]
    fn noise_free_latency_and_current_come_back() {
        for latency in [0.0, 1.3, 5.0] {
            let (fixes, headings) = drive(latency);
            let e = estimate_gps_latency(&fixes, &headings, &LatencyOptions::default()).unwrap();
            assert!((e.latency_s - latency).abs() < 0.02, "{latency}: {e:?}");
            assert!((e.current_mps[0] - 0.2).abs() < 0.01, "{e:?}");
            assert!((e.current_mps[1] + 0.1).abs() < 0.01, "{e:?}");
            assert!(e.heading_offset_rad.abs() < 0.005, "{e:?}");
        }
    }

    #[test]
    fn a_steady_circle_does_not_identify_the_latency_with_an_offset_fitted() {
        let mut headings = Vec::new();
        let mut fixes = Vec::new();
        for k in 0..600 {
            let t = k as f64;
            let a = 0.1 * t;
            // GPS-like noise, deterministic: a noise-free circle fits every L exactly
            let noise = |i: f64| 0.5 * ((t * 12.9898 + i).sin() * 43_758.545).fract();
            fixes.push(PositionFix {
                t: t + 2.0,
                x: 10.0 * a.sin() + noise(0.0),
                y: -10.0 * a.cos() + noise(1.0),
            });
            for j in 0..4 {
                let t = t + 0.25 * j as f64;
                headings.push(HeadingSample {
                    t,
                    yaw: wrap_pi(0.1 * t),
                });
            }
        }
        let err = estimate_gps_latency(&fixes, &headings, &LatencyOptions::default()).unwrap_err();
        assert!(matches!(err, LatencyError::Unidentifiable { .. }), "{err}");
        // Without the offset, the circle alone identifies it.
        let options = LatencyOptions {
            fit_heading_offset: false,
            ..LatencyOptions::default()
        };
        let e = estimate_gps_latency(&fixes, &headings, &options).unwrap();
        assert!((e.latency_s - 2.0).abs() < 0.1, "{e:?}");
    }

    #[test]
    fn online_memory_is_bounded_by_the_window() {
        let (fixes, headings) = drive(2.0);
        let mut online = OnlineLatency::new(OnlineLatencyOptions {
            window_s: 200.0,
            ..OnlineLatencyOptions::default()
        })
        .unwrap();
        let mut hi = 0;
        for f in &fixes {
            online.on_fix(*f);
            for h in headings.iter().filter(|h| h.t <= f.t && h.t > f.t - 1.0) {
                online.on_heading(*h);
            }
            online.poll(f.t);
            hi = hi.max(online.held().1);
        }
        assert!(hi <= 2011, "{hi}");
        let e = online.estimate().unwrap();
        assert!((e.latency_s - 2.0).abs() < 0.02, "{e:?}");
    }

    /// Noise-free driving at a speed that changes (0.5-1.1 m/s) with a varying turn rate in a
    /// current, the compass reading the true heading plus `deviation` (A..E, rad) of it.
    fn drive_under_a_swing(
        latency: f64,
        deviation: &[f64; 5],
    ) -> (Vec<PositionFix>, Vec<HeadingSample>) {
        let dt = 0.01;
        let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.3f64);
        let (mut truth, mut headings) = (Vec::new(), Vec::new());
        for k in 0..90_000 {
            let t = k as f64 * dt;
            let omega = 0.15 * (t / 20.0).sin() + 0.05 * (t / 7.0).sin();
            let v = 0.8 + 0.3 * (t / 45.0).sin();
            if k % 10 == 0 {
                let psi = std::f64::consts::FRAC_PI_2 - yaw;
                headings.push(HeadingSample {
                    t,
                    yaw: wrap_pi(yaw - harmonic_deviation(deviation, psi)),
                });
            }
            if k % 100 == 0 {
                truth.push(PositionFix {
                    t: t + latency,
                    x,
                    y,
                });
            }
            x += (v * yaw.cos() + 0.08) * dt;
            y += (v * yaw.sin() - 0.05) * dt;
            yaw += omega * dt;
        }
        (truth, headings)
    }

    #[test]
    fn a_heading_dependent_deviation_comes_back_with_the_latency() {
        let deviation = [12f64, 5.0, -3.0, 1.5, -1.0].map(f64::to_radians);
        let options = LatencyOptions {
            fit_deviation_harmonics: true,
            ..LatencyOptions::default()
        };
        for latency in [0.5, 4.0] {
            let (fixes, headings) = drive_under_a_swing(latency, &deviation);
            let e = estimate_gps_latency(&fixes, &headings, &options).unwrap();
            // the curve, not only the coefficients: the worst error over every heading
            let worst = worst_curve_error_deg(&e, &deviation);
            eprintln!("{latency} s: {:.4} s, worst {worst:.4} deg", e.latency_s);
            assert!((e.latency_s - latency).abs() < 0.03, "{latency}: {e:?}");
            // noise-free, measured 0.092 deg at both latencies: the 8 s secants average the swing
            assert!(worst < 0.2, "{latency}: worst {worst} deg, {e:?}");
            assert!(
                (e.current_mps[0] - 0.08).abs() < 0.005 && (e.current_mps[1] + 0.05).abs() < 0.005,
                "{e:?}"
            );
        }
        // the constant offset alone leaves the swing in the residual, and its latency off
        let (fixes, headings) = drive_under_a_swing(4.0, &deviation);
        let constant = estimate_gps_latency(&fixes, &headings, &LatencyOptions::default());
        let harmonic = estimate_gps_latency(&fixes, &headings, &options).unwrap();
        if let Ok(c) = constant {
            assert!(
                c.rms_mps > 5.0 * harmonic.rms_mps,
                "{c:?} against {harmonic:?}"
            );
        }
    }

    /// The worst error of a fitted curve against `truth` (A..E, rad) over every heading (deg).
    fn worst_curve_error_deg(e: &LatencyEstimate, truth: &[f64; 5]) -> f64 {
        let [b, c, d, ee] = e.deviation_harmonics_rad;
        let fitted = [e.heading_offset_rad, b, c, d, ee];
        (0..360)
            .map(|k| {
                let psi = (k as f64).to_radians();
                (harmonic_deviation(&fitted, psi) - harmonic_deviation(truth, psi)).abs()
            })
            .fold(0.0, f64::max)
            .to_degrees()
    }

    /// GPS noise alone fits a curve (the one-cycle terms trade against the current): on a
    /// compass with no swing the curve must be dropped for the constant, and a true swing kept.
    #[test]
    fn a_curve_the_noise_draws_is_dropped_and_a_swing_is_kept() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let options = LatencyOptions {
            fit_deviation_harmonics: true,
            ..LatencyOptions::default()
        };
        let swing = [0.0, 5.0, -3.0, 1.5, -1.0].map(f64::to_radians);
        let noise = Normal::new(0.0, 0.5).unwrap();
        let (mut kept_null, mut kept_swing, mut worst_null, mut worst_swing) =
            (0, 0, 0.0f64, 0.0f64);
        for seed in 0..10u64 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            for (deviation, kept, worst) in [
                ([0.0; 5], &mut kept_null, &mut worst_null),
                (swing, &mut kept_swing, &mut worst_swing),
            ] {
                let (mut fixes, headings) = drive_under_a_swing(2.0, &deviation);
                for f in &mut fixes {
                    f.x += noise.sample(&mut rng);
                    f.y += noise.sample(&mut rng);
                }
                let e = estimate_gps_latency(&fixes, &headings, &options).unwrap();
                assert!(e.harmonics_chi2.is_some(), "{e:?}");
                if e.deviation_harmonics_rad != [0.0; 4] {
                    *kept += 1;
                }
                *worst = worst.max(worst_curve_error_deg(&e, &deviation));
            }
        }
        eprintln!(
            "null: {kept_null}/10 kept, worst {worst_null:.2} deg; swing: {kept_swing}/10 kept, worst {worst_swing:.2} deg"
        );
        // measured (10 seeds, 0.5 m white GPS noise, 900 s at 0.5-1.1 m/s): null 0/10 kept
        // (worst 0.36 deg, the constant's error), swing 10/10 kept (worst 3.54 deg: the one-cycle
        // terms trade against the current, told apart only by the speed's spread)
        assert!(
            kept_null <= 2,
            "the noise's curve kept in {kept_null} of 10"
        );
        assert_eq!(kept_swing, 10);
        assert!(
            worst_null < 0.7 && worst_swing < 5.0,
            "{worst_null} {worst_swing}"
        );
    }

    #[test]
    fn the_true_heading_under_a_deviation_reads_back() {
        let deviation = [12f64, 5.0, -3.0, 1.5, -1.0].map(f64::to_radians);
        for k in 0..36 {
            let psi = (10.0 * k as f64).to_radians();
            let read = psi + harmonic_deviation(&deviation, psi);
            assert!(
                (heading_under_deviation(&deviation, read) - psi).abs() < 1e-6,
                "{k}"
            );
        }
    }
}
