//! What the controller sees: the estimate stage (the pose now and `lag` ahead), the peer view
//! (real reports carried by the lag) and the virtual peers, simulated in-process.

use std::collections::BTreeMap;

use estimation::heading::wrap_pi;
use estimation::motion::{EstimatorConfig, MotionEstimate, MotionEstimator};
use mission::agent::{MissionState, OwnState, PeerState, VehicleAgent};
use mission::config::Facts;
use mission::geometry::Pose;
use mission::targets::TargetSet;
use telemetry::{Direction, PoseInFrame, Telemetry};

use super::report::peer_record;
use super::FleetReport;
use crate::config::ExecutiveConfig;

/// A forward speed and a turn rate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Motion {
    pub(super) v: f64,
    pub(super) omega: f64,
}

/// A vehicle simulated in-process from the same kinematics and control law (Table 3's setup).
#[derive(Debug, Clone)]
pub(super) struct VirtualPeer {
    agent: VehicleAgent,
    pose: Pose,
    motion: Motion,
}

/// The mission's vehicles in `virtual_ids` other than `me`, at rest at their initial poses.
pub(super) fn virtual_peers(
    agents: &[VehicleAgent],
    facts: &Facts,
    virtual_ids: &[u32],
    me: u32,
) -> Vec<VirtualPeer> {
    agents
        .iter()
        .enumerate()
        .filter(|(_, a)| virtual_ids.contains(&a.id) && a.id != me)
        .map(|(i, a)| VirtualPeer {
            agent: a.clone(),
            pose: facts.initial_poses[i],
            motion: Motion { v: 0.0, omega: 0.0 },
        })
        .collect()
}

pub(super) fn estimator_name(exec: &ExecutiveConfig) -> &'static str {
    match exec.estimator {
        EstimatorConfig::DecayingWeights(_) => "decaying_weights",
        EstimatorConfig::Kalman(_) => "kalman",
    }
}

pub(super) struct EstimateInput {
    pub(super) now: f64,
    /// Lag compensation (s): how far ahead the controller looks.
    pub(super) lag: f64,
    pub(super) estimator: &'static str,
    /// The GPS latency tracked online, if it is.
    pub(super) fix_latency_s: Option<f64>,
    /// Fixes the estimator has refused so far.
    pub(super) fixes_rejected: u64,
}

/// The estimate stage's output.
pub(super) struct Estimate {
    /// The vehicle now: what the others are told.
    pub(super) present: Option<OwnState>,
    /// The vehicle `lag` ahead (now without lag compensation): what the controller steers.
    pub(super) ahead: Option<OwnState>,
    pub(super) records: Vec<Telemetry>,
}

/// The controller's view of the vehicle from an estimate. The kinematics of eq. 2-4 are over
/// ground, so in a current it steers the course and speed over ground, not the heading and the
/// speed through the water.
fn own_state(now: f64, e: &MotionEstimate) -> OwnState {
    let (course, ground_speed) = e.course_over_ground();
    OwnState {
        t: now,
        pose: Pose::new(e.x, e.y, course),
        v: ground_speed,
        omega: e.omega,
    }
}

/// The estimate stage: the pose now and, with lag compensation, predicted from the commands
/// issued `lag` ahead; the records are of the estimate the controller steers by.
pub(super) fn estimate(estimator: &dyn MotionEstimator, input: &EstimateInput) -> Estimate {
    let EstimateInput {
        now,
        lag,
        estimator: name,
        fix_latency_s,
        fixes_rejected,
    } = *input;
    let present = estimator.estimate(now);
    let ahead = if lag > 0.0 {
        estimator.predict(now + lag)
    } else {
        present
    };
    let mut records = Vec::new();
    if let Some(e) = &ahead {
        records.push(Telemetry::PoseInFrame(PoseInFrame::enu(
            now, e.x, e.y, e.yaw,
        )));
        records.push(Telemetry::MotionEstimate(telemetry::MotionEstimate {
            t: now,
            v: e.v,
            omega: e.omega,
            covariance: e
                .covariance
                .map(|c| c.iter().flat_map(|row| row.iter().copied()).collect()),
            current_mps: e.current,
            estimator: if lag > 0.0 {
                format!("{name} (predicted {lag} s ahead)")
            } else {
                name.into()
            },
            fix_latency_s,
            fixes_rejected,
        }));
    }
    Estimate {
        present: present.map(|e| own_state(now, &e)),
        ahead: ahead.map(|e| own_state(now, &e)),
        records,
    }
}

/// A pose carried `dt` seconds along the unicycle arc of (v, omega); not backwards.
fn carried(pose: Pose, motion: Motion, dt: f64) -> Pose {
    if !(dt > 0.0 && motion.v.is_finite() && motion.omega.is_finite()) {
        return pose;
    }
    let (x, y, theta) =
        estimation::motion::arc(pose.x, pose.y, pose.theta, motion.v, motion.omega, dt);
    Pose::new(x, y, theta)
}

/// The one place a [`PeerState`] is made: none until the vehicle has a cluster and an order.
fn peer_state(
    id: u32,
    cluster: Option<usize>,
    order: Option<usize>,
    pose: Pose,
    state: MissionState,
    t: f64,
) -> Option<PeerState> {
    Some(PeerState {
        id,
        cluster: cluster?,
        order: order?,
        pose,
        state,
        t,
    })
}

/// An agent of ours (this vehicle, a virtual one) at `pose` as a peer sees it at `t`.
pub(super) fn agent_peer(agent: &VehicleAgent, pose: Pose, t: f64) -> Option<PeerState> {
    let a = agent.assignment?;
    peer_state(
        agent.id,
        Some(a.cluster),
        Some(a.order),
        pose,
        agent.state(),
        t,
    )
}

/// The peer-view stage: each real peer's last report, carried along its reported motion to
/// `lag` ahead of `now`.
pub(super) fn peer_view(
    reports: &BTreeMap<u32, FleetReport>,
    now: f64,
    lag: f64,
) -> Vec<PeerState> {
    reports
        .values()
        .filter_map(|r| {
            let reported = Pose::new(r.x, r.y, r.yaw);
            let pose = if lag > 0.0 {
                let motion = Motion {
                    v: r.v,
                    omega: r.omega,
                };
                carried(reported, motion, now + lag - r.t)
            } else {
                reported
            };
            peer_state(r.id, r.cluster, r.order, pose, r.state, r.t)
        })
        .collect()
}

pub(super) struct VirtualsInput<'a> {
    pub(super) dt: f64,
    pub(super) now: f64,
    pub(super) lag: f64,
    /// This vehicle as the virtual ones see it.
    pub(super) own: Option<PeerState>,
    pub(super) targets: &'a TargetSet,
}

/// The virtuals stage's output.
pub(super) struct SteppedVirtuals {
    /// The virtual peers as the controller sees them (carried by the lag).
    pub(super) seen: Vec<PeerState>,
    pub(super) records: Vec<Telemetry>,
}

/// The virtuals stage: steps every virtual vehicle once (each sees this vehicle and the other
/// virtual ones as they were before the step), records it, and moves it by eq. 2-4.
pub(super) fn step_virtuals(
    virtuals: &mut [VirtualPeer],
    input: &VirtualsInput,
) -> SteppedVirtuals {
    let now = input.now;
    let before: Vec<PeerState> = input
        .own
        .into_iter()
        .chain(
            virtuals
                .iter()
                .filter_map(|vp| agent_peer(&vp.agent, vp.pose, now)),
        )
        .collect();
    let mut records = Vec::with_capacity(virtuals.len());
    for vp in virtuals.iter_mut() {
        let state = OwnState {
            t: now,
            pose: vp.pose,
            v: vp.motion.v,
            omega: vp.motion.omega,
        };
        let out = vp.agent.step(now, &state, &before, input.targets);
        vp.motion = Motion {
            v: out.v,
            omega: out.omega,
        };
        let report = FleetReport {
            id: vp.agent.id,
            t: now,
            x: vp.pose.x,
            y: vp.pose.y,
            yaw: wrap_pi(vp.pose.theta),
            v: out.v,
            omega: out.omega,
            cluster: out.cluster,
            order: out.order,
            state: out.state,
        };
        records.push(peer_record(&report, Direction::Rx, true));
        vp.pose = vp.pose.step(out.v, out.omega, input.dt);
    }
    let seen = virtuals
        .iter()
        .filter_map(|vp| agent_peer(&vp.agent, carried(vp.pose, vp.motion, input.lag), now))
        .collect();
    SteppedVirtuals { seen, records }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(id: u32, t: f64, slot: Option<usize>) -> FleetReport {
        FleetReport {
            id,
            t,
            x: 0.0,
            y: 0.0,
            yaw: 0.0,
            v: 1.0,
            omega: 0.0,
            cluster: slot,
            order: slot,
            state: MissionState::Transit,
        }
    }

    #[test]
    fn peers_are_carried_to_lag_ahead_and_unassigned_ones_are_left_out() {
        let reports: BTreeMap<u32, FleetReport> =
            [(1, report(1, 9.0, Some(0))), (2, report(2, 9.0, None))]
                .into_iter()
                .collect();
        let now = peer_view(&reports, 10.0, 0.0);
        assert_eq!(now.len(), 1);
        assert_eq!((now[0].id, now[0].pose.x, now[0].t), (1, 0.0, 9.0));
        let ahead = peer_view(&reports, 10.0, 0.5);
        assert!((ahead[0].pose.x - 1.5).abs() < 1e-9, "{:?}", ahead[0].pose);
    }

    #[test]
    fn a_pose_is_not_carried_backwards_or_by_an_unknown_motion() {
        let p = Pose::new(1.0, 2.0, 0.3);
        let m = Motion { v: 1.0, omega: 0.1 };
        assert_eq!(carried(p, m, -1.0), p);
        assert_eq!(carried(p, Motion { v: f64::NAN, ..m }, 1.0), p);
        assert_ne!(carried(p, m, 1.0), p);
    }

    #[test]
    fn the_estimate_is_absent_until_the_estimator_has_one() {
        let estimator = EstimatorConfig::default()
            .build()
            .expect("default estimator");
        let e = estimate(
            estimator.as_ref(),
            &EstimateInput {
                now: 0.0,
                lag: 0.5,
                estimator: "x",
                fix_latency_s: None,
                fixes_rejected: 0,
            },
        );
        assert!(e.present.is_none() && e.ahead.is_none() && e.records.is_empty());
    }

    #[test]
    fn no_virtual_peers_step_to_nothing() {
        let set = TargetSet::new(vec![mission::targets::Target::at(0.0, 0.0)]);
        let stepped = step_virtuals(
            &mut [],
            &VirtualsInput {
                dt: 0.5,
                now: 0.0,
                lag: 0.0,
                own: None,
                targets: &set,
            },
        );
        assert!(stepped.seen.is_empty() && stepped.records.is_empty());
    }
}
