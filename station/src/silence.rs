//! Which vehicles went quiet (pure): a vehicle not heard from for longer than allowed raises one
//! warning, and one notice when it is heard again, so a long silence does not flood the log.

use std::collections::{BTreeMap, BTreeSet};

use telemetry::{LogEvent, LogLevel};

/// The part name on the station's events.
pub const EVENT_NAME: &str = "station.silence";

/// Tracks each expected vehicle's last report and who is silent now.
#[derive(Debug, Clone)]
pub struct SilenceWatch {
    silent_after_s: f64,
    /// Mission time the station started: a vehicle never heard from is silent from then on.
    start_t: f64,
    last_heard: BTreeMap<u32, Option<f64>>,
    silent: BTreeSet<u32>,
}

impl SilenceWatch {
    pub fn new(vehicles: &[u32], silent_after_s: f64, start_t: f64) -> SilenceWatch {
        SilenceWatch {
            silent_after_s,
            start_t,
            last_heard: vehicles.iter().map(|&id| (id, None)).collect(),
            silent: BTreeSet::new(),
        }
    }

    /// A report from `id` at mission time `t` (a vehicle not in the mission is tracked too).
    pub fn heard(&mut self, id: u32, t: f64) {
        let last = self.last_heard.entry(id).or_insert(None);
        *last = Some(last.map_or(t, |l| l.max(t)));
    }

    /// The events due at `now`: a warning for each vehicle gone silent, a notice for each back.
    pub fn check(&mut self, now: f64) -> Vec<LogEvent> {
        let mut out = Vec::new();
        for (&id, &last) in &self.last_heard {
            let quiet_s = now - last.unwrap_or(self.start_t);
            let is_silent = quiet_s > self.silent_after_s;
            if is_silent && self.silent.insert(id) {
                let message = match last {
                    None => format!(
                        "vehicle {id} not heard from since the station started ({quiet_s:.0} s)"
                    ),
                    Some(_) => format!("vehicle {id} not heard from for {quiet_s:.0} s"),
                };
                let numbers = [("id", f64::from(id)), ("quiet_s", quiet_s)];
                let e = LogEvent::new(
                    now,
                    LogLevel::Warning,
                    EVENT_NAME,
                    "vehicle_silent",
                    message,
                );
                out.push(e.with_numbers(&numbers));
            } else if !is_silent && self.silent.remove(&id) {
                let message = format!("vehicle {id} heard again");
                let e = LogEvent::new(now, LogLevel::Info, EVENT_NAME, "vehicle_heard", message);
                out.push(e.with_numbers(&[("id", f64::from(id)), ("quiet_s", quiet_s)]));
            }
        }
        out
    }

    /// The vehicles silent at the last check.
    pub fn silent(&self) -> &BTreeSet<u32> {
        &self.silent
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_silent_vehicle_is_warned_about_once_and_its_return_noted_once() {
        let mut watch = SilenceWatch::new(&[1, 2], 10.0, 0.0);
        watch.heard(1, 1.0);
        watch.heard(2, 1.0);
        assert!(watch.check(5.0).is_empty());
        watch.heard(1, 9.0);
        let events = watch.check(12.0);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].level, LogLevel::Warning as u8);
        assert_eq!(events[0].message, "vehicle 2 not heard from for 11 s");
        assert_eq!(events[0].kind, "vehicle_silent");
        assert_eq!(events[0].number("id"), Some(2.0));
        assert_eq!(events[0].number("quiet_s"), Some(11.0));
        // Still silent: no second warning.
        assert!(watch.check(15.0).is_empty());
        assert_eq!(watch.silent().iter().copied().collect::<Vec<_>>(), vec![2]);
        watch.heard(2, 16.0);
        let events = watch.check(16.5);
        assert_eq!(events.len(), 1);
        assert_eq!(events[0].message, "vehicle 2 heard again");
        assert_eq!(events[0].kind, "vehicle_heard");
        assert!(watch.silent().is_empty());
    }

    #[test]
    fn a_vehicle_never_heard_is_silent_from_the_start() {
        let mut watch = SilenceWatch::new(&[3], 10.0, 100.0);
        assert!(watch.check(105.0).is_empty());
        let events = watch.check(111.0);
        assert_eq!(
            events[0].message,
            "vehicle 3 not heard from since the station started (11 s)"
        );
    }
}
