//! The frontseat link's sans-IO state machine: what to send and when (the `$OSD` poll, re-sending
//! the held `$OMP`/`$OMS` before its timeout lapses, never re-sending a refused command), the
//! link's state and its named conditions, and the mission-control requests (`$OMSTART` once,
//! resent only when `$OSI` shows no mission running; `$OMSTOP` until acknowledged; `$OJW`). Time is an argument (f64 seconds); no IO here.
//!
//! Read as the public drivers read the Iver2 (Goby3's `iver_driver`, PeRL/ACFR `remotehelm`):
//! only `$C` and `$OSI` keep the link alive (every `$OSD` draws an `$ACK`, so acks prove nothing
//! about the data); nothing is commanded before the first `$OSI` after a connect; whether a mode
//! accepts commands is a per-mode setting ([`ModePolicy`]); an unknown mode stops commanding.

use crate::sentence::{
    Ack, AckError, AckType, BatteryState, DataRequest, HeadingReference, Mode, Ojw, OmStart,
    OmStop, Osd, SafetyError, Sentence,
};

use super::settings::{HelmCommand, LinkConfig};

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

/// Whether `$OSI` mode `mode` shows a frontseat mission running, as PeRL reads the modes: `N`
/// and `P` (and `W`, a mission) run one, `S` has none; the manual and servo modes say nothing.
fn mission_running(mode: &Mode) -> Option<bool> {
    match mode {
        Mode::Normal | Mode::Park | Mode::Mission => Some(true),
        Mode::Stopped => Some(false),
        _ => None,
    }
}

/// A mission-control request waiting for its `$ACK`.
#[derive(Debug, Clone)]
struct Pending {
    sentence: Sentence,
    command: AckType,
    attempts: u32,
    /// None: until acknowledged.
    max_attempts: Option<u32>,
    interval_s: f64,
    /// When to send next (the first time, or again after silence or a refusal); for a
    /// request confirmed by mode, when the `$ACK`'s timeout is up and the mode is checked.
    next_send: f64,
    /// `$OMSTART`: never resent blindly; at each `$ACK` timeout the `$OSI` mode decides.
    confirm_by_mode: bool,
    /// `$ACK` timeouts passed (for a request confirmed by mode; bounded by `max_attempts`).
    rounds: u32,
    /// The mode of the last `$OSI` since the last send.
    mode_seen: Option<Mode>,
}

#[derive(Debug, Clone)]
struct Refusal {
    ack_type: AckType,
    error: AckError,
    /// (mode, safety error) of the last `$OSI` when the refusal came.
    frontseat: Option<(Mode, SafetyError)>,
}

fn is_bad_value(error: AckError) -> bool {
    matches!(
        error,
        AckError::BadOpos
            | AckError::BadOjw
            | AckError::BadOms
            | AckError::BadOmp
            | AckError::BadOpk
    )
}

/// The sans-IO frontseat link. Feed it connection changes, received sentences, commands and
/// time; take from it the sentences to send and the events.
#[derive(Debug)]
pub struct FrontseatLink {
    config: LinkConfig,
    osd: Osd,
    connected: bool,
    /// When the last `$C` or `$OSI` came (or the connect).
    last_data: f64,
    battery_fault: bool,
    leak: bool,
    declination_deg: Option<f64>,
    pending: Option<Pending>,
    next_poll: f64,
    held: Option<HelmCommand>,
    /// The held command changed and has not been sent yet.
    held_new: bool,
    last_command_sent: Option<f64>,
    frontseat: Option<(Mode, SafetyError)>,
    refusal: Option<Refusal>,
    state: LinkState,
    conditions: Vec<Condition>,
    transmits: Vec<Sentence>,
    events: Vec<LinkEvent>,
}

impl FrontseatLink {
    pub fn new(config: LinkConfig) -> Self {
        let osd = Osd {
            requests: config
                .osd_fields
                .iter()
                .map(|f| DataRequest::from_code(f))
                .collect(),
        };
        FrontseatLink {
            config,
            osd,
            connected: false,
            last_data: 0.0,
            battery_fault: false,
            leak: false,
            declination_deg: None,
            pending: None,
            next_poll: 0.0,
            held: None,
            held_new: false,
            last_command_sent: None,
            frontseat: None,
            refusal: None,
            state: LinkState::Connecting,
            conditions: vec![Condition::LinkDown],
            transmits: Vec::new(),
            events: Vec::new(),
        }
    }

    pub fn config(&self) -> &LinkConfig {
        &self.config
    }
    pub fn state(&self) -> LinkState {
        self.state
    }
    /// The conditions now active.
    pub fn conditions(&self) -> &[Condition] {
        &self.conditions
    }
    pub fn has(&self, condition: &Condition) -> bool {
        self.conditions.contains(condition)
    }
    /// The command held (whether or not it may be sent now).
    pub fn held(&self) -> Option<&HelmCommand> {
        self.held.as_ref()
    }
    /// Mode and safety error of the last `$OSI`.
    pub fn frontseat_status(&self) -> Option<&(Mode, SafetyError)> {
        self.frontseat.as_ref()
    }

    /// The transport is up: poll at once, restart the no-data clock, and wait for an `$OSI`
    /// (the mode may have changed while the link was down).
    pub fn on_connected(&mut self, now: f64) {
        self.connected = true;
        self.last_data = now;
        self.frontseat = None;
        if let Some(p) = &mut self.pending {
            // A start already sent may have taken: it waits for its timeout and the mode.
            if !(p.confirm_by_mode && p.attempts > 0) {
                p.next_send = now;
            }
        }
        self.next_poll = now;
        self.last_command_sent = None;
        self.update(now);
    }

    /// The transport is gone.
    pub fn on_disconnected(&mut self, now: f64) {
        self.connected = false;
        self.transmits.clear();
        self.update(now);
    }

    /// A valid sentence arrived.
    pub fn on_sentence(&mut self, now: f64, sentence: &Sentence) {
        match sentence {
            Sentence::Compass(_) => self.last_data = now,
            Sentence::Opi(opi) => {
                self.battery_fault = opi.state == BatteryState::Fault;
                self.leak = opi.leak;
            }
            Sentence::Osi(osi) => {
                self.last_data = now;
                if osi.declination_deg.is_some() {
                    self.declination_deg = osi.declination_deg;
                }
                if let Some(p) = &mut self.pending {
                    p.mode_seen = Some(osi.mode.clone());
                }
                let status = (osi.mode.clone(), osi.error.clone());
                if let Some(r) = &self.refusal {
                    if !is_bad_value(r.error) && r.frontseat.as_ref() != Some(&status) {
                        self.refusal = None;
                    }
                }
                self.frontseat = Some(status);
            }
            Sentence::Ack(ack) => {
                self.on_mission_ack(now, ack);
                self.on_ack(ack);
            }
            _ => {}
        }
        self.update(now);
    }

    fn on_mission_ack(&mut self, now: f64, ack: &Ack) {
        let Some(p) = &mut self.pending else { return };
        if ack.command != p.command || p.attempts == 0 {
            return;
        }
        let command = p.command;
        if ack.is_ok() {
            self.pending = None;
            self.mission_event(now, MissionEvent::Acknowledged { command });
            return;
        }
        let error = ack.error;
        let out_of_tries = p.max_attempts.is_some_and(|m| p.attempts >= m);
        let attempts = p.attempts;
        // A refused start is still checked by mode at its timeout; a stop is resent at once.
        if !p.confirm_by_mode {
            p.next_send = now.min(p.next_send);
        }
        self.mission_event(now, MissionEvent::Refused { command, error });
        if out_of_tries {
            self.pending = None;
            self.mission_event(now, MissionEvent::Failed { command, attempts });
        }
    }

    fn mission_event(&mut self, t: f64, event: MissionEvent) {
        self.events.push(LinkEvent::Mission { t, event });
    }

    fn request(
        &mut self,
        now: f64,
        sentence: Sentence,
        command: AckType,
        max: Option<u32>,
        interval_s: f64,
        confirm_by_mode: bool,
    ) {
        if let Some(p) = &self.pending {
            if p.command == AckType::OmStop && command != AckType::OmStop {
                self.mission_event(now, MissionEvent::Ignored { command });
                return;
            }
            if p.command == AckType::OmStop && command == AckType::OmStop {
                return;
            }
        }
        self.pending = Some(Pending {
            sentence,
            command,
            attempts: 0,
            max_attempts: max,
            interval_s,
            next_send: now,
            confirm_by_mode,
            rounds: 0,
            mode_seen: None,
        });
        self.update(now);
    }

    /// Start the frontseat's mission: `$OMSTART` once, then wait `omstart_ack_timeout_s` for its
    /// `$ACK`. A resend could restart a mission that took and only lost its `$ACK` (PeRL sends
    /// once), so at each timeout the `$OSI` since the send decides: a mission running is taken
    /// as the start done (`Running`); no mission (`S`) is sent again (`NotStarted`); no `$OSI`,
    /// or a mode that does not say, waits another timeout (`Unconfirmed`). At most
    /// `omstart_attempts` timeouts in all, then `Failed`. Reported as [`LinkEvent::Mission`].
    pub fn start_mission(&mut self, now: f64, start: OmStart) {
        let (max, interval) = (
            self.config.omstart_attempts.max(1),
            self.config.omstart_ack_timeout_s,
        );
        self.request(
            now,
            Sentence::OmStart(start),
            AckType::OmStart,
            Some(max),
            interval,
            true,
        );
    }

    /// Stop the frontseat's mission: release the helm and send `$OMSTOP,0` every
    /// `omstop_resend_s` until an ok `$ACK,1` comes (across reconnects), at most
    /// `omstop_attempts` times. Nothing replaces a pending stop. Reported as
    /// [`LinkEvent::Mission`] `Acknowledged { command: OmStop }` or `Failed`.
    pub fn stop_mission(&mut self, now: f64) {
        self.held = None;
        self.held_new = false;
        self.refusal = None;
        let (max, interval) = (
            self.config.omstop_attempts.max(1),
            self.config.omstop_resend_s,
        );
        self.request(
            now,
            Sentence::OmStop(OmStop { code: 0 }),
            AckType::OmStop,
            Some(max),
            interval,
            false,
        );
    }

    /// Jump to waypoint `waypoint`: `$OJW` once, `Failed` after `ojw_ack_timeout_s` of silence.
    pub fn jump_to_waypoint(&mut self, now: f64, waypoint: u32) {
        let interval = self.config.ojw_ack_timeout_s;
        self.request(
            now,
            Sentence::Ojw(Ojw { waypoint }),
            AckType::Ojw,
            Some(1),
            interval,
            false,
        );
    }

    /// The `$ACK` type of the mission-control request still waiting, if any.
    pub fn mission_pending(&self) -> Option<AckType> {
        self.pending.as_ref().map(|p| p.command)
    }

    fn poll_mission(&mut self, now: f64) {
        let Some(p) = &mut self.pending else { return };
        if now < p.next_send {
            return;
        }
        if p.confirm_by_mode && p.attempts > 0 {
            self.confirm_by_mode(now);
            return;
        }
        if p.max_attempts.is_some_and(|m| p.attempts >= m) {
            let (command, attempts) = (p.command, p.attempts);
            self.pending = None;
            self.mission_event(now, MissionEvent::Failed { command, attempts });
            return;
        }
        p.attempts += 1;
        p.next_send = now + p.interval_s;
        p.mode_seen = None;
        let (command, attempt) = (p.command, p.attempts);
        self.transmits.push(p.sentence.clone());
        self.mission_event(now, MissionEvent::Sent { command, attempt });
    }

    /// A start's `$ACK` timeout is up: the `$OSI` mode since the send decides (see
    /// [`Self::start_mission`]).
    fn confirm_by_mode(&mut self, now: f64) {
        let Some(p) = &mut self.pending else { return };
        p.rounds += 1;
        let (command, attempts, interval) = (p.command, p.attempts, p.interval_s);
        let max = p.max_attempts.unwrap_or(1);
        let mode = p.mode_seen.clone();
        let running = mode.as_ref().and_then(mission_running);
        let code = |m: &Mode| m.code().to_string();
        if running == Some(true) {
            let mode = mode.as_ref().map(code).unwrap_or_default();
            self.pending = None;
            self.mission_event(now, MissionEvent::Running { command, mode });
            return;
        }
        if p.rounds >= max {
            self.pending = None;
            self.mission_event(now, MissionEvent::Failed { command, attempts });
            return;
        }
        p.next_send = now + interval;
        if running == Some(false) {
            p.attempts += 1;
            p.mode_seen = None;
            let attempt = p.attempts;
            self.transmits.push(p.sentence.clone());
            let mode = mode.as_ref().map(code).unwrap_or_default();
            let not_started = MissionEvent::NotStarted {
                command,
                mode,
                attempt,
                max,
            };
            self.mission_event(now, not_started);
            self.mission_event(now, MissionEvent::Sent { command, attempt });
        } else {
            let unconfirmed = MissionEvent::Unconfirmed {
                command,
                mode: mode.as_ref().map(code),
                wait_s: interval,
            };
            self.mission_event(now, unconfirmed);
        }
    }

    fn on_ack(&mut self, ack: &Ack) {
        let Some(held) = &self.held else { return };
        // Only an answer to a command we sent counts against it.
        if ack.is_ok() || ack.command != held.ack_type() || self.held_new || self.refusal.is_some()
        {
            return;
        }
        self.refusal = Some(Refusal {
            ack_type: ack.command,
            error: ack.error,
            frontseat: self.frontseat.clone(),
        });
    }

    /// Hold a command: sent now (or after `min_command_interval_s`) and re-sent until changed.
    /// Giving the same command again changes nothing (a refused one stays refused).
    pub fn hold(&mut self, now: f64, command: HelmCommand) {
        if self.held == Some(command) {
            return;
        }
        self.held = Some(command);
        self.held_new = true;
        self.refusal = None;
        self.update(now);
    }

    /// Stop commanding: nothing more is sent; the frontseat's override lapses on its timeout.
    pub fn release(&mut self, now: f64) {
        self.held = None;
        self.held_new = false;
        self.refusal = None;
        self.update(now);
    }

    /// Advance time: raise time-driven conditions and queue what is due to be sent.
    pub fn poll(&mut self, now: f64) {
        self.update(now);
        if !self.connected {
            return;
        }
        if now >= self.next_poll {
            self.transmits.push(Sentence::Osd(self.osd.clone()));
            self.next_poll += self.config.poll_period_s;
            if self.next_poll <= now {
                self.next_poll = now + self.config.poll_period_s;
            }
        }
        self.poll_mission(now);
        if let Some(due) = self.command_due() {
            if now >= due {
                let sentence = self
                    .held
                    .and_then(|h| h.sentence_for(&self.config, self.declination_deg));
                if let Some(sentence) = sentence {
                    self.transmits.push(sentence);
                    self.last_command_sent = Some(now);
                    self.held_new = false;
                }
            }
        }
    }

    /// When `poll` should next be called (None while disconnected).
    pub fn next_deadline(&self) -> Option<f64> {
        if !self.connected {
            return None;
        }
        let mut t = self.next_poll;
        if !self.has(&Condition::NoData) {
            // just past the limit: the condition needs strictly more than it
            t = t.min(self.last_data + self.config.no_data_timeout_s + 1e-3);
        }
        if let Some(p) = &self.pending {
            t = t.min(p.next_send);
        }
        if let Some(due) = self.command_due() {
            t = t.min(due);
        }
        Some(t)
    }

    /// Sentences to send, in order.
    pub fn take_transmits(&mut self) -> Vec<Sentence> {
        std::mem::take(&mut self.transmits)
    }

    /// Events since the last call, in order.
    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }

    /// Whether the held command may be sent now: connected, an `$OSI` seen, its mode accepts
    /// commands, and no blocking condition (a battery fault or a leak alone does not block: the
    /// executive's policy decides).
    pub fn may_command(&self) -> bool {
        self.held.is_some()
            && self.connected
            && self.mode_accepts()
            && self.conditions.iter().all(|c| match c {
                Condition::Parked | Condition::Stopped => true, // by the mode policy
                Condition::BatteryFault | Condition::Leak => true,
                _ => false,
            })
    }

    /// The last `$OSI`'s mode accepts commands (false before the first).
    fn mode_accepts(&self) -> bool {
        self.frontseat
            .as_ref()
            .is_some_and(|(mode, _)| self.config.mode_accepts_commands.accepts(mode))
    }

    fn command_due(&self) -> Option<f64> {
        let held = self.held.as_ref()?;
        if !self.may_command() {
            return None;
        }
        let min = self.config.min_command_interval_s;
        Some(match self.last_command_sent {
            None => f64::NEG_INFINITY,
            Some(sent) if self.held_new => sent + min,
            Some(sent) => {
                let resend = (f64::from(held.timeout_s()) * self.config.resend_fraction).max(min);
                sent + resend
            }
        })
    }

    fn active_conditions(&self, now: f64) -> Vec<Condition> {
        let mut c = Vec::new();
        if !self.connected {
            c.push(Condition::LinkDown);
        } else {
            if now - self.last_data > self.config.no_data_timeout_s {
                c.push(Condition::NoData);
            }
            if self.frontseat.is_none() {
                c.push(Condition::NoStatus);
            }
        }
        if self.battery_fault {
            c.push(Condition::BatteryFault);
        }
        if self.leak {
            c.push(Condition::Leak);
        }
        if matches!(self.held, Some(HelmCommand::Course(_)))
            && self.config.oms_heading_reference == HeadingReference::True
            && self.declination_deg.is_none()
        {
            c.push(Condition::DeclinationUnknown);
        }
        if let Some((mode, error)) = &self.frontseat {
            match mode {
                Mode::Park => c.push(Condition::Parked),
                Mode::Stopped => c.push(Condition::Stopped),
                Mode::Unknown(raw) => c.push(Condition::UnknownMode { raw: raw.clone() }),
                _ => {}
            }
            if !error.is_none() {
                c.push(Condition::SafetyError(error.clone()));
            }
        }
        if let Some(r) = &self.refusal {
            c.push(Condition::CommandRefused {
                command: r.ack_type,
                error: r.error,
            });
        }
        c
    }

    fn derive_state(&self) -> LinkState {
        let has = |c: &Condition| self.conditions.contains(c);
        if !self.connected {
            LinkState::Connecting
        } else if has(&Condition::NoData) {
            LinkState::Error
        } else if (self.frontseat.is_some() && !self.mode_accepts())
            || self.conditions.iter().any(|c| {
                matches!(
                    c,
                    Condition::SafetyError(_) | Condition::CommandRefused { .. }
                )
            })
        {
            LinkState::FrontseatInControl
        } else if self.may_command() {
            LinkState::Commanding
        } else {
            LinkState::Listening
        }
    }

    fn update(&mut self, now: f64) {
        let after = self.active_conditions(now);
        for c in &self.conditions {
            if !after.contains(c) {
                self.events.push(LinkEvent::ConditionCleared {
                    t: now,
                    condition: c.clone(),
                });
            }
        }
        for c in &after {
            if !self.conditions.contains(c) {
                self.events.push(LinkEvent::ConditionRaised {
                    t: now,
                    condition: c.clone(),
                });
            }
        }
        self.conditions = after;
        let state = self.derive_state();
        if state != self.state {
            self.events.push(LinkEvent::StateChanged {
                t: now,
                from: self.state,
                to: state,
            });
            self.state = state;
        }
    }
}
