//! The bench check's steps as a sans-IO state machine: fed the frontseat's bytes, the time and
//! the operator's go-ahead; it says what to send, what to tell the operator and what to record,
//! and ends with a [`Report`] naming the behaviour profile the vehicle's answers match.
//!
//! It reads no clock and moves no bytes: `handle_bytes`, `handle_timeout` and `proceed` take
//! `now` (seconds of the vehicle's time since the session began, in order); after each the
//! caller drains `poll_output` and sleeps until `poll_timeout`. One step runs at a time, each
//! a fixed script of sends on its own offsets, so every step and the whole session are bounded
//! in time: [`BenchPlan::longest_session_s`].

use std::collections::VecDeque;

use bytes::BytesMut;
use drivers::codec::SentenceCodec;
use drivers::sentence::{frame, Ack, AckType, Actuators, Mode, Omp, Osi, Sentence};
use uvc_sim::{BehaviourProfile, CommandLapse, OsdLetters, RepeatedStart};

/// The `$OSD` the session polls with between steps: Goby's layout, asking for everything.
pub const POLL_OSD: &str = "OSD,G,C,S,P,,,";

/// How the session runs: what it sends and how long it waits.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchPlan {
    /// The mission file `$OMSTART` starts (it must be on the UVC).
    pub mission: String,
    /// Seconds between `$OSD` polls during a step.
    pub poll_s: f64,
    /// Seconds a step waits for the answers to what it sent.
    pub answer_wait_s: f64,
    /// The small `$OMP`'s timeout (s): the command timeout the lapse step lets run out.
    pub lapse_timeout_s: u32,
    /// Seconds watched after that timeout before the lapse is judged.
    pub lapse_margin_s: f64,
    /// The timeout (s) of the `$OMP` that is live while the repeated `$OMSTART` goes out.
    pub live_timeout_s: u32,
    /// The small `$OMP`'s motor byte (0x80 is neutral).
    pub small_motor: u8,
    /// `$OMSTOP` is sent this often until acknowledged ...
    pub omstop_resend_s: f64,
    /// ... at most this many times.
    pub omstop_attempts: u32,
    /// Wait for the operator before each step (else go on at once: `--yes`).
    pub interactive: bool,
}

impl BenchPlan {
    /// The defaults for `mission`: 1 s polls, 3 s answers, a 3 s lapse watched 4 s more, a
    /// motor byte 16 above neutral.
    pub fn new(mission: &str) -> BenchPlan {
        BenchPlan {
            mission: mission.to_string(),
            poll_s: 1.0,
            answer_wait_s: 3.0,
            lapse_timeout_s: 3,
            lapse_margin_s: 4.0,
            live_timeout_s: 30,
            small_motor: 0x90,
            omstop_resend_s: 2.0,
            omstop_attempts: 5,
            interactive: true,
        }
    }

    /// Checks the numbers (each error names its value and its bound).
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("poll_s", self.poll_s),
            ("answer_wait_s", self.answer_wait_s),
            ("lapse_margin_s", self.lapse_margin_s),
            ("omstop_resend_s", self.omstop_resend_s),
        ];
        for (key, value) in positive {
            if !(value.is_finite() && value > 0.0 && value <= 60.0) {
                return Err(format!("{key} = {value} must be in (0, 60] s"));
            }
        }
        if !(1..=120).contains(&self.lapse_timeout_s) || !(1..=120).contains(&self.live_timeout_s) {
            return Err(format!(
                "the $OMP timeouts must be in 1..=120 s (the UVC's range): lapse {} s, live {} s",
                self.lapse_timeout_s, self.live_timeout_s
            ));
        }
        if self.small_motor == Actuators::NEUTRAL_BYTE {
            return Err(format!(
                "the small $OMP's motor byte {:#04X} is neutral: a lapse could not be told from a hold",
                self.small_motor
            ));
        }
        if !(1..=20).contains(&self.omstop_attempts) {
            return Err(format!(
                "omstop_attempts = {} must be in 1..=20",
                self.omstop_attempts
            ));
        }
        if self.mission.is_empty() || self.mission.contains([',', '*', '$', '\r', '\n']) {
            return Err(format!(
                "mission {:?} must be a file name without ',', '*' or '$'",
                self.mission
            ));
        }
        Ok(())
    }

    /// The longest the session can run (s of vehicle time, operator waits not counted).
    pub fn longest_session_s(&self) -> f64 {
        STEPS.iter().map(|s| self.script(*s).end_s).sum()
    }

    /// An `$OMP` body as the executive's codec writes it: fins neutral, `motor`.
    fn omp(&self, motor: u8, timeout_s: u32) -> String {
        let a = Actuators {
            motor,
            ..Actuators::NEUTRAL
        };
        Sentence::Omp(Omp::from_actuators(a, timeout_s)).body()
    }

    fn omstart(&self) -> String {
        // ignore GPS and sounder and pressure calibration: on the bench there are none
        format!("OMSTART,1,1,1,0,{}", self.mission)
    }

    fn omstop_sends(&self) -> Vec<(f64, Action)> {
        (0..self.omstop_attempts)
            .map(|i| {
                (
                    f64::from(i) * self.omstop_resend_s,
                    Action::SendUnlessAcked("OMSTOP,0".into(), AckType::OmStop),
                )
            })
            .collect()
    }

    /// What step `kind` sends, when (s from its start), and how long it lasts.
    fn script(&self, kind: StepKind) -> Script {
        let wait = self.answer_wait_s;
        let poll = self.poll_s;
        let (actions, end_s, polls) = match kind {
            StepKind::OsdGoby => (vec![(0.0, Action::Send(POLL_OSD.into()))], wait, false),
            StepKind::OsdSingleS => (vec![(0.0, Action::Send("OSD,S".into()))], wait, false),
            StepKind::OsdSingleC => (vec![(0.0, Action::Send("OSD,C".into()))], wait, false),
            StepKind::OsdStateInPlace => (vec![(0.0, Action::Send("OSD,,,S".into()))], wait, false),
            StepKind::Start => (
                vec![(0.0, Action::Send(self.omstart()))],
                wait + 2.0 * poll,
                true,
            ),
            StepKind::OmpNeutral => (
                vec![(0.0, Action::Send(self.omp(Actuators::NEUTRAL_BYTE, 10)))],
                wait,
                true,
            ),
            StepKind::OmpSmallThenLapse => (
                vec![(
                    0.0,
                    Action::Send(self.omp(self.small_motor, self.lapse_timeout_s)),
                )],
                f64::from(self.lapse_timeout_s) + self.lapse_margin_s,
                true,
            ),
            StepKind::RepeatedStart => {
                let live_at = wait;
                let repeat_at = live_at + wait;
                (
                    vec![
                        (0.0, Action::StartIfStopped),
                        (
                            live_at,
                            Action::Send(self.omp(self.small_motor, self.live_timeout_s)),
                        ),
                        (repeat_at, Action::MarkThenSend(self.omstart())),
                    ],
                    repeat_at + wait + poll,
                    true,
                )
            }
            StepKind::OmsDepthZero | StepKind::OmsAfterStop => {
                (vec![(0.0, Action::SendOmsDepthZero)], wait, true)
            }
            StepKind::Stop | StepKind::FinalStop => (
                self.omstop_sends(),
                f64::from(self.omstop_attempts) * self.omstop_resend_s,
                true,
            ),
        };
        Script {
            actions,
            end_s,
            polls,
        }
    }
}

/// One step of the session, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepKind {
    OsdGoby,
    OsdSingleS,
    OsdSingleC,
    OsdStateInPlace,
    Start,
    OmpNeutral,
    OmpSmallThenLapse,
    RepeatedStart,
    OmsDepthZero,
    Stop,
    OmsAfterStop,
    /// Not a question: the vehicle is left stopped, whatever came before.
    FinalStop,
}

const STEPS: [StepKind; 12] = [
    StepKind::OsdGoby,
    StepKind::OsdSingleS,
    StepKind::OsdSingleC,
    StepKind::OsdStateInPlace,
    StepKind::Start,
    StepKind::OmpNeutral,
    StepKind::OmpSmallThenLapse,
    StepKind::RepeatedStart,
    StepKind::OmsDepthZero,
    StepKind::Stop,
    StepKind::OmsAfterStop,
    StepKind::FinalStop,
];

impl StepKind {
    pub fn title(self) -> &'static str {
        match self {
            StepKind::OsdGoby => "$OSD,G,C,S,P,,, (Goby's request)",
            StepKind::OsdSingleS => "$OSD,S (one letter, state)",
            StepKind::OsdSingleC => "$OSD,C (one letter, compass)",
            StepKind::OsdStateInPlace => "$OSD,,,S (state in its place)",
            StepKind::Start => "$OMSTART (once)",
            StepKind::OmpNeutral => "a neutral $OMP",
            StepKind::OmpSmallThenLapse => "a small $OMP, then its command timeout lapses",
            StepKind::RepeatedStart => "a repeated $OMSTART while an $OMP is live",
            StepKind::OmsDepthZero => "$OMS at depth 0, speed 0",
            StepKind::Stop => "$OMSTOP",
            StepKind::OmsAfterStop => "$OMS at depth 0 after the stop",
            StepKind::FinalStop => "$OMSTOP to leave the vehicle stopped",
        }
    }

    /// What the operator should watch (printed before the step).
    pub fn watch(self, plan: &BenchPlan) -> String {
        match self {
            StepKind::OsdGoby => "Nothing moves. The frontseat should answer with $C, $GPRMC, $OSI, $OPI and $ACK,8. Note the mode the UVC's screen shows.".into(),
            StepKind::OsdSingleS => "Nothing moves. Which one sentence answers tells whether the UVC reads $OSD letters by name ($OSI) or by position ($GPRMC).".into(),
            StepKind::OsdSingleC => "Nothing moves. A second reading of the same question: $C by name, $GPRMC by position.".into(),
            StepKind::OsdStateInPlace => "Nothing moves. State asked in its Goby position: $OSI either way.".into(),
            StepKind::Start => format!("The UVC should start mission {:?} and show it running (N or P). Props must be clear of the water and of hands.", plan.mission),
            StepKind::OmpNeutral => "Fins to centre, motor off: nothing should turn. The mode should show M (manual override).".into(),
            StepKind::OmpSmallThenLapse => format!("THE PROP TURNS SLOWLY (motor byte {:#04X}) for {} s, then the command timeout lapses and nothing is resent. Watch what the motor does {} s later: stops (park), keeps turning (hold), or the mission ends (stop).", plan.small_motor, plan.lapse_timeout_s, plan.lapse_margin_s),
            StepKind::RepeatedStart => format!("The prop turns slowly again ({} s timeout), then $OMSTART is sent a second time. Watch whether the mission restarts (override dropped, the prop stops, the mission timer resets) or nothing changes.", plan.live_timeout_s),
            StepKind::OmsDepthZero => "Manual servo at the surface, speed 0: the fins may move to hold the present heading; the prop should not turn. The mode should show A.".into(),
            StepKind::Stop => "The mission stops: mode S, fins centred, prop off.".into(),
            StepKind::OmsAfterStop => "With no mission running the UVC should refuse this $OMS (error 45). Nothing should move.".into(),
            StepKind::FinalStop => "The vehicle is left stopped.".into(),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Action {
    Send(String),
    /// `$OMSTART` if the last `$OSI` showed no mission running (`S`).
    StartIfStopped,
    /// Notes the last `$OSI` before it, then sends.
    MarkThenSend(String),
    /// `$OMSTOP` unless an ok `$ACK` of this type came in this step.
    SendUnlessAcked(String, AckType),
    /// `$OMS,<the last compass heading>,0.0,10.0,0.0,5`.
    SendOmsDepthZero,
}

#[derive(Debug, Clone, PartialEq)]
struct Script {
    actions: Vec<(f64, Action)>,
    end_s: f64,
    polls: bool,
}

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
    /// Record this event text.
    Event(String),
    /// The session is over.
    Done(Report),
}

/// What one step showed.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub title: &'static str,
    /// The lines sent (without `$`, `*hh` and line end), polls left out.
    pub sent: Vec<String>,
    pub observed: Vec<String>,
}

/// One open point's answer, or why it could not be told.
pub type Answer<T> = Result<T, String>;

/// The session's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub steps: Vec<StepReport>,
    pub command_lapse: Answer<CommandLapse>,
    pub repeated_omstart: Answer<RepeatedStart>,
    pub osd_letters: Answer<OsdLetters>,
    /// Whether the last `$OMSTOP` was acknowledged.
    pub stopped: bool,
}

impl Report {
    /// The profile the answers make, when every point was told.
    pub fn profile(&self) -> Option<BehaviourProfile> {
        Some(BehaviourProfile {
            command_lapse: *self.command_lapse.as_ref().ok()?,
            repeated_omstart: *self.repeated_omstart.as_ref().ok()?,
            osd_letters: *self.osd_letters.as_ref().ok()?,
        })
    }

    /// The report for people: each step, then each answer and the profile.
    pub fn text(&self) -> String {
        let mut t = String::from("bench check report\n");
        for (i, s) in self.steps.iter().enumerate() {
            t.push_str(&format!("step {}: {}\n", i + 1, s.title));
            for line in &s.sent {
                t.push_str(&format!("  sent ${line}\n"));
            }
            for line in &s.observed {
                t.push_str(&format!("  saw  {line}\n"));
            }
        }
        fn answer<T: Copy>(a: &Answer<T>, word: fn(T) -> &'static str) -> String {
            match a {
                Ok(v) => word(*v).to_string(),
                Err(why) => format!("undetermined ({why})"),
            }
        }
        t.push_str(&format!(
            "command timeout lapse: {}\n",
            answer(&self.command_lapse, CommandLapse::word)
        ));
        t.push_str(&format!(
            "repeated $OMSTART: {}\n",
            answer(&self.repeated_omstart, RepeatedStart::word)
        ));
        t.push_str(&format!(
            "$OSD letters: {}\n",
            answer(&self.osd_letters, OsdLetters::word)
        ));
        match self.profile() {
            Some(p) => t.push_str(&format!("profile: {}\n", p.name())),
            None => t.push_str("profile: none (a point above is undetermined)\n"),
        }
        if !self.stopped {
            t.push_str(
                "WARNING: the last $OMSTOP was never acknowledged: stop the mission on the UVC\n",
            );
        }
        t
    }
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
        self.out.push_back(Output::Event(format!(
            "step {}: {}",
            self.index + 1,
            kind.title()
        )));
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

    /// Every `$ACK` of `ack_type` in this step, as text.
    fn acks_text(&self, ack_type: AckType) -> Vec<String> {
        let acks: Vec<String> = self
            .seen
            .iter()
            .filter_map(|(t, s)| match s {
                Seen::Ack(a) if a.command == ack_type => Some(if a.is_ok() {
                    format!("$ACK for {ack_type} ok at {t:.1} s")
                } else {
                    format!("$ACK for {ack_type} refused: {} at {t:.1} s", a.error)
                }),
                _ => None,
            })
            .collect();
        if acks.is_empty() {
            vec![format!("no $ACK for {ack_type}")]
        } else {
            acks
        }
    }

    /// The `$OSI`s of this step at or after `from` s.
    fn osis_from(&self, from: f64) -> impl Iterator<Item = (f64, &Osi)> {
        self.seen.iter().filter_map(move |(t, s)| match s {
            Seen::Osi(o) if *t + 1e-9 >= from => Some((*t, o)),
            _ => None,
        })
    }

    fn modes_text(&self) -> String {
        let mut modes: Vec<String> = Vec::new();
        for (_, o) in self.osis_from(0.0) {
            let m = o.mode.code().to_string();
            if modes.last() != Some(&m) {
                modes.push(m);
            }
        }
        if modes.is_empty() {
            "no $OSI".into()
        } else {
            format!("$OSI modes {}", modes.join(" -> "))
        }
    }

    fn answered(&self) -> [bool; 4] {
        let has = |f: fn(&Seen) -> bool| self.seen.iter().any(|(_, s)| f(s));
        [
            has(|s| matches!(s, Seen::Compass)),
            has(|s| matches!(s, Seen::Gps)),
            has(|s| matches!(s, Seen::Osi(_))),
            has(|s| matches!(s, Seen::Power)),
        ]
    }

    fn finish_step(&mut self, now: f64) {
        let kind = self.step();
        let mut observed = Vec::new();
        match kind {
            StepKind::OsdGoby
            | StepKind::OsdSingleS
            | StepKind::OsdSingleC
            | StepKind::OsdStateInPlace => {
                let answered = self.answered();
                let names: Vec<&str> = ["$C", "$GPRMC", "$OSI", "$OPI"]
                    .iter()
                    .zip(answered)
                    .filter_map(|(n, a)| a.then_some(*n))
                    .collect();
                observed.push(if names.is_empty() {
                    "no data answered".to_string()
                } else {
                    format!("answered {}", names.join(" "))
                });
                observed.extend(self.acks_text(AckType::Osd));
                if kind == StepKind::OsdGoby {
                    observed.push(self.modes_text());
                }
                self.osd_answers.push((kind, answered));
            }
            StepKind::Start | StepKind::OmpNeutral | StepKind::OmsDepthZero => {
                let ack = match kind {
                    StepKind::Start => AckType::OmStart,
                    StepKind::OmpNeutral => AckType::Omp,
                    _ => AckType::Oms,
                };
                observed.extend(self.acks_text(ack));
                observed.push(self.modes_text());
            }
            StepKind::OmpSmallThenLapse => {
                observed.extend(self.acks_text(AckType::Omp));
                observed.push(self.modes_text());
                let (lapse, lines) = self.judge_lapse();
                observed.extend(lines);
                self.command_lapse = lapse;
            }
            StepKind::RepeatedStart => {
                observed.extend(self.acks_text(AckType::Omp));
                observed.extend(self.acks_text(AckType::OmStart));
                observed.push(self.modes_text());
                let (repeated, lines) = self.judge_repeated_start();
                observed.extend(lines);
                self.repeated_omstart = repeated;
            }
            StepKind::Stop | StepKind::FinalStop => {
                observed.extend(self.acks_text(AckType::OmStop));
                observed.push(self.modes_text());
                self.stopped = self.acked(AckType::OmStop).is_some();
            }
            StepKind::OmsAfterStop => {
                observed.extend(self.acks_text(AckType::Oms));
                if self.acked(AckType::Oms).is_some() {
                    observed.push(
                        "WARNING: a stopped UVC took $OMS: it does not need a running mission"
                            .into(),
                    );
                }
                observed.push(self.modes_text());
            }
        }
        for line in &observed {
            self.out.push_back(Output::Say(format!("  saw {line}")));
            self.out.push_back(Output::Event(line.clone()));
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

    /// Lapse: the `$OSI` from a second after the timeout on says what the UVC did.
    fn judge_lapse(&self) -> (Answer<CommandLapse>, Vec<String>) {
        let mut lines = Vec::new();
        if self.acked(AckType::Omp).is_none() {
            return (
                Err("the small $OMP was not acknowledged ok: no command to lapse".into()),
                lines,
            );
        }
        let small = self.plan.small_motor;
        let timeout = f64::from(self.plan.lapse_timeout_s);
        let before = self
            .osis_from(0.0)
            .filter(|(t, _)| *t < timeout)
            .filter_map(|(_, o)| o.actuators.map(|a| a.motor))
            .any(|m| m == small);
        lines.push(format!(
            "motor byte {small:#04X} {} in $OSI before the {timeout} s timeout",
            if before { "shown" } else { "never shown" }
        ));
        let Some((t, after)) = self.osis_from(timeout + 1.0).last() else {
            return (
                Err(format!(
                    "no $OSI from {} s after the command on",
                    timeout + 1.0
                )),
                lines,
            );
        };
        let motor = after.actuators.map(|a| a.motor);
        lines.push(format!(
            "at {t:.1} s ({:.1} s past the timeout): mode {}, motor byte {}",
            t - timeout,
            after.mode.code(),
            motor.map_or("unknown".to_string(), |m| format!("{m:#04X}"))
        ));
        let answer = match (&after.mode, motor) {
            (Mode::Stopped, _) => Ok(CommandLapse::Stop),
            (_, Some(m)) if m == small && before => Ok(CommandLapse::HoldCourse),
            (_, Some(Actuators::NEUTRAL_BYTE)) => Ok(CommandLapse::Park),
            (mode, m) => Err(format!(
                "mode {} and motor byte {} after the lapse match no profile",
                mode.code(),
                m.map_or("unknown".to_string(), |m| format!("{m:#04X}"))
            )),
        };
        (answer, lines)
    }

    /// Repeated start: the `$OSI` before it and a poll after it.
    fn judge_repeated_start(&self) -> (Answer<RepeatedStart>, Vec<String>) {
        let mut lines = Vec::new();
        let Some((sent_at, before)) = &self.mark else {
            return (Err("the repeated $OMSTART was never sent".into()), lines);
        };
        let Some(before) = before else {
            return (Err("no $OSI before the repeated $OMSTART".into()), lines);
        };
        let remaining = |o: &Osi| o.extra.get(1).and_then(|t| t.trim().parse::<f64>().ok());
        let overridden = |o: &Osi| matches!(o.mode, Mode::ManualOverride | Mode::Servo);
        if !overridden(before) {
            return (
                Err(format!(
                    "the $OMP was not live when $OMSTART went again (mode {})",
                    before.mode.code()
                )),
                lines,
            );
        }
        let Some((t, after)) = self.osis_from(sent_at + self.plan.poll_s).last() else {
            return (Err("no $OSI after the repeated $OMSTART".into()), lines);
        };
        let (r0, r1) = (remaining(before), remaining(after));
        lines.push(format!(
            "before: mode {}, mission time left {}; {:.1} s after: mode {}, mission time left {}",
            before.mode.code(),
            r0.map_or("unknown".into(), |r| format!("{r} s")),
            t - sent_at,
            after.mode.code(),
            r1.map_or("unknown".into(), |r| format!("{r} s")),
        ));
        let clock_reset = matches!((r0, r1), (Some(a), Some(b)) if b > a + 0.5);
        let answer = if clock_reset || !overridden(after) && after.mode != Mode::Stopped {
            Ok(RepeatedStart::Restart)
        } else if overridden(after) {
            Ok(RepeatedStart::Ignore)
        } else {
            Err(format!(
                "mode {} after the repeated $OMSTART matches no profile",
                after.mode.code()
            ))
        };
        (answer, lines)
    }

    /// `$OSD` letters: by name if a lone `S` gets `$OSI` and a lone `C` gets `$C` (and neither
    /// `$GPRMC`); by position if both get `$GPRMC` only.
    fn judge_osd(&self) -> Answer<OsdLetters> {
        let of = |k: StepKind| {
            self.osd_answers
                .iter()
                .find(|(kind, _)| *kind == k)
                .map(|(_, a)| *a)
        };
        let (Some(s), Some(c)) = (of(StepKind::OsdSingleS), of(StepKind::OsdSingleC)) else {
            return Err("the one-letter $OSD steps did not run".into());
        };
        // [C, G, S, P]
        let by_name = s == [false, false, true, false] && c == [true, false, false, false];
        let by_position = s == [false, true, false, false] && c == [false, true, false, false];
        match (by_name, by_position) {
            (true, false) => Ok(OsdLetters::ByName),
            (false, true) => Ok(OsdLetters::ByPosition),
            _ => Err(format!(
                "$OSD,S answered [C G S P] = {s:?} and $OSD,C {c:?}: neither by name nor by position"
            )),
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
