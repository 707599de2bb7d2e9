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
    Ack, AckError, AckType, BatteryState, DataRequest, HeadingReference, Mode, Osd, SafetyError,
    Sentence,
};

use super::settings::{HelmCommand, LinkConfig};

mod events;
mod mission;

pub use self::events::{Condition, LinkEvent, LinkState, MissionEvent};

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
