//! What an authenticated sender says may still be wrong (a bug, a bad clock, a unit slip): a
//! peer's report and a feed's target set are checked against what a vehicle and an animal can
//! be before the controller sees them. A refused one is dropped, so the peer goes stale as when
//! silent and the feed's previous set (else the configured targets) stays, as for a stale feed.

use message_text::Num;
use mission::config::MAX_COORD_M;
use telemetry::{LogLevel, Telemetry};

use super::{event, FeedTargets, FleetReport};

/// Fastest a vehicle of the fleet can be reported (m/s): the Iver2 tops out near 2.6 m/s (5 kn),
/// so twice that is a report that is wrong, not a fast vehicle.
pub const MAX_PEER_SPEED_MPS: f64 = 5.0;
/// Fastest reported turn (rad/s): the Iver2's fins give about 0.4 rad/s.
pub const MAX_PEER_TURN_RADPS: f64 = 2.0;
/// Fastest target (m/s): a tagged shark's bursts reach about 1.5 m/s; 10 m/s is no animal here.
pub const MAX_TARGET_SPEED_MPS: f64 = 10.0;
/// Most points in one set: a tracker's cloud of a few thousand particles fits.
pub const MAX_TARGETS: usize = 20_000;
/// Seconds between two events about refusals of one kind (the first is said at once).
const SAY_EVERY_S: f64 = 10.0;

/// Why `report` cannot describe a vehicle of the fleet, if it cannot.
pub fn peer_problem(report: &FleetReport) -> Option<String> {
    let FleetReport {
        t,
        x,
        y,
        yaw,
        v,
        omega,
        ..
    } = *report;
    if !(t.is_finite() && yaw.is_finite()) {
        return Some(format!(
            "its time {} or yaw {} is not a number",
            Num(t),
            Num(yaw)
        ));
    }
    if let Some(problem) = position_problem(x, y) {
        return Some(problem);
    }
    if !(v.is_finite() && v.abs() <= MAX_PEER_SPEED_MPS) {
        return Some(format!(
            "v = {} m/s is beyond {} m/s",
            Num(v),
            Num(MAX_PEER_SPEED_MPS)
        ));
    }
    if !(omega.is_finite() && omega.abs() <= MAX_PEER_TURN_RADPS) {
        return Some(format!(
            "omega = {} rad/s is beyond {} rad/s",
            Num(omega),
            Num(MAX_PEER_TURN_RADPS)
        ));
    }
    None
}

/// Why `feed` cannot be a target set to circle at `now`, if it cannot: empty, too many points,
/// a point off the map or too fast, or older than `max_age_s` (its targets would be moved so
/// far by eq. 27 that the standoff means nothing).
pub fn feed_problem(feed: &FeedTargets, now: f64, max_age_s: f64) -> Option<String> {
    if feed.targets.is_empty() {
        return Some("the set is empty".into());
    }
    if feed.targets.len() > MAX_TARGETS {
        return Some(format!(
            "{} points are more than {MAX_TARGETS}",
            feed.targets.len()
        ));
    }
    let age_s = now - feed.t;
    if !feed.t.is_finite() || age_s > max_age_s {
        return Some(format!(
            "its time of validity {} is {} s old, more than max_age_s {} s",
            Num(feed.t),
            Num(age_s),
            Num(max_age_s)
        ));
    }
    feed.targets.iter().enumerate().find_map(|(i, p)| {
        if let Some(problem) = position_problem(p.x, p.y) {
            return Some(format!("point {i}: {problem}"));
        }
        let motion = [p.theta, p.omega].iter().all(|x| x.is_finite());
        if !(motion && p.v.is_finite() && p.v.abs() <= MAX_TARGET_SPEED_MPS) {
            return Some(format!(
                "point {i}: v = {} m/s, theta {}, omega {} is no animal's motion (at most {} m/s)",
                Num(p.v),
                Num(p.theta),
                Num(p.omega),
                Num(MAX_TARGET_SPEED_MPS)
            ));
        }
        None
    })
}

fn position_problem(x: f64, y: f64) -> Option<String> {
    let on_map = |c: f64| c.is_finite() && c.abs() <= MAX_COORD_M;
    (!(on_map(x) && on_map(y))).then(|| {
        format!(
            "({}, {}) m is beyond {} km of the mission's origin",
            Num(x),
            Num(y),
            Num(MAX_COORD_M / 1000.0)
        )
    })
}

/// Refusals of one kind, said as events at most every [`SAY_EVERY_S`] with their count.
#[derive(Debug, Default)]
pub struct Refusals {
    pub total: u64,
    unsaid: u64,
    said_t: Option<f64>,
}

impl Refusals {
    /// Counts one refusal at `now`; the event to log, when one is due.
    pub fn refuse(&mut self, now: f64, name: &str, what: String) -> Option<Telemetry> {
        self.total += 1;
        self.unsaid += 1;
        if self.said_t.is_some_and(|t| now - t < SAY_EVERY_S) {
            return None;
        }
        let more = match self.unsaid {
            1 => String::new(),
            n => format!(" ({n} refused since the last word, {} in all)", self.total),
        };
        let numbers = [
            ("since_last", self.unsaid as f64),
            ("total", self.total as f64),
        ];
        self.said_t = Some(now);
        self.unsaid = 0;
        let message = format!("{what}{more}");
        Some(event(
            now,
            LogLevel::Warning,
            name,
            "refused",
            &numbers,
            message,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mission::agent::MissionState;
    use mission::targets::Target;

    fn report() -> FleetReport {
        FleetReport {
            id: 1,
            t: 10.0,
            x: 20.0,
            y: -5.0,
            yaw: 0.3,
            v: 1.2,
            omega: 0.05,
            cluster: Some(0),
            order: Some(1),
            state: MissionState::Circumnavigate,
        }
    }

    #[test]
    fn a_report_off_the_map_or_too_fast_is_refused_with_its_numbers() {
        assert_eq!(peer_problem(&report()), None);
        let far = FleetReport {
            x: 1e308,
            ..report()
        };
        assert_eq!(
            peer_problem(&far).unwrap(),
            "(1e308, -5) m is beyond 1000 km of the mission's origin"
        );
        let fast = FleetReport {
            v: 1e308,
            ..report()
        };
        assert_eq!(
            peer_problem(&fast).unwrap(),
            "v = 1e308 m/s is beyond 5 m/s"
        );
        let nan = FleetReport {
            yaw: f64::NAN,
            ..report()
        };
        assert!(peer_problem(&nan).unwrap().contains("not a number"));
    }

    #[test]
    fn an_empty_far_fast_or_old_set_is_refused() {
        let set = |targets: Vec<Target>, t: f64| FeedTargets { t, targets };
        let ok = set(vec![Target::at(10.0, 10.0)], 99.0);
        assert_eq!(feed_problem(&ok, 100.0, 5.0), None);
        assert_eq!(
            feed_problem(&set(Vec::new(), 99.0), 100.0, 5.0).unwrap(),
            "the set is empty"
        );
        let far = set(vec![Target::at(10.0, 10.0), Target::at(1e300, 0.0)], 99.0);
        assert!(feed_problem(&far, 100.0, 5.0)
            .unwrap()
            .starts_with("point 1: (1e300, 0) m is beyond 1000 km"));
        let old = set(vec![Target::at(10.0, 10.0)], 100.0 - 1e6);
        assert_eq!(
            feed_problem(&old, 100.0, 5.0).unwrap(),
            "its time of validity -999900 is 1000000 s old, more than max_age_s 5 s"
        );
        let fast = Target {
            v: 50.0,
            ..Target::at(0.0, 0.0)
        };
        assert!(feed_problem(&set(vec![fast], 99.0), 100.0, 5.0)
            .unwrap()
            .contains("is no animal's motion"));
    }

    #[test]
    fn refusals_are_said_at_once_then_every_ten_seconds_with_their_count() {
        let mut r = Refusals::default();
        assert!(r.refuse(0.0, "fleet.refused", "a".into()).is_some());
        assert!(r.refuse(1.0, "fleet.refused", "b".into()).is_none());
        assert!(r.refuse(2.0, "fleet.refused", "c".into()).is_none());
        let Some(Telemetry::LogEvent(e)) = r.refuse(10.5, "fleet.refused", "d".into()) else {
            panic!("no event after 10 s");
        };
        assert_eq!(e.message, "d (3 refused since the last word, 4 in all)");
        assert_eq!(
            (e.kind.as_str(), e.number("since_last")),
            ("refused", Some(3.0))
        );
        assert_eq!(e.number("total"), Some(4.0));
        assert_eq!(r.total, 4);
    }
}
