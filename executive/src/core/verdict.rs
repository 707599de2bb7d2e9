//! The safety stage: the envelope's verdict on this period and the records of what changed.

use std::collections::BTreeMap;

use mission::targets::TargetSet;
use telemetry::{LogLevel, Telemetry};

use super::progress::HoldReason;
use super::{condition_change, event, FleetReport};
use crate::safety::Verdict;
use crate::safety::{
    FixInput, FrontseatStatus, PeerSeen, SafetyEnvelope, SafetyInputs, SafetyReport, Transition,
};

/// What the envelope looks at this period.
pub(super) struct SafetyView<'a> {
    pub(super) now: f64,
    /// Seconds since the mission started.
    pub(super) elapsed_s: f64,
    pub(super) fix: Option<FixInput>,
    pub(super) heading_t: Option<f64>,
    /// Where the controller sees this vehicle (ENU).
    pub(super) own_enu: Option<[f64; 2]>,
    pub(super) targets: &'a TargetSet,
    pub(super) reports: &'a BTreeMap<u32, FleetReport>,
    pub(super) frontseat: FrontseatStatus,
    /// The frontseat protocol's name of its mission stop, for the abort's event.
    pub(super) stop: &'static str,
}

/// The safety stage's output.
pub(super) struct Checked {
    pub(super) verdict: Verdict,
    pub(super) records: Vec<Telemetry>,
    /// Every condition breached now, by kind, in words (for the run's progress).
    pub(super) breaches: Vec<(HoldReason, String)>,
}

/// The safety stage: without an envelope, command; with one, its verdict and transitions.
pub(super) fn check(envelope: Option<&mut SafetyEnvelope>, view: &SafetyView) -> Checked {
    let Some(envelope) = envelope else {
        return Checked {
            verdict: Verdict::Command,
            records: Vec::new(),
            breaches: Vec::new(),
        };
    };
    let target_points: Vec<[f64; 2]> = view.targets.targets().iter().map(|t| [t.x, t.y]).collect();
    let seen: Vec<PeerSeen> = view
        .reports
        .values()
        .map(|r| PeerSeen {
            id: r.id,
            last_report_t: r.t,
        })
        .collect();
    let report = envelope.check(&SafetyInputs {
        now: view.now,
        mission_elapsed_s: view.elapsed_s,
        fix: view.fix,
        heading_t: view.heading_t,
        own_enu: view.own_enu,
        targets: &target_points,
        peers: &seen,
        frontseat: view.frontseat.clone(),
    });
    Checked {
        records: transition_records(view.now, view.stop, &report),
        breaches: report
            .breaches
            .iter()
            .map(|b| (HoldReason::Breach(b.kind().to_string()), b.to_string()))
            .collect(),
        verdict: report.verdict,
    }
}

fn transition_records(now: f64, stop: &str, report: &SafetyReport) -> Vec<Telemetry> {
    let breaches = report.transitions.iter().flat_map(|tr| {
        let (b, raised) = match tr {
            Transition::Raised(b) => (b, true),
            Transition::Cleared(b) => (b, false),
        };
        let kind = b.kind().to_string();
        condition_change(now, "safety", &kind, raised, b.numbers(), b.to_string())
    });
    let peers = report.peer_transitions.iter().map(|tr| {
        let (kind, numbers) = tr.kind_numbers();
        event(
            now,
            LogLevel::Warning,
            "safety.peer",
            kind,
            &numbers,
            tr.to_string(),
        )
    });
    let abort = (!report.abort_cause.is_empty()).then(|| {
        let cause: Vec<String> = report.abort_cause.iter().map(|b| b.to_string()).collect();
        let message = format!(
            "abort: {}; stopping the frontseat's mission ({stop} until acknowledged)",
            cause.join("; ")
        );
        let count = [("causes", report.abort_cause.len() as f64)];
        event(
            now,
            LogLevel::Error,
            "safety.abort",
            "abort",
            &count,
            message,
        )
    });
    breaches.chain(peers).chain(abort).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn without_an_envelope_the_controller_commands() {
        let set = TargetSet::new(vec![mission::targets::Target::at(0.0, 0.0)]);
        let checked = check(
            None,
            &SafetyView {
                now: 0.0,
                elapsed_s: 0.0,
                fix: None,
                heading_t: None,
                own_enu: None,
                targets: &set,
                reports: &BTreeMap::new(),
                frontseat: FrontseatStatus {
                    link_up: false,
                    data_fresh: false,
                    mode_allows_commands: false,
                    mode: String::new(),
                    safety_error: None,
                    power_fault: None,
                },
                stop: "$OMSTOP",
            },
        );
        assert_eq!(checked.verdict, Verdict::Command);
        assert!(checked.records.is_empty());
    }
}
