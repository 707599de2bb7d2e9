//! The bench check's steps as a sans-IO state machine: fed the frontseat's bytes, the time and
//! the operator's go-ahead; it says what to send, what to tell the operator and what to record,
//! and ends with a [`Report`] naming the behaviour profile the vehicle's answers match.
//!
//! It reads no clock and moves no bytes: `handle_bytes`, `handle_timeout` and `proceed` take
//! `now` (seconds of the vehicle's time since the session began, in order); after each the
//! caller drains `poll_output` and sleeps until `poll_timeout`. One step runs at a time, each
//! a fixed script of sends on its own offsets, so every step and the whole session are bounded
//! in time: [`BenchPlan::longest_session_s`].

mod judge;
mod plan;
mod report;

use std::collections::VecDeque;

use bytes::BytesMut;
use drivers::codec::SentenceCodec;
use drivers::sentence::{frame, Ack, AckType, Mode, Osi, Sentence};
use plan::{Action, STEPS};
use uvc_sim::{CommandLapse, RepeatedStart};

pub use plan::{BenchPlan, StepKind, POLL_OSD};
pub use report::{Answer, Report, StepReport};

/// What came from the frontseat, when.
#[derive(Debug, Clone, PartialEq)]
enum Seen {
    Ack(Ack),
    Osi(Osi),
    Compass,
    Gps,
    Power,
}

/// What the caller must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Write these bytes to the frontseat.
    Send(Vec<u8>),
    /// Tell the operator (a step's title and what to watch, an observation).
    Say(String),
    /// Wait for the operator's go-ahead, then call [`BenchSession::proceed`].
    AwaitOperator,
    /// Record these bytes, as they went out or came in.
    Bytes { outgoing: bool, bytes: Vec<u8> },
    /// Record this event: its kind ("step_started", "step_observed") and its text.
    Event(&'static str, String),
    /// The session is over.
    Done(Report),
}

enum Phase {
    /// Step `index` announced; waiting for the operator.
    Waiting,
    /// Step `index` running since `started`.
    Running {
        started: f64,
        next_action: usize,
        next_poll: f64,
    },
    Done,
}

/// The session.
pub struct BenchSession {
    plan: BenchPlan,
    index: usize,
    phase: Phase,
    codec: SentenceCodec,
    rx: BytesMut,
    /// This step's arrivals, with their times (s from the step's start).
    seen: Vec<(f64, Seen)>,
    sent: Vec<String>,
    /// The last `$OSI` before a `MarkThenSend` (and its time from the step's start).
    mark: Option<(f64, Option<Osi>)>,
    last_osi: Option<Osi>,
    last_heading_deg: Option<f64>,
    out: VecDeque<Output>,
    steps: Vec<StepReport>,
    /// Per `$OSD` variant step: which data answered (C, G, S, P).
    osd_answers: Vec<(StepKind, [bool; 4])>,
    command_lapse: Answer<CommandLapse>,
    repeated_omstart: Answer<RepeatedStart>,
    stopped: bool,
}

impl BenchSession {
    /// A session about to announce its first step at `now`.
    pub fn new(plan: BenchPlan, now: f64) -> BenchSession {
        let mut s = BenchSession {
            plan,
            index: 0,
            phase: Phase::Waiting,
            codec: SentenceCodec::new(),
            rx: BytesMut::new(),
            seen: Vec::new(),
            sent: Vec::new(),
            mark: None,
            last_osi: None,
            last_heading_deg: None,
            out: VecDeque::new(),
            steps: Vec::new(),
            osd_answers: Vec::new(),
            command_lapse: Err("not asked".into()),
            repeated_omstart: Err("not asked".into()),
            stopped: false,
        };
        s.announce(now);
        s
    }

    fn step(&self) -> StepKind {
        STEPS[self.index]
    }

    fn announce(&mut self, now: f64) {
        let kind = self.step();
        self.out.push_back(Output::Say(format!(
            "step {} of {}: {}\n  watch: {}",
            self.index + 1,
            STEPS.len(),
            kind.title(),
            kind.watch(&self.plan)
        )));
        self.out.push_back(Output::Event(
            "step_started",
            format!("step {}: {}", self.index + 1, kind.title()),
        ));
        // the last stop is not a question: it goes at once
        if self.plan.interactive && kind != StepKind::FinalStop {
            self.out.push_back(Output::AwaitOperator);
        } else {
            self.proceed(now);
        }
    }

    /// The operator said go (or `--yes`): the announced step starts at `now`.
    pub fn proceed(&mut self, now: f64) {
        if !matches!(self.phase, Phase::Waiting) {
            return;
        }
        self.seen.clear();
        self.sent.clear();
        self.mark = None;
        self.phase = Phase::Running {
            started: now,
            next_action: 0,
            next_poll: now,
        };
        self.handle_timeout(now);
    }

    /// When to call [`BenchSession::handle_timeout`] next (none: waiting or done).
    pub fn poll_timeout(&self) -> Option<f64> {
        let Phase::Running {
            started,
            next_action,
            next_poll,
        } = self.phase
        else {
            return None;
        };
        let script = self.plan.script(self.step());
        let mut t = started + script.end_s;
        if let Some((at, _)) = script.actions.get(next_action) {
            t = t.min(started + at);
        }
        if script.polls {
            t = t.min(next_poll);
        }
        Some(t)
    }

    #[must_use]
    pub fn poll_output(&mut self) -> Option<Output> {
        self.out.pop_front()
    }

    fn send(&mut self, body: &str, counted: bool) {
        let line = frame(body);
        self.out.push_back(Output::Bytes {
            outgoing: true,
            bytes: line.as_bytes().to_vec(),
        });
        self.out.push_back(Output::Send(line.into_bytes()));
        if counted {
            self.sent.push(body.to_string());
        }
    }

    /// Bytes from the frontseat at `now`.
    pub fn handle_bytes(&mut self, now: f64, bytes: &[u8]) {
        self.out.push_back(Output::Bytes {
            outgoing: false,
            bytes: bytes.to_vec(),
        });
        self.rx.extend_from_slice(bytes);
        let started = match self.phase {
            Phase::Running { started, .. } => Some(started),
            _ => None,
        };
        // bounded: each item takes at least one byte off the buffer
        while let Some(decoded) = self.codec.decode_item(&mut self.rx) {
            let Ok(sentence) = decoded.result else {
                continue;
            };
            let seen = match sentence {
                Sentence::Ack(a) => Seen::Ack(a),
                Sentence::Osi(o) => {
                    self.last_osi = Some(o.clone());
                    Seen::Osi(o)
                }
                Sentence::Compass(c) => {
                    self.last_heading_deg = Some(c.heading_deg);
                    Seen::Compass
                }
                Sentence::Gprmc(_) => Seen::Gps,
                Sentence::Opi(_) => Seen::Power,
                _ => continue,
            };
            if let Some(started) = started {
                self.seen.push((now - started, seen));
            }
        }
        self.handle_timeout(now);
    }

    /// Time has come to `now`: sends what is due, ends the step when its time is up.
    pub fn handle_timeout(&mut self, now: f64) {
        let Phase::Running {
            started,
            mut next_action,
            mut next_poll,
        } = self.phase
        else {
            return;
        };
        let script = self.plan.script(self.step());
        let t = now - started;
        while let Some((at, action)) = script.actions.get(next_action) {
            if *at > t + 1e-9 {
                break;
            }
            next_action += 1;
            self.act(t, action);
        }
        if script.polls && now + 1e-9 >= next_poll {
            self.send(POLL_OSD, false);
            // the next poll a whole period on, however late this one was
            while next_poll <= now + 1e-9 {
                next_poll += self.plan.poll_s;
            }
        }
        let stop_acked = matches!(self.step(), StepKind::Stop | StepKind::FinalStop)
            && self
                .acked(AckType::OmStop)
                .is_some_and(|at| t >= at + self.plan.poll_s);
        if t + 1e-9 >= script.end_s || stop_acked {
            self.finish_step(now);
        } else {
            self.phase = Phase::Running {
                started,
                next_action,
                next_poll,
            };
        }
    }

    fn act(&mut self, t: f64, action: &Action) {
        match action {
            Action::Send(body) => self.send(body, true),
            Action::StartIfStopped => {
                if self
                    .last_osi
                    .as_ref()
                    .is_some_and(|o| o.mode == Mode::Stopped)
                {
                    let body = self.plan.omstart();
                    self.send(&body, true);
                }
            }
            Action::MarkThenSend(body) => {
                self.mark = Some((t, self.last_osi.clone()));
                self.send(body, true);
            }
            Action::SendUnlessAcked(body, ack_type) => {
                if self.acked(*ack_type).is_none() {
                    self.send(body, true);
                }
            }
            Action::SendOmsDepthZero => {
                let heading = self.last_heading_deg.unwrap_or(0.0).rem_euclid(360.0);
                let body = format!(
                    "OMS,{:.1},0.0,10.0,0.0,5",
                    (heading * 10.0).round() / 10.0 % 360.0
                );
                self.send(&body, true);
            }
        }
    }

    /// When (s from the step's start) an ok `$ACK` of `ack_type` came in this step.
    fn acked(&self, ack_type: AckType) -> Option<f64> {
        self.seen.iter().find_map(|(t, s)| match s {
            Seen::Ack(a) if a.command == ack_type && a.is_ok() => Some(*t),
            _ => None,
        })
    }

    fn finish_step(&mut self, now: f64) {
        let kind = self.step();
        let observed = self.observe(kind);
        for line in &observed {
            self.out.push_back(Output::Say(format!("  saw {line}")));
            self.out
                .push_back(Output::Event("step_observed", line.clone()));
        }
        self.steps.push(StepReport {
            title: kind.title(),
            sent: std::mem::take(&mut self.sent),
            observed,
        });
        self.index += 1;
        if self.index == STEPS.len() {
            self.phase = Phase::Done;
            let report = self.report();
            self.out.push_back(Output::Done(report));
        } else {
            self.phase = Phase::Waiting;
            self.announce(now);
        }
    }

    fn report(&self) -> Report {
        Report {
            steps: self.steps.clone(),
            command_lapse: self.command_lapse.clone(),
            repeated_omstart: self.repeated_omstart.clone(),
            osd_letters: self.judge_osd(),
            stopped: self.stopped,
        }
    }
}

#[cfg(test)]
mod tests;
