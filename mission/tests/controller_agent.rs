//! The per-vehicle state machine: transit, wait, start (all waiting or timeout), circling with
//! peers, hold/abort; and the closed loop of Alg. 1's order with eq. 16/22 in both directions.

use mission::agent::{
    AgentConfig, AgentOutput, MissionState, OwnState, PeerState, StartMode, StartWhen,
    VehicleAgent, WaitMode,
};
use mission::allocation::{allocate, Assignment};
use mission::control::{Gains, Guard};
use mission::geometry::{wrap_pi, Direction, Pose};
use mission::targets::{Target, TargetSet};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

const DT: f64 = 0.1;

fn own(t: f64, pose: Pose, v: f64) -> OwnState {
    OwnState {
        t,
        pose,
        v,
        omega: 0.0,
    }
}

fn assignment(order: usize, n: usize, bp: (f64, f64)) -> Assignment {
    Assignment {
        cluster: 0,
        order,
        cluster_size: n,
        boundary_point: bp,
    }
}

fn peer(id: u32, order: usize, pose: Pose, state: MissionState, t: f64) -> PeerState {
    PeerState {
        id,
        cluster: 0,
        order,
        pose,
        state,
        t,
    }
}

/// A tiny simulation: every agent steps with the others' states of the same instant, then
/// the paper's Euler kinematics (eq. 2-4) move it. Returns the outputs per step.
fn simulate(
    agents: &mut [VehicleAgent],
    poses: &mut [Pose],
    targets: &TargetSet,
    steps: usize,
) -> Vec<Vec<AgentOutput>> {
    let mut last_v = vec![0.0; agents.len()];
    let mut last_omega = vec![0.0; agents.len()];
    let mut history = Vec::with_capacity(steps);
    for s in 0..steps {
        let now = s as f64 * DT;
        let peers: Vec<PeerState> = agents
            .iter()
            .zip(poses.iter())
            .map(|(a, p)| PeerState {
                id: a.id,
                cluster: a.assignment.map_or(usize::MAX, |x| x.cluster),
                order: a.assignment.map_or(0, |x| x.order),
                pose: *p,
                state: a.state(),
                t: now,
            })
            .collect();
        let mut outs = Vec::with_capacity(agents.len());
        for (i, a) in agents.iter_mut().enumerate() {
            let o = OwnState {
                t: now,
                pose: poses[i],
                v: last_v[i],
                omega: last_omega[i],
            };
            outs.push(a.step(now, &o, &peers, targets));
        }
        for (i, o) in outs.iter().enumerate() {
            poses[i] = poses[i].step(o.v, o.omega, DT);
            last_v[i] = o.v;
            last_omega[i] = o.omega;
        }
        history.push(outs);
    }
    history
}

#[test]
fn transit_heads_for_the_boundary_point_then_waits() {
    let g = Gains::table1_simulation();
    let cfg = AgentConfig {
        heading_gain: 2.0,
        omega_max: Some(1.0),
        ..AgentConfig::new(g, 8.0, 2)
    };
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let mut a = VehicleAgent::new(1, cfg, Some(assignment(0, 2, (8.0, 0.0))));
    assert_eq!(a.state(), MissionState::Transit);
    // At (8, -20) heading east, the point is due north: +pi/2 error * 2 -> clamped to 1.0.
    let out = a.step(0.0, &own(0.0, Pose::new(8.0, -20.0, 0.0), 0.0), &[], &set);
    assert_eq!(
        (out.state, out.v, out.omega),
        (MissionState::Transit, 2.5, 1.0)
    );
    // Heading north already: straight on.
    let out = a.step(
        0.1,
        &own(0.1, Pose::new(8.0, -20.0, FRAC_PI_2), 2.5),
        &[],
        &set,
    );
    assert!(out.omega.abs() < 1e-12);
    // Within rho_o = 2 m of the point: wait, and stop (the default wait mode).
    let out = a.step(
        0.2,
        &own(0.2, Pose::new(8.0, -1.5, FRAC_PI_2), 2.5),
        &[],
        &set,
    );
    assert_eq!(
        (out.state, out.v, out.omega),
        (MissionState::Wait, 0.0, 0.0)
    );
}

#[test]
fn loiter_wait_keeps_v_min_towards_the_point() {
    let g = Gains::table1_simulation();
    let cfg = AgentConfig {
        wait_mode: WaitMode::Loiter,
        ..AgentConfig::new(g, 8.0, 2)
    };
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let mut a = VehicleAgent::new(1, cfg, Some(assignment(0, 2, (8.0, 0.0))));
    // 1 m east of the point heading north: steer back west-ish (left turn), at v_min = 1.
    let out = a.step(
        0.0,
        &own(0.0, Pose::new(9.0, 0.0, FRAC_PI_2), 0.0),
        &[],
        &set,
    );
    assert_eq!(out.state, MissionState::Wait);
    assert_eq!(out.v, 1.0);
    assert!((out.omega - FRAC_PI_2).abs() < 1e-12, "{out:?}");
}

#[test]
fn starts_when_the_whole_cluster_is_waiting() {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let mut a = VehicleAgent::new(
        0,
        AgentConfig::new(g, 8.0, 3),
        Some(assignment(0, 3, (8.0, 0.0))),
    );
    let me = own(0.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 0.0);
    let p1 = Pose::new(-4.0, 6.9, 0.0);
    let p2 = Pose::new(-4.0, -6.9, 0.0);
    // One peer still in transit: keep waiting, even if the other peer reported twice.
    let peers = [
        peer(1, 1, p1, MissionState::Wait, 0.0),
        peer(1, 1, p1, MissionState::Wait, 0.0),
        peer(2, 2, p2, MissionState::Transit, 0.0),
    ];
    assert_eq!(a.step(0.0, &me, &peers, &set).state, MissionState::Wait);
    // A peer of another cluster does not count.
    let other = PeerState {
        cluster: 5,
        ..peer(2, 2, p2, MissionState::Wait, 1.0)
    };
    let peers = [peer(1, 1, p1, MissionState::Wait, 1.0), other];
    assert_eq!(a.step(1.0, &me, &peers, &set).state, MissionState::Wait);
    // Everyone waiting (or already started): circumnavigate, in this very step.
    let peers = [
        peer(1, 1, p1, MissionState::Wait, 2.0),
        peer(2, 2, p2, MissionState::Circumnavigate, 2.0),
    ];
    let out = a.step(2.0, &me, &peers, &set);
    assert_eq!(out.state, MissionState::Circumnavigate);
    assert!(out.v > 0.0 && out.rho.is_some());
}

/// Sec. 2.5's test (R_des 8 m + rho_o 2 m = 10 m about the centre) beside our barrier, on the
/// same two situations: the barrier waits for states, the paper's test for distances.
#[test]
fn the_papers_start_test_counts_distance_to_the_centre_not_waiting() {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let config = |start_when| AgentConfig {
        rho_o: 2.0,
        start_when,
        ..AgentConfig::new(g, 8.0, 2)
    };
    let agent =
        |start_when| VehicleAgent::new(0, config(start_when), Some(assignment(0, 2, (8.0, 0.0))));
    assert_eq!(
        AgentConfig::new(g, 8.0, 2).start_when,
        StartWhen::AllWaiting,
        "the default"
    );
    let near = Pose::new(-9.0, 0.0, 0.0);
    let far = Pose::new(-30.0, 0.0, 0.0);

    // 1. Still in transit, 9.5 m from the centre, the peer 9 m from it and in transit too.
    let me = own(0.0, Pose::new(0.0, 9.5, 0.0), 1.0);
    let peers = [peer(1, 1, near, MissionState::Transit, 0.0)];
    let mut barrier = agent(StartWhen::AllWaiting);
    assert_eq!(
        barrier.step(0.0, &me, &peers, &set).state,
        MissionState::Transit
    );
    let mut paper = agent(StartWhen::AllCloseToCentre);
    let out = paper.step(0.0, &me, &peers, &set);
    assert_eq!(out.state, MissionState::Circumnavigate);
    assert!(out.rho.is_some(), "circles in this very step: {out:?}");

    // 2. Waiting at the boundary point, the peer waiting 30 m out (a stale peer, or one 10 m
    // or more from the centre, never counts).
    let me = own(1.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 0.0);
    let peers = [peer(1, 1, far, MissionState::Wait, 1.0)];
    let mut barrier = agent(StartWhen::AllWaiting);
    assert_eq!(
        barrier.step(1.0, &me, &peers, &set).state,
        MissionState::Circumnavigate
    );
    let mut paper = agent(StartWhen::AllCloseToCentre);
    assert_eq!(paper.step(1.0, &me, &peers, &set).state, MissionState::Wait);
    let edge = [peer(
        1,
        1,
        Pose::new(-10.0, 0.0, 0.0),
        MissionState::Wait,
        2.0,
    )];
    assert_eq!(paper.step(2.0, &me, &edge, &set).state, MissionState::Wait);
    let stale = [peer(1, 1, near, MissionState::Wait, -10.0)];
    assert_eq!(paper.step(3.0, &me, &stale, &set).state, MissionState::Wait);
    let peers = [peer(1, 1, near, MissionState::Wait, 4.0)];
    assert_eq!(
        paper.step(4.0, &me, &peers, &set).state,
        MissionState::Circumnavigate
    );

    // 3. The wait timeout (120 s) still starts a vehicle whose peer never comes close.
    let mut paper = agent(StartWhen::AllCloseToCentre);
    let peers = [peer(1, 1, far, MissionState::Wait, 0.0)];
    assert_eq!(paper.step(0.0, &me, &peers, &set).state, MissionState::Wait);
    assert_eq!(paper.step(119.9, &me, &[], &set).state, MissionState::Wait);
    assert_eq!(
        paper.step(120.0, &me, &[], &set).state,
        MissionState::Circumnavigate
    );
}

#[test]
fn a_lost_vehicle_cannot_block_the_start() {
    let g = Gains::table1_simulation();
    let cfg = AgentConfig {
        start_timeout: 30.0,
        ..AgentConfig::new(g, 8.0, 2)
    };
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let mut a = VehicleAgent::new(0, cfg, Some(assignment(0, 2, (8.0, 0.0))));
    let me = own(0.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 0.0);
    assert_eq!(a.step(10.0, &me, &[], &set).state, MissionState::Wait);
    // A stale "waiting" report (older than peer_timeout = 5 s) does not count either.
    let stale = [peer(
        1,
        1,
        Pose::new(-8.0, 0.0, 0.0),
        MissionState::Wait,
        20.0,
    )];
    assert_eq!(a.step(39.9, &me, &stale, &set).state, MissionState::Wait);
    // 30 s after it started waiting (at t = 10) it goes alone.
    assert_eq!(
        a.step(40.0, &me, &stale, &set).state,
        MissionState::Circumnavigate
    );
}

#[test]
fn circling_uses_fresh_neighbours_and_drops_missing_terms() {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let cfg = AgentConfig {
        start: StartMode::Circumnavigate,
        delta_gamma: FRAC_PI_2,
        ..AgentConfig::new(g, 8.0, 3)
    };
    // Order 1 of 3 at gamma = 0 on the circle, tangent (clockwise).
    let mut a = VehicleAgent::new(1, cfg, Some(assignment(1, 3, (8.0, 0.0))));
    assert_eq!(a.state(), MissionState::Circumnavigate);
    let me = own(0.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 2.5);
    // Predecessor at gamma = -pi/2 + 0.1 (gap pi/2 - 0.1: e_1 = 0.1), successor at pi/2 + 0.05
    // (gap for e_2 = pi/2 + 0.05: e_2 = -0.05).
    let pred = peer(
        0,
        0,
        Pose::new(
            8.0 * (-FRAC_PI_2 + 0.1).cos(),
            8.0 * (-FRAC_PI_2 + 0.1).sin(),
            0.0,
        ),
        MissionState::Circumnavigate,
        0.0,
    );
    let succ = peer(
        2,
        2,
        Pose::new(
            8.0 * (FRAC_PI_2 + 0.05).cos(),
            8.0 * (FRAC_PI_2 + 0.05).sin(),
            0.0,
        ),
        MissionState::Circumnavigate,
        0.0,
    );
    let out = a.step(0.0, &me, &[pred, succ], &set);
    assert!(
        (out.e.unwrap() - 0.1).abs() < 1e-9 && (out.e_next.unwrap() + 0.05).abs() < 1e-9,
        "{out:?}"
    );
    // eq. 22 on the circle (rho = beta = 0): v = 2.5 + 8 * 5 * (-0.05 - 0.1) = -3.5 -> v_min.
    assert_eq!(out.v, 1.0);
    // Without the successor only -e_1 counts: same clamp; without both: v_nom exactly.
    let out = a.step(0.0, &me, &[], &set);
    assert_eq!((out.e, out.e_next, out.v), (None, None, 2.5));
    // A stale predecessor (older than 5 s) is dropped, the fresh successor kept:
    // v = 2.5 + 40 * (-0.05) = 0.5 -> v_min; successor ahead by 0.01 instead: 2.5 - 0.4 = 2.1.
    let stale_pred = PeerState { t: -6.0, ..pred };
    let out = a.step(0.0, &me, &[stale_pred, succ], &set);
    assert_eq!(out.e, None);
    assert!(out.e_next.is_some());
    let succ2 = peer(
        2,
        2,
        Pose::new(
            8.0 * (FRAC_PI_2 + 0.01).cos(),
            8.0 * (FRAC_PI_2 + 0.01).sin(),
            0.0,
        ),
        MissionState::Circumnavigate,
        0.0,
    );
    let out = a.step(0.0, &me, &[succ2], &set);
    assert!((out.v - 2.1).abs() < 1e-9, "{out:?}");
    assert_eq!(out.guard, Guard::None);
}

#[test]
fn chain_ends_have_one_phase_term() {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let cfg = AgentConfig {
        start: StartMode::Circumnavigate,
        ..AgentConfig::new(g, 8.0, 2)
    };
    let p0 = Pose::new(8.0, 0.0, -FRAC_PI_2);
    let p1 = Pose::new(-8.0, 0.0, FRAC_PI_2);
    let mut first = VehicleAgent::new(0, cfg, Some(assignment(0, 2, (8.0, 0.0))));
    let mut last = VehicleAgent::new(1, cfg, Some(assignment(1, 2, (-8.0, 0.0))));
    let peers = [
        peer(0, 0, p0, MissionState::Circumnavigate, 0.0),
        peer(1, 1, p1, MissionState::Circumnavigate, 0.0),
    ];
    let o0 = first.step(0.0, &own(0.0, p0, 2.5), &peers, &set);
    let o1 = last.step(0.0, &own(0.0, p1, 2.5), &peers, &set);
    assert!(o0.e.is_none() && o0.e_next.is_some());
    assert!(o1.e.is_some() && o1.e_next.is_none());
    // Both see the same e_1 (pi apart, Delta gamma = pi: 0).
    assert!(o0.e_next.unwrap().abs() < 1e-12 && o1.e.unwrap().abs() < 1e-12);
}

#[test]
fn hold_release_and_abort() {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let cfg = AgentConfig {
        start: StartMode::Circumnavigate,
        wait_mode: WaitMode::Loiter,
        ..AgentConfig::new(g, 8.0, 1)
    };
    let mut a = VehicleAgent::new(0, cfg, Some(assignment(0, 1, (8.0, 0.0))));
    a.hold();
    let out = a.step(0.0, &own(0.0, Pose::new(8.0, 0.0, 0.0), 2.5), &[], &set);
    assert_eq!((out.state, out.v), (MissionState::Hold, 1.0));
    // The hold point is where the hold started: 5 m east of it, heading east -> turn around.
    let out = a.step(1.0, &own(1.0, Pose::new(13.0, 0.0, 0.0), 1.0), &[], &set);
    assert!((out.omega.abs() - PI).abs() < 1e-9, "{out:?}");
    a.release();
    let out = a.step(
        2.0,
        &own(2.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 1.0),
        &[],
        &set,
    );
    assert_eq!(out.state, MissionState::Circumnavigate);
    a.abort();
    a.release(); // an abort is not released
    let out = a.step(
        3.0,
        &own(3.0, Pose::new(8.0, 0.0, -FRAC_PI_2), 1.0),
        &[],
        &set,
    );
    assert_eq!(
        (out.state, out.v, out.omega),
        (MissionState::Abort, 0.0, 0.0)
    );
}

#[test]
fn unassigned_vehicle_holds() {
    let g = Gains::table1_simulation();
    let mut a = VehicleAgent::new(9, AgentConfig::new(g, 8.0, 1), None);
    let out = a.step(
        0.0,
        &own(0.0, Pose::new(1.0, 2.0, 0.0), 0.0),
        &[],
        &TargetSet::new(vec![]),
    );
    assert_eq!(
        (out.state, out.v, out.omega),
        (MissionState::Hold, 0.0, 0.0)
    );
}

#[test]
fn agent_types_serialize() {
    let g = Gains::table1_simulation();
    let a = VehicleAgent::new(
        3,
        AgentConfig::new(g, 8.0, 4),
        Some(assignment(2, 4, (1.0, 2.0))),
    );
    let json = serde_json::to_string(&a).unwrap();
    let back: VehicleAgent = serde_json::from_str(&json).unwrap();
    assert_eq!(back, a);
    assert!(json.contains("\"transit\""), "{json}");
    // The logged types carry JSON schemas (for the MCAP channels).
    let schema = serde_json::to_string(&schemars::schema_for!(AgentOutput)).unwrap();
    for field in [
        "\"rho\"",
        "\"e_next\"",
        "\"guard\"",
        "\"circumnavigate\"",
        "\"cos_beta\"",
    ] {
        assert!(schema.contains(field), "{field} missing from {schema}");
    }
}

/// Starts n vehicles scattered around one target, runs Alg. 1 + the full state machine, and
/// returns the last outputs and the final poses.
fn mission(direction: Direction, n: usize, steps: usize) -> (Vec<Vec<AgentOutput>>, Vec<Pose>) {
    let g = Gains::table1_simulation();
    let target = Target::at(3.0, -2.0);
    // Scattered starts: distances 25..45 m, bearings not in order of id.
    let mut poses: Vec<Pose> = (0..n)
        .map(|i| {
            let a = (i * 7 % n) as f64 * TAU / n as f64 + 0.3 * (i as f64).sin();
            let r = 25.0 + 20.0 * ((i * 3 % 5) as f64 / 5.0);
            Pose::new(
                target.x + r * a.cos(),
                target.y + r * a.sin(),
                0.4 * i as f64,
            )
        })
        .collect();
    let starts: Vec<(f64, f64)> = poses.iter().map(|p| (p.x, p.y)).collect();
    let alloc = allocate(&starts, &[target], 8.0, direction);
    let cfg = AgentConfig {
        direction,
        heading_gain: 1.0,
        omega_max: Some(1.0),
        ..AgentConfig::new(g, 8.0, n)
    };
    let mut agents: Vec<VehicleAgent> = (0..n)
        .map(|i| VehicleAgent::new(i as u32, cfg, alloc.assignments[i]))
        .collect();
    let set = TargetSet::with_groups(vec![target], &alloc.groups());
    let h = simulate(&mut agents, &mut poses, &set, steps);
    (h, poses)
}

fn check_converged(direction: Direction, n: usize) {
    // 200 s: transit (up to ~45 m at 2.5 m/s), then the phase chain with v saturating in
    // [1, 3] m/s (at most 0.25 rad/s relative phase rate) has ample time.
    let (h, poses) = mission(direction, n, 2000);
    let last = h.last().unwrap();
    for o in last {
        assert_eq!(o.state, MissionState::Circumnavigate);
        // Tolerances: the Euler discretisation (dt = 0.1 s) leaves a small steady offset in
        // rho and beta (paper-notes); measured here: rho = -0.078 m, beta = 0.0156 rad, e ~ 0.
        // 0.2 m and 0.05 rad bound it with margin, while a wrong sign or a diverging loop
        // would be metres and radians off.
        assert!(o.rho.unwrap().abs() < 0.2, "{direction:?} n {n}: {o:?}");
        assert!(o.beta.unwrap().abs() < 0.05, "{direction:?} n {n}: {o:?}");
        if let Some(e) = o.e {
            assert!(e.abs() < 0.01, "{direction:?} n {n}: {o:?}");
        }
    }
    // And the phases really are evenly spread: sorted bearings 2 pi / n apart.
    let mut gammas: Vec<f64> = poses.iter().map(|p| (p.y + 2.0).atan2(p.x - 3.0)).collect();
    gammas.sort_by(f64::total_cmp);
    for w in gammas.windows(2) {
        assert!((w[1] - w[0] - TAU / n as f64).abs() < 0.02, "{gammas:?}");
    }
    // The motion goes the chosen way: gamma decreases clockwise, increases counter-clockwise.
    let before: Vec<f64> = h[h.len() - 2].iter().map(|o| o.gamma.unwrap()).collect();
    let after: Vec<f64> = last.iter().map(|o| o.gamma.unwrap()).collect();
    for (b, a) in before.iter().zip(&after) {
        let d = wrap_pi(a - b);
        match direction {
            Direction::Clockwise => assert!(d < 0.0),
            Direction::CounterClockwise => assert!(d > 0.0),
        }
    }
    // Every vehicle went through transit first, and all but the last to arrive waited (the
    // last one finds everyone waiting and starts in the step it arrives).
    assert!(h[0].iter().all(|o| o.state == MissionState::Transit));
    let waited = (0..n)
        .filter(|&i| h.iter().any(|s| s[i].state == MissionState::Wait))
        .count();
    assert!(waited >= n - 1, "{waited} of {n} waited");
}

#[test]
fn alg1_order_converges_clockwise() {
    check_converged(Direction::Clockwise, 5);
}

#[test]
fn alg1_order_converges_counter_clockwise() {
    check_converged(Direction::CounterClockwise, 5);
}

#[test]
fn alg1_order_starts_the_chain_at_zero_phase_error() {
    // Right after the start every e is small: the order matches the boundary points'
    // angular order for the circling direction (a wrong order gives e of +-2 pi / n or more).
    for direction in [Direction::Clockwise, Direction::CounterClockwise] {
        let (h, _) = mission(direction, 6, 2000);
        let start = h
            .iter()
            .position(|s| s.iter().all(|o| o.state == MissionState::Circumnavigate))
            .expect("the mission started");
        for o in &h[start] {
            if let Some(e) = o.e {
                assert!(e.abs() < 0.3, "{direction:?}: {o:?}");
            }
        }
    }
}

#[test]
fn reversed_order_would_not_converge_to_the_same_spacing() {
    // The check above can fail: give the clockwise chain the counter-clockwise order and the
    // initial phase errors are about 2 pi / n * 2, i.e. far from zero.
    let n = 6;
    let target = Target::at(0.0, 0.0);
    let starts: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let a = TAU * k as f64 / n as f64;
            (8.0 * a.cos(), 8.0 * a.sin())
        })
        .collect();
    let right = allocate(&starts, &[target], 8.0, Direction::Clockwise);
    let wrong = allocate(&starts, &[target], 8.0, Direction::CounterClockwise);
    let e_of = |alloc: &mission::allocation::Allocation| {
        let mut worst: f64 = 0.0;
        for i in 0..n {
            let a = alloc.assignments[i].unwrap();
            if a.order == 0 {
                continue;
            }
            let j = (0..n)
                .find(|&j| alloc.assignments[j].unwrap().order == a.order - 1)
                .unwrap();
            let gi = starts[i].1.atan2(starts[i].0);
            let gj = starts[j].1.atan2(starts[j].0);
            let e = mission::geometry::phase_error(gi, gj, TAU / n as f64, Direction::Clockwise);
            worst = worst.max(e.abs());
        }
        worst
    };
    assert!(e_of(&right) < 1e-9);
    assert!(e_of(&wrong) > 1.0);
}

#[test]
fn per_vehicle_radius_circles_its_own_radius() {
    // Two vehicles, R_des = 10 and 12 (the paper's two-AUV test), Delta gamma = pi.
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let base = AgentConfig {
        start: StartMode::Circumnavigate,
        delta_gamma: PI,
        ..AgentConfig::new(g, 10.0, 2)
    };
    let mut agents = vec![
        VehicleAgent::new(0, base, Some(assignment(0, 2, (10.0, 0.0)))),
        VehicleAgent::new(
            1,
            AgentConfig {
                r_des: 12.0,
                min_standoff: 3.0,
                ..base
            },
            Some(assignment(1, 2, (-12.0, 0.0))),
        ),
    ];
    let mut poses = vec![Pose::new(20.0, 5.0, 2.0), Pose::new(-5.0, 18.0, -1.0)];
    let h = simulate(&mut agents, &mut poses, &set, 3000);
    let last = h.last().unwrap();
    let r0 = poses[0].x.hypot(poses[0].y);
    let r1 = poses[1].x.hypot(poses[1].y);
    assert!(
        (r0 - 10.0).abs() < 0.3 && (r1 - 12.0).abs() < 0.3,
        "r {r0} {r1}"
    );
    // Different radii with a common v_nom: the phase chain settles with v inside its limits.
    assert!(last[1].e.unwrap().abs() < 0.05, "{:?}", last[1]);
}

/// One vehicle circling from `start` with start = circumnavigate; returns the final |rho|.
fn final_rho(start: Pose, rho_saturation: Option<f64>) -> f64 {
    let g = Gains::table1_simulation();
    let set = TargetSet::new(vec![Target::at(0.0, 0.0)]);
    let cfg = AgentConfig {
        start: StartMode::Circumnavigate,
        rho_saturation,
        ..AgentConfig::new(g, 8.0, 1)
    };
    let mut agents = vec![VehicleAgent::new(
        0,
        cfg,
        Some(assignment(0, 1, (8.0, 0.0))),
    )];
    let mut poses = vec![start];
    let h = simulate(&mut agents, &mut poses, &set, 1200);
    h.last().unwrap()[0].rho.unwrap().abs()
}

#[test]
fn far_starts_converge_with_the_rho_saturation() {
    // 30 m out (rho = -22 m): the saturated law brings the vehicle to the circle within 120 s
    // (the Euler offset is 0.078 m); the paper's law alone, |K_rho rho| = 6.6 rad per step,
    // aliases and stays far out, which is why the saturation is the default.
    let g = Gains::table1_simulation();
    let sat = mission::control::default_rho_saturation(&g);
    for start in [
        Pose::new(30.0, 0.0, FRAC_PI_2),
        Pose::new(-12.0, 27.0, 0.3),
        Pose::new(3.0, 1.0, 2.0),
    ] {
        assert!(final_rho(start, sat) < 0.2, "{start:?}");
    }
    assert!(final_rho(Pose::new(30.0, 0.0, FRAC_PI_2), None) > 5.0);
}

#[test]
fn two_particle_clouds_each_get_an_evenly_phased_team() {
    // Cloud A: 40 particles within 4 m of (0, 0); cloud B: 20 within 3 m of (80, 0).
    // 6 vehicles: 4 to A, 2 to B (proportional). Phase is about each cloud's centroid.
    let g = Gains::table1_simulation();
    let mut targets = Vec::new();
    for k in 0..40 {
        let a = k as f64 * 2.399_963; // golden angle: an even, deterministic spread
        let r = 4.0 * ((k as f64 + 0.5) / 40.0).sqrt();
        targets.push(Target::at(r * a.cos(), r * a.sin()));
    }
    for k in 0..20 {
        let a = k as f64 * 2.399_963;
        let r = 3.0 * ((k as f64 + 0.5) / 20.0).sqrt();
        targets.push(Target::at(80.0 + r * a.cos(), r * a.sin()));
    }
    let mut poses = vec![
        Pose::new(-30.0, 5.0, 0.0),
        Pose::new(5.0, 30.0, 1.0),
        Pose::new(10.0, -35.0, 2.0),
        Pose::new(-20.0, -20.0, 3.0),
        Pose::new(110.0, 10.0, 4.0),
        Pose::new(70.0, -30.0, 5.0),
    ];
    let starts: Vec<(f64, f64)> = poses.iter().map(|p| (p.x, p.y)).collect();
    let alloc = allocate(&starts, &targets, 8.0, Direction::CounterClockwise);
    assert_eq!(alloc.clusters.len(), 2);
    let sizes: Vec<usize> = alloc
        .assignments
        .iter()
        .map(|a| a.unwrap().cluster_size)
        .collect();
    assert_eq!(sizes, vec![4, 4, 4, 4, 2, 2]);
    let mut agents: Vec<VehicleAgent> = (0..6)
        .map(|i| {
            let n_c = sizes[i];
            let cfg = AgentConfig {
                direction: Direction::CounterClockwise,
                omega_max: Some(1.0),
                tau: 5,
                ..AgentConfig::new(g, 8.0, n_c)
            };
            VehicleAgent::new(i as u32, cfg, alloc.assignments[i])
        })
        .collect();
    let set = TargetSet::with_groups(targets.clone(), &alloc.groups());
    let h = simulate(&mut agents, &mut poses, &set, 3000);
    // The last 50 s: every phase error settled, nobody closer than R_des - 0.5 m to any
    // particle (the tracked particle switches as the vehicle goes round, so rho about the
    // nearest one jitters a little more than about a single target).
    for s in &h[2500..] {
        for o in s {
            assert_eq!(o.state, MissionState::Circumnavigate);
            assert!(o.rho.unwrap() < 0.5, "{o:?}");
            if let Some(e) = o.e {
                assert!(e.abs() < 0.05, "{o:?}");
            }
        }
    }
    for (i, p) in poses.iter().enumerate() {
        let closest = targets
            .iter()
            .map(|t| (t.x - p.x).hypot(t.y - p.y))
            .fold(f64::INFINITY, f64::min);
        assert!(closest > 7.5, "vehicle {i} at {closest} m from a particle");
    }
}
