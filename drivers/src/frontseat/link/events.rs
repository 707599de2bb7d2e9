//! What the link reports: its state, its named conditions, and its events.

use crate::sentence::{AckError, AckType, SafetyError};

/// The link's state, derived from connection, conditions and the held command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum LinkState {
    /// No transport (link down).
    Connecting,
    /// Connected, data flowing, no command held: we only listen (and poll).
    Listening,
    /// Connected, data flowing, a command held and being sent.
    Commanding,
    /// The frontseat has control: a mode that does not accept commands (by [`ModePolicy`]), a
    /// safety error, or our command refused.
    FrontseatInControl,
    /// Connected but no data for too long (`NoData`).
    Error,
}

/// A named condition; each is raised by its cause and clears itself when the cause clears.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Condition {
    /// No transport. Clears on connect.
    LinkDown,
    /// No `$C` or `$OSI` for longer than `no_data_timeout_s` (an `$ACK` or another talker
    /// does not count). Clears on the next `$C` or `$OSI`.
    NoData,
    /// Connected, and no `$OSI` yet since: the mode is unknown, so nothing is commanded.
    NoStatus,
    /// `$OSI` mode text that no spelling in the mode table names, carried raw: nothing is
    /// commanded while it holds. Clears when `$OSI` reports a known mode.
    UnknownMode { raw: String },
    /// `$OPI` battery state `F`: a battery fault. Clears when `$OPI` reports another state.
    /// It does not stop commanding by itself; the executive's policy decides.
    BatteryFault,
    /// `$OPI` leak flag 1. Clears when `$OPI` reports 0. Like `BatteryFault`, it does not stop
    /// commanding by itself: the executive's safety policy (`on_power_fault`) decides.
    Leak,
    /// A course in true heading is held and no `$OSI` has given the declination yet.
    DeclinationUnknown,
    /// `$OSI` mode `P`. Clears when `$OSI` reports another mode.
    Parked,
    /// `$OSI` mode `S`. Clears when `$OSI` reports another mode.
    Stopped,
    /// `$OSI` error field other than `N`. Clears when it reads `N` again.
    SafetyError(SafetyError),
    /// An `$ACK` with status error for the held command's type. Clears when a different command
    /// is given or the command is released, or (except for bad-value errors 18-22, which only a
    /// different command can fix) when `$OSI` reports a different mode or safety error than
    /// when the refusal came: the command is then tried once more, never blindly. A reconnect
    /// does not clear it.
    CommandRefused { command: AckType, error: AckError },
}

impl Condition {
    /// Its stable name, the same however [`Display`](std::fmt::Display) words it.
    pub fn kind(&self) -> &'static str {
        match self {
            Condition::LinkDown => "link_down",
            Condition::NoData => "no_data",
            Condition::NoStatus => "no_status",
            Condition::UnknownMode { .. } => "unknown_mode",
            Condition::BatteryFault => "battery_fault",
            Condition::Leak => "leak",
            Condition::DeclinationUnknown => "declination_unknown",
            Condition::Parked => "parked",
            Condition::Stopped => "stopped",
            Condition::SafetyError(_) => "safety_error",
            Condition::CommandRefused { .. } => "command_refused",
        }
    }
}

/// What the condition is, in words (`no data`, `$OMP refused: bad $OMP values (21)`).
impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Condition::LinkDown => f.write_str("link down"),
            Condition::NoData => f.write_str("no data ($C or $OSI) for too long"),
            Condition::NoStatus => f.write_str("no $OSI yet: the mode is unknown"),
            Condition::UnknownMode { raw } => {
                write!(f, "unknown mode {:?}", message_text::elide(raw))
            }
            Condition::BatteryFault => f.write_str("battery fault ($OPI state F)"),
            Condition::Leak => f.write_str("leak ($OPI leak flag 1)"),
            Condition::DeclinationUnknown => {
                f.write_str("declination unknown (no $OSI has given it)")
            }
            Condition::Parked => f.write_str("parked (mode P)"),
            Condition::Stopped => f.write_str("stopped (mode S)"),
            Condition::SafetyError(e) => {
                write!(f, "safety error {}", message_text::elide(e.code()))
            }
            Condition::CommandRefused { command, error } => {
                write!(f, "{command} refused: {error}")
            }
        }
    }
}

impl MissionEvent {
    /// Its stable name ("sent", "acknowledged", ...), the same however it is worded.
    pub fn kind(&self) -> &'static str {
        match self {
            MissionEvent::Sent { .. } => "sent",
            MissionEvent::Acknowledged { .. } => "acknowledged",
            MissionEvent::Refused { .. } => "refused",
            MissionEvent::Failed { .. } => "failed",
            MissionEvent::Ignored { .. } => "ignored",
            MissionEvent::Running { .. } => "running",
            MissionEvent::NotStarted { .. } => "not_started",
            MissionEvent::Unconfirmed { .. } => "unconfirmed",
        }
    }

    /// The request it is about.
    pub fn command(&self) -> AckType {
        match self {
            MissionEvent::Sent { command, .. }
            | MissionEvent::Acknowledged { command }
            | MissionEvent::Refused { command, .. }
            | MissionEvent::Failed { command, .. }
            | MissionEvent::Ignored { command }
            | MissionEvent::Running { command, .. }
            | MissionEvent::NotStarted { command, .. }
            | MissionEvent::Unconfirmed { command, .. } => *command,
        }
    }

    /// Its numbers by name: the request's `$ACK` type, and the attempts, error or wait it has.
    pub fn numbers(&self) -> Vec<(&'static str, f64)> {
        let mut out = vec![("command", f64::from(self.command().code()))];
        match self {
            MissionEvent::Sent { attempt, .. } => out.push(("attempt", f64::from(*attempt))),
            MissionEvent::Refused { error, .. } => out.push(("error", f64::from(error.code()))),
            MissionEvent::Failed { attempts, .. } => out.push(("attempts", f64::from(*attempts))),
            MissionEvent::NotStarted { attempt, max, .. } => {
                out.extend([("attempt", f64::from(*attempt)), ("max", f64::from(*max))]);
            }
            MissionEvent::Unconfirmed { wait_s, .. } => out.push(("wait_s", *wait_s)),
            MissionEvent::Acknowledged { .. }
            | MissionEvent::Ignored { .. }
            | MissionEvent::Running { .. } => {}
        }
        out
    }
}

/// What happened to the request, in words (`$OMSTART sent (attempt 2)`).
impl std::fmt::Display for MissionEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MissionEvent::Sent { command, attempt } => {
                write!(f, "{command} sent (attempt {attempt})")
            }
            MissionEvent::Acknowledged { command } => write!(f, "{command} acknowledged"),
            MissionEvent::Refused { command, error } => write!(f, "{command} refused: {error}"),
            MissionEvent::Failed { command, attempts } => {
                write!(
                    f,
                    "{command} given up: no ok answer after {attempts} attempt(s)"
                )
            }
            MissionEvent::Ignored { command } => write!(
                f,
                "{command} not sent: an $OMSTOP still waits for its acknowledgement"
            ),
            MissionEvent::Running { command, mode } => write!(
                f,
                "{command} taken as done without its $ACK: $OSI mode {} shows a mission running",
                message_text::elide(mode)
            ),
            MissionEvent::NotStarted {
                command,
                mode,
                attempt,
                max,
            } => write!(
                f,
                "{command} not acknowledged and $OSI mode {} shows no mission running: sending \
                 again (attempt {attempt} of {max})",
                message_text::elide(mode)
            ),
            MissionEvent::Unconfirmed {
                command,
                mode,
                wait_s,
            } => match mode {
                Some(mode) => write!(
                    f,
                    "{command} not acknowledged and $OSI mode {} does not say whether it took: \
                     not sent again, waiting {} s more",
                    message_text::elide(mode),
                    message_text::Num(*wait_s)
                ),
                None => write!(
                    f,
                    "{command} not acknowledged and no $OSI since it was sent: not sent again, \
                     waiting {} s more",
                    message_text::Num(*wait_s)
                ),
            },
        }
    }
}

/// What the state machine reports.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum LinkEvent {
    StateChanged {
        t: f64,
        from: LinkState,
        to: LinkState,
    },
    ConditionRaised {
        t: f64,
        condition: Condition,
    },
    ConditionCleared {
        t: f64,
        condition: Condition,
    },
    /// Progress of a mission-control request (`$OMSTART`, `$OMSTOP`, `$OJW`).
    Mission {
        t: f64,
        event: MissionEvent,
    },
}

/// What happened to a mission-control request. `command` is the `$ACK` type that answers it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum MissionEvent {
    /// The request went out (attempt 1-based).
    Sent { command: AckType, attempt: u32 },
    /// The frontseat acknowledged it with status ok.
    Acknowledged { command: AckType },
    /// The frontseat answered with an error; a start or stop is tried again.
    Refused { command: AckType, error: AckError },
    /// No ok answer after `attempts` tries: the request is given up.
    Failed { command: AckType, attempts: u32 },
    /// Not taken: an `$OMSTOP` is still waiting for its acknowledgement.
    Ignored { command: AckType },
    /// No ok `$ACK` within its timeout, but the `$OSI` since the send shows a mission running
    /// (`mode`, as on the wire): the start is done, its `$ACK` was lost. Nothing is resent.
    Running { command: AckType, mode: String },
    /// No ok `$ACK` within its timeout and the `$OSI` since the send shows no mission running
    /// (`mode`): sent again, as attempt `attempt` of `max`.
    NotStarted {
        command: AckType,
        mode: String,
        attempt: u32,
        max: u32,
    },
    /// No ok `$ACK` within its timeout and no `$OSI` since the send that says whether the
    /// mission runs (`mode`: the one that came, None if none did): not resent; `wait_s` more.
    Unconfirmed {
        command: AckType,
        mode: Option<String>,
        wait_s: f64,
    },
}
