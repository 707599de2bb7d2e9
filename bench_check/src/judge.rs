//! The bench check's judgement: what each step showed (the lines of the report) and what the
//! vehicle's answers say about the three open points of its behaviour profile.

use drivers::sentence::{AckType, Actuators, Mode, Osi};
use uvc_sim::{CommandLapse, OsdLetters, RepeatedStart};

use super::{Answer, BenchSession, Seen, StepKind};

impl BenchSession {
    /// What step `kind` showed, as the lines the operator and the log get; keeps the answer the
    /// step gives.
    pub(super) fn observe(&mut self, kind: StepKind) -> Vec<String> {
        let mut observed = Vec::new();
        match kind {
            StepKind::OsdGoby
            | StepKind::OsdSingleS
            | StepKind::OsdSingleC
            | StepKind::OsdStateInPlace => self.observe_osd(kind, &mut observed),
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
        observed
    }

    /// An `$OSD` step: which data answered, and its `$ACK`s (and modes, for Goby's request).
    fn observe_osd(&mut self, kind: StepKind, observed: &mut Vec<String>) {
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
    pub(super) fn judge_osd(&self) -> Answer<OsdLetters> {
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
}
