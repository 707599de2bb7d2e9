//! The timing a calibration log shows (the GPS latency relative to the compass, the compass's
//! deviation curve, the actuation lags), the `[executive]` keys it gives, and those keys pooled
//! over several logs.

use estimation::latency::{estimate_gps_latency, LatencyError, LatencyEstimate, LatencyOptions};
use estimation::motion::{HeadingSample, PositionFix};

use super::lags::{self, LagFit};
use super::{CalibrationLog, Heading};

/// The timing a calibration log shows: the GPS latency relative to the compass and the
/// actuation lags, each or why not.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    pub latency: Result<LatencyEstimate, LatencyError>,
    pub turn_lag: Result<lags::LagFit, lags::LagError>,
    pub speed_lag: Result<lags::LagFit, lags::LagError>,
}

/// The `[executive]` keys the timing gives (absent: not estimated).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExecutiveTiming {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fix_latency_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lag_compensation_s: Option<f64>,
    /// The compass's deviation curve [A, B, C, D, E] (deg) the latency fit found with it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub compass_deviation_deg: Option<[f64; 5]>,
}

/// The headings with a latency fit's deviation curve taken out (its heading-dependent part; the
/// constant turns no rate).
fn true_headings(headings: &[Heading], e: &LatencyEstimate) -> Vec<Heading> {
    let [b, c, d, ee] = e.deviation_harmonics_rad;
    let curve = [0.0, b, c, d, ee];
    if curve == [0.0; 5] {
        return headings.to_vec();
    }
    let quarter = std::f64::consts::FRAC_PI_2;
    headings
        .iter()
        .map(|h| {
            let psi = estimation::latency::heading_under_deviation(&curve, quarter - h.yaw);
            Heading {
                t: h.t,
                yaw: estimation::heading::wrap_pi(quarter - psi),
            }
        })
        .collect()
}

/// The deviation curve [A, B, C, D, E] (deg) of a latency fit, each to 0.01 deg.
pub fn deviation_curve_deg(e: &LatencyEstimate) -> [f64; 5] {
    let [b, c, d, ee] = e.deviation_harmonics_rad;
    [e.heading_offset_rad, b, c, d, ee].map(|k| (k.to_degrees() * 100.0).round() / 100.0)
}

/// The latency fit's options for a calibration run: it drives every heading at several speeds,
/// so the deviation's curve is fitted, not only its constant.
pub fn calibration_latency_options() -> LatencyOptions {
    LatencyOptions {
        fit_deviation_harmonics: true,
        ..LatencyOptions::default()
    }
}

/// `[executive]` as `circum calibrate` writes it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExecutiveSection {
    pub executive: ExecutiveTiming,
}

/// Rounded to 10 ms: finer than any of the fits resolves.
fn centiseconds(s: f64) -> f64 {
    (s * 100.0).round() / 100.0
}

impl Timing {
    /// The GPS latency (from the fixes at their receive times), then the lags: the turn rate's
    /// from the yaw after fin-only changes, the speed's from the yaw after motor changes.
    pub fn of_log(log: &CalibrationLog, latency: &LatencyOptions, lag: &lags::LagOptions) -> Self {
        let received: Vec<PositionFix> = log
            .received_fixes
            .iter()
            .map(|f| PositionFix {
                t: f.t,
                x: f.x,
                y: f.y,
            })
            .collect();
        let headings: Vec<HeadingSample> = log
            .headings
            .iter()
            .map(|h| HeadingSample { t: h.t, yaw: h.yaw })
            .collect();
        let latency = estimate_gps_latency(&received, &headings, latency);
        // the lags from the turn rate the vehicle truly had: a swing's curve makes the compass
        // turn faster on some headings than the vehicle does
        let headings = match &latency {
            Ok(e) => true_headings(&log.headings, e),
            Err(_) => log.headings.clone(),
        };
        let turn_lag = lags::turn_lag(&log.settings, &headings, lag);
        let speed_lag = match &turn_lag {
            // from the true headings too: a curve the noise could have drawn is not fitted
            // (`min_harmonics_chi2`), so on a world with no swing these are the compass's own
            Ok(turn) => lags::speed_lag(&log.settings, &headings, turn.time_constant_s, lag),
            Err(e) => Err(e.clone()),
        };
        Timing {
            latency,
            turn_lag,
            speed_lag,
        }
    }

    /// The `[executive]` keys: `fix_latency_s` the latency (at least 0: the executive subtracts
    /// it), `lag_compensation_s` the turn rate's time constant (the lag the controller's heading
    /// sees; the speed's is reported beside it).
    pub fn executive_section(&self) -> ExecutiveSection {
        ExecutiveSection {
            executive: ExecutiveTiming {
                fix_latency_s: self
                    .latency
                    .as_ref()
                    .ok()
                    .map(|e| centiseconds(e.latency_s.max(0.0))),
                lag_compensation_s: self
                    .turn_lag
                    .as_ref()
                    .ok()
                    .map(|l| centiseconds(l.time_constant_s)),
                compass_deviation_deg: self.latency.as_ref().ok().map(deviation_curve_deg),
            },
        }
    }
}

/// The logs' timing pooled: latencies weighted by their inverse variance, lags by their steps.
pub fn pooled_timing(timings: &[Timing]) -> (ExecutiveSection, Option<f64>) {
    let (mut wl, mut sl) = (0.0, 0.0);
    for e in timings.iter().filter_map(|t| t.latency.as_ref().ok()) {
        let w = 1.0 / e.std_error_s.max(1e-3).powi(2);
        wl += w;
        sl += w * e.latency_s;
    }
    let lag_mean = |fits: Vec<&LagFit>| {
        let steps: usize = fits.iter().map(|f| f.steps).sum();
        (steps > 0).then(|| {
            fits.iter()
                .map(|f| f.time_constant_s * f.steps as f64)
                .sum::<f64>()
                / steps as f64
        })
    };
    let turn = lag_mean(
        timings
            .iter()
            .filter_map(|t| t.turn_lag.as_ref().ok())
            .collect(),
    );
    let speed = lag_mean(
        timings
            .iter()
            .filter_map(|t| t.speed_lag.as_ref().ok())
            .collect(),
    );
    let cs = |s: f64| (s * 100.0).round() / 100.0;
    // the logs' deviation curves, each coefficient their mean
    let curves: Vec<[f64; 5]> = timings
        .iter()
        .filter_map(|t| t.latency.as_ref().ok())
        .map(deviation_curve_deg)
        .collect();
    let curve = (!curves.is_empty()).then(|| {
        let mut mean = [0.0; 5];
        for c in &curves {
            for (m, k) in mean.iter_mut().zip(c) {
                *m += k / curves.len() as f64;
            }
        }
        mean.map(cs)
    });
    let section = ExecutiveSection {
        executive: ExecutiveTiming {
            fix_latency_s: (wl > 0.0).then(|| cs((sl / wl).max(0.0))),
            lag_compensation_s: turn.map(cs),
            compass_deviation_deg: curve,
        },
    };
    (section, speed.map(cs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(latency_s: f64, std_error_s: f64, curve_a_deg: f64, turn: (f64, usize)) -> Timing {
        let estimate = LatencyEstimate {
            latency_s,
            std_error_s,
            current_mps: [0.0, 0.0],
            heading_offset_rad: curve_a_deg.to_radians(),
            deviation_harmonics_rad: [0.0; 4],
            deviation_std_error_rad: [0.0; 5],
            harmonics_chi2: None,
            rms_mps: 0.01,
            secants: 100,
        };
        let lag = LagFit {
            time_constant_s: turn.0,
            steps: turn.1,
            rms: 0.01,
        };
        Timing {
            latency: Ok(estimate),
            turn_lag: Ok(lag),
            speed_lag: Ok(LagFit {
                time_constant_s: 2.0 * turn.0,
                ..lag
            }),
        }
    }

    #[test]
    fn logs_pool_latencies_by_their_variance_lags_by_their_steps_and_curves_by_their_mean() {
        // standard errors 0.1 and 0.2 s: weights 4 to 1
        let (section, speed) = pooled_timing(&[
            timing(2.0, 0.1, 1.0, (3.0, 3)),
            timing(3.0, 0.2, 2.0, (2.0, 1)),
        ]);
        let e = section.executive;
        assert_eq!(e.fix_latency_s, Some(2.2));
        assert_eq!(e.lag_compensation_s, Some(2.75));
        assert_eq!(speed, Some(5.5));
        assert_eq!(e.compass_deviation_deg, Some([1.5, 0.0, 0.0, 0.0, 0.0]));
        // a log with no latency adds nothing to it; none at all, no key
        let mut failed = timing(9.0, 0.1, 9.0, (3.0, 1));
        failed.latency = Err(LatencyError::TooFewSecants {
            secants: 0,
            needed: 30,
            secant_s: 8.0,
            min_speed_mps: 0.2,
        });
        let (section, _) = pooled_timing(&[failed.clone()]);
        assert_eq!(section.executive.fix_latency_s, None);
        assert_eq!(section.executive.compass_deviation_deg, None);
        let (section, _) = pooled_timing(&[timing(2.0, 0.1, 0.0, (3.0, 1)), failed]);
        assert_eq!(section.executive.fix_latency_s, Some(2.0));
    }
}
