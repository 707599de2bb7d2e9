//! The Iver2 link's own counters: lines received, decode errors by class, and events the
//! frontseat client dropped, logged on `/link/counters` when they changed, every
//! [`RECORD_CADENCE_S`].

use std::collections::BTreeMap;

use drivers::frontseat::{Direction, FrontseatEvent};
use drivers::sentence::ErrorClass;
use telemetry::{event, FrontseatSentence, LinkCounters, LogLevel, Telemetry};

use super::LINK;
use crate::core::RECORD_CADENCE_S;

/// Lines received from the frontseat (every decode error among them), the decode errors by
/// class, and the events the frontseat client dropped (its channel to the shell full), since the
/// start; logged when they changed, every [`RECORD_CADENCE_S`].
#[derive(Debug)]
pub(crate) struct FrontseatCounters {
    lines: u64,
    errors: BTreeMap<ErrorClass, u64>,
    /// Events the client dropped, as it last said.
    dropped_events: u64,
    /// As last logged: a rise is also said as an event.
    dropped_logged: u64,
    logged_t: f64,
    changed: bool,
}

impl Default for FrontseatCounters {
    fn default() -> Self {
        FrontseatCounters {
            lines: 0,
            errors: ErrorClass::ALL.iter().map(|&c| (c, 0)).collect(),
            dropped_events: 0,
            dropped_logged: 0,
            logged_t: f64::NEG_INFINITY,
            // The zeros are logged at the first period.
            changed: true,
        }
    }
}

impl FrontseatCounters {
    /// Counts `ev`; returns the record of a line or the event of a decode error.
    pub(crate) fn on_event(&mut self, now: f64, ev: &FrontseatEvent) -> Option<Telemetry> {
        match ev {
            FrontseatEvent::Line {
                direction, line, ..
            } => {
                if matches!(direction, Direction::In) {
                    self.lines += 1;
                    self.changed = true;
                }
                Some(Telemetry::FrontseatSentence(FrontseatSentence {
                    direction: match direction {
                        Direction::In => telemetry::Direction::Rx,
                        Direction::Out => telemetry::Direction::Tx,
                    },
                    text: line.clone(),
                }))
            }
            FrontseatEvent::DecodeError { error, .. } => {
                *self.errors.entry(error.class()).or_default() += 1;
                self.changed = true;
                let (kind, message) = (error.class().as_str(), error.to_string());
                let numbers = [("errors", self.errors.values().sum::<u64>() as f64)];
                Some(event(
                    now,
                    LogLevel::Warning,
                    "frontseat.decode",
                    kind,
                    &numbers,
                    message,
                ))
            }
            _ => None,
        }
    }

    /// The client's count of dropped events (it only grows).
    pub(crate) fn take_dropped(&mut self, total: u64) {
        if total > self.dropped_events {
            self.dropped_events = total;
            self.changed = true;
        }
    }

    /// The counters stage: their record when they changed and the cadence is up, and an event
    /// when the client dropped events since the last record.
    pub(crate) fn cadence(&mut self, now: f64) -> Vec<Telemetry> {
        if !(self.changed && now - self.logged_t >= RECORD_CADENCE_S) {
            return Vec::new();
        }
        self.logged_t = now;
        self.flush(now)
    }

    /// The record (and the drops' event) now, whatever the cadence, if they changed.
    pub(crate) fn flush(&mut self, now: f64) -> Vec<Telemetry> {
        if !self.changed {
            return Vec::new();
        }
        self.changed = false;
        let counts = std::iter::once(("lines", self.lines))
            .chain(std::iter::once(("dropped_events", self.dropped_events)))
            .chain(self.errors.iter().map(|(c, &n)| (c.as_str(), n)))
            .map(|(k, n)| (k.to_string(), n))
            .collect();
        let mut out = vec![Telemetry::LinkCounters(LinkCounters {
            link: LINK.into(),
            counts,
        })];
        if self.dropped_events > self.dropped_logged {
            let (total, new) = (
                self.dropped_events,
                self.dropped_events - self.dropped_logged,
            );
            let message = format!(
                "{new} frontseat events dropped ({total} in all): the executive fell behind the link"
            );
            let numbers = [("dropped", new as f64), ("total", total as f64)];
            let kind = "events_dropped";
            out.push(event(
                now,
                LogLevel::Warning,
                "frontseat.dropped",
                kind,
                &numbers,
                message,
            ));
            self.dropped_logged = total;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode_error(t: f64) -> FrontseatEvent {
        let error = drivers::sentence::Sentence::parse("$OSD,C,G,Y,S,D*00\r\n").expect_err("bad");
        FrontseatEvent::DecodeError { t, error }
    }

    #[test]
    fn counters_start_with_every_class_at_zero_and_log_on_a_cadence() {
        let mut c = FrontseatCounters::default();
        let Some(Telemetry::LinkCounters(first)) = c.cadence(0.0).pop() else {
            panic!("the zeros are logged first");
        };
        assert_eq!(first.counts.len(), 2 + ErrorClass::ALL.len());
        assert!(first.counts.values().all(|&n| n == 0));
        assert!(c.cadence(20.0).is_empty(), "unchanged");
        c.on_event(21.0, &decode_error(21.0));
        assert_eq!(c.cadence(25.0).len(), 1, "changed, 25 s after the last");
        c.on_event(26.0, &decode_error(26.0));
        assert!(
            c.cadence(30.0).is_empty(),
            "changed, but 5 s after the last"
        );
        let Some(Telemetry::LinkCounters(again)) = c.cadence(35.0).pop() else {
            panic!("due at 35 s");
        };
        assert_eq!(again.counts["bad_checksum"], 2);
    }

    /// Dropped events: counted on the record, said once per rise as an event, and flushed at
    /// the end whatever the cadence.
    #[test]
    fn dropped_events_are_counted_and_said_when_they_rise() {
        let mut c = FrontseatCounters::default();
        let _ = c.cadence(0.0);
        c.take_dropped(40);
        let out = c.cadence(10.0);
        let Some(Telemetry::LinkCounters(r)) = out.first() else {
            panic!("{out:?}");
        };
        assert_eq!(r.counts["dropped_events"], 40);
        let Some(Telemetry::LogEvent(e)) = out.get(1) else {
            panic!("{out:?}");
        };
        assert_eq!(
            e.message,
            "40 frontseat events dropped (40 in all): the executive fell behind the link"
        );
        c.take_dropped(40);
        assert!(c.cadence(25.0).is_empty(), "no rise, nothing to say");
        c.take_dropped(45);
        assert!(c.cadence(19.0).is_empty(), "not due: 9 s after the last");
        let out = c.flush(19.5);
        assert_eq!(out.len(), 2, "flushed at the end: {out:?}");
    }

    #[test]
    fn only_received_lines_are_counted() {
        let mut c = FrontseatCounters::default();
        let line = |direction| FrontseatEvent::Line {
            t: 0.0,
            direction,
            line: "$OMS".into(),
        };
        assert!(c.on_event(0.0, &line(Direction::Out)).is_some());
        assert!(c.on_event(0.0, &line(Direction::In)).is_some());
        assert_eq!(c.lines, 1);
    }
}
