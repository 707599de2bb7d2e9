//! The tracking stage (issue 13): the vehicle's receiver lines and its peers' detections into
//! the particle filter, and each period the cloud, down-sampled, as the target set.
//!
//! An own detection waits until the pose history covers its time of reception (the next
//! period's pose), then is stamped with the interpolated pose, applied, and shared with the
//! peers. A peer's detection carries its own pose and is applied as it comes (late and out of
//! order is the tracker's business). The tracker's `Lost` status and a vehicle closer to the
//! estimate than `min_distance_m` are named conditions: `Lost` releases the helm; a vehicle too
//! close keeps commanding, since the controller's standoff escape (raised to `min_distance_m`)
//! is what takes it away, where a released vehicle would hold its course; its set is then the
//! mean alone, so it escapes the estimate, not the nearest of the set's points.
//!
//! The set the controller circles is the estimate's mean and the particles of a credible ellipse
//! whose mass follows the estimate's spread (`keep_clear_sigmas`): wide while the estimate is
//! uncertain, so circling its nearest point keeps `min_distance_m` from every place the animal
//! may be, and shrinking to the mean alone once it is sure, so the vehicles circle the animal at
//! R_des instead of R_des beyond the cloud's far edge (where each bearing says less).
//!
//! Where the animal may be is not only the cloud (issue 25): a real animal owes the filter's
//! motion model nothing. [`KeepClear`] is the disc about the mean holding `region_mass` of the
//! cloud (the whole cloud while the bearings disagree with the estimate), widened by the
//! animal's reach at the filter's top speed since the fleet's last detection. "Too close" is
//! measured to that disc; when the disc and `min_distance_m` reach past R_des the set gains a
//! ring about the mean, so the team's circle widens (a lost track on `circle_last` widens it
//! as the reach grows, to `max_region_m`); a vehicle too close escapes the mean straight out, its
//! standoff raised to the disc. The bearings' consistency check is a condition of its own.

use std::collections::VecDeque;

use drivers::receiver::ReceivedLine;
use estimation::geodesy::{Enu, LocalFrame};
use estimation::tracker::{
    Detection, Estimate, ObserverPose, Outcome, PoseHistory, Tracker, TrackerStatus,
};
use mission::targets::Target;
use serde::{Deserialize, Serialize};
use telemetry::{
    covariance_type, DetectionOrigin, LocationFix, LogLevel, PointCloud, ReceiverLine,
    TagDetection, Telemetry, TrackerConsistency, TrackerEstimate, TrackerKeepClear, TrackerState,
};

use super::{event, FleetReport};
use crate::targets_config::{OnLost, TargetsSettings};

mod condition;

use self::condition::transition;
pub use self::condition::TrackCondition;

/// Own detections waiting for a pose, at most (a receiver flooding faster is cut).
const MAX_PENDING: usize = 64;
/// Poses kept beyond the tracker's history (one per period).
const POSE_CAPACITY: usize = 4096;
/// Room (m) left between a widened circle and the edge of "too close": about the |rho| a vehicle
/// circling a moving set keeps (0.5-3 m in the tracking missions), so a vehicle on the widened
/// circle is not flagged too close at every wobble.
const WIDEN_MARGIN_M: f64 = 5.0;
/// A widening that moved by more than this (m) since the set was drawn re-draws it at once.
const WIDEN_REDRAW_M: f64 = 2.0;
/// Points of the ring that widens the circle.
const RING_POINTS: usize = 16;
/// A widening that changed by more than this (m) since the last one logged is logged again.
const WIDEN_LOG_STEP_M: f64 = 5.0;

/// Where the animal may be, this period: a disc about the estimate's mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepClear {
    /// The mass of the cloud the disc holds before the reach.
    pub mass: f64,
    /// The radius (m) about the mean holding `mass` of the cloud.
    pub credible_m: f64,
    /// Seconds since the fleet's last detection.
    pub since_detection_s: f64,
    /// How far the animal may have swum since (m): `since_detection_s` times the top speed.
    pub reach_m: f64,
    /// The disc's radius (m): `credible_m + reach_m`, at most `max_region_m`.
    pub region_m: f64,
    /// The ring's radius (m) about the mean that widens the circle (0: not widened): what the
    /// disc, `min_distance_m` and a margin need beyond R_des.
    pub widen_m: f64,
}

impl KeepClear {
    /// The disc for `estimate` at `now` (its consistency picks the mass).
    pub(super) fn of(
        tracker: &Tracker,
        settings: &TargetsSettings,
        r_des: f64,
        now: f64,
        estimate: &Estimate,
    ) -> KeepClear {
        let mass = if estimate.consistency.consistent {
            settings.region_mass
        } else {
            settings.inconsistent_mass
        };
        let credible_m = tracker.credible_radius(now, mass).unwrap_or(0.0);
        let region_m = (credible_m + estimate.reach_m).min(settings.max_region_m);
        KeepClear {
            mass,
            credible_m,
            since_detection_s: estimate.since_detection_s,
            reach_m: estimate.reach_m,
            region_m,
            // no standoff configured, nothing to keep clear of
            widen_m: if settings.min_distance_m > 0.0 {
                (region_m + settings.min_distance_m + WIDEN_MARGIN_M - r_des).max(0.0)
            } else {
                0.0
            },
        }
    }
}

/// `the animal may be X m from the estimate (...)`, for the events that log a widening.
impl std::fmt::Display for KeepClear {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the animal may be {:.1} m from the estimate ({:.0} % of the cloud within {:.1} m, reach {:.1} m in {:.1} s)",
            self.region_m,
            self.mass * 100.0,
            self.credible_m,
            self.reach_m,
            self.since_detection_s
        )
    }
}

/// A detection as it goes over the fleet link: the tag and the stamped detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SharedDetection {
    pub tag: u32,
    pub detection: Detection,
}

/// What the fleet link carries: a vehicle's report, or a detection. Untagged, so a report's JSON
/// is what it was before detections were shared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FleetPayload {
    Report(FleetReport),
    Detection { detection: SharedDetection },
}

struct Pending {
    t: f64,
    tag: u32,
    bearing: f64,
    range: Option<f64>,
}

/// What the stage is told each period.
pub(super) struct TrackingInput<'a> {
    pub(super) now: f64,
    /// This vehicle's pose now (none before the first estimate).
    pub(super) pose: Option<ObserverPose>,
    pub(super) frame: Option<&'a LocalFrame>,
}

/// The stage's output.
pub(super) struct Tracked {
    /// The target set for this period (none: keep the one in use).
    pub(super) targets: Option<Vec<Target>>,
    pub(super) condition: Option<TrackCondition>,
    /// The controller's standoff this period while too close (m): the disc plus
    /// `min_distance_m`; none: the configured one.
    pub(super) standoff_m: Option<f64>,
    /// Own detections applied this period, for the peers.
    pub(super) share: Vec<SharedDetection>,
    pub(super) records: Vec<Telemetry>,
}

/// The tracker and what feeds it.
pub(super) struct Tracking {
    me: u32,
    /// This vehicle's circling radius (R_des), which the credible set's mass is measured against.
    r_des: f64,
    settings: TargetsSettings,
    tracker: Tracker,
    poses: PoseHistory,
    pending: VecDeque<Pending>,
    particles_t: f64,
    /// When the controller's set was last drawn from the cloud.
    drawn_t: f64,
    /// Whether that set was the mean alone because this vehicle was too close to the estimate.
    drawn_too_close: bool,
    /// The ring's radius that set was drawn with (m).
    drawn_widen_m: f64,
    /// The widening last logged (m).
    logged_widen_m: f64,
    applied: u64,
    refused: u64,
    /// The condition in force, with its numbers as of the last period.
    raised: Option<TrackCondition>,
    /// The consistency condition in force.
    raised_consistency: Option<TrackCondition>,
}

impl Tracking {
    pub(super) fn new(me: u32, r_des: f64, settings: TargetsSettings) -> Result<Tracking, String> {
        let tracker = Tracker::new(settings.tracker.clone()).map_err(|e| e.to_string())?;
        let span = settings.tracker.history_s + 10.0;
        Ok(Tracking {
            me,
            r_des,
            poses: PoseHistory::new(span, POSE_CAPACITY),
            tracker,
            settings,
            pending: VecDeque::new(),
            particles_t: f64::NEG_INFINITY,
            drawn_t: f64::NEG_INFINITY,
            drawn_too_close: false,
            drawn_widen_m: 0.0,
            logged_widen_m: 0.0,
            applied: 0,
            refused: 0,
            raised: None,
            raised_consistency: None,
        })
    }

    pub(super) fn min_distance_m(&self) -> f64 {
        self.settings.min_distance_m
    }

    /// A line from this vehicle's receiver at `now`: logged; a detection waits for its pose.
    pub(super) fn on_line(&mut self, now: f64, line: &ReceivedLine) -> Vec<Telemetry> {
        let record = Telemetry::ReceiverLine(ReceiverLine {
            t: now,
            text: line.line.clone(),
            error: line.result.as_ref().err().map(|e| e.to_string()),
        });
        if let Ok(raw) = &line.result {
            if self.pending.len() >= MAX_PENDING {
                self.pending.pop_front();
                self.refused += 1;
            }
            self.pending.push_back(Pending {
                t: now,
                tag: raw.tag,
                bearing: raw.bearing_rad(),
                range: raw.range_m,
            });
        }
        vec![record]
    }

    /// A peer's detection, applied at its own time.
    pub(super) fn on_peer(&mut self, shared: SharedDetection) -> Vec<Telemetry> {
        if shared.detection.vehicle == self.me {
            return Vec::new();
        }
        vec![self.apply(shared, DetectionOrigin::Peer)]
    }

    fn apply(&mut self, shared: SharedDetection, origin: DetectionOrigin) -> Telemetry {
        let d = shared.detection;
        let outcome = match self.tracker.update(d) {
            Ok(applied) => {
                self.applied += 1;
                match applied.outcome {
                    Outcome::Initialised => "initialised".to_string(),
                    Outcome::Updated { resampled, .. } if resampled => "resampled".to_string(),
                    Outcome::Updated { .. } => "updated".to_string(),
                    Outcome::Outlier { .. } => "outlier".to_string(),
                    Outcome::Reinitialised { .. } => "reinitialised".to_string(),
                }
            }
            Err(refused) => {
                self.refused += 1;
                format!("refused: {refused}")
            }
        };
        Telemetry::TagDetection(TagDetection {
            t: d.t,
            vehicle: d.vehicle,
            origin,
            tag: shared.tag,
            observer_x: d.observer.x,
            observer_y: d.observer.y,
            observer_yaw: d.observer.yaw,
            bearing: d.bearing,
            range: d.range,
            outcome,
        })
    }

    /// Own detections whose time the pose history now covers, stamped and applied.
    fn stamp_pending(&mut self, records: &mut Vec<Telemetry>) -> Vec<SharedDetection> {
        let mut share = Vec::new();
        while let Some(p) = self.pending.front() {
            let observer = match self.poses.span() {
                Some((_, newest)) if p.t > newest => break,
                _ => self.poses.at(p.t),
            };
            let p = self.pending.pop_front().expect("front exists");
            let Some(observer) = observer else {
                self.refused += 1;
                let message = format!("detection at t = {:.2} s has no pose: dropped", p.t);
                let numbers = [("detection_t", p.t)];
                let kind = "detection_without_pose";
                records.push(event(
                    p.t,
                    LogLevel::Warning,
                    "tracker",
                    kind,
                    &numbers,
                    message,
                ));
                continue;
            };
            let shared = SharedDetection {
                tag: p.tag,
                detection: Detection {
                    t: p.t,
                    vehicle: self.me,
                    observer,
                    bearing: p.bearing,
                    range: p.range,
                },
            };
            records.push(self.apply(shared, DetectionOrigin::Own));
            share.push(shared);
        }
        share
    }

    /// The stage, once per period.
    pub(super) fn period(&mut self, input: &TrackingInput) -> Tracked {
        let now = input.now;
        let mut records = Vec::new();
        if let Some(pose) = input.pose {
            // A repeated time (two periods in one instant) keeps the first pose.
            let _ = self.poses.push(now, pose);
        }
        let share = self.stamp_pending(&mut records);
        let status = self.tracker.status(now);
        let estimate = self.tracker.estimate_at(now);
        let keep = estimate
            .as_ref()
            .map(|e| KeepClear::of(&self.tracker, &self.settings, self.r_des, now, e));
        let distance = match (&estimate, input.pose) {
            (Some(e), Some(pose)) => Some((e.mean[0] - pose.x).hypot(e.mean[1] - pose.y)),
            _ => None,
        };
        let min = self.settings.min_distance_m;
        let region = keep.map_or(0.0, |k| k.region_m);
        // Too close to where the animal may be, the set is the mean alone, so the controller's
        // standoff escape heads straight away from it: among a wide set's points the vehicle
        // escaped the nearest one and met the next, and crossed the estimate (to 0.3 m of the
        // animal).
        let too_close = min > 0.0 && distance.is_some_and(|d| d < min + region);
        let widen = if too_close {
            0.0
        } else {
            keep.map_or(0.0, |k| k.widen_m)
        };
        let targets = self.redraw(now, status, estimate.as_ref(), too_close, widen);
        let condition = self.condition(status, distance, too_close, region);
        let consistency = estimate
            .as_ref()
            .map(|e| e.consistency)
            .filter(|c| !c.consistent)
            .map(TrackCondition::Inconsistent);
        records.extend(transition(&mut self.raised, now, condition));
        records.extend(transition(&mut self.raised_consistency, now, consistency));
        if let Some(k) = keep {
            records.extend(self.log_widening(now, widen, &k));
        }
        if status != TrackerStatus::Waiting {
            records.extend(self.estimate_records(
                now,
                status,
                estimate.as_ref(),
                keep,
                input.frame,
            ));
        }
        Tracked {
            targets,
            condition,
            standoff_m: too_close.then_some(min + region),
            share,
            records,
        }
    }

    /// The target set drawn anew when due (its refresh, or the escape or widening changed),
    /// and only while the cloud is circled.
    fn redraw(
        &mut self,
        now: f64,
        status: TrackerStatus,
        estimate: Option<&Estimate>,
        too_close: bool,
        widen: f64,
    ) -> Option<Vec<Target>> {
        let due = now - self.drawn_t >= self.settings.refresh_s
            || too_close != self.drawn_too_close
            || (widen - self.drawn_widen_m).abs() > WIDEN_REDRAW_M;
        // A lost track circled as it was (`circle_last`) is drawn too, so its circle widens.
        let draws = match status {
            TrackerStatus::Tracking => true,
            TrackerStatus::Lost { .. } => self.settings.on_lost == OnLost::CircleLast,
            TrackerStatus::Waiting => false,
        };
        let e = estimate.filter(|_| due && draws)?;
        self.drawn_t = now;
        self.drawn_too_close = too_close;
        self.drawn_widen_m = widen;
        Some(if too_close {
            moving_targets(e, std::iter::once(e.mean))
        } else {
            self.draw_targets(now, e, widen)
        })
    }

    /// The track's condition: lost (when a lost track releases the helm), else too close to
    /// the estimate while tracking.
    fn condition(
        &self,
        status: TrackerStatus,
        distance: Option<f64>,
        too_close: bool,
        region: f64,
    ) -> Option<TrackCondition> {
        match status {
            TrackerStatus::Lost { reason } if self.settings.on_lost == OnLost::Release => {
                Some(TrackCondition::Lost(reason))
            }
            TrackerStatus::Tracking if too_close => {
                distance.map(|distance| TrackCondition::TooClose {
                    distance,
                    min: self.settings.min_distance_m,
                    region,
                })
            }
            _ => None,
        }
    }

    /// An event when the circle is widened, narrowed back, or its widening moved by more than
    /// `WIDEN_LOG_STEP_M` since the last one logged: the choice, with its numbers.
    fn log_widening(&mut self, now: f64, widen: f64, keep: &KeepClear) -> Option<Telemetry> {
        let was = self.logged_widen_m;
        let (kind, message) =
            if widen > 0.0 && (was == 0.0 || (widen - was).abs() > WIDEN_LOG_STEP_M) {
                (
                    "circle_widened",
                    format!("circle widened by {widen:.1} m: {keep}"),
                )
            } else if widen == 0.0 && was > 0.0 {
                (
                    "circle_narrowed",
                    format!("circle narrowed back to R_des: {keep}"),
                )
            } else {
                return None;
            };
        self.logged_widen_m = widen;
        let numbers = [
            ("widen_m", widen),
            ("mass", keep.mass),
            ("credible_m", keep.credible_m),
            ("since_detection_s", keep.since_detection_s),
            ("reach_m", keep.reach_m),
            ("region_m", keep.region_m),
        ];
        Some(event(
            now,
            LogLevel::Info,
            "tracker",
            kind,
            &numbers,
            message,
        ))
    }

    /// The estimate's mean, `count` points of its credible set at `now` (mass from
    /// `credible_mass_of`) and, when `widen` > 0, a ring of that radius about the mean, each
    /// moving with the estimate's mean velocity until the next draw.
    fn draw_targets(&self, now: f64, e: &Estimate, widen: f64) -> Vec<Target> {
        let mass = credible_mass_of(&self.settings, self.r_des, &e.covariance);
        let core = if mass > 0.0 {
            self.tracker
                .downsample_within(now, self.settings.count, mass)
        } else {
            Vec::new()
        };
        let ring = (0..RING_POINTS).filter(|_| widen > 0.0).map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / RING_POINTS as f64;
            [e.mean[0] + widen * a.cos(), e.mean[1] + widen * a.sin()]
        });
        moving_targets(e, std::iter::once(e.mean).chain(core).chain(ring))
    }

    fn estimate_records(
        &mut self,
        now: f64,
        status: TrackerStatus,
        estimate: Option<&Estimate>,
        keep: Option<KeepClear>,
        frame: Option<&LocalFrame>,
    ) -> Vec<Telemetry> {
        let (name, detail) = match status {
            TrackerStatus::Waiting => ("waiting", String::new()),
            TrackerStatus::Tracking => ("tracking", String::new()),
            TrackerStatus::Lost { reason } => ("lost", TrackCondition::Lost(reason).to_string()),
        };
        let mut out = vec![Telemetry::TrackerState(TrackerState {
            t: now,
            status: name.into(),
            detail,
            mean: estimate.map(|e| e.mean),
            covariance: estimate.map(|e| {
                let c = e.covariance;
                [c[0][0], c[0][1], c[1][0], c[1][1]]
            }),
            ess: estimate.map(|e| e.ess),
            particles: estimate.map_or(0, |e| e.particles),
            applied: self.applied,
            refused: self.refused,
            keep_clear: keep.map(|k| TrackerKeepClear {
                region_m: k.region_m,
                mass: k.mass,
                credible_m: k.credible_m,
                since_detection_s: k.since_detection_s,
                reach_m: k.reach_m,
                widen_m: if self.drawn_too_close { 0.0 } else { k.widen_m },
            }),
            consistency: estimate.map(|e| TrackerConsistency {
                consistent: e.consistency.consistent,
                nis_mean: e.consistency.nis_mean,
                window: e.consistency.window,
                lower: e.consistency.lower,
                upper: e.consistency.upper,
                inflation: e.consistency.inflation,
            }),
        })];
        if let (Some(e), Some(frame)) = (estimate, frame) {
            let g = frame.to_geodetic(&Enu {
                e: e.mean[0],
                n: e.mean[1],
                u: 0.0,
            });
            let c = e.covariance;
            let mut fix = LocationFix::new(now, g.lat_deg, g.lon_deg, 0.0);
            fix.frame_id = "tracker".into();
            fix.position_covariance = [c[0][0], c[0][1], 0.0, c[1][0], c[1][1], 0.0, 0.0, 0.0, 0.0];
            fix.position_covariance_type = covariance_type::APPROXIMATED;
            out.push(Telemetry::TrackerEstimate(TrackerEstimate(fix)));
        }
        if now - self.particles_t >= self.settings.particles_period_s {
            self.particles_t = now;
            let cloud = self.tracker.particles_at(now);
            let points = cloud.iter().map(|p| [p.x, p.y]);
            out.push(Telemetry::PointCloud(PointCloud::from_xy(
                now, "enu", points,
            )));
        }
        out
    }
}

/// Targets at `points`, each moving with the estimate's mean velocity.
fn moving_targets(e: &Estimate, points: impl Iterator<Item = [f64; 2]>) -> Vec<Target> {
    let v = e.velocity[0].hypot(e.velocity[1]);
    let theta = e.velocity[1].atan2(e.velocity[0]);
    points
        .map(|[x, y]| Target {
            v,
            theta,
            ..Target::at(x, y)
        })
        .collect()
}

/// The mass of the credible ellipse the controller's set is drawn from, for an estimate of
/// position `covariance`. A vehicle circling the set's nearest point at `r_des` is about
/// `r_des + k_m sigma` from the mean (k_m: the ellipse's radius in sigmas, sigma: the largest
/// axis), and the animal is within `keep_clear_sigmas` sigmas of it; so `k_m = k - (r_des -
/// min_distance_m) / sigma` keeps `min_distance_m` from the animal. 0 (the mean alone) once the
/// estimate is that sure, capped by `credible_mass`; `keep_clear_sigmas = 0` is the fixed mass.
pub(super) fn credible_mass_of(
    settings: &TargetsSettings,
    r_des: f64,
    covariance: &[[f64; 2]; 2],
) -> f64 {
    let k = settings.keep_clear_sigmas;
    if k <= 0.0 {
        return settings.credible_mass;
    }
    let [[a, b], [_, d]] = *covariance;
    let sigma = ((a + d) / 2.0 + ((a - d) / 2.0).hypot(b)).sqrt();
    if !sigma.is_finite() {
        return settings.credible_mass;
    }
    let k_m = k - (r_des - settings.min_distance_m) / sigma.max(1e-9);
    if k_m <= 0.0 {
        return 0.0;
    }
    // The chi-square CDF with 2 degrees of freedom: the mass inside k_m sigmas.
    (1.0 - (-k_m * k_m / 2.0).exp()).min(settings.credible_mass)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::receiver::{CircumFormat, ReceiverFormat};
    use telemetry::LogEvent;

    fn settings() -> TargetsSettings {
        let mut s: TargetsSettings = toml::from_str("source = \"tracker\"\ncount = 20\n").unwrap();
        s.tracker.particles = 500;
        s.min_distance_m = 5.0;
        s
    }

    fn line(bearing_deg: f64) -> ReceivedLine {
        // 00:00:10 on 1 January 2026.
        let time = drivers::sentence::NmeaTime {
            hour: 0,
            minute: 0,
            second: 10.0,
        };
        let date = drivers::sentence::NmeaDate {
            day: 1,
            month: 1,
            year: 26,
        };
        let raw = drivers::receiver::RawDetection {
            time,
            date,
            tag: 7,
            bearing_deg,
            range_m: Some(40.0),
            snr_db: Some(20.0),
        };
        let text = CircumFormat.format(&raw);
        ReceivedLine {
            result: CircumFormat.parse(&text),
            line: text.trim_end().to_string(),
        }
    }

    fn pose(x: f64, y: f64, yaw: f64) -> Option<ObserverPose> {
        Some(ObserverPose { x, y, yaw })
    }

    #[test]
    fn an_own_detection_waits_for_its_pose_then_is_shared_and_gives_targets() {
        // A ring's mean is the observer: no standoff here, the next test has one.
        let s = TargetsSettings {
            min_distance_m: 0.0,
            ..settings()
        };
        let mut t = Tracking::new(1, 20.0, s).unwrap();
        let input = |now, p| TrackingInput {
            now,
            pose: p,
            frame: None,
        };
        let out = t.period(&input(0.0, pose(0.0, 0.0, 0.0)));
        assert!(out.targets.is_none() && out.share.is_empty(), "waiting");
        let records = t.on_line(0.3, &line(90.0));
        assert!(matches!(&records[0], Telemetry::ReceiverLine(r) if r.error.is_none()));
        let out = t.period(&input(0.5, pose(0.5, 0.0, 0.0)));
        assert_eq!(out.share.len(), 1);
        let d = out.share[0].detection;
        assert!((d.observer.x - 0.3).abs() < 1e-9, "interpolated: {d:?}");
        assert_eq!(d.vehicle, 1);
        // The mean, then `count` points of the ring (40 m wide: its credible set is most of it).
        let targets = out.targets.as_ref().expect("drawn");
        assert_eq!(targets.len(), 1 + 20);
        let mean = t.tracker.estimate_at(0.5).expect("tracking").mean;
        assert_eq!([targets[0].x, targets[0].y], mean);
        assert!(out.condition.is_none());
        assert!(out
            .records
            .iter()
            .any(|r| matches!(r, Telemetry::TagDetection(_))));
        assert!(out
            .records
            .iter()
            .any(|r| matches!(r, Telemetry::PointCloud(_))));
    }

    #[test]
    fn too_close_to_the_estimate_the_set_is_the_mean_alone_at_once() {
        // The ring of a 40 m range about the observer: its mean is the observer, 5 m away at most.
        let mut t = Tracking::new(1, 20.0, settings()).unwrap();
        let input = |now, x| TrackingInput {
            now,
            pose: pose(x, 0.0, 0.0),
            frame: None,
        };
        t.period(&input(0.0, 0.0));
        t.on_line(0.3, &line(90.0));
        let out = t.period(&input(0.5, 0.0));
        let mean = t.tracker.estimate_at(0.5).expect("tracking").mean;
        assert!(mean[0].hypot(mean[1]) < 5.0, "{mean:?}");
        let targets = out.targets.expect("drawn");
        assert_eq!(targets.len(), 1, "the mean alone");
        assert_eq!([targets[0].x, targets[0].y], mean);
        // Within the refresh: no new set while still too close ...
        assert!(t.period(&input(1.0, 0.0)).targets.is_none());
        // ... but a new one, the whole credible set and the ring that widens the circle past the
        // 40 m ring's region, the period the vehicle is out of that region.
        let out = t.period(&input(1.5, 100.0));
        assert!(out.condition.is_none());
        assert_eq!(out.targets.expect("redrawn").len(), 1 + 20 + RING_POINTS);
        assert!(t.period(&input(2.0, 100.0)).targets.is_none());
        // And back in: the mean alone again, before the refresh is due.
        assert_eq!(
            t.period(&input(2.5, 0.0)).targets.expect("redrawn").len(),
            1
        );
    }

    #[test]
    fn the_credible_mass_follows_the_spread_and_keeps_the_standoff() {
        let s = TargetsSettings {
            min_distance_m: 10.0,
            keep_clear_sigmas: 3.0,
            credible_mass: 1.0,
            ..settings()
        };
        let iso = |sigma: f64| [[sigma * sigma, 0.0], [0.0, sigma * sigma]];
        // sigma 10 m: 3 - (25 - 10) / 10 = 1.5 sigmas, 1 - exp(-1.5^2 / 2) of the mass.
        let m = credible_mass_of(&s, 25.0, &iso(10.0));
        assert!((m - (1.0 - (-1.125f64).exp())).abs() < 1e-12, "{m}");
        // The largest axis counts: a 10 m by 1 m ellipse is as wide as the 10 m circle.
        let thin = credible_mass_of(&s, 25.0, &[[100.0, 0.0], [0.0, 1.0]]);
        assert!((thin - m).abs() < 1e-12, "{thin}");
        // Sure (sigma 5 m: 3 sigmas are the 15 m between R_des and the standoff): the mean alone.
        assert_eq!(credible_mass_of(&s, 25.0, &iso(5.0)), 0.0);
        // Unsure: capped by credible_mass.
        let capped = TargetsSettings {
            credible_mass: 0.5,
            ..s.clone()
        };
        assert_eq!(credible_mass_of(&capped, 25.0, &iso(40.0)), 0.5);
        // Off: the fixed mass, whatever the spread.
        let fixed = TargetsSettings {
            keep_clear_sigmas: 0.0,
            credible_mass: 0.3,
            ..s
        };
        assert_eq!(credible_mass_of(&fixed, 25.0, &iso(1.0)), 0.3);
        assert_eq!(credible_mass_of(&fixed, 25.0, &[[f64::NAN; 2]; 2]), 0.3);
    }

    #[test]
    fn a_peer_detection_is_applied_and_own_echoes_ignored() {
        let mut t = Tracking::new(1, 20.0, settings()).unwrap();
        let det = |vehicle| SharedDetection {
            tag: 7,
            detection: Detection {
                t: 1.0,
                vehicle,
                observer: ObserverPose {
                    x: 0.0,
                    y: 0.0,
                    yaw: 0.0,
                },
                bearing: 1.0,
                range: Some(30.0),
            },
        };
        assert!(t.on_peer(det(1)).is_empty());
        let r = t.on_peer(det(2));
        assert!(matches!(&r[0], Telemetry::TagDetection(d) if d.outcome == "initialised"));
        assert_eq!(t.applied, 1);
    }

    #[test]
    fn lost_and_too_close_are_conditions() {
        let mut s = settings();
        s.tracker.lost_after_s = 30.0;
        s.min_distance_m = 100.0;
        let mut t = Tracking::new(1, 20.0, s).unwrap();
        t.period(&TrackingInput {
            now: 0.0,
            pose: pose(0.0, 0.0, 0.0),
            frame: None,
        });
        t.on_line(0.2, &line(90.0));
        let out = t.period(&TrackingInput {
            now: 0.5,
            pose: pose(0.0, 0.0, 0.0),
            frame: None,
        });
        assert!(
            matches!(out.condition, Some(TrackCondition::TooClose { min, .. }) if min == 100.0),
            "{:?}",
            out.condition
        );
        let too_close = tracker_events(&out.records);
        assert_eq!(kinds(&too_close), ["too_close_raised"]);
        let e = &too_close[0];
        assert_eq!(e.number("min_m"), Some(100.0), "{}", e.message);
        let (distance, region) = (e.number("distance_m"), e.number("region_m"));
        assert!(
            distance.zip(region).is_some_and(|(d, r)| d < 100.0 + r),
            "{}",
            e.message
        );
        let out = t.period(&TrackingInput {
            now: 100.0,
            pose: pose(0.0, 0.0, 0.0),
            frame: None,
        });
        assert!(matches!(out.condition, Some(TrackCondition::Lost(_))));
        assert!(out.targets.is_none());
        // One condition gives way to another: the first cleared, then the second raised.
        assert_eq!(
            condition_kinds(&out.records),
            [("too_close", false), ("track_lost", true)]
        );
        let lost = tracker_events(&out.records);
        assert_eq!(kinds(&lost), ["too_close_cleared", "track_lost_raised"]);
        assert!(lost[1].number("since_s").is_some(), "{}", lost[1].message);
        // Still lost, longer: no event; then no condition: cleared with its last numbers.
        let still = t.period(&TrackingInput {
            now: 110.0,
            pose: pose(0.0, 0.0, 0.0),
            frame: None,
        });
        assert!(tracker_events(&still.records).is_empty());
        assert_eq!(
            transition(&mut t.raised, 111.0, None)
                .iter()
                .filter_map(|r| match r {
                    Telemetry::LogEvent(e) => Some(e.message.clone()),
                    _ => None,
                })
                .collect::<Vec<_>>(),
            vec![format!("cleared: {}", still.condition.unwrap())]
        );
    }

    #[cfg(feature = "shell")]
    #[test]
    fn the_live_view_shows_the_tracker_s_conditions_until_they_clear() {
        let mut t = Tracking::new(1, 20.0, settings()).unwrap();
        let mut view = live::view::FleetView::new(5, 1.0);
        let mut step = |now: f64, condition: Option<TrackCondition>| {
            for r in transition(&mut t.raised, now, condition) {
                view.ingest(1, now, &r);
            }
            view.vehicles[&1]
                .safety
                .values()
                .cloned()
                .collect::<Vec<_>>()
        };
        let close = |distance| TrackCondition::TooClose {
            distance,
            min: 5.0,
            region: 2.0,
        };
        let lost = |since_s| {
            TrackCondition::Lost(estimation::tracker::LostReason::NoDetection { since_s })
        };
        assert_eq!(
            step(1.0, Some(close(3.2))),
            ["too close to the estimate: 3.2 m < 5 m + 2.0 m where the animal may be"]
        );
        // The same condition, other numbers: shown as raised.
        assert_eq!(
            step(2.0, Some(close(4.1))),
            ["too close to the estimate: 3.2 m < 5 m + 2.0 m where the animal may be"]
        );
        assert_eq!(
            step(3.0, Some(lost(31.0))),
            ["track lost: no detection for 31.0 s"]
        );
        step(4.0, Some(lost(45.5)));
        assert!(step(5.0, None).is_empty());
    }

    /// A tracker with one detection from the origin: a 40 m ring about (0, 0), its mean there.
    fn one_detection(settings: TargetsSettings) -> Tracking {
        let mut t = Tracking::new(1, 25.0, settings).unwrap();
        t.period(&TrackingInput {
            now: 0.0,
            pose: pose(0.0, 0.0, 0.0),
            frame: None,
        });
        t.on_line(0.3, &line(90.0));
        t
    }

    #[test]
    fn the_region_grows_with_the_reach_and_widens_the_circle_with_a_ring() {
        let mut s = settings();
        s.min_distance_m = 10.0;
        s.tracker.lost_after_s = 600.0;
        let mut t = one_detection(s);
        let far = |now| TrackingInput {
            now,
            pose: pose(300.0, 0.0, 0.0),
            frame: None,
        };
        let first = t.period(&far(0.5));
        let e = t.tracker.estimate_at(0.5).unwrap();
        let k = KeepClear::of(&t.tracker, &t.settings, 25.0, 0.5, &e);
        assert_eq!(k.mass, 0.95);
        assert!(
            (k.reach_m - 0.2 * t.tracker.config().speed_bound()).abs() < 1e-9,
            "{k:?}"
        );
        assert!(
            (k.region_m - (k.credible_m + k.reach_m)).abs() < 1e-9,
            "{k:?}"
        );
        // the 40 m ring's 95 % disc is about 40 m: widened at once, by disc + 10 + 5 - 25
        assert!(
            (k.widen_m - (k.region_m + 10.0 + WIDEN_MARGIN_M - 25.0)).abs() < 1e-9,
            "{k:?}"
        );
        let set = first.targets.expect("drawn");
        let ring: Vec<_> = set
            .iter()
            .filter(|p| ((p.x - e.mean[0]).hypot(p.y - e.mean[1]) - k.widen_m).abs() < 1e-6)
            .collect();
        assert_eq!(ring.len(), RING_POINTS, "{set:?}");
        let widened = tracker_events(&first.records);
        assert!(
            widened.iter().any(|e| e.kind == "circle_widened"
                && e.number("widen_m") == Some(k.widen_m)
                && e.number("mass") == Some(0.95)),
            "{widened:?}"
        );
        // 60 s without a detection: the reach is 60 s at the top speed, the set re-drawn at
        // once (before the refresh) with the wider ring, and the widening logged again.
        let later = t.period(&far(60.3));
        let e = t.tracker.estimate_at(60.3).unwrap();
        let k60 = KeepClear::of(&t.tracker, &t.settings, 25.0, 60.3, &e);
        assert!((k60.since_detection_s - 60.0).abs() < 1e-9, "{k60:?}");
        assert!(k60.widen_m > k.widen_m + 50.0, "{k:?} then {k60:?}");
        let set = later.targets.expect("re-drawn");
        let mean = [set[0].x, set[0].y];
        let on_ring = set
            .iter()
            .filter(|p| ((p.x - mean[0]).hypot(p.y - mean[1]) - k60.widen_m).abs() < 1e-6)
            .count();
        assert_eq!(on_ring, RING_POINTS, "{k60:?}: {set:?}");
        assert!(tracker_events(&later.records)
            .iter()
            .any(|e| e.kind == "circle_widened" && e.number("widen_m") == Some(k60.widen_m)));
        // the numbers go to /tracker/state
        let state = later.records.iter().find_map(|r| match r {
            Telemetry::TrackerState(s) => s.keep_clear,
            _ => None,
        });
        assert_eq!(state.map(|s| s.region_m), Some(k60.region_m));
        // capped: never wider than max_region_m allows
        let mut capped = settings();
        capped.min_distance_m = 10.0;
        capped.max_region_m = 30.0;
        capped.tracker.lost_after_s = 600.0;
        let mut t = one_detection(capped);
        t.period(&far(0.5));
        t.period(&far(200.0));
        let e = t.tracker.estimate_at(200.0).unwrap();
        let k = KeepClear::of(&t.tracker, &t.settings, 25.0, 200.0, &e);
        assert_eq!(k.region_m, 30.0);
        assert_eq!(k.widen_m, 30.0 + 10.0 + WIDEN_MARGIN_M - 25.0);
    }

    #[test]
    fn too_close_is_measured_to_the_region_and_raises_the_standoff_to_it() {
        let mut s = settings();
        s.min_distance_m = 10.0;
        s.tracker.lost_after_s = 600.0;
        let mut t = one_detection(s);
        let at = |now, x| TrackingInput {
            now,
            pose: pose(x, 0.0, 0.0),
            frame: None,
        };
        t.period(&at(0.5, 300.0));
        let e = t.tracker.estimate_at(1.0).unwrap();
        let k = KeepClear::of(&t.tracker, &t.settings, 25.0, 1.0, &e);
        // outside min_distance_m of the mean, inside it of the region: too close
        let d = 10.0 + k.region_m - 1.0;
        let out = t.period(&at(1.0, e.mean[0] + d));
        match out.condition {
            Some(TrackCondition::TooClose {
                distance,
                min,
                region,
            }) => {
                assert!((distance - d).abs() < 0.5, "{distance} vs {d}");
                assert_eq!((min, region), (10.0, k.region_m));
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(out.standoff_m, Some(10.0 + k.region_m));
        assert_eq!(out.targets.expect("the mean alone").len(), 1);
        // out again: the configured standoff
        let out = t.period(&at(1.5, 300.0));
        assert_eq!(out.standoff_m, None);
        assert!(out.condition.is_none());
    }

    #[test]
    fn bearings_that_disagree_give_the_region_the_whole_cloud() {
        let mut s = settings();
        s.min_distance_m = 10.0;
        s.region_mass = 0.5;
        let mut t = one_detection(s);
        t.period(&TrackingInput {
            now: 0.5,
            pose: pose(300.0, 0.0, 0.0),
            frame: None,
        });
        let mut e = t.tracker.estimate_at(0.5).unwrap();
        let agree = KeepClear::of(&t.tracker, &t.settings, 25.0, 0.5, &e);
        e.consistency.consistent = false;
        let disagree = KeepClear::of(&t.tracker, &t.settings, 25.0, 0.5, &e);
        assert_eq!((agree.mass, disagree.mass), (0.5, 1.0));
        assert!(
            disagree.credible_m > agree.credible_m,
            "{agree:?} {disagree:?}"
        );
        let c = TrackCondition::Inconsistent(estimation::tracker::Consistency {
            nis_mean: 3.214,
            window: 20,
            window_s: 40.0,
            lower: 0.52,
            upper: 1.71,
            consistent: false,
            inflation: 2.0,
        });
        assert_eq!(
            c.to_string(),
            "bearings inconsistent: NIS mean 3.21 over 20 bearings outside [0.52, 1.71] (motion noise x2.00)"
        );
        let mut raised = None;
        let events = transition(&mut raised, 1.0, Some(c));
        assert_eq!(
            condition_kinds(&events),
            [("bearings_inconsistent", true)],
            "{events:?}"
        );
    }

    /// The `/conditions` records' (kind, raised), in order.
    fn condition_kinds(records: &[Telemetry]) -> Vec<(&str, bool)> {
        records
            .iter()
            .filter_map(|r| match r {
                Telemetry::Condition(c) => Some((c.kind.as_str(), c.raised)),
                _ => None,
            })
            .collect()
    }

    fn tracker_events(records: &[Telemetry]) -> Vec<LogEvent> {
        records
            .iter()
            .filter_map(|r| match r {
                Telemetry::LogEvent(e) if e.name == "tracker" => Some(e.clone()),
                _ => None,
            })
            .collect()
    }

    fn kinds(events: &[LogEvent]) -> Vec<&str> {
        events.iter().map(|e| e.kind.as_str()).collect()
    }

    #[test]
    fn the_fleet_payload_keeps_a_report_as_it_was() {
        let report = FleetReport {
            id: 3,
            t: 1.0,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            v: 0.5,
            omega: 0.0,
            cluster: None,
            order: None,
            state: mission::agent::MissionState::Transit,
        };
        let json = serde_json::to_string(&report).unwrap();
        let back: FleetPayload = serde_json::from_str(&json).unwrap();
        assert_eq!(back, FleetPayload::Report(report));
        let d = FleetPayload::Detection {
            detection: SharedDetection {
                tag: 1,
                detection: Detection {
                    t: 2.0,
                    vehicle: 3,
                    observer: ObserverPose {
                        x: 1.0,
                        y: 2.0,
                        yaw: 0.5,
                    },
                    bearing: 0.7,
                    range: None,
                },
            },
        };
        let json = serde_json::to_string(&d).unwrap();
        assert_eq!(serde_json::from_str::<FleetPayload>(&json).unwrap(), d);
    }
}
