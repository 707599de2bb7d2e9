//! Replay's statistics against the simulator's ground truth: at the same samples and targets,
//! the true errors from the simulated vehicle's real pose instead of the logged (noisy, late) one.

use std::path::{Path, PathBuf};

use mission::geometry::{self, Pose};

use crate::stats::{Moments, VehicleStats};

/// Why a ground-truth file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum TruthError {
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} line {line}: {reason}")]
    Row {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    #[error("{path}: no column {column:?} in the header")]
    Column { path: PathBuf, column: &'static str },
}

/// A simulated vehicle's true path: (t, x, y, yaw), time-ordered (uvc-sim's truth CSV).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TruthTrack {
    rows: Vec<(f64, f64, f64, f64)>,
}

impl TruthTrack {
    pub fn new(mut rows: Vec<(f64, f64, f64, f64)>) -> TruthTrack {
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        TruthTrack { rows }
    }

    /// Reads uvc-sim's truth CSV (columns `t`, `x`, `y`, `yaw` by name; others ignored).
    pub fn read_csv(path: &Path) -> Result<TruthTrack, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
        let column = |column: &'static str| {
            header
                .iter()
                .position(|h| *h == column)
                .ok_or_else(|| TruthError::Column {
                    path: path.to_path_buf(),
                    column,
                })
        };
        let columns = [column("t")?, column("x")?, column("y")?, column("yaw")?];
        let mut rows = Vec::new();
        for (i, line) in lines.enumerate() {
            let fields: Vec<&str> = line.split(',').collect();
            let mut value = [0.0; 4];
            for (v, &c) in value.iter_mut().zip(&columns) {
                *v = fields
                    .get(c)
                    .and_then(|f| f.parse::<f64>().ok())
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| TruthError::Row {
                        path: path.to_path_buf(),
                        line: i + 2,
                        reason: format!("column {} is not a finite number: {line:?}", c + 1),
                    })?;
            }
            rows.push((value[0], value[1], value[2], value[3]));
        }
        Ok(TruthTrack::new(rows))
    }

    /// The true pose at `t`, linear between the two rows around it (the yaw the short way round);
    /// `None` outside the track.
    /// The track's (x, y) points in time order.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.rows.iter().map(|r| (r.1, r.2)).collect()
    }

    pub fn pose_at(&self, t: f64) -> Option<Pose> {
        let i = self.rows.partition_point(|r| r.0 < t);
        let (t1, x1, y1, yaw1) = *self.rows.get(i)?;
        if t1 == t {
            return Some(Pose::new(x1, y1, yaw1));
        }
        let (t0, x0, y0, yaw0) = *self.rows.get(i.checked_sub(1)?)?;
        let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
        let yaw = geometry::wrap_pi(yaw0 + s * geometry::wrap_pi(yaw1 - yaw0));
        Some(Pose::new(x0 + s * (x1 - x0), y0 + s * (y1 - y0), yaw))
    }
}

/// One vehicle's errors at replay's samples: logged against true.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TruthComparison {
    /// |rho| from the logged pose.
    pub logged_abs_rho: Moments,
    /// rho, |rho| and |beta| from the true pose, to the same target.
    pub true_rho: Moments,
    pub true_abs_rho: Moments,
    pub true_abs_beta: Moments,
    /// |e|, the phase error to the preceding vehicle (from the logged poses: a peer's true pose
    /// is not known here).
    pub abs_phase_error: Moments,
    /// e with the vehicle's own bearing from its true pose (the peer's as logged: exact for a
    /// virtual peer, which the executive itself propagates); its spread is the true sigma_gamma.
    pub true_phase_error: Moments,
}

/// Compares the samples of `stats` (kept with `keep_samples`) that count for its statistics
/// (while circumnavigating, from `from_s` seconds on) with the true track. Sample times count from
/// the log's first record, which the caller aligns with the track's time 0.
pub fn compare(stats: &VehicleStats, track: &TruthTrack, from_s: f64) -> TruthComparison {
    let mut out = TruthComparison::default();
    for sample in &stats.samples {
        if !sample.circumnavigating || sample.t < from_s {
            continue;
        }
        let Some(pose) = track.pose_at(sample.t) else {
            continue;
        };
        let (tx, ty) = sample.target;
        let errors = geometry::circle_errors(&pose, tx, ty, stats.r_des, stats.direction);
        out.logged_abs_rho.push(sample.rho.abs());
        out.true_rho.push(errors.rho);
        out.true_abs_rho.push(errors.rho.abs());
        out.true_abs_beta.push(errors.beta.abs());
        if let Some(e) = sample.e {
            out.abs_phase_error.push(e.abs());
            // the gap grows with the own bearing in the circling direction, e falls with it
            let logged = geometry::bearing(tx, ty, sample.x, sample.y);
            let truth = geometry::bearing(tx, ty, pose.x, pose.y);
            let moved = geometry::wrap_pi(truth - logged);
            out.true_phase_error
                .push(geometry::wrap_pi(e - stats.direction.sign() * moved));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::{Direction, Sample};

    #[test]
    fn a_truth_csv_is_read_by_column_name_and_interpolated() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("truth.csv");
        std::fs::write(
            &path,
            "t,x,y,yaw,v\n0.0,0.0,0.0,3.0,1\n1.0,2.0,4.0,-3.0,1\n2.0,2.0,6.0,0.0,1\n",
        )
        .unwrap();
        let track = TruthTrack::read_csv(&path).unwrap();
        let p = track.pose_at(0.5).unwrap();
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
        // 3.0 -> -3.0 is 0.28 rad the short way, through pi
        let mid = geometry::wrap_pi(3.0 + 0.5 * (2.0 * std::f64::consts::PI - 6.0));
        assert!((p.theta - mid).abs() < 1e-12, "{}", p.theta);
        assert_eq!(track.pose_at(2.0).unwrap().y, 6.0);
        assert!(track.pose_at(-0.1).is_none() && track.pose_at(2.1).is_none());

        std::fs::write(&path, "t,x,y\n0,0,0\n").unwrap();
        let err = TruthTrack::read_csv(&path).unwrap_err().to_string();
        assert!(err.contains("no column \"yaw\""), "{err}");
        std::fs::write(&path, "t,x,y,yaw\n0,0,nan,0\n").unwrap();
        let err = TruthTrack::read_csv(&path).unwrap_err().to_string();
        assert!(err.contains("line 2") && err.contains("column 3"), "{err}");
    }

    /// A vehicle truly on the circle, heading along it, while its log put it 1 m outside: logged
    /// |rho| 1, true 0; samples before `from_s` or outside circling do not count.
    #[test]
    fn true_errors_are_taken_at_the_samples_that_count() {
        // clockwise around (0, 0) at R = 8: at (8, 0) the tangent heads south
        let track = TruthTrack::new(vec![
            (0.0, 8.0, 0.0, -std::f64::consts::FRAC_PI_2),
            (100.0, 8.0, 0.0, -std::f64::consts::FRAC_PI_2),
        ]);
        let sample = |t: f64, circumnavigating: bool| Sample {
            t,
            x: 9.0,
            y: 0.0,
            yaw: 0.0,
            rho: -1.0,
            beta: 0.3,
            gamma: Some(1.4),
            e: Some(-0.2),
            target: (0.0, 0.0),
            circumnavigating,
        };
        let stats = VehicleStats {
            name: "0".into(),
            rho: Moments::default(),
            beta: Moments::default(),
            gamma: Moments::default(),
            skipped: Default::default(),
            samples: vec![sample(5.0, true), sample(20.0, false), sample(30.0, true)],
            first_targets: Vec::new(),
            last_targets: Vec::new(),
            r_des: 8.0,
            direction: Direction::Clockwise,
        };
        let c = compare(&stats, &track, 10.0);
        assert_eq!(c.true_abs_rho.count, 1);
        assert_eq!(c.logged_abs_rho.mean(), Some(1.0));
        assert!(c.true_abs_rho.mean().unwrap() < 1e-12);
        assert!(c.true_abs_beta.mean().unwrap() < 1e-12);
        assert_eq!(c.abs_phase_error.mean(), Some(0.2));
        assert_eq!(compare(&stats, &track, 0.0).true_abs_rho.count, 2);
    }
}
