//! The control, helm and fuse stages: the agent's (v, omega) mapped to the configured helm
//! sentence, overridden by the safety verdict, and the command the estimator is told of.

use drivers::frontseat::{Course, HelmCommand};
use drivers::sentence::{Actuators, Omp, METRES_PER_FOOT, MPS_PER_KNOT};
use estimation::heading::yaw_to_compass;
use estimation::motion::MotionEstimator;
use mission::agent::{AgentOutput, OwnState};

use drivers::frontseat::{FrontseatEvent, LinkEvent, MissionEvent};
use drivers::sentence::AckType;
use telemetry::{LogLevel, Telemetry};

use super::perception::Motion;
use super::{event, HelmAction};
use crate::config::{CommandMode, ExecutiveConfig};
use crate::safety::{SafeCommand, Verdict};

/// Who has the helm after a period.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum HelmState {
    /// Nothing commanded: the frontseat's own mission has the helm.
    #[default]
    Released,
    /// The controller's command, which the estimator is told of.
    Controller,
    /// The safety envelope's command instead of the controller's.
    SafeCommand,
    /// The safety envelope aborted: the frontseat's mission is stopped and nothing is commanded
    /// for the rest of the run.
    Aborted,
}

impl HelmState {
    pub fn name(self) -> &'static str {
        match self {
            HelmState::Released => "released",
            HelmState::Controller => "controller",
            HelmState::SafeCommand => "safe_command",
            HelmState::Aborted => "aborted",
        }
    }

    /// Whether a command is held (the controller's or a safe one).
    pub fn is_commanding(self) -> bool {
        matches!(self, HelmState::Controller | HelmState::SafeCommand)
    }
}

/// The control stage's output: the agent's step on the vehicle it saw.
pub(super) struct Controlled {
    pub(super) own: OwnState,
    pub(super) out: AgentOutput,
}

pub(super) struct HelmInput<'a> {
    pub(super) exec: &'a ExecutiveConfig,
    pub(super) declination_deg: f64,
    /// None: no estimate, so no control this period.
    pub(super) control: Option<&'a Controlled>,
    pub(super) verdict: &'a Verdict,
}

/// The helm stage's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct HelmDecision {
    pub(super) action: HelmAction,
    pub(super) state: HelmState,
    /// The (v, omega) the actuators reach with the controller's command (none without control).
    pub(super) reachable: Option<Motion>,
}

/// The helm stage: the controller's command mapped to the helm, unless the verdict says release,
/// a safe command or abort; released without control (an abort needs none).
pub(super) fn decide(input: &HelmInput) -> HelmDecision {
    if *input.verdict == Verdict::Abort {
        return HelmDecision {
            action: HelmAction::Abort,
            state: HelmState::Aborted,
            reachable: None,
        };
    }
    let Some(control) = input.control else {
        return HelmDecision {
            action: HelmAction::Release,
            state: HelmState::Released,
            reachable: None,
        };
    };
    let asked = Motion {
        v: control.out.v,
        omega: control.out.omega,
    };
    let mapped = helm_command(input.exec, input.declination_deg, &control.own, asked);
    let (action, state) = match input.verdict {
        Verdict::Command => (HelmAction::Hold(mapped.command), HelmState::Controller),
        Verdict::Release => (HelmAction::Release, HelmState::Released),
        Verdict::SafeCommand(c) => (
            HelmAction::Hold(safe_command(input.exec.command.timeout_s, c)),
            HelmState::SafeCommand,
        ),
        Verdict::Abort => unreachable!("decided above"),
    };
    HelmDecision {
        action,
        state,
        reachable: Some(mapped.reachable),
    }
}

/// An `$OMP` of `motor` and one yaw-fin byte for both yaw fins, pitch fins neutral.
fn omp(motor: u8, fin: u8, timeout_s: u32) -> HelmCommand {
    HelmCommand::Primitive(Omp {
        yaw_top: fin,
        yaw_bottom: fin,
        pitch_left: Actuators::NEUTRAL_BYTE,
        pitch_right: Actuators::NEUTRAL_BYTE,
        motor,
        timeout_s,
    })
}

/// A calibration run's decision: where the controller would command, the schedule's held
/// setting (released once the schedule is over); whatever the envelope decided stands.
pub(super) fn calibrating(
    exec: &ExecutiveConfig,
    decision: HelmDecision,
    run: &mut super::calibration::CalibrationRun,
    now: f64,
) -> HelmDecision {
    if decision.state != HelmState::Controller {
        return decision;
    }
    let Some((motor, fin)) = run.setting(now) else {
        return HelmDecision {
            action: HelmAction::Release,
            state: HelmState::Released,
            reachable: None,
        };
    };
    let command = omp(motor, fin, exec.command.timeout_s);
    let map = &exec.actuator;
    HelmDecision {
        action: HelmAction::Hold(command),
        state: HelmState::Controller,
        reachable: Some(Motion {
            v: map.speed(motor),
            omega: map.turn_rate(motor, fin),
        }),
    }
}

/// A helm sentence and the motion it gives.
struct Mapped {
    command: HelmCommand,
    reachable: Motion,
}

/// (v, omega) as the configured helm sentence, and the (v, omega) the actuators will reach
/// with it: the speed of the motor byte and the turn rate of the fin byte at that speed
/// (`$OMP`), or the speed and the turn rate clamped to what the fins can do (`$OMS`).
fn helm_command(exec: &ExecutiveConfig, declination_deg: f64, own: &OwnState, m: Motion) -> Mapped {
    let c = &exec.command;
    let map = &exec.actuator;
    match c.mode {
        CommandMode::Omp => {
            let motor = map.motor_for(m.v);
            let fin = map.fin_for(motor, m.omega);
            let command = omp(motor, fin, c.timeout_s);
            let reachable = Motion {
                v: map.speed(motor),
                omega: map.turn_rate(motor, fin),
            };
            Mapped { command, reachable }
        }
        CommandMode::Oms => {
            let v = m.v.max(0.0);
            let limit = map.turn.max_turn_rate(v);
            let omega = if m.omega.is_finite() {
                m.omega.clamp(-limit, limit)
            } else {
                0.0
            };
            let heading = own.pose.theta + omega * c.heading_lead_s;
            let command = HelmCommand::Course(Course {
                heading_magnetic_deg: yaw_to_compass(heading, declination_deg),
                depth_m: c.depth_ft * METRES_PER_FOOT,
                max_pitch_deg: c.max_pitch_deg,
                speed_kn: v / MPS_PER_KNOT,
                timeout_s: c.timeout_s,
            });
            let reachable = Motion { v, omega };
            Mapped { command, reachable }
        }
    }
}

fn safe_command(timeout_s: u32, c: &SafeCommand) -> HelmCommand {
    match *c {
        SafeCommand::HeadingSpeed {
            heading_deg,
            depth_ft,
            max_pitch_deg,
            speed_kn,
        } => HelmCommand::Course(Course {
            heading_magnetic_deg: heading_deg,
            depth_m: depth_ft * METRES_PER_FOOT,
            max_pitch_deg,
            speed_kn,
            timeout_s,
        }),
        SafeCommand::Actuators {
            yaw_top,
            yaw_bottom,
            pitch_left,
            pitch_right,
            motor,
        } => HelmCommand::Primitive(Omp {
            yaw_top,
            yaw_bottom,
            pitch_left,
            pitch_right,
            motor,
            timeout_s,
        }),
    }
}

/// What the estimator is told of the helm this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum EstimatorCommand {
    /// Our command, as the actuators will carry it out.
    Ours(Motion),
    /// Ours no more: v and omega go back to random walks.
    Forget,
    /// Nothing new.
    Unchanged,
}

/// The fuse stage. The estimator's command model (and lag compensation) must see what the
/// actuators can do, not what the controller asked: an unreachable omega predicts a turn that
/// never happens.
pub(super) fn fuse(previous: HelmState, decision: &HelmDecision) -> EstimatorCommand {
    match (decision.state, decision.reachable) {
        (HelmState::Controller, Some(m)) => EstimatorCommand::Ours(m),
        _ if previous == HelmState::Controller => EstimatorCommand::Forget,
        _ => EstimatorCommand::Unchanged,
    }
}

impl EstimatorCommand {
    pub(super) fn tell(self, now: f64, estimator: &mut dyn MotionEstimator) {
        match self {
            EstimatorCommand::Ours(m) => estimator.on_command(now, m.v, m.omega),
            EstimatorCommand::Forget => estimator.on_command(now, f64::NAN, f64::NAN),
            EstimatorCommand::Unchanged => {}
        }
    }
}

/// How the abort's `$OMSTOP` went, from the frontseat link's mission events.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum AbortProgress {
    /// No abort.
    #[default]
    None,
    /// `$OMSTOP` sent `attempts` times (0: asked for, none out yet), no ok `$ACK,1` yet.
    Sending { attempts: u32 },
    /// Acknowledged after `attempts`: the frontseat's mission is stopped.
    Acknowledged { attempts: u32 },
    /// The link gave up after `attempts`.
    Failed { attempts: u32 },
}

/// The helm as last decided and as last given to the frontseat.
#[derive(Debug, Default)]
pub(super) struct HelmTrack {
    pub(super) state: HelmState,
    /// What the frontseat was last given on this connection.
    sent: Option<HelmAction>,
    pub(super) abort: AbortProgress,
}

impl HelmTrack {
    /// Takes this period's decision; whether its action is new to the frontseat. An abort is new
    /// once per run: the link keeps its `$OMSTOP` pending across reconnects until acknowledged,
    /// and a stop once acknowledged is not repeated on a frontseat someone may have restarted.
    pub(super) fn settle(&mut self, decision: &HelmDecision) -> bool {
        self.state = decision.state;
        if decision.action == HelmAction::Abort {
            let first = self.abort == AbortProgress::None;
            if first {
                self.abort = AbortProgress::Sending { attempts: 0 };
            }
            self.sent = Some(HelmAction::Abort);
            return first;
        }
        let changed = self.sent != Some(decision.action);
        self.sent = Some(decision.action);
        changed
    }

    pub(super) fn forget_sent(&mut self) {
        self.sent = None;
    }

    /// Follows the abort's `$OMSTOP` through the link's mission events; the outcome's event.
    pub(super) fn on_event(&mut self, now: f64, ev: &FrontseatEvent) -> Option<Telemetry> {
        let AbortProgress::Sending { attempts } = self.abort else {
            return None;
        };
        let FrontseatEvent::Link(LinkEvent::Mission { event: e, .. }) = ev else {
            return None;
        };
        let abort = |level, message: String| Some(event(now, level, "safety.abort", message));
        match *e {
            MissionEvent::Sent {
                command: AckType::OmStop,
                attempt,
            } => {
                self.abort = AbortProgress::Sending { attempts: attempt };
                None
            }
            MissionEvent::Acknowledged {
                command: AckType::OmStop,
            } => {
                self.abort = AbortProgress::Acknowledged { attempts };
                abort(
                    LogLevel::Warning,
                    format!(
                        "$OMSTOP acknowledged after {attempts} attempt(s): the frontseat's \
                         mission is stopped and the helm stays released"
                    ),
                )
            }
            MissionEvent::Failed {
                command: AckType::OmStop,
                attempts,
            } => {
                self.abort = AbortProgress::Failed { attempts };
                abort(
                    LogLevel::Error,
                    format!(
                        "$OMSTOP failed after {attempts} attempt(s): the frontseat's mission \
                         may still run; the helm stays released"
                    ),
                )
            }
            _ => None,
        }
    }

    /// At the run's end: the event of an abort still unacknowledged.
    pub(super) fn on_end(&self, now: f64) -> Option<Telemetry> {
        let AbortProgress::Sending { attempts } = self.abort else {
            return None;
        };
        let message = format!(
            "$OMSTOP not acknowledged after {attempts} attempt(s) when the run ended: the \
             frontseat's mission may still run"
        );
        Some(event(now, LogLevel::Error, "safety.abort", message))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decision(state: HelmState) -> HelmDecision {
        HelmDecision {
            action: HelmAction::Release,
            state,
            reachable: Some(Motion { v: 1.0, omega: 0.1 }),
        }
    }

    #[test]
    fn the_estimator_is_told_of_our_commands_and_when_they_stop() {
        use HelmState::*;
        let ours = EstimatorCommand::Ours(Motion { v: 1.0, omega: 0.1 });
        assert_eq!(fuse(Released, &decision(Controller)), ours);
        assert_eq!(fuse(Controller, &decision(Controller)), ours);
        assert_eq!(
            fuse(Controller, &decision(SafeCommand)),
            EstimatorCommand::Forget
        );
        assert_eq!(
            fuse(Controller, &decision(Released)),
            EstimatorCommand::Forget
        );
        assert_eq!(
            fuse(SafeCommand, &decision(Released)),
            EstimatorCommand::Unchanged
        );
        assert_eq!(
            fuse(Released, &decision(Released)),
            EstimatorCommand::Unchanged
        );
    }

    #[test]
    fn an_action_is_new_once_per_connection() {
        let mut track = HelmTrack::default();
        let release = decision(HelmState::Released);
        assert!(track.settle(&release), "nothing given yet");
        assert!(!track.settle(&release), "the same again");
        track.forget_sent();
        assert!(track.settle(&release), "a new connection");
        assert!(!track.state.is_commanding());
    }

    #[test]
    fn a_calibration_run_holds_its_settings_only_where_the_controller_would_command() {
        use crate::core::calibration::{CalibrationRun, CalibrationSettings};
        let exec: ExecutiveConfig = toml::from_str("").expect("all keys have defaults");
        let settings = CalibrationSettings::default();
        let first = settings.schedule(exec.actuator.turn.neutral)[0];
        let mut run = CalibrationRun::new(&settings, exec.actuator.turn.neutral);
        // the envelope released or aborted: the schedule does not override it
        for state in [
            HelmState::Released,
            HelmState::Aborted,
            HelmState::SafeCommand,
        ] {
            let d = decision(state);
            assert_eq!(calibrating(&exec, d, &mut run, 0.0), d);
        }
        let d = calibrating(&exec, decision(HelmState::Controller), &mut run, 0.0);
        let HelmAction::Hold(HelmCommand::Primitive(omp)) = d.action else {
            panic!("{d:?}");
        };
        assert_eq!(
            (omp.motor, omp.yaw_top, omp.yaw_bottom),
            (first.0, first.1, first.1)
        );
        // past the schedule: released
        let d = calibrating(
            &exec,
            decision(HelmState::Controller),
            &mut run,
            16.0 * 45.0,
        );
        assert_eq!(d.state, HelmState::Released);
    }

    #[test]
    fn without_control_the_helm_is_released() {
        let exec: ExecutiveConfig = toml::from_str("").expect("defaults");
        let d = decide(&HelmInput {
            exec: &exec,
            declination_deg: 0.0,
            control: None,
            verdict: &Verdict::Command,
        });
        assert_eq!(
            (d.action, d.state, d.reachable),
            (HelmAction::Release, HelmState::Released, None)
        );
    }
}
