//! How the parts fare: link states and counters, events (`foxglove.Log`), the simulator's
//! ground truth.

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::*;

/// A link changed state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinkState {
    /// Which link ("frontseat", "fleet", "targets").
    pub link: String,
    /// New state.
    pub state: String,
    /// Previous state, if any.
    pub previous: Option<String>,
    /// Why, in words.
    pub detail: String,
}

impl Record for LinkState {
    const SCHEMA_NAME: &'static str = "circum.LinkState";
    const TOPICS: &'static [&'static str] = &[TOPIC_LINK_STATE];
}

/// The frontseat's state as the vehicle seam reports it, logged when it changes: what the live
/// view shows, with no protocol's sentences to parse.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FrontseatState {
    pub t: f64,
    /// The mode's name ("Normal", "Park", ...; empty before the first).
    pub mode: String,
    /// Whether the mode takes the backseat's commands.
    pub accepts_commands: bool,
    /// The frontseat's own safety fault, by name (none: no fault).
    pub fault: Option<String>,
    /// A power fault, in words.
    pub power_fault: Option<String>,
    pub battery_percent: Option<f64>,
    /// The leak sensor, when the vehicle reports one.
    pub leak: Option<bool>,
}

impl Record for FrontseatState {
    const SCHEMA_NAME: &'static str = "circum.FrontseatState";
    const TOPICS: &'static [&'static str] = &[TOPIC_FRONTSEAT_STATUS];
}

/// A condition raised or cleared (a safety breach, a tracker condition): what a reader keys
/// on is `kind`, never the wording of `text`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Condition {
    /// When it was raised or cleared (mission time).
    pub t: f64,
    /// Who holds it: "safety" or "tracker".
    pub source: String,
    /// Its stable name ("standoff", "frontseat_link", "track_lost", ...), the same while it holds.
    pub kind: String,
    /// Raised (true) or cleared (false).
    pub raised: bool,
    /// Its numbers by name (`age_s`, `limit_s`, ...; when cleared: its last ones).
    pub numbers: BTreeMap<String, f64>,
    /// The condition with its numbers, as the event says it.
    pub text: String,
}

impl Record for Condition {
    const SCHEMA_NAME: &'static str = "circum.Condition";
    const TOPICS: &'static [&'static str] = &[TOPIC_CONDITIONS];
}

/// A link's running counters (accepted, forged, replayed, malformed ...).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LinkCounters {
    pub link: String,
    pub counts: BTreeMap<String, u64>,
}

impl Record for LinkCounters {
    const SCHEMA_NAME: &'static str = "circum.LinkCounters";
    const TOPICS: &'static [&'static str] = &[TOPIC_LINK_COUNTERS];
}

/// `foxglove.LogLevel` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
#[repr(u8)]
pub enum LogLevel {
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

/// An event: `foxglove.Log`'s fields (what Foxglove's Log panel shows), and the two a reader
/// keys on instead of the wording: a stable `kind` and the event's `numbers` by name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LogEvent {
    pub timestamp: Timestamp,
    /// `foxglove.LogLevel`: 1 debug, 2 info, 3 warning, 4 error, 5 fatal.
    pub level: u8,
    pub message: String,
    /// Which part raised it ("safety", "frontseat", ...).
    pub name: String,
    pub file: String,
    pub line: u32,
    /// What happened, as a stable snake_case name ("stop_acknowledged", "fix_time_fallback",
    /// ...); the same however the message is worded. Empty in logs from before it existed.
    #[serde(default)]
    pub kind: String,
    /// The event's numbers by name (`attempts`, `latency_s`, ...).
    #[serde(default)]
    pub numbers: BTreeMap<String, f64>,
}

impl LogEvent {
    /// An event of `kind` at `t` from part `name`, with the source location of the caller.
    #[track_caller]
    pub fn new(
        t: f64,
        level: LogLevel,
        name: &str,
        kind: &str,
        message: impl Into<String>,
    ) -> LogEvent {
        let at = std::panic::Location::caller();
        LogEvent {
            timestamp: Timestamp::from_secs(t),
            level: level as u8,
            message: message.into(),
            name: name.into(),
            file: at.file().into(),
            line: at.line(),
            kind: kind.into(),
            numbers: BTreeMap::new(),
        }
    }

    /// The event with `numbers` by name.
    pub fn with_numbers(self, numbers: &[(&str, f64)]) -> LogEvent {
        numbers.iter().fold(self, |e, &(n, v)| e.with(n, v))
    }

    /// The event with `number` named `name`.
    pub fn with(mut self, name: &str, number: f64) -> LogEvent {
        self.numbers.insert(name.into(), number);
        self
    }

    /// Its number `name`, if it has one.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.numbers.get(name).copied()
    }
}

/// An event record ([`LogEvent`]) of `kind` from part `name`, with its numbers and its words.
#[track_caller]
pub fn event(
    t: f64,
    level: LogLevel,
    name: &str,
    kind: &str,
    numbers: &[(&str, f64)],
    message: impl Into<String>,
) -> Telemetry {
    Telemetry::LogEvent(LogEvent::new(t, level, name, kind, message).with_numbers(numbers))
}

impl Record for LogEvent {
    const SCHEMA_NAME: &'static str = "foxglove.Log";
    const TOPICS: &'static [&'static str] = &[TOPIC_EVENTS];
}

/// The simulator's ground truth for one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Truth {
    pub t: f64,
    pub vehicle: String,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
    /// Actuator bytes in effect, if the simulator models them.
    pub actuators: Option<ActuatorBytes>,
}

impl Record for Truth {
    const SCHEMA_NAME: &'static str = "circum.Truth";
    const TOPICS: &'static [&'static str] = &[TOPIC_TRUTH];
}
