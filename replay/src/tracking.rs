//! Tracking the tagged animal (issue 13) from the logs: each vehicle's tracker estimate
//! (`/tracker/state`) against the simulator's animal truth, the 95 % ellipse's coverage, the time
//! to first convergence, and each vehicle's closest approach to the true animal from its own
//! measured fixes (`/gps/enu`), as replay recomputes rather than trusts.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use telemetry::read::LogReader;
use telemetry::Telemetry;

use crate::draw::{
    draw_time_series, draw_trajectories, Panel, PathSeries, Series, TrajectoryFigure,
};
use crate::truth::TruthTrack;

/// An estimate is converged within this (m): the published field accuracy.
pub const CONVERGED_M: f64 = 10.0;
/// Chi-square with 2 degrees of freedom at 95 %.
const CHI2_2_95: f64 = 5.991;

/// Why tracking statistics could not be made.
#[derive(Debug, thiserror::Error)]
pub enum TrackingError {
    #[error("{path}: {message}")]
    Log { path: PathBuf, message: String },
    #[error("animal truth {path}: {message}")]
    Truth { path: PathBuf, message: String },
    #[error("figure: {0}")]
    Figure(String),
}

/// One vehicle's tracking, against the truth. Times are the truth's: seconds from its time 0.
#[derive(Debug, Clone, Default)]
pub struct VehicleTracking {
    pub vehicle: String,
    /// (t, error m) of every estimate within the truth's time span.
    pub errors: Vec<(f64, f64)>,
    /// Each of those errors in the estimate's own sigmas (the Mahalanobis distance of the truth
    /// from the mean; NaN without a covariance), in the same order.
    pub error_sigmas: Vec<f64>,
    /// Estimates whose 95 % ellipse held the true animal.
    pub inside: usize,
    /// Least distance of a fix to the true animal (m), and its time.
    pub closest: Option<(f64, f64)>,
    /// The first time the error fell under [`CONVERGED_M`].
    pub converged_t: Option<f64>,
    /// The vehicle's own measured path (ENU fixes, m).
    pub path: Vec<(f64, f64)>,
    /// The estimate's mean over time: (t, x, y).
    pub estimates: Vec<(f64, f64, f64)>,
    /// The particle clouds it logged, with their truth times.
    pub clouds: Vec<(f64, Vec<[f64; 2]>)>,
}

/// Mean, median and 95th percentile of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub count: usize,
}

impl Spread {
    pub fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Some(Spread {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            median: at(0.5),
            p95: at(0.95),
            count: v.len(),
        })
    }
}

impl VehicleTracking {
    /// The error's spread from `from_s` on.
    pub fn spread(&self, from_s: f64) -> Option<Spread> {
        let v: Vec<f64> = self
            .errors
            .iter()
            .filter(|(t, _)| *t >= from_s)
            .map(|e| e.1)
            .collect();
        Spread::of(&v)
    }

    pub fn inside_fraction(&self) -> Option<f64> {
        (!self.errors.is_empty()).then(|| self.inside as f64 / self.errors.len() as f64)
    }

    /// The error (m, and in the estimate's sigmas) of the estimate nearest in time to the
    /// closest approach: whether the vehicle came close because the estimate was off.
    pub fn error_at_closest(&self) -> Option<(f64, f64)> {
        let (t, _) = self.closest?;
        let i = (0..self.errors.len()).min_by(|&a, &b| {
            (self.errors[a].0 - t)
                .abs()
                .total_cmp(&(self.errors[b].0 - t).abs())
        })?;
        Some((
            self.errors[i].1,
            self.error_sigmas.get(i).copied().unwrap_or(f64::NAN),
        ))
    }
}

/// Reads `log` (one vehicle's executive log, stamped in UTC) against the animal's true track,
/// whose time 0 is the UTC `truth_epoch_unix` (in the lab: the simulator's start, the
/// executives' `--epoch-unix`).
pub fn track_log(
    log: &Path,
    animal: &TruthTrack,
    truth_epoch_unix: f64,
) -> Result<VehicleTracking, TrackingError> {
    let err = |message: String| TrackingError::Log {
        path: log.to_path_buf(),
        message,
    };
    let mut reader = LogReader::open(log).map_err(|e| err(e.to_string()))?;
    let mut out = VehicleTracking {
        ..VehicleTracking::default()
    };
    while let Some(m) = reader.next_message().map_err(|e| err(e.to_string()))? {
        let Ok(record) = m.telemetry() else { continue };
        match record {
            Telemetry::TrackerState(s) => {
                let t = s.t - truth_epoch_unix;
                let (Some(mean), Some(truth)) = (s.mean, animal.pose_at(t)) else {
                    continue;
                };
                let d = [truth.x - mean[0], truth.y - mean[1]];
                let e = d[0].hypot(d[1]);
                out.errors.push((t, e));
                if e < CONVERGED_M && out.converged_t.is_none() {
                    out.converged_t = Some(t);
                }
                let m2 = s.covariance.map_or(f64::NAN, |c| mahalanobis2(c, d));
                if m2 <= CHI2_2_95 {
                    out.inside += 1;
                }
                out.error_sigmas.push(m2.sqrt());
                out.estimates.push((t, mean[0], mean[1]));
            }
            Telemetry::PointCloud(c) => {
                if let Some(points) = c.xy() {
                    let t = c.timestamp.sec as f64 + f64::from(c.timestamp.nsec) * 1e-9;
                    out.clouds.push((t - truth_epoch_unix, points));
                }
            }
            Telemetry::EnuFix(f) => {
                let t = f.t - truth_epoch_unix;
                let Some(truth) = animal.pose_at(t) else {
                    continue;
                };
                let r = (truth.x - f.x).hypot(truth.y - f.y);
                if out.closest.is_none_or(|(_, c)| r < c) {
                    out.closest = Some((t, r));
                }
                out.path.push((f.x, f.y));
            }
            _ => {}
        }
    }
    // The metadata may come after the messages: named once all is read.
    out.vehicle = reader.info().vehicle.clone().unwrap_or_else(|| {
        log.file_stem()
            .map_or(String::new(), |s| s.to_string_lossy().into_owned())
    });
    Ok(out)
}

/// d' C^-1 d for a row-major 2x2 covariance (infinite when singular).
fn mahalanobis2(c: [f64; 4], d: [f64; 2]) -> f64 {
    let det = c[0] * c[3] - c[1] * c[2];
    if det.is_nan() || det <= 0.0 {
        return f64::INFINITY;
    }
    (c[3] * d[0] * d[0] - (c[1] + c[2]) * d[0] * d[1] + c[0] * d[1] * d[1]) / det
}

/// The animal's truth CSV (`t,x,y,...`).
pub fn read_animal(animal_csv: &Path) -> Result<TruthTrack, TrackingError> {
    TruthTrack::read_csv(animal_csv).map_err(|e| TrackingError::Truth {
        path: animal_csv.to_path_buf(),
        message: e.to_string(),
    })
}

/// Every log against the animal truth CSV (time 0 at the UTC `truth_epoch_unix`).
pub fn track_logs(
    logs: &[PathBuf],
    animal_csv: &Path,
    truth_epoch_unix: f64,
) -> Result<Vec<VehicleTracking>, TrackingError> {
    let animal = read_animal(animal_csv)?;
    logs.iter()
        .map(|l| track_log(l, &animal, truth_epoch_unix))
        .collect()
}

/// The tracking table: per vehicle and pooled, from `from_s` on.
pub fn tracking_table(tracks: &[VehicleTracking], from_s: f64) -> String {
    let mut text = String::new();
    let _ = writeln!(
        text,
        "\ntracking (estimate vs simulator's animal, from {from_s} s on):\n{:<8} {:>8} {:>10} {:>10} {:>10} {:>14} {:>12} {:>14} {:>24}",
        "vehicle", "samples", "mean m", "median m", "p95 m", "in 95% ellipse", "first <10 m", "closest m", "error then m (sigmas)"
    );
    let f = |v: Option<f64>, d: usize| v.map_or("-".to_string(), |v| format!("{v:.d$}"));
    let mut pooled = Vec::new();
    for t in tracks {
        let s = t.spread(from_s);
        pooled.extend(t.errors.iter().filter(|e| e.0 >= from_s).map(|e| e.1));
        let then = t
            .error_at_closest()
            .map_or("-".to_string(), |(e, k)| format!("{e:.2} ({k:.1})"));
        let _ = writeln!(
            text,
            "{:<8} {:>8} {:>10} {:>10} {:>10} {:>14} {:>12} {:>14} {:>24}",
            t.vehicle,
            s.map_or(0, |s| s.count),
            f(s.map(|s| s.mean), 2),
            f(s.map(|s| s.median), 2),
            f(s.map(|s| s.p95), 2),
            f(t.inside_fraction(), 3),
            f(t.converged_t, 1),
            f(t.closest.map(|c| c.1), 2),
            then,
        );
    }
    if let Some(s) = Spread::of(&pooled) {
        let _ = writeln!(
            text,
            "{:<8} {:>8} {:>10.2} {:>10.2} {:>10.2}",
            "all", s.count, s.mean, s.median, s.p95
        );
    }
    text
}

/// Error against time, one series per vehicle, to `out`.
pub fn draw_errors(out: &Path, tracks: &[VehicleTracking]) -> Result<(), TrackingError> {
    let panel = Panel {
        y_label: "estimate error (m)".into(),
        series: tracks
            .iter()
            .map(|t| Series {
                label: format!("vehicle {}", t.vehicle),
                points: t.errors.clone(),
            })
            .collect(),
        y_range: None,
        legend: true,
    };
    draw_time_series(out, "tracking error", "t (s)", &[panel], (1000, 500))
        .map_err(|e| TrackingError::Figure(e.to_string()))
}

/// Plan view: each vehicle's path, the true animal's track, and from `from_s` on the first
/// vehicle's estimate track and its particle clouds every `cloud_every_s` (light points), to
/// `out`. Before `from_s` the cloud is the initial wedge, hundreds of metres wide.
pub fn draw_paths(
    out: &Path,
    tracks: &[VehicleTracking],
    animal: &TruthTrack,
    from_s: f64,
    cloud_every_s: f64,
) -> Result<(), TrackingError> {
    let mut fig = TrajectoryFigure {
        title: format!(
            "tracking: paths, the animal and the estimate (tracks), clouds every {cloud_every_s} s from {from_s} s"
        ),
        ..TrajectoryFigure::default()
    };
    for t in tracks {
        fig.paths.push(PathSeries {
            label: format!("vehicle {}", t.vehicle),
            points: t.path.clone(),
            headings: Vec::new(),
        });
    }
    fig.target_tracks.push(animal.points());
    if let Some(first) = tracks.first() {
        let estimates = first.estimates.iter().filter(|e| e.0 >= from_s);
        fig.target_tracks
            .push(estimates.map(|e| (e.1, e.2)).collect());
        let mut next_t = from_s;
        for (t, cloud) in &first.clouds {
            if *t >= next_t {
                next_t = t + cloud_every_s;
                fig.targets_start.extend(cloud.iter().map(|p| (p[0], p[1])));
            }
        }
    }
    draw_trajectories(out, &fig, (1000, 1000)).map_err(|e| TrackingError::Figure(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_and_ellipse() {
        let s = Spread::of(&[1.0, 2.0, 3.0, 4.0, 100.0]).unwrap();
        assert_eq!((s.median, s.p95, s.count), (3.0, 100.0, 5));
        assert!((s.mean - 22.0).abs() < 1e-12);
        // 1 m off with a 1 m^2 variance: inside; 3 m off: outside (3^2 > 5.991)
        assert!(mahalanobis2([1.0, 0.0, 0.0, 1.0], [1.0, 0.0]) <= CHI2_2_95);
        assert!(mahalanobis2([1.0, 0.0, 0.0, 1.0], [3.0, 0.0]) > CHI2_2_95);
        assert_eq!(mahalanobis2([0.0; 4], [1.0, 0.0]), f64::INFINITY);
    }

    #[test]
    fn the_error_at_the_closest_approach_is_the_nearest_estimate_s() {
        let mut t = VehicleTracking {
            errors: vec![(10.0, 1.0), (20.0, 8.0), (30.0, 2.0)],
            error_sigmas: vec![0.5, 3.2, 1.0],
            ..VehicleTracking::default()
        };
        assert_eq!(t.error_at_closest(), None, "no fix, no closest approach");
        t.closest = Some((21.0, 7.5));
        assert_eq!(t.error_at_closest(), Some((8.0, 3.2)));
        t.closest = Some((29.0, 7.5));
        assert_eq!(t.error_at_closest(), Some((2.0, 1.0)));
        let table = tracking_table(&[t], 0.0);
        assert!(table.contains("error then m (sigmas)"), "{table}");
        assert!(table.contains("2.00 (1.0)"), "{table}");
    }
}
