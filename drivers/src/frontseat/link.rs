//! The frontseat link's sans-IO state machine: what to send and when (the `$OSD` poll, re-sending
//! the held `$OMP`/`$OMS` before its timeout lapses, never re-sending a refused command), the
//! link's state and its named conditions. Time is an argument (f64 seconds); no IO here.

use crate::sentence::{
    Ack, AckError, AckType, DataRequest, Mode, Omp, Oms, Osd, SafetyError, Sentence,
};

/// Settings of the link state machine.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// `$OSD` poll period (s).
    pub poll_period_s: f64,
    /// The letters asked for in each `$OSD`.
    pub osd_fields: Vec<String>,
    /// No valid sentence for longer than this raises `NoData` and stops commanding (s).
    pub no_data_timeout_s: f64,
    /// A held command is re-sent after this fraction of its own timeout.
    pub resend_fraction: f64,
    /// Commands are never sent closer together than this (s); a new command waits for it.
    pub min_command_interval_s: f64,
    /// Whether commands are sent while the vehicle reports `P` (park). The protocol page says
    /// park means the frontseat is in control, so the default is no (unconfirmed: a setting).
    pub command_while_parked: bool,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            poll_period_s: 1.0,
            osd_fields: ["C", "G", "Y", "S", "D"].map(String::from).to_vec(),
            no_data_timeout_s: 10.0,
            resend_fraction: 0.5,
            min_command_interval_s: 0.2,
            command_while_parked: false,
        }
    }
}

/// A helm command the backseat holds (re-sends) until it gives another or releases.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum HelmCommand {
    /// `$OMP`: raw fins and motor.
    Primitive(Omp),
    /// `$OMS`: heading, depth and speed for the UVC's own autopilot.
    Servo(Oms),
}

impl HelmCommand {
    /// The `$ACK` type that answers this command.
    pub fn ack_type(&self) -> AckType {
        match self {
            HelmCommand::Primitive(_) => AckType::Omp,
            HelmCommand::Servo(_) => AckType::Oms,
        }
    }
    pub fn timeout_s(&self) -> u32 {
        match self {
            HelmCommand::Primitive(c) => c.timeout_s,
            HelmCommand::Servo(c) => c.timeout_s,
        }
    }
    pub fn sentence(&self) -> Sentence {
        match self {
            HelmCommand::Primitive(c) => Sentence::Omp(*c),
            HelmCommand::Servo(c) => Sentence::Oms(*c),
        }
    }
}

/// The link's state, derived from connection, conditions and the held command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum LinkState {
    /// No transport (link down).
    Connecting,
    /// Connected, data flowing, no command held: we only listen (and poll).
    Listening,
    /// Connected, data flowing, a command held and being sent.
    Commanding,
    /// The frontseat has control: parked, stopped, a safety error, or our command refused.
    FrontseatInControl,
    /// Connected but no data for too long (`NoData`).
    Error,
}

/// A named condition; each is raised by its cause and clears itself when the cause clears.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Condition {
    /// No transport. Clears on connect.
    LinkDown,
    /// No valid sentence for longer than `no_data_timeout_s`. Clears on the next valid sentence.
    NoData,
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
    last_rx: f64,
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
            last_rx: 0.0,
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

    /// The transport is up: poll at once, restart the no-data clock.
    pub fn on_connected(&mut self, now: f64) {
        self.connected = true;
        self.last_rx = now;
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
        self.last_rx = now;
        match sentence {
            Sentence::Osi(osi) => {
                let status = (osi.mode.clone(), osi.error.clone());
                if let Some(r) = &self.refusal {
                    if !is_bad_value(r.error) && r.frontseat.as_ref() != Some(&status) {
                        self.refusal = None;
                    }
                }
                self.frontseat = Some(status);
            }
            Sentence::Ack(ack) => self.on_ack(ack),
            _ => {}
        }
        self.update(now);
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
        if let Some(due) = self.command_due() {
            if now >= due {
                if let Some(held) = self.held {
                    self.transmits.push(held.sentence());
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
            t = t.min(self.last_rx + self.config.no_data_timeout_s + 1e-3);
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

    /// Whether the held command may be sent now (nothing blocks it).
    pub fn may_command(&self) -> bool {
        self.held.is_some()
            && self.connected
            && self.conditions.iter().all(|c| match c {
                Condition::Parked => self.config.command_while_parked,
                _ => false,
            })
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
        } else if now - self.last_rx > self.config.no_data_timeout_s {
            c.push(Condition::NoData);
        }
        if let Some((mode, error)) = &self.frontseat {
            match mode {
                Mode::Park => c.push(Condition::Parked),
                Mode::Stopped => c.push(Condition::Stopped),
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
        } else if self.conditions.iter().any(|c| match c {
            Condition::Parked => !self.config.command_while_parked || self.held.is_none(),
            Condition::Stopped | Condition::SafetyError(_) | Condition::CommandRefused { .. } => {
                true
            }
            _ => false,
        }) {
            LinkState::FrontseatInControl
        } else if self.held.is_some() {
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
