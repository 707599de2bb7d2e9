//! The control, helm and fuse stages: the agent's (v, omega) as an intent the vehicle turns into
//! its command, overridden by the safety verdict, and the command the estimator is told of.

use estimation::motion::MotionEstimator;
use mission::agent::{AgentOutput, OwnState};
use telemetry::{LogLevel, Telemetry};

use super::perception::Motion;
use super::{event, HelmAction};
use crate::safety::Verdict;
use crate::vehicle::{Commanded, Frontseat, Intent, Observation, RequestProgress};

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

pub(super) struct HelmInput<'a, F> {
    pub(super) vehicle: &'a F,
    /// None: no estimate, so no control this period.
    pub(super) control: Option<&'a Controlled>,
    pub(super) verdict: &'a Verdict,
}

/// The helm stage's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct HelmDecision<C> {
    pub(super) action: HelmAction<C>,
    pub(super) state: HelmState,
    /// The (v, omega) the actuators reach with the controller's command (none without control).
    pub(super) reachable: Option<Motion>,
}

fn reached(c: &Commanded<impl Copy>) -> Option<Motion> {
    c.reachable.map(|(v, omega)| Motion { v, omega })
}

/// The helm stage: the controller's command as the vehicle carries it out, unless the verdict
/// says release, a safe command or abort; released without control (an abort needs none).
pub(super) fn decide<F: Frontseat>(input: &HelmInput<F>) -> HelmDecision<F::Command> {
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
    let mapped = input.vehicle.command(&Intent::Motion {
        v: control.out.v,
        omega: control.out.omega,
        yaw: control.own.pose.theta,
    });
    let (action, state) = match input.verdict {
        Verdict::Command => (HelmAction::Hold(mapped.command), HelmState::Controller),
        Verdict::Release => (HelmAction::Release, HelmState::Released),
        Verdict::SafeCommand(c) => {
            let safe = input.vehicle.command(&Intent::Safe(c.clone()));
            (HelmAction::Hold(safe.command), HelmState::SafeCommand)
        }
        Verdict::Abort => unreachable!("decided above"),
    };
    HelmDecision {
        action,
        state,
        reachable: reached(&mapped),
    }
}

/// A calibration run's decision: where the controller would command, the schedule's held
/// setting (released once the schedule is over); whatever the envelope decided stands.
pub(super) fn calibrating<F: Frontseat>(
    vehicle: &F,
    decision: HelmDecision<F::Command>,
    run: &mut super::calibration::CalibrationRun,
    now: f64,
) -> HelmDecision<F::Command> {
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
    let held = vehicle.command(&Intent::Actuators { motor, fin });
    HelmDecision {
        action: HelmAction::Hold(held.command),
        state: HelmState::Controller,
        reachable: reached(&held),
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
pub(super) fn fuse<C>(previous: HelmState, decision: &HelmDecision<C>) -> EstimatorCommand {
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

/// How the abort's mission stop went, from the frontseat's observations.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum AbortProgress {
    /// No abort.
    #[default]
    None,
    /// The stop sent `attempts` times (0: asked for, none out yet), not acknowledged yet.
    Sending { attempts: u32 },
    /// Acknowledged after `attempts`: the frontseat's mission is stopped.
    Acknowledged { attempts: u32 },
    /// The link gave up after `attempts`.
    Failed { attempts: u32 },
}

/// The helm as last decided and as last given to the frontseat.
#[derive(Debug)]
pub(super) struct HelmTrack<C> {
    pub(super) state: HelmState,
    /// What the frontseat was last given on this connection.
    sent: Option<HelmAction<C>>,
    pub(super) abort: AbortProgress,
}

impl<C> Default for HelmTrack<C> {
    fn default() -> Self {
        HelmTrack {
            state: HelmState::default(),
            sent: None,
            abort: AbortProgress::default(),
        }
    }
}

impl<C: Copy + PartialEq> HelmTrack<C> {
    /// Takes this period's decision; whether its action is new to the frontseat. An abort is new
    /// once per run: the link keeps its stop pending across reconnects until acknowledged,
    /// and a stop once acknowledged is not repeated on a frontseat someone may have restarted.
    pub(super) fn settle(&mut self, decision: &HelmDecision<C>) -> bool {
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

    /// Follows the abort's stop (`stop` its name) through the observations; the outcome's event.
    pub(super) fn observe(
        &mut self,
        now: f64,
        stop: &str,
        seen: &Observation,
    ) -> Option<Telemetry> {
        let AbortProgress::Sending { attempts } = self.abort else {
            return None;
        };
        let Observation::Stop(progress) = seen else {
            return None;
        };
        let abort = |level, kind: &str, attempts: u32, message: String| {
            let numbers = [("attempts", f64::from(attempts))];
            Some(event(now, level, "safety.abort", kind, &numbers, message))
        };
        match *progress {
            RequestProgress::Sent { attempt } => {
                self.abort = AbortProgress::Sending { attempts: attempt };
                None
            }
            RequestProgress::Confirmed => {
                self.abort = AbortProgress::Acknowledged { attempts };
                abort(
                    LogLevel::Warning,
                    "stop_acknowledged",
                    attempts,
                    format!(
                        "{stop} acknowledged after {attempts} attempt(s): the frontseat's \
                         mission is stopped and the helm stays released"
                    ),
                )
            }
            RequestProgress::Failed { attempts } => {
                self.abort = AbortProgress::Failed { attempts };
                abort(
                    LogLevel::Error,
                    "stop_failed",
                    attempts,
                    format!(
                        "{stop} failed after {attempts} attempt(s): the frontseat's mission \
                         may still run; the helm stays released"
                    ),
                )
            }
        }
    }

    /// At the run's end: the event of an abort still unacknowledged.
    pub(super) fn on_end(&self, now: f64, stop: &str) -> Option<Telemetry> {
        let AbortProgress::Sending { attempts } = self.abort else {
            return None;
        };
        let message = format!(
            "{stop} not acknowledged after {attempts} attempt(s) when the run ended: the \
             frontseat's mission may still run"
        );
        let numbers = [("attempts", f64::from(attempts))];
        let kind = "stop_unacknowledged_at_end";
        Some(event(
            now,
            LogLevel::Error,
            "safety.abort",
            kind,
            &numbers,
            message,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::ExecutiveConfig;
    use crate::vehicle::iver2::Iver2;
    use drivers::frontseat::HelmCommand;

    fn iver2(exec: &ExecutiveConfig) -> Iver2 {
        Iver2::with_modes(exec, Default::default())
    }

    fn decision(state: HelmState) -> HelmDecision<HelmCommand> {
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
            assert_eq!(calibrating(&iver2(&exec), d, &mut run, 0.0), d);
        }
        let d = calibrating(
            &iver2(&exec),
            decision(HelmState::Controller),
            &mut run,
            0.0,
        );
        let HelmAction::Hold(HelmCommand::Primitive(omp)) = d.action else {
            panic!("{d:?}");
        };
        assert_eq!(
            (omp.motor, omp.yaw_top, omp.yaw_bottom),
            (first.0, first.1, first.1)
        );
        // past the schedule: released
        let d = calibrating(
            &iver2(&exec),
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
            vehicle: &iver2(&exec),
            control: None,
            verdict: &Verdict::Command,
        });
        assert_eq!(
            (d.action, d.state, d.reachable),
            (HelmAction::Release, HelmState::Released, None)
        );
    }
}
