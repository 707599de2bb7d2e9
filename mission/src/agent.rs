//! The per-vehicle mission state machine (transit to the boundary point, wait, circumnavigate,
//! plus hold and abort) and its one pure step, shared by the simulator and the executive.

use crate::allocation::Assignment;
use crate::control::{
    circle_command, default_rho_saturation, heading_law, CircleSettings, Gains, Guard,
};
use crate::geometry::{bearing, circle_errors, phase_error, wrap_pi, Direction, Pose};
use crate::targets::{Target, TargetSet};
use serde::{Deserialize, Serialize};

/// A vehicle's identifier within the fleet.
pub type VehicleId = u32;

/// The mission state of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MissionState {
    /// Driving straight to the boundary point.
    Transit,
    /// Within rho_o of the boundary point, waiting for the rest of the cluster.
    Wait,
    /// Circling (eq. 16, 22).
    Circumnavigate,
    /// Imposed by the executive's safety envelope: hold where the hold started.
    Hold,
    /// Imposed by the executive: no motion commanded (v = 0, omega = 0); terminal.
    Abort,
}

impl MissionState {
    pub fn as_str(self) -> &'static str {
        match self {
            MissionState::Transit => "transit",
            MissionState::Wait => "wait",
            MissionState::Circumnavigate => "circumnavigate",
            MissionState::Hold => "hold",
            MissionState::Abort => "abort",
        }
    }
}

/// The logged name of the state (telemetry's vocabulary mirrors ours: it uses none of our crates).
impl From<MissionState> for telemetry::MissionState {
    fn from(state: MissionState) -> Self {
        match state {
            MissionState::Transit => telemetry::MissionState::Transit,
            MissionState::Wait => telemetry::MissionState::Wait,
            MissionState::Circumnavigate => telemetry::MissionState::Circumnavigate,
            MissionState::Hold => telemetry::MissionState::Hold,
            MissionState::Abort => telemetry::MissionState::Abort,
        }
    }
}

/// What a waiting (or holding) vehicle does: the paper pauses motion (`stop`); an AUV that
/// cannot stop loiters at v_min, steering back towards its hold point.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum WaitMode {
    #[default]
    Stop,
    Loiter,
}

/// Where a vehicle starts: with the initialisation of Alg. 1 (transit, wait) or circling at once.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum StartMode {
    #[default]
    Initialise,
    Circumnavigate,
}

/// When the vehicles of a cluster stop the initialisation and start circling.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum StartWhen {
    /// Ours, a barrier: every vehicle of the cluster waits within rho_o of its boundary point.
    #[default]
    AllWaiting,
    /// Sec. 2.5's test: every vehicle of the cluster is closer to the cluster's centre X_o than
    /// R_des + rho_o, waiting or still in transit (then it starts from where it is).
    AllCloseToCentre,
}

/// Which speed eq. 16's feedback-linearisation term uses.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum TurnRateSpeed {
    /// The v commanded in the same step (the paper's simulation).
    #[default]
    Commanded,
    /// The estimated speed (`OwnState::v`), as the paper's field tests did.
    Estimated,
}

/// Everything that configures one vehicle's agent (the config builds it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct AgentConfig {
    pub gains: Gains,
    /// This vehicle's desired radius.
    pub r_des: f64,
    /// Desired phase offset to the predecessor (default 2 pi / n_c).
    pub delta_gamma: f64,
    pub direction: Direction,
    /// Look-ahead in control steps for choosing the tracked target (sec. 2.4).
    pub tau: u32,
    /// Distance to the boundary point below which a vehicle waits.
    pub rho_o: f64,
    /// Speed in transit (clamped to [v_min, v_max]).
    pub transit_speed: f64,
    /// Heading P-gain (1/s) in transit, loiter and the standoff escape.
    pub heading_gain: f64,
    /// Turn-rate limit (rad/s) applied to every command, if any.
    pub omega_max: Option<f64>,
    pub wait_mode: WaitMode,
    /// After this long waiting, start circling even if some of the cluster never arrived.
    pub start_timeout: f64,
    /// Peer reports older than this are ignored (their e terms are dropped).
    pub peer_timeout: f64,
    /// Inside this distance of the tracked target the vehicle steers away.
    pub min_standoff: f64,
    /// Saturation (m) of eq. 16's rho feedback term (`control::turn_rate`); None: the paper's
    /// law exactly, which from far starts (|rho| >> K_beta / K_rho) commands turns that alias.
    pub rho_saturation: Option<f64>,
    pub start: StartMode,
    /// The cluster's start test; either way `start_timeout` starts a vehicle that waited that long.
    pub start_when: StartWhen,
    pub turn_rate_speed: TurnRateSpeed,
}

impl AgentConfig {
    /// Defaults around the given gains, radius and cluster size: Delta gamma = 2 pi / n_c,
    /// transit at v_nom, tau = 1, rho_o = R_des / 4, min standoff R_des / 4, heading gain 1/s,
    /// no turn-rate limit, stop while waiting, start when all wait (timeout 120 s), peer timeout
    /// 5 s, the default rho saturation, eq. 16 with the commanded v.
    pub fn new(gains: Gains, r_des: f64, n_c: usize) -> Self {
        Self {
            gains,
            r_des,
            delta_gamma: std::f64::consts::TAU / n_c.max(1) as f64,
            direction: Direction::Clockwise,
            tau: 1,
            rho_o: r_des / 4.0,
            transit_speed: gains.v_nom,
            heading_gain: 1.0,
            omega_max: None,
            wait_mode: WaitMode::Stop,
            start_timeout: 120.0,
            peer_timeout: 5.0,
            min_standoff: r_des / 4.0,
            rho_saturation: default_rho_saturation(&gains),
            start: StartMode::Initialise,
            start_when: StartWhen::AllWaiting,
            turn_rate_speed: TurnRateSpeed::Commanded,
        }
    }
}

/// This vehicle's own state: pose and estimated motion at time t.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct OwnState {
    pub t: f64,
    pub pose: Pose,
    /// Estimated forward speed (m/s).
    pub v: f64,
    /// Estimated turn rate (rad/s).
    pub omega: f64,
}

/// A peer's last report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct PeerState {
    pub id: VehicleId,
    pub cluster: usize,
    pub order: usize,
    pub pose: Pose,
    pub state: MissionState,
    /// The report's time (mission time).
    pub t: f64,
}

/// One step's result: the command and everything worth logging about it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct AgentOutput {
    pub t: f64,
    pub v: f64,
    pub omega: f64,
    /// The state after this step.
    pub state: MissionState,
    pub cluster: Option<usize>,
    pub order: Option<usize>,
    /// The tracked target's index (circling only).
    pub target: Option<usize>,
    /// Errors about the tracked target (circling only).
    pub rho: Option<f64>,
    pub beta: Option<f64>,
    /// Bearing about the cluster centroid X_o (used for eq. 10).
    pub gamma: Option<f64>,
    /// e_i to the predecessor (None for order 0 or a missing/stale predecessor).
    pub e: Option<f64>,
    /// e_{i+1} of the successor as seen here (None for order n-1 or a missing successor).
    pub e_next: Option<f64>,
    pub guard: Guard,
}

/// The mission state machine of one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleAgent {
    pub id: VehicleId,
    pub config: AgentConfig,
    pub assignment: Option<Assignment>,
    state: MissionState,
    /// When the vehicle started waiting.
    wait_since: Option<f64>,
    /// Hold: where it holds and the state to return to on release.
    hold_point: Option<(f64, f64)>,
    resume: Option<MissionState>,
    /// The target of the last circling step: where the next nearest-target search starts.
    nearest_hint: Option<usize>,
}

impl VehicleAgent {
    /// A new agent; without an assignment (no targets) it holds where it first steps.
    pub fn new(id: VehicleId, config: AgentConfig, assignment: Option<Assignment>) -> Self {
        let state = match (assignment, config.start) {
            (None, _) => MissionState::Hold,
            (Some(_), StartMode::Circumnavigate) => MissionState::Circumnavigate,
            (Some(_), StartMode::Initialise) => MissionState::Transit,
        };
        Self {
            id,
            config,
            assignment,
            state,
            wait_since: None,
            hold_point: None,
            resume: None,
            nearest_hint: None,
        }
    }

    pub fn state(&self) -> MissionState {
        self.state
    }

    /// Imposed by the safety envelope: hold where the vehicle is at its next step.
    pub fn hold(&mut self) {
        if matches!(self.state, MissionState::Hold | MissionState::Abort) {
            return;
        }
        self.resume = Some(self.state);
        self.state = MissionState::Hold;
        self.hold_point = None;
    }

    /// Ends an imposed hold, back to the state it interrupted.
    pub fn release(&mut self) {
        if self.state == MissionState::Hold {
            if let Some(s) = self.resume.take() {
                self.state = s;
                self.hold_point = None;
            }
        }
    }

    /// Imposed by the executive; terminal.
    pub fn abort(&mut self) {
        self.state = MissionState::Abort;
    }

    fn fresh<'a>(&self, now: f64, peers: &'a [PeerState]) -> impl Iterator<Item = &'a PeerState> {
        let (id, timeout) = (self.id, self.config.peer_timeout);
        let cluster = self.assignment.map(|a| a.cluster);
        peers.iter().filter(move |p| {
            p.id != id && Some(p.cluster) == cluster && now - p.t <= timeout && p.t <= now + timeout
        })
    }

    /// One control step at time `now`.
    pub fn step(
        &mut self,
        now: f64,
        own: &OwnState,
        peers: &[PeerState],
        targets: &TargetSet,
    ) -> AgentOutput {
        let cfg = self.config;
        let g = cfg.gains;
        let mut out = AgentOutput {
            t: now,
            v: 0.0,
            omega: 0.0,
            state: self.state,
            cluster: self.assignment.map(|a| a.cluster),
            order: self.assignment.map(|a| a.order),
            target: None,
            rho: None,
            beta: None,
            gamma: None,
            e: None,
            e_next: None,
            guard: Guard::None,
        };
        let Some(asg) = self.assignment else {
            self.hold_at(own, &mut out);
            return out;
        };
        if self.state == MissionState::Transit {
            let (bx, by) = asg.boundary_point;
            if own.pose.distance_to(bx, by) < cfg.rho_o {
                self.state = MissionState::Wait;
                self.wait_since = Some(now);
            }
        }
        if matches!(self.state, MissionState::Transit | MissionState::Wait) {
            let timed_out = self.state == MissionState::Wait
                && now - *self.wait_since.get_or_insert(now) >= cfg.start_timeout;
            if timed_out || self.cluster_ready(now, own, peers, targets, asg) {
                self.state = MissionState::Circumnavigate;
            }
        }
        out.state = self.state;
        match self.state {
            MissionState::Abort => {}
            MissionState::Hold => self.hold_at(own, &mut out),
            MissionState::Transit => {
                out.v = g.clamp_speed(cfg.transit_speed);
                let clearance = cfg.min_standoff.max(cfg.r_des - cfg.rho_o);
                let heading = transit_heading(
                    (own.pose.x, own.pose.y),
                    asg.boundary_point,
                    targets.targets(),
                    clearance,
                );
                out.omega = heading_law(own.pose.theta, heading, cfg.heading_gain, cfg.omega_max);
            }
            MissionState::Wait => self.wait_at(own, asg.boundary_point, &mut out),
            MissionState::Circumnavigate => {
                self.circle(now, own, peers, targets, asg, &mut out);
                self.nearest_hint = out.target.or(self.nearest_hint);
            }
        }
        out
    }

    /// The cluster's start test ([`StartWhen`]) on this vehicle and its fresh peers.
    fn cluster_ready(
        &self,
        now: f64,
        own: &OwnState,
        peers: &[PeerState],
        targets: &TargetSet,
        asg: Assignment,
    ) -> bool {
        // Distinct peers that pass (a peer may appear in several reports).
        let mut passing: Vec<VehicleId> = match self.config.start_when {
            StartWhen::AllWaiting => {
                if self.state != MissionState::Wait {
                    return false;
                }
                self.fresh(now, peers)
                    .filter(|p| {
                        matches!(p.state, MissionState::Wait | MissionState::Circumnavigate)
                    })
                    .map(|p| p.id)
                    .collect()
            }
            StartWhen::AllCloseToCentre => {
                let Some((cx, cy)) = targets.centroid(asg.cluster) else {
                    return false;
                };
                let reach = self.config.r_des + self.config.rho_o;
                if own.pose.distance_to(cx, cy) >= reach {
                    return false;
                }
                self.fresh(now, peers)
                    .filter(|p| p.pose.distance_to(cx, cy) < reach)
                    .map(|p| p.id)
                    .collect()
            }
        };
        passing.sort_unstable();
        passing.dedup();
        1 + passing.len() >= asg.cluster_size
    }

    fn hold_at(&mut self, own: &OwnState, out: &mut AgentOutput) {
        let p = *self.hold_point.get_or_insert((own.pose.x, own.pose.y));
        self.wait_at(own, p, out);
    }

    fn wait_at(&self, own: &OwnState, point: (f64, f64), out: &mut AgentOutput) {
        let cfg = &self.config;
        match cfg.wait_mode {
            WaitMode::Stop => {
                out.v = 0.0;
                out.omega = 0.0;
            }
            WaitMode::Loiter => {
                out.v = cfg.gains.clamp_speed(cfg.gains.v_min);
                let heading = bearing(own.pose.x, own.pose.y, point.0, point.1);
                out.omega = heading_law(own.pose.theta, heading, cfg.heading_gain, cfg.omega_max);
            }
        }
    }

    fn circle(
        &self,
        now: f64,
        own: &OwnState,
        peers: &[PeerState],
        targets: &TargetSet,
        asg: Assignment,
        out: &mut AgentOutput,
    ) {
        let cfg = &self.config;
        let g = &cfg.gains;
        let Some(j) = targets.nearest_predicted_from(
            asg.cluster,
            &own.pose,
            own.v,
            own.omega,
            g.dt,
            cfg.tau,
            self.nearest_hint,
        ) else {
            // No target to circle: hold position rather than guess.
            let p = (own.pose.x, own.pose.y);
            self.wait_at(own, p, out);
            return;
        };
        let t = targets.targets()[j];
        let errors = circle_errors(&own.pose, t.x, t.y, cfg.r_des, cfg.direction);
        out.target = Some(j);
        out.rho = Some(errors.rho);
        out.beta = Some(errors.beta);
        // Phase is measured about the cluster centroid X_o (paper-notes).
        let (cx, cy) = targets.centroid(asg.cluster).unwrap_or((t.x, t.y));
        let gamma = bearing(cx, cy, own.pose.x, own.pose.y);
        out.gamma = Some(gamma);
        let peer_gamma = |order: usize| {
            self.fresh(now, peers)
                .filter(|p| p.order == order)
                .max_by(|a, b| a.t.total_cmp(&b.t))
                .map(|p| bearing(cx, cy, p.pose.x, p.pose.y))
        };
        let e_own = if asg.order > 0 {
            peer_gamma(asg.order - 1)
                .map(|gp| phase_error(gamma, gp, cfg.delta_gamma, cfg.direction))
        } else {
            None
        };
        let e_next = if asg.order + 1 < asg.cluster_size {
            peer_gamma(asg.order + 1)
                .map(|gs| phase_error(gs, gamma, cfg.delta_gamma, cfg.direction))
        } else {
            None
        };
        out.e = e_own;
        out.e_next = e_next;
        let settings = CircleSettings {
            direction: cfg.direction,
            r_des: cfg.r_des,
            min_standoff: cfg.min_standoff,
            heading_gain: cfg.heading_gain,
            omega_max: cfg.omega_max,
            rho_saturation: cfg.rho_saturation,
        };
        let v_turn = match cfg.turn_rate_speed {
            TurnRateSpeed::Commanded => None,
            TurnRateSpeed::Estimated => Some(own.v),
        };
        let cmd = circle_command(g, &settings, &errors, own.pose.theta, e_own, e_next, v_turn);
        out.v = cmd.v;
        out.omega = cmd.omega;
        out.guard = cmd.guard;
    }
}

/// The heading of a transit leg from `from` to `goal` that keeps `clearance` from every target
/// (a boundary point can lie beyond a target): straight at the goal when the segment clears every
/// target; else along the tangent to the clearance circle of the nearest target the segment cuts,
/// on the side nearer the goal; from inside a circle, tangentially and outwards (radially out at
/// its centre), so the vehicle spirals out instead of crossing the target.
pub fn transit_heading(
    from: (f64, f64),
    goal: (f64, f64),
    targets: &[Target],
    clearance: f64,
) -> f64 {
    let (x, y) = from;
    let to_goal = bearing(x, y, goal.0, goal.1);
    let (gx, gy) = (goal.0 - x, goal.1 - y);
    let len2 = gx * gx + gy * gy;
    // The nearest target whose clearance circle the straight leg cuts.
    let blocking = targets
        .iter()
        .filter(|t| {
            let s = if len2 > 0.0 {
                (((t.x - x) * gx + (t.y - y) * gy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (x + s * gx - t.x).hypot(y + s * gy - t.y) < clearance
        })
        .map(|t| (t, (t.x - x).hypot(t.y - y)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some((t, d)) = blocking else {
        return to_goal;
    };
    // Of two candidate headings, the one that turns less away from the goal.
    let nearer_goal = |a: f64, b: f64| {
        if wrap_pi(a - to_goal).abs() <= wrap_pi(b - to_goal).abs() {
            a
        } else {
            b
        }
    };
    if d > clearance {
        let to_target = bearing(x, y, t.x, t.y);
        let half = (clearance / d).asin();
        nearer_goal(to_target + half, to_target - half)
    } else {
        let away = bearing(t.x, t.y, x, y);
        let swing = std::f64::consts::FRAC_PI_2 * (d / clearance);
        wrap_pi(nearer_goal(away + swing, away - swing))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transit_heading_is_straight_when_clear() {
        let t = [Target::at(10.0, 10.0)];
        let h = transit_heading((0.0, 0.0), (20.0, 0.0), &t, 5.0);
        assert!(h.abs() < 1e-12, "{h}");
    }

    #[test]
    fn transit_heading_takes_the_tangent_past_a_blocking_target() {
        // Target 0.5 m left of the leg, 10 m ahead, clearance 5 m: the tangents are at
        // atan2(0.5, 10) +- asin(5 / |(10, 0.5)|) = 2.86 deg +- 29.9 deg; the right one turns less.
        let t = [Target::at(10.0, 0.5)];
        let h = transit_heading((0.0, 0.0), (20.0, 0.0), &t, 5.0);
        let expected = 0.5f64.atan2(10.0) - (5.0 / 100.25f64.sqrt()).asin();
        assert!((expected + 0.4729).abs() < 1e-4, "{expected}");
        assert!((h - expected).abs() < 1e-9, "{h} vs {expected}");
    }

    #[test]
    fn transit_heading_spirals_out_from_inside() {
        let t = [Target::at(0.0, 0.0)];
        // At the centre side (1 m out on +x, goal far on -x): mostly radially out, swung 18 deg.
        let h = transit_heading((1.0, 0.0), (-30.0, 0.0), &t, 5.0);
        assert!(
            (h.abs() - std::f64::consts::FRAC_PI_2 * 0.2).abs() < 1e-9,
            "{h}"
        );
    }

    /// The lab geometry: start at (0, 0) heading north, one target at (20, 10), R_des = 8 m, its
    /// boundary point (28, 10) beyond it. Euler-steps the Table 1 field gains with a turn-rate
    /// limit like the Iver2's (0.13 rad/s) and checks the transit never comes within the
    /// clearance (R_des - rho_o = 5 m) less a 1 m allowance for the turning radius.
    #[test]
    fn transit_routes_around_the_target_to_a_far_boundary_point() {
        use crate::allocation::Assignment;
        use crate::control::Gains;
        let mut cfg = AgentConfig::new(Gains::table1_field(), 8.0, 1);
        cfg.rho_o = 3.0;
        cfg.omega_max = Some(0.13);
        let asg = Assignment {
            cluster: 0,
            order: 0,
            cluster_size: 1,
            boundary_point: (28.0, 10.0),
        };
        let mut agent = VehicleAgent::new(0, cfg, Some(asg));
        let targets = TargetSet::new(vec![Target::at(20.0, 10.0)]);
        let mut pose = Pose::new(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let mut min_d = f64::INFINITY;
        let mut arrived = false;
        for k in 0..400 {
            let own = OwnState {
                t: k as f64,
                pose,
                v: 0.56,
                omega: 0.0,
            };
            let out = agent.step(k as f64, &own, &[], &targets);
            if out.state != MissionState::Transit {
                arrived = true;
                break;
            }
            min_d = min_d.min(pose.distance_to(20.0, 10.0));
            pose = pose.step(out.v, out.omega, 1.0);
        }
        assert!(arrived, "never reached the boundary point");
        assert!(
            min_d >= 4.0,
            "came within {min_d:.2} m of the target in transit"
        );
    }
}
