//! The targets stage: the configured schedule (with its jumps) or, once one came, the shore
//! station's feed, both moving by eq. 27; the set in use is logged when it moves and on a cadence.

use mission::config::{Facts, MissionConfig};
use mission::schedule::{Jump, TargetSchedule};
use mission::targets::TargetSet;
use telemetry::{TargetOrigin, Telemetry};

use super::{FeedTargets, RECORD_CADENCE_S};

/// Control periods a feed is caught up in at most; any rest in one step.
const MAX_CATCH_UP_STEPS: usize = 1000;

fn target_set_record(t: f64, source: TargetOrigin, set: &TargetSet) -> Telemetry {
    Telemetry::TargetSet(mission::targets::target_set_record(
        t,
        source,
        set.targets(),
    ))
}

/// The targets the controller steers by.
pub(super) struct TargetTrack {
    schedule: TargetSchedule,
    /// The shore station's (or the tracker's) last set, moving by eq. 27 like the configured
    /// targets.
    feed: Option<TargetSchedule>,
    /// Who gave `feed`.
    feed_source: TargetOrigin,
    logged_t: f64,
}

impl TargetTrack {
    /// The mission's targets and their jumps, from mission time `t0`.
    pub(super) fn configured(mission: &MissionConfig, facts: &Facts, t0: f64) -> Self {
        let jumps = mission
            .targets
            .iter()
            .enumerate()
            .flat_map(|(g, tg)| {
                tg.jumps.iter().map(move |j| Jump {
                    t: t0 + j.t,
                    group: g,
                    to: j.to,
                })
            })
            .collect();
        let schedule = TargetSchedule::new(
            t0,
            facts.targets.clone(),
            facts.target_group.clone(),
            facts.allocation.groups(),
            jumps,
        );
        TargetTrack::new(schedule)
    }

    fn new(schedule: TargetSchedule) -> Self {
        TargetTrack {
            schedule,
            feed: None,
            feed_source: TargetOrigin::Feed,
            logged_t: f64::NEG_INFINITY,
        }
    }

    /// The set in use.
    pub(super) fn set(&self) -> &TargetSet {
        match &self.feed {
            Some(feed) => feed.set(),
            None => self.schedule.set(),
        }
    }

    /// The targets stage: moves the sets to `now`; the record of the one in use when it moved
    /// or the cadence is up.
    pub(super) fn advance(&mut self, now: f64) -> Option<Telemetry> {
        // The configured schedule runs on under a feed, so its jumps keep their times.
        let config_moved = self.schedule.advance_to(now);
        let (moved, source) = match &mut self.feed {
            Some(feed) => (feed.advance_to(now), self.feed_source),
            None => (config_moved, TargetOrigin::Config),
        };
        if !(moved || now - self.logged_t >= RECORD_CADENCE_S) {
            return None;
        }
        self.logged_t = now;
        Some(target_set_record(now, source, self.set()))
    }

    /// Takes a feed's set at `now`, caught up from its time of validity in steps of `dt`.
    pub(super) fn take_feed(&mut self, now: f64, dt: f64, feed: FeedTargets) -> Telemetry {
        self.take_set(now, dt, feed, TargetOrigin::Feed)
    }

    /// [`Self::take_feed`] for a set from `source`; its record names the source.
    pub(super) fn take_set(
        &mut self,
        now: f64,
        dt: f64,
        feed: FeedTargets,
        source: TargetOrigin,
    ) -> Telemetry {
        let n = feed.targets.len();
        let t = if feed.t.is_finite() && feed.t <= now {
            feed.t
        } else {
            now
        };
        let mut schedule = TargetSchedule::new(
            t,
            feed.targets,
            vec![0; n],
            vec![(0..n).collect()],
            Vec::new(),
        );
        for _ in 0..MAX_CATCH_UP_STEPS {
            if now - schedule.time() <= dt {
                break;
            }
            schedule.step(dt);
        }
        schedule.advance_to(now);
        let record = target_set_record(now, source, schedule.set());
        self.feed = Some(schedule);
        self.feed_source = source;
        self.logged_t = now;
        record
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mission::targets::Target;

    fn still(x: f64) -> TargetTrack {
        TargetTrack::new(TargetSchedule::new(
            0.0,
            vec![Target::at(x, 0.0)],
            vec![0],
            vec![vec![0]],
            Vec::new(),
        ))
    }

    fn source_of(r: Option<Telemetry>) -> Option<&'static str> {
        match r {
            Some(Telemetry::TargetSet(s)) => Some(s.source.name()),
            Some(other) => panic!("not a target set: {other:?}"),
            None => None,
        }
    }

    #[test]
    fn a_still_set_is_logged_at_once_then_on_the_cadence() {
        let mut track = still(1.0);
        assert_eq!(source_of(track.advance(0.0)), Some("config"));
        assert_eq!(source_of(track.advance(9.9)), None);
        assert_eq!(source_of(track.advance(10.0)), Some("config"));
    }

    #[test]
    fn a_feed_replaces_the_configured_set_and_restarts_the_cadence() {
        let mut track = still(1.0);
        track.advance(0.0);
        let feed = FeedTargets {
            t: f64::NAN,
            targets: vec![Target::at(7.0, 0.0)],
        };
        assert!(matches!(
            track.take_feed(5.0, 0.5, feed),
            Telemetry::TargetSet(_)
        ));
        assert_eq!(track.set().targets()[0].x, 7.0);
        assert_eq!(source_of(track.advance(14.9)), None);
        assert_eq!(source_of(track.advance(15.0)), Some("feed"));
    }
}
