//! The bench check's plan: its settings, its twelve steps in order, and the fixed script of
//! sends each step runs on its own offsets (what bounds every step in time).

use drivers::sentence::{AckType, Actuators, Omp, Sentence};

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

    pub(super) fn omstart(&self) -> String {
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
    pub(super) fn script(&self, kind: StepKind) -> Script {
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

pub(super) const STEPS: [StepKind; 12] = [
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

/// What a step does at an offset of its script.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Action {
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

/// A step's sends on their offsets (s from its start), its length, and whether it polls.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Script {
    pub(super) actions: Vec<(f64, Action)>,
    pub(super) end_s: f64,
    pub(super) polls: bool,
}
