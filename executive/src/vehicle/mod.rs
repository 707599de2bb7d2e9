//! The seam between the executive's core and a vehicle's frontseat protocol. Intents go in (the
//! controller's speed and turn rate, the safety envelope's fallback, a calibration run's raw
//! setting); observations come out (fixes, headings, the mode, power, faults, the link's health,
//! how a mission stop went). The core knows nothing else of the vehicle: the Iver2's Remote Helm
//! ([`iver2::Iver2`]) is the first implementation, and `design.md` says what a second one needs.

pub mod iver2;

use telemetry::{CommandKind, Telemetry};

use crate::safety::SafeCommand;

/// What the helm is asked to do this period, in the vehicle's own terms of motion.
#[derive(Debug, Clone, PartialEq)]
pub enum Intent {
    /// The controller's speed (m/s) and turn rate (rad/s, counter-clockwise), computed on a vehicle
    /// at yaw `yaw` (rad, ENU): a helm that holds headings steers to where the turn leads.
    Motion { v: f64, omega: f64, yaw: f64 },
    /// The safety envelope's fallback command.
    Safe(SafeCommand),
    /// A calibration run's held setting, in the protocol's own actuator units.
    Actuators { motor: u8, fin: u8 },
}

/// The command that carries out an intent, and the motion the vehicle reaches with it (what the
/// estimator's command model is told: an unreachable turn rate predicts a turn that never comes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commanded<C> {
    pub command: C,
    /// (v m/s, omega rad/s); `None` when the protocol cannot say (a safe command).
    pub reachable: Option<(f64, f64)>,
}

/// A helm command as `/control` records it.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandFields {
    pub kind: CommandKind,
    pub actuators: Option<telemetry::ActuatorBytes>,
    pub course: Option<telemetry::OmsValues>,
    pub timeout_s: Option<u32>,
}

/// A helm command the link wrote, known from the protocol's own sentence (not a text prefix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandWritten {
    /// Link time its last byte left.
    pub t: f64,
    pub kind: CommandKind,
}

/// A request to the frontseat's own mission: to start it (`--start-mission`), or to stop it
/// (the safety envelope's abort, and every end of a run).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissionRequest {
    Start,
    Stop,
}

/// How a mission request goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RequestProgress {
    /// Sent, the `attempt`-th time (1-based).
    Sent { attempt: u32 },
    /// The frontseat confirmed it (acknowledged, or its state shows it done).
    Confirmed,
    /// The link gave up after `attempts`.
    Failed { attempts: u32 },
}

/// What a frontseat said, in the core's terms.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// A GPS position. `utc_s`: its own time of validity (Unix s), when it carries one.
    /// `moved_only`: the protocol repeats its last fix, so this one counts only where it moved.
    Fix {
        lat_deg: f64,
        lon_deg: f64,
        utc_s: Option<f64>,
        source: &'static str,
        moved_only: bool,
    },
    /// A compass heading (deg, magnetic, clockwise from north).
    Heading { compass_deg: f64 },
    /// The magnetic declination the frontseat uses (deg, east positive).
    Declination { deg: f64 },
    /// The frontseat's mode, by name, and whether it takes the backseat's commands.
    Mode {
        name: String,
        accepts_commands: bool,
    },
    /// The frontseat's own safety fault, by name (`None`: no fault).
    Fault(Option<String>),
    /// Power: a fault in words (`None`: none), and the battery and leak sensor where reported.
    Power {
        fault: Option<String>,
        battery_percent: Option<f64>,
        leak: Option<bool>,
    },
    /// Data came over the link: it is up.
    LinkUp,
    /// The link dropped: nothing arrives, and a new connection knows no command of ours.
    LinkDown,
    /// Whether data arrives within the link's staleness limit.
    DataFresh(bool),
    /// The mission stop's progress (the core follows the abort's stop by it).
    Stop(RequestProgress),
}

/// What one event of the protocol's link gave: observations for the core, and the protocol's
/// own records of it (its lines, link states and conditions), logged before the core's.
#[derive(Debug, Default)]
pub struct Observed {
    pub observations: Vec<Observation>,
    pub records: Vec<Telemetry>,
}

/// A frontseat protocol as the core drives it. Pure: plain data in and out, times given.
pub trait Frontseat {
    /// What the protocol's link task reports.
    type Event;
    /// What the protocol's link sends to hold the helm.
    type Command: Copy + PartialEq + std::fmt::Debug;
    /// The mission stop's name in the log (the Iver2's `$OMSTOP`).
    const STOP: &'static str;
    /// The mission start's name in the log (the Iver2's `$OMSTART`).
    const START: &'static str;

    /// What `ev`, at mission time `now`, tells the core.
    fn observe(&mut self, now: f64, ev: &Self::Event) -> Observed;
    /// The command for `intent`, and the motion it reaches.
    fn command(&self, intent: &Intent) -> Commanded<Self::Command>;
    /// The turn actuator's setting that holds a straight course, in the units of
    /// [`Intent::Actuators`] (the Iver2's fin byte): where a calibration run's turns start.
    fn turn_neutral(&self) -> u8;
    /// `command` as `/control` records it.
    fn fields(command: &Self::Command) -> CommandFields;
    /// The helm command `ev` wrote, if it is one.
    fn command_written(ev: &Self::Event) -> Option<CommandWritten>;
    /// The protocol's own records due at `now` (counters on their cadence).
    fn cadence(&mut self, now: f64) -> Vec<Telemetry>;
    /// Its records now, whatever the cadence (the run's end).
    fn flush(&mut self, now: f64) -> Vec<Telemetry>;
    /// The link task's count of events it dropped (its channel to the shell full).
    fn take_dropped(&mut self, total: u64);
    /// The mission request `ev` reports on, and how it goes: what the shell waits on for a
    /// start and for an end's stop.
    fn request_progress(ev: &Self::Event) -> Option<(MissionRequest, RequestProgress)>;
    /// The link time of `ev` when it is the answer a period runs on (the Iver2's `$OSI`, its
    /// answer to the poll), for the shell's scheduler.
    fn answer_t(ev: &Self::Event) -> Option<f64>;
}
