//! The mission-control requests: `$OMSTART` confirmed by mode, `$OMSTOP` until acknowledged,
//! `$OJW`, and their events.

use crate::sentence::{Ack, AckType, Mode, Ojw, OmStart, OmStop, Sentence};

use super::{FrontseatLink, LinkEvent, MissionEvent, Pending};

/// Whether `$OSI` mode `mode` shows a frontseat mission running, as PeRL reads the modes: `N`
/// and `P` (and `W`, a mission) run one, `S` has none; the manual and servo modes say nothing.
fn mission_running(mode: &Mode) -> Option<bool> {
    match mode {
        Mode::Normal | Mode::Park | Mode::Mission => Some(true),
        Mode::Stopped => Some(false),
        _ => None,
    }
}

impl FrontseatLink {
    pub(super) fn on_mission_ack(&mut self, now: f64, ack: &Ack) {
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

    pub(super) fn mission_event(&mut self, t: f64, event: MissionEvent) {
        self.events.push(LinkEvent::Mission { t, event });
    }

    pub(super) fn request(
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

    pub(super) fn poll_mission(&mut self, now: f64) {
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
    pub(super) fn confirm_by_mode(&mut self, now: f64) {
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
}
