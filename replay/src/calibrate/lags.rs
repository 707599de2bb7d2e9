//! The actuation lags: first-order time constants of the turn rate and of the speed, fitted to the
//! step responses at the setting changes of a calibration log (issue 15).
//!
//! Method. A change of fin at the same motor value is a turn-rate step: after it the yaw follows
//! yaw(t) = a + w1 t + d tau (1 - e^(-t / tau)) (t from the change, w1 the new turn rate, d the old
//! minus the new), linear in (a, w1, d) for a given tau. A change of motor value is a speed step:
//! the position follows p(t) = p0 + v1 A(t) + d B(t) + c t with A = int u(yaw), B = int
//! e^(-t / tau) u(yaw) (u the heading's unit vector, c the current, taken as known), linear in
//! (p0, v1, d). For each tau on a grid the residuals of every step are summed, and the tau of the
//! least sum is kept (refined by a parabola through its neighbours). Fixes enter at their times of
//! validity: receive times minus the estimated GPS latency.

use message_text::Num;
use thiserror::Error;

use super::{held_spans, solve, unwrap_headings, yaw_at, Fix, Heading, Setting};

/// How the steps are used.
#[derive(Debug, Clone, PartialEq)]
pub struct LagOptions {
    /// Seconds after a change fitted (the step's span is cut at the next change).
    pub window_s: f64,
    /// The time constants searched (s) and the grid step.
    pub min_s: f64,
    pub max_s: f64,
    pub step_s: f64,
    /// Fewest seconds a step's span needs after its change.
    pub min_span_s: f64,
}

impl Default for LagOptions {
    fn default() -> Self {
        LagOptions {
            window_s: 40.0,
            min_s: 0.1,
            max_s: 15.0,
            step_s: 0.05,
            min_span_s: 15.0,
        }
    }
}

/// One fitted time constant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagFit {
    pub time_constant_s: f64,
    /// Steps pooled.
    pub steps: usize,
    /// RMS residual at the best tau (rad for the turn, m for the speed).
    pub rms: f64,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum LagError {
    #[error("no {kind} steps of at least {} s between held settings: the {kind} lag needs one", Num(*.min_span_s))]
    NoSteps { kind: &'static str, min_span_s: f64 },
    #[error("the {kind} lag fit is degenerate over {steps} steps")]
    Degenerate { kind: &'static str, steps: usize },
    #[error("the {kind} lag's best fit is at the search bound {} s: the steps do not show a lag in ({}, {}) s", Num(*.at_s), Num(*.min_s), Num(*.max_s))]
    AtBound {
        kind: &'static str,
        at_s: f64,
        min_s: f64,
        max_s: f64,
    },
}

/// A setting change: when, and how long the new setting was held (capped by the window).
#[derive(Debug, Clone, Copy)]
struct Step {
    t0: f64,
    t1: f64,
}

/// Changes from one commanded (motor >= 0) setting to another: fin-only ones (`turn`), or ones
/// where the motor changed (`speed`).
fn steps(settings: &[Setting], options: &LagOptions, speed: bool) -> Vec<Step> {
    let spans = held_spans(settings);
    spans
        .windows(2)
        .filter(|w| w[0].0 >= 0.0 && w[1].0 >= 0.0)
        .filter(|w| {
            if speed {
                w[0].0 != w[1].0
            } else {
                w[0].0 == w[1].0 && w[0].1 != w[1].1
            }
        })
        .map(|w| Step {
            t0: w[1].2,
            t1: w[1].3.min(w[1].2 + options.window_s),
        })
        .filter(|s| s.t1 - s.t0 >= options.min_span_s)
        .collect()
}

/// The tau of least pooled residual on the grid, refined by a parabola; `rss(tau)` gives the sum
/// and the number of residuals.
fn best_tau(
    kind: &'static str,
    steps: usize,
    options: &LagOptions,
    rss: impl Fn(f64) -> Option<(f64, usize)>,
) -> Result<LagFit, LagError> {
    let n = ((options.max_s - options.min_s) / options.step_s).ceil() as usize;
    let taus: Vec<f64> = (0..=n)
        .map(|k| (options.min_s + k as f64 * options.step_s).min(options.max_s))
        .collect();
    let values: Vec<Option<(f64, usize)>> = taus.iter().map(|&t| rss(t)).collect();
    let best = values
        .iter()
        .enumerate()
        .filter_map(|(k, v)| v.map(|v| (k, v)))
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .ok_or(LagError::Degenerate { kind, steps })?;
    let (k, (sum, count)) = best;
    if k == 0 || k == n {
        return Err(LagError::AtBound {
            kind,
            at_s: taus[k],
            min_s: options.min_s,
            max_s: options.max_s,
        });
    }
    let mut tau = taus[k];
    if let (Some((a, _)), Some((c, _))) = (values[k - 1], values[k + 1]) {
        let curvature = a - 2.0 * sum + c;
        if curvature > 0.0 {
            tau += 0.5 * options.step_s * (a - c) / curvature;
        }
    }
    Ok(LagFit {
        time_constant_s: tau,
        steps,
        rms: (sum / count.max(1) as f64).sqrt(),
    })
}

/// The turn-rate time constant from the fin-only steps, by the yaw after each.
pub fn turn_lag(
    settings: &[Setting],
    headings: &[Heading],
    options: &LagOptions,
) -> Result<LagFit, LagError> {
    let steps = steps(settings, options, false);
    if steps.is_empty() {
        return Err(LagError::NoSteps {
            kind: "turn-rate",
            min_span_s: options.min_span_s,
        });
    }
    let unwrapped = unwrap_headings(headings);
    // per step: (seconds since the change, yaw since the change)
    let samples: Vec<Vec<(f64, f64)>> = steps
        .iter()
        .map(|s| {
            let lo = unwrapped.partition_point(|h| h.t < s.t0);
            let hi = unwrapped.partition_point(|h| h.t <= s.t1);
            let base = unwrapped.get(lo).map_or(0.0, |h| h.yaw);
            unwrapped[lo..hi.max(lo)]
                .iter()
                .map(|h| (h.t - s.t0, h.yaw - base))
                .collect()
        })
        .collect();
    best_tau("turn-rate", steps.len(), options, |tau| {
        let mut total = (0.0, 0);
        for step in &samples {
            // yaw = a + w1 t + d tau (1 - e^(-t/tau)): normal equations in (a, w1, d)
            let mut m = vec![vec![0.0; 4]; 3];
            for &(t, yaw) in step {
                let r = [1.0, t, tau * (1.0 - (-t / tau).exp())];
                for i in 0..3 {
                    for j in 0..3 {
                        m[i][j] += r[i] * r[j];
                    }
                    m[i][3] += r[i] * yaw;
                }
            }
            let c = solve(m)?;
            for &(t, yaw) in step {
                let fit = c[0] + c[1] * t + c[2] * tau * (1.0 - (-t / tau).exp());
                total.0 += (yaw - fit).powi(2);
                total.1 += 1;
            }
        }
        Some(total)
    })
}

/// Integration step for the heading integrals of the speed fit (s).
const INTEGRATION_STEP_S: f64 = 0.05;

/// The speed time constant from the motor steps, by the positions after each. `fixes` are at
/// their times of validity; `current` (m/s, east and north) is the water's, as the latency fit
/// found it.
pub fn speed_lag(
    settings: &[Setting],
    fixes: &[Fix],
    headings: &[Heading],
    current: [f64; 2],
    options: &LagOptions,
) -> Result<LagFit, LagError> {
    let steps = steps(settings, options, true);
    let unwrapped = unwrap_headings(headings);
    // per step: the fixes in its span (seconds since the change, x, y)
    let samples: Vec<(Step, Vec<Fix>)> = steps
        .iter()
        .map(|s| {
            let lo = fixes.partition_point(|f| f.t < s.t0);
            let hi = fixes.partition_point(|f| f.t <= s.t1);
            let kept = fixes[lo..hi.max(lo)]
                .iter()
                .filter(|f| yaw_at(&unwrapped, f.t).is_some())
                .map(|f| Fix {
                    t: f.t - s.t0,
                    x: f.x - current[0] * (f.t - s.t0),
                    y: f.y - current[1] * (f.t - s.t0),
                })
                .collect();
            (*s, kept)
        })
        .filter(|(_, kept): &(Step, Vec<Fix>)| kept.len() >= 8)
        .collect();
    if samples.is_empty() {
        return Err(LagError::NoSteps {
            kind: "speed",
            min_span_s: options.min_span_s,
        });
    }
    best_tau("speed", samples.len(), options, |tau| {
        let mut total = (0.0, 0);
        for (step, kept) in &samples {
            // A(t) and B(t) at each fix, integrated on a fine grid from the change
            let mut rows: Vec<([f64; 4], [f64; 4], f64, f64)> = Vec::with_capacity(kept.len());
            let (mut a, mut b) = ([0.0f64; 2], [0.0f64; 2]);
            let mut t = 0.0;
            for f in kept {
                while t < f.t {
                    let dt = INTEGRATION_STEP_S.min(f.t - t);
                    let mid = t + 0.5 * dt;
                    let yaw = yaw_at(&unwrapped, step.t0 + mid).unwrap_or(0.0);
                    let (c, s) = (yaw.cos(), yaw.sin());
                    let w = (-mid / tau).exp();
                    a = [a[0] + c * dt, a[1] + s * dt];
                    b = [b[0] + w * c * dt, b[1] + w * s * dt];
                    t += dt;
                }
                rows.push(([1.0, 0.0, a[0], b[0]], [0.0, 1.0, a[1], b[1]], f.x, f.y));
            }
            let mut m = vec![vec![0.0; 5]; 4];
            for (rx, ry, x, y) in &rows {
                for (r, v) in [(rx, x), (ry, y)] {
                    for i in 0..4 {
                        for j in 0..4 {
                            m[i][j] += r[i] * r[j];
                        }
                        m[i][4] += r[i] * v;
                    }
                }
            }
            let c = solve(m)?;
            for (rx, ry, x, y) in &rows {
                let dot = |r: &[f64; 4]| r.iter().zip(&c).map(|(a, b)| a * b).sum::<f64>();
                total.0 += (x - dot(rx)).powi(2) + (y - dot(ry)).powi(2);
                total.1 += 2;
            }
        }
        Some(total)
    })
}
