//! The actuation lags: first-order time constants of the turn rate and of the speed, fitted to the
//! step responses at the setting changes of a calibration log (issue 15).
//!
//! Method. A change of fin at the same motor value is a turn-rate step: after it the yaw follows
//! yaw(t) = a + w1 t + d tau (1 - e^(-t / tau)) (t from the change, w1 the new turn rate, d the old
//! minus the new), linear in (a, w1, d) for a given tau. A change of motor value is a speed step,
//! seen in the yaw too: turning, the turn rate is proportional to the speed (see [`speed_lag`]).
//! The compass, not the GPS: half a metre of fix noise hides a speed transient of a few seconds.
//! For each tau on a grid the residuals of every step are summed, and the tau of the least sum is
//! kept (refined by a parabola through its neighbours).

use message_text::Num;
use thiserror::Error;

use super::{held_spans, solve, unwrap_headings, Heading, Setting};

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

/// Changes from one commanded (motor >= 0) setting to another: fin-only ones (turn steps), or
/// motor-only ones (`speed`).
fn steps(settings: &[Setting], options: &LagOptions, speed: bool) -> Vec<Step> {
    let spans = held_spans(settings);
    spans
        .windows(2)
        .filter(|w| w[0].0 >= 0.0 && w[1].0 >= 0.0)
        .filter(|w| {
            if speed {
                w[0].0 != w[1].0 && w[0].1 == w[1].1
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
    let samples = yaw_after(&steps, headings);
    best_tau("turn-rate", steps.len(), options, |tau| {
        // yaw = a + w1 t + d tau (1 - e^(-t/tau))
        pooled_rss(&samples, |t| [1.0, t, tau * (1.0 - (-t / tau).exp())])
    })
}

/// The speed time constant from the motor-only steps, by the yaw after each: at a fin held off
/// neutral the turn rate is proportional to the speed, so after a motor step it follows the
/// speed's lag and then the turn rate's own (`turn_lag_s`, from [`turn_lag`]):
/// omega(t) = w1 + d (tau_v e^(-t / tau_v) - tau_w e^(-t / tau_w)) / (tau_v - tau_w), integrated
/// to the yaw, linear in (yaw0, w1, d) for a given tau_v. A motor step at the neutral fin shows
/// nothing (d = 0 for every tau_v): the schedule needs motor steps taken while turning.
pub fn speed_lag(
    settings: &[Setting],
    headings: &[Heading],
    turn_lag_s: f64,
    options: &LagOptions,
) -> Result<LagFit, LagError> {
    let steps = steps(settings, options, true);
    if steps.is_empty() {
        return Err(LagError::NoSteps {
            kind: "speed (motor-only)",
            min_span_s: options.min_span_s,
        });
    }
    let samples = yaw_after(&steps, headings);
    let tw = turn_lag_s;
    // the integral of (tau_v e^(-s/tau_v) - tau_w e^(-s/tau_w)) / (tau_v - tau_w) over [0, t]
    let cascade = move |t: f64, tv: f64| {
        let rise = |tau: f64| tau * tau * (1.0 - (-t / tau).exp());
        if (tv - tw).abs() < 1e-6 {
            // the limit tau_v = tau_w: (tau + s) e^(-s/tau) integrated
            let e = (-t / tw).exp();
            2.0 * tw * tw * (1.0 - e) - tw * t * e
        } else {
            (rise(tv) - rise(tw)) / (tv - tw)
        }
    };
    best_tau("speed", steps.len(), options, |tau| {
        pooled_rss(&samples, |t| [1.0, t, cascade(t, tau)])
    })
}

/// Per step: (seconds since the change, unwrapped yaw since the change) of the headings in it.
fn yaw_after(steps: &[Step], headings: &[Heading]) -> Vec<Vec<(f64, f64)>> {
    let unwrapped = unwrap_headings(headings);
    steps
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
        .collect()
}

/// The least-squares yaw = c . row(t) of each step, its residuals summed over the steps.
fn pooled_rss<const K: usize>(
    samples: &[Vec<(f64, f64)>],
    row: impl Fn(f64) -> [f64; K],
) -> Option<(f64, usize)> {
    let mut total = (0.0, 0);
    for step in samples {
        let mut m = vec![vec![0.0; K + 1]; K];
        for &(t, yaw) in step {
            let r = row(t);
            for i in 0..K {
                for j in 0..K {
                    m[i][j] += r[i] * r[j];
                }
                m[i][K] += r[i] * yaw;
            }
        }
        let c = solve(m)?;
        for &(t, yaw) in step {
            let fit: f64 = row(t).iter().zip(&c).map(|(r, c)| r * c).sum();
            total.0 += (yaw - fit).powi(2);
            total.1 += 1;
        }
    }
    Some(total)
}
