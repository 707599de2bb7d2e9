//! The report stage: the control and command records of the period, this vehicle's fleet report,
//! and whether it is due on the fleet link (at the link's rate).

use estimation::heading::wrap_pi;
use mission::agent::{AgentOutput, OwnState};
use telemetry::{Command, CommandKind, ControlState, Direction, PeerReport, Telemetry};

use super::helm::{Controlled, HelmDecision, HelmState};
use super::{FleetReport, HelmAction};
use crate::vehicle::{CommandFields, Frontseat};

/// When this vehicle's report goes out on the fleet link.
#[derive(Debug)]
pub(super) struct ReportCadence {
    /// Seconds between reports; none without a fleet link.
    period_s: Option<f64>,
    last_t: f64,
}

impl ReportCadence {
    pub(super) fn new(period_s: Option<f64>) -> Self {
        ReportCadence {
            period_s,
            last_t: f64::NEG_INFINITY,
        }
    }

    /// Whether a report at `now` is due; if so, it counts as sent.
    fn due(&mut self, now: f64) -> bool {
        let due = self.period_s.is_some_and(|p| now - self.last_t >= p);
        if due {
            self.last_t = now;
        }
        due
    }
}

pub(super) struct ReportInput<'a, C> {
    pub(super) me: u32,
    pub(super) now: f64,
    pub(super) control: Option<&'a Controlled>,
    pub(super) decision: &'a HelmDecision<C>,
    /// This vehicle now (the controller may have looked ahead).
    pub(super) present: Option<OwnState>,
}

/// The report stage's output.
pub(super) struct Reported {
    pub(super) report: Option<FleetReport>,
    /// The report to send now.
    pub(super) send: Option<FleetReport>,
    pub(super) records: Vec<Telemetry>,
}

/// The report stage: nothing without control; else the records and the report of the pose now.
pub(super) fn report<F: Frontseat>(
    cadence: &mut ReportCadence,
    input: &ReportInput<F::Command>,
) -> Reported {
    let Some(Controlled { own, out }) = input.control else {
        return Reported {
            report: None,
            send: None,
            records: Vec::new(),
        };
    };
    let now = input.now;
    // What was logged is what the estimator was told: the reachable motion of our command.
    let logged = match (input.decision.state, input.decision.reachable) {
        (HelmState::Controller, Some(m)) => m,
        _ => super::perception::Motion {
            v: out.v,
            omega: out.omega,
        },
    };
    let mut records = vec![
        control_record(now, out),
        Telemetry::Command(command_record::<F>(
            now,
            &input.decision.action,
            logged.v,
            logged.omega,
        )),
    ];
    let reported = input.present.unwrap_or(*own);
    let report = FleetReport {
        id: input.me,
        t: now,
        x: reported.pose.x,
        y: reported.pose.y,
        yaw: wrap_pi(reported.pose.theta),
        v: reported.v,
        omega: reported.omega,
        cluster: out.cluster,
        order: out.order,
        state: out.state,
    };
    let send = cadence.due(now).then_some(report);
    if send.is_some() {
        records.push(peer_record(&report, Direction::Tx, false));
    }
    Reported {
        report: Some(report),
        send,
        records,
    }
}

fn control_record(now: f64, out: &AgentOutput) -> Telemetry {
    Telemetry::ControlState(ControlState {
        t: now,
        state: out.state.into(),
        target_index: out.target.map(|t| t as u32),
        rho: out.rho,
        beta: out.beta,
        gamma: out.gamma,
        e: out.e,
        e_next: out.e_next,
        cluster: out.cluster.map(|c| c as u32),
        guard: out.guard.into(),
        v: out.v,
        omega: out.omega,
        order_index: out.order.map(|o| o as u32),
        // The shell times the period and hands the time in (`Period::timed`).
        compute_us: 0.0,
    })
}

/// A fleet report as a log record.
pub fn peer_record(r: &FleetReport, direction: Direction, simulated: bool) -> Telemetry {
    Telemetry::PeerReport(PeerReport {
        direction,
        id: r.id,
        t: r.t,
        x: r.x,
        y: r.y,
        yaw: r.yaw,
        v: r.v,
        omega: r.omega,
        order_index: r.order.map(|o| o as u32),
        cluster: r.cluster.map(|c| c as u32),
        state: r.state.into(),
        simulated,
    })
}

fn command_record<F: Frontseat>(
    t: f64,
    helm: &HelmAction<F::Command>,
    v: f64,
    omega: f64,
) -> Command {
    let fields = match helm {
        HelmAction::Hold(c) => F::fields(c),
        // An abort commands nothing (its stop is mission control): logged as a stop.
        HelmAction::Release | HelmAction::Abort => CommandFields {
            kind: CommandKind::Stop,
            actuators: None,
            course: None,
            timeout_s: None,
        },
    };
    let CommandFields {
        kind,
        actuators: omp,
        course: oms,
        timeout_s,
    } = fields;
    Command {
        t,
        kind,
        v,
        omega,
        omp,
        oms,
        timeout_s: timeout_s.map(f64::from),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_are_due_at_the_fleet_rate_and_never_without_a_link() {
        let mut c = ReportCadence::new(Some(2.0));
        assert!(c.due(0.0));
        assert!(!c.due(1.9));
        assert!(c.due(2.0));
        let mut none = ReportCadence::new(None);
        assert!(!none.due(0.0) && !none.due(100.0));
    }

    #[test]
    fn a_release_is_a_stop_record() {
        let c = command_record::<crate::vehicle::iver2::Iver2>(1.0, &HelmAction::Release, 0.5, 0.0);
        assert_eq!(c.kind, CommandKind::Stop);
        assert!(c.omp.is_none() && c.oms.is_none() && c.timeout_s.is_none());
    }
}
