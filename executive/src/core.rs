//! The executive's pure core: frontseat data, peer reports and target sets in; helm commands,
//! fleet reports and log records out. No tokio, no clock: `now` is mission seconds, given.

use std::collections::BTreeMap;

use drivers::frontseat::{self as fs, FrontseatEvent, HelmCommand, LinkEvent};
use drivers::sentence::{Mode, Omp, Oms, SafetyError};
use estimation::geodesy::{Geodetic, LocalFrame};
use estimation::heading::{compass_to_yaw, wrap_pi, yaw_to_compass};
use estimation::motion::{HeadingSample, MotionEstimator, PositionFix};
use serde::{Deserialize, Serialize};

use crate::config::{CommandMode, ExecutiveConfig};
use crate::safety::{
    FixInput, FrontseatStatus, PeerSeen, SafeCommand, SafetyEnvelope, SafetyInputs, Transition,
    Verdict,
};
use mission::agent::{MissionState, OwnState, PeerState, VehicleAgent};
use mission::config::{Facts, MissionConfig};
use mission::geometry::Pose;
use mission::schedule::{Jump, TargetSchedule};
use mission::targets::{Target, TargetSet};
use telemetry::{self as tm, LogLevel, Telemetry};

/// Knots per metre per second.
const KNOTS_PER_MPS: f64 = 1.943_844_5;

/// What one vehicle tells the others over the fleet link, each report period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FleetReport {
    pub id: u32,
    /// Mission time of the pose (s).
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub omega: f64,
    pub cluster: Option<usize>,
    pub order: Option<usize>,
    pub state: MissionState,
}

/// A target set from the shore station's feed (ENU, the mission's frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedTargets {
    /// Time of validity (s).
    pub t: f64,
    pub targets: Vec<Target>,
}

/// What the helm should do this period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HelmAction {
    Hold(HelmCommand),
    Release,
}

/// One control period's result.
#[derive(Debug, Clone)]
pub struct Period {
    pub helm: HelmAction,
    /// This vehicle's report for the fleet (absent until it has an estimate).
    pub report: Option<FleetReport>,
    /// Everything to log, in order.
    pub records: Vec<Telemetry>,
}

/// Why the executive cannot start.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    #[error("vehicle {id} is not in the mission (known: {known:?})")]
    UnknownVehicle { id: u32, known: Vec<u32> },
    #[error("{0}")]
    Config(String),
}

/// A vehicle simulated in-process from the same kinematics and control law (Table 3's setup).
#[derive(Debug, Clone)]
struct VirtualPeer {
    agent: VehicleAgent,
    pose: Pose,
    motion: (f64, f64),
}

/// The executive of one vehicle.
pub struct ExecutiveCore {
    me: u32,
    dt: f64,
    exec: ExecutiveConfig,
    agent: VehicleAgent,
    frame: Option<LocalFrame>,
    estimator: Box<dyn MotionEstimator>,
    safety: Option<SafetyEnvelope>,
    peers: BTreeMap<u32, FleetReport>,
    virtuals: Vec<VirtualPeer>,
    schedule: TargetSchedule,
    /// The shore station's last set, moving by eq. 27 like the configured targets.
    feed: Option<TargetSchedule>,
    targets_logged_t: f64,
    /// Lines received from the frontseat ("lines", every decode error among them) and the decode
    /// errors by class, since the start.
    frontseat_counts: BTreeMap<String, u64>,
    /// When the counts were last logged, and whether they changed since.
    frontseat_counts_logged_t: f64,
    frontseat_counts_changed: bool,
    declination_deg: f64,
    fix: Option<FixInput>,
    last_rmc: Option<(f64, f64, String)>,
    heading_t: Option<f64>,
    link_up: bool,
    data_fresh: bool,
    mode: Option<Mode>,
    safety_error: Option<SafetyError>,
    start_t: f64,
    commanding: bool,
    /// Whether the estimator was last told of a command of ours.
    commands_fused: bool,
    fixes_rejected: u64,
}

fn event(t: f64, level: LogLevel, name: &str, message: impl Into<String>) -> Telemetry {
    Telemetry::LogEvent(tm::LogEvent::new(t, level, name, message))
}

fn target_set_record(t: f64, source: &str, set: &TargetSet) -> Telemetry {
    Telemetry::TargetSet(mission::targets::target_set_record(
        t,
        source,
        set.targets(),
    ))
}

impl ExecutiveCore {
    /// The executive of vehicle `me` for a checked mission, starting at mission time `t0`.
    pub fn new(
        mission: &MissionConfig,
        facts: &Facts,
        exec: &ExecutiveConfig,
        me: u32,
        t0: f64,
    ) -> Result<Self, CoreError> {
        let agents = facts.agents(mission);
        let known: Vec<u32> = agents.iter().map(|a| a.id).collect();
        let unknown = || CoreError::UnknownVehicle {
            id: me,
            known: known.clone(),
        };
        let index = agents.iter().position(|a| a.id == me).ok_or_else(unknown)?;
        let mut agent = agents[index].clone();
        agent.config.turn_rate_speed = exec.turn_rate_speed;
        let virtual_ids = exec.virtual_ids();
        let virtuals = agents
            .iter()
            .enumerate()
            .filter(|(_, a)| virtual_ids.contains(&a.id) && a.id != me)
            .map(|(i, a)| VirtualPeer {
                agent: a.clone(),
                pose: facts.initial_poses[i],
                motion: (0.0, 0.0),
            })
            .collect();
        let frame = match exec.origin {
            Some(origin) => {
                Some(LocalFrame::new(origin).map_err(|e| CoreError::Config(e.to_string()))?)
            }
            None => None,
        };
        let estimator = exec
            .estimator
            .build()
            .map_err(|e| CoreError::Config(e.to_string()))?;
        let safety = match &exec.safety {
            Some(s) => {
                Some(SafetyEnvelope::new(s.clone()).map_err(|e| CoreError::Config(e.to_string()))?)
            }
            None => None,
        };
        let jumps = mission
            .targets
            .iter()
            .enumerate()
            .flat_map(|(g, tg)| {
                tg.jumps.iter().map(move |j| Jump {
                    t: t0 + j.t,
                    group: g,
                    to: j.to,
                })
            })
            .collect();
        let schedule = TargetSchedule::new(
            t0,
            facts.targets.clone(),
            facts.target_group.clone(),
            facts.allocation.groups(),
            jumps,
        );
        Ok(ExecutiveCore {
            me,
            dt: mission.control.dt,
            exec: exec.clone(),
            agent,
            frame,
            estimator,
            safety,
            peers: BTreeMap::new(),
            virtuals,
            schedule,
            feed: None,
            targets_logged_t: f64::NEG_INFINITY,
            frontseat_counts: std::iter::once("lines")
                .chain(
                    drivers::sentence::ErrorClass::ALL
                        .iter()
                        .map(|c| c.as_str()),
                )
                .map(|k| (k.to_string(), 0))
                .collect(),
            frontseat_counts_logged_t: f64::NEG_INFINITY,
            frontseat_counts_changed: true,
            declination_deg: 0.0,
            fix: None,
            last_rmc: None,
            heading_t: None,
            link_up: false,
            data_fresh: false,
            mode: None,
            safety_error: None,
            start_t: t0,
            commanding: false,
            commands_fused: false,
            fixes_rejected: 0,
        })
    }

    pub fn id(&self) -> u32 {
        self.me
    }

    /// The ENU frame, once known.
    pub fn frame(&self) -> Option<&LocalFrame> {
        self.frame.as_ref()
    }

    pub fn state(&self) -> MissionState {
        self.agent.state()
    }

    /// Whether the last period commanded the helm.
    pub fn is_commanding(&self) -> bool {
        self.commanding
    }

    /// A frontseat event at mission time `now`; returns what to log.
    pub fn on_frontseat(&mut self, now: f64, ev: &FrontseatEvent) -> Vec<Telemetry> {
        let mut out = Vec::new();
        // The link is up once a sentence comes over it, not at connect: a frontseat that accepts
        // and closes at once (a dead bridge, a refusing simulator) must not clear "link down".
        if matches!(
            ev,
            FrontseatEvent::Osi { .. }
                | FrontseatEvent::Compass { .. }
                | FrontseatEvent::Gprmc { .. }
                | FrontseatEvent::Opi { .. }
                | FrontseatEvent::Ack { .. }
        ) {
            self.link_up = true;
        }
        if let FrontseatEvent::Line {
            direction: fs::Direction::In,
            ..
        } = ev
        {
            self.count_frontseat("lines");
        }
        match ev {
            FrontseatEvent::Line {
                direction, line, ..
            } => out.push(Telemetry::FrontseatSentence(tm::FrontseatSentence {
                direction: match direction {
                    fs::Direction::In => tm::Direction::Rx,
                    fs::Direction::Out => tm::Direction::Tx,
                },
                text: line.clone(),
            })),
            FrontseatEvent::DecodeError { error, .. } => {
                self.count_frontseat(error.class().as_str());
                out.push(event(
                    now,
                    LogLevel::Warning,
                    "frontseat.decode",
                    error.to_string(),
                ))
            }
            FrontseatEvent::Osi { osi, .. } => {
                if let Some(d) = osi.declination_deg {
                    self.declination_deg = d;
                }
                self.mode = Some(osi.mode.clone());
                self.safety_error = match &osi.error {
                    SafetyError::None => None,
                    other => Some(other.clone()),
                };
                // $OSI repeats the last fix; use it only until a $GPRMC (with its own time) is seen.
                if self.last_rmc.is_none() {
                    let changed = self
                        .fix
                        .is_none_or(|f| f.lat_deg != osi.lat_deg || f.lon_deg != osi.lon_deg);
                    if changed {
                        self.take_fix(now, osi.lat_deg, osi.lon_deg, "osi", &mut out);
                    }
                }
            }
            FrontseatEvent::Gprmc { gprmc, .. } => {
                if let (true, Some(lat), Some(lon)) = (gprmc.valid, gprmc.lat_deg, gprmc.lon_deg) {
                    let stamp = format!("{:?}", gprmc.time);
                    let new = self
                        .last_rmc
                        .as_ref()
                        .is_none_or(|(la, lo, s)| *s != stamp || *la != lat || *lo != lon);
                    if new {
                        self.last_rmc = Some((lat, lon, stamp));
                        self.take_fix(now, lat, lon, "gprmc", &mut out);
                    }
                }
            }
            FrontseatEvent::Compass { compass, .. } => {
                let yaw = compass_to_yaw(compass.heading_deg, self.declination_deg);
                self.heading_t = Some(now);
                if let Err(e) = self.estimator.on_heading(HeadingSample { t: now, yaw }) {
                    out.push(event(
                        now,
                        LogLevel::Warning,
                        "estimator.heading",
                        e.to_string(),
                    ));
                }
                out.push(Telemetry::CompassHeading(tm::CompassHeading {
                    t: now,
                    compass_deg: compass.heading_deg,
                    declination_deg: self.declination_deg,
                    yaw,
                }));
            }
            FrontseatEvent::Ack { ack, .. } => {
                if !ack.is_ok() {
                    out.push(event(
                        now,
                        LogLevel::Warning,
                        "frontseat.ack",
                        format!("{ack:?}"),
                    ));
                }
            }
            FrontseatEvent::Opi { .. } => {}
            FrontseatEvent::Link(link) => match link {
                LinkEvent::StateChanged { from, to, .. } => {
                    out.push(Telemetry::LinkState(tm::LinkState {
                        link: "frontseat".into(),
                        state: format!("{to:?}"),
                        previous: Some(format!("{from:?}")),
                        detail: String::new(),
                    }))
                }
                LinkEvent::ConditionRaised { condition, .. } => {
                    if matches!(condition, fs::Condition::NoData) {
                        self.data_fresh = false;
                    }
                    out.push(event(
                        now,
                        LogLevel::Warning,
                        "frontseat.condition",
                        format!("raised: {condition:?}"),
                    ))
                }
                LinkEvent::ConditionCleared { condition, .. } => {
                    if matches!(condition, fs::Condition::NoData) {
                        self.data_fresh = true;
                    }
                    out.push(event(
                        now,
                        LogLevel::Info,
                        "frontseat.condition",
                        format!("cleared: {condition:?}"),
                    ))
                }
            },
            FrontseatEvent::Connected { target, .. } => {
                self.data_fresh = true;
                out.push(event(
                    now,
                    LogLevel::Info,
                    "frontseat.link",
                    format!("connected to {target}"),
                ));
            }
            FrontseatEvent::Disconnected { reason, .. } => {
                self.link_up = false;
                out.push(event(
                    now,
                    LogLevel::Warning,
                    "frontseat.link",
                    format!("disconnected: {reason}"),
                ));
            }
            FrontseatEvent::Reconnecting {
                attempt, delay_s, ..
            } => out.push(event(
                now,
                LogLevel::Info,
                "frontseat.link",
                format!("reconnect attempt {attempt} in {delay_s:.1} s"),
            )),
        }
        out
    }

    fn take_fix(&mut self, now: f64, lat: f64, lon: f64, source: &str, out: &mut Vec<Telemetry>) {
        let t = now - self.exec.fix_latency_s;
        let geo = Geodetic::new(lat, lon, 0.0);
        out.push(Telemetry::LocationFix(tm::LocationFix::new(
            t, lat, lon, 0.0,
        )));
        if self.frame.is_none() {
            match LocalFrame::from_first_fix(&geo) {
                Ok(frame) => {
                    out.push(event(
                        now,
                        LogLevel::Info,
                        "origin",
                        format!("ENU origin taken from the first fix: lat {lat:.7}, lon {lon:.7}"),
                    ));
                    self.frame = Some(frame);
                }
                Err(e) => {
                    out.push(event(now, LogLevel::Warning, "origin", e.to_string()));
                    return;
                }
            }
        }
        let Some(frame) = &self.frame else { return };
        let enu = frame.to_enu(&geo);
        let accepted = match self.estimator.on_fix(PositionFix {
            t,
            x: enu.e,
            y: enu.n,
        }) {
            Ok(()) => true,
            Err(e) => {
                self.fixes_rejected += 1;
                out.push(event(
                    now,
                    LogLevel::Warning,
                    "estimator.fix",
                    e.to_string(),
                ));
                false
            }
        };
        if accepted {
            self.fix = Some(FixInput {
                t,
                lat_deg: lat,
                lon_deg: lon,
            });
        }
        out.push(Telemetry::EnuFix(tm::EnuFix {
            t,
            x: enu.e,
            y: enu.n,
            z: enu.u,
            source: source.into(),
            accepted,
        }));
    }

    /// A peer's report (from the fleet link) at mission time `now`.
    pub fn on_peer_report(&mut self, _now: f64, report: FleetReport) -> Vec<Telemetry> {
        let mut out = Vec::new();
        if report.id == self.me {
            return out;
        }
        out.push(peer_record(&report, tm::Direction::Rx, false));
        self.peers.insert(report.id, report);
        out
    }

    /// A target set from the shore station's feed; replaces the configured targets. Its
    /// targets are where they were at `feed.t` and move from there by eq. 27 (their v, theta,
    /// omega), like the configured ones; a `t` after `now` or not finite is taken as `now`.
    pub fn on_target_set(&mut self, now: f64, feed: FeedTargets) -> Vec<Telemetry> {
        let n = feed.targets.len();
        let t = if feed.t.is_finite() && feed.t <= now {
            feed.t
        } else {
            now
        };
        let mut schedule = TargetSchedule::new(
            t,
            feed.targets,
            vec![0; n],
            vec![(0..n).collect()],
            Vec::new(),
        );
        // Catch up to now in control periods (at most 1000; any rest in one step).
        for _ in 0..1000 {
            if now - schedule.time() <= self.dt {
                break;
            }
            schedule.step(self.dt);
        }
        schedule.advance_to(now);
        let rec = target_set_record(now, "feed", schedule.set());
        self.feed = Some(schedule);
        self.targets_logged_t = now;
        vec![rec]
    }

    fn frontseat_status(&self) -> FrontseatStatus {
        FrontseatStatus {
            link_up: self.link_up,
            data_fresh: self.data_fresh,
            mode_allows_commands: matches!(
                self.mode,
                Some(
                    Mode::Normal
                        | Mode::ManualPark
                        | Mode::ManualOverride
                        | Mode::Servo
                        | Mode::Mission
                )
            ),
            mode: self
                .mode
                .as_ref()
                .map(|m| format!("{m:?}"))
                .unwrap_or_default(),
            safety_error: self.safety_error.as_ref().map(|e| format!("{e:?}")),
        }
    }

    fn count_frontseat(&mut self, key: &str) {
        if let Some(n) = self.frontseat_counts.get_mut(key) {
            *n += 1;
            self.frontseat_counts_changed = true;
        }
    }

    /// One control period at mission time `now`.
    pub fn period(&mut self, now: f64) -> Period {
        let mut records = Vec::new();
        // The frontseat's decode counts, like the fleet link's: when they changed, every 10 s.
        if self.frontseat_counts_changed && now - self.frontseat_counts_logged_t >= 10.0 {
            records.push(Telemetry::LinkCounters(tm::LinkCounters {
                link: "frontseat".into(),
                counts: self.frontseat_counts.clone(),
            }));
            self.frontseat_counts_logged_t = now;
            self.frontseat_counts_changed = false;
        }
        // The set in use is logged when it moves and every 10 s: the feed's once one came.
        let config_moved = self.schedule.advance_to(now);
        let (moved, source, set) = match &mut self.feed {
            Some(feed) => (feed.advance_to(now), "feed", feed.set()),
            None => (config_moved, "config", self.schedule.set()),
        };
        if moved || now - self.targets_logged_t >= 10.0 {
            records.push(target_set_record(now, source, set));
            self.targets_logged_t = now;
        }
        let lag = self.exec.lag_compensation_s;
        let present = self.estimator.estimate(now);
        // With lag compensation the controller sees the whole geometry `lag` ahead: its own pose
        // predicted from the commands issued, every peer's carried along its reported motion.
        let estimate = if lag > 0.0 {
            self.estimator.predict(now + lag)
        } else {
            present
        };
        let own = estimate.map(|e| own_state(now, &e));
        // What the others see of us (reports, virtual peers) is the pose now.
        let own_now = present.map(|e| own_state(now, &e));
        if let Some(e) = &estimate {
            records.push(Telemetry::PoseInFrame(tm::PoseInFrame::enu(
                now, e.x, e.y, e.yaw,
            )));
            records.push(Telemetry::MotionEstimate(tm::MotionEstimate {
                t: now,
                v: e.v,
                omega: e.omega,
                covariance: e
                    .covariance
                    .map(|c| c.iter().flat_map(|row| row.iter().copied()).collect()),
                current_mps: e.current,
                estimator: if lag > 0.0 {
                    format!("{} (predicted {lag} s ahead)", estimator_name(&self.exec))
                } else {
                    estimator_name(&self.exec).into()
                },
            }));
        }

        // Peers the controller sees: real reports and the virtual vehicles.
        let mut peer_states: Vec<PeerState> = self
            .peers
            .values()
            .filter_map(|r| {
                let pose = if lag > 0.0 {
                    carried(Pose::new(r.x, r.y, r.yaw), r.v, r.omega, now + lag - r.t)
                } else {
                    Pose::new(r.x, r.y, r.yaw)
                };
                Some(PeerState {
                    id: r.id,
                    cluster: r.cluster?,
                    order: r.order?,
                    pose,
                    state: r.state,
                    t: r.t,
                })
            })
            .collect();
        let targets = match &self.feed {
            Some(feed) => feed.set(),
            None => self.schedule.set(),
        };
        let own_peer = match (own_now.as_ref(), self.agent.assignment) {
            (Some(own), Some(a)) => Some(PeerState {
                id: self.me,
                cluster: a.cluster,
                order: a.order,
                pose: own.pose,
                state: self.agent.state(),
                t: now,
            }),
            _ => None,
        };
        step_virtuals(
            &mut self.virtuals,
            self.dt,
            now,
            own_peer,
            targets,
            &mut records,
        );
        for vp in &self.virtuals {
            if let Some(a) = vp.agent.assignment {
                peer_states.push(PeerState {
                    id: vp.agent.id,
                    cluster: a.cluster,
                    order: a.order,
                    pose: carried(vp.pose, vp.motion.0, vp.motion.1, lag),
                    state: vp.agent.state(),
                    t: now,
                });
            }
        }

        // The safety envelope.
        let frontseat = self.frontseat_status();
        let verdict = match &mut self.safety {
            None => Verdict::Command,
            Some(envelope) => {
                let target_points: Vec<[f64; 2]> =
                    targets.targets().iter().map(|t| [t.x, t.y]).collect();
                let seen: Vec<PeerSeen> = self
                    .peers
                    .values()
                    .map(|r| PeerSeen {
                        id: r.id,
                        last_report_t: r.t,
                    })
                    .collect();
                let inputs = SafetyInputs {
                    now,
                    mission_elapsed_s: now - self.start_t,
                    fix: self.fix,
                    heading_t: self.heading_t,
                    own_enu: estimate.map(|e| [e.x, e.y]),
                    targets: &target_points,
                    peers: &seen,
                    frontseat,
                };
                let report = envelope.check(&inputs);
                for tr in &report.transitions {
                    records.push(match tr {
                        Transition::Raised(b) => {
                            event(now, LogLevel::Error, "safety", format!("breach: {b}"))
                        }
                        Transition::Cleared(b) => {
                            event(now, LogLevel::Info, "safety", format!("cleared: {b}"))
                        }
                    });
                }
                for tr in &report.peer_transitions {
                    records.push(event(
                        now,
                        LogLevel::Warning,
                        "safety.peer",
                        format!("{tr:?}"),
                    ));
                }
                report.verdict
            }
        };

        let Some(own) = own else {
            self.commanding = false;
            if self.commands_fused {
                self.estimator.on_command(now, f64::NAN, f64::NAN);
                self.commands_fused = false;
            }
            return Period {
                helm: HelmAction::Release,
                report: None,
                records,
            };
        };
        let out = self.agent.step(now, &own, &peer_states, targets);
        let (command, v_real, omega_real) = self.helm_command(&own, out.v, out.omega);
        let helm = match &verdict {
            Verdict::Command => HelmAction::Hold(command),
            Verdict::Release => HelmAction::Release,
            Verdict::SafeCommand(c) => HelmAction::Hold(self.safe_command(c)),
        };
        self.commanding = matches!(helm, HelmAction::Hold(_));
        if matches!(verdict, Verdict::Command) {
            // The estimator's command model (and lag compensation) must see what the actuators
            // can do, not what the controller asked: an unreachable omega predicts a turn that
            // never happens.
            self.estimator.on_command(now, v_real, omega_real);
        } else if self.commands_fused {
            // Not ours any more (released or a safe command): v and omega go back to random walks.
            self.estimator.on_command(now, f64::NAN, f64::NAN);
        }
        self.commands_fused = matches!(verdict, Verdict::Command);
        records.push(Telemetry::ControlState(tm::ControlState {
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
            compute_us: 0.0,
        }));
        let (v_log, omega_log) = match helm {
            HelmAction::Hold(_) if matches!(verdict, Verdict::Command) => (v_real, omega_real),
            _ => (out.v, out.omega),
        };
        records.push(Telemetry::Command(command_record(
            now, &helm, v_log, omega_log,
        )));
        let reported = own_now.unwrap_or(own);
        let report = FleetReport {
            id: self.me,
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
        Period {
            helm,
            report: Some(report),
            records,
        }
    }

    /// (v, omega) as the configured helm sentence, and the (v, omega) the actuators will reach
    /// with it: the speed of the motor byte and the turn rate of the fin byte at that speed
    /// (`$OMP`), or the speed and the turn rate clamped to what the fins can do (`$OMS`).
    fn helm_command(&self, own: &OwnState, v: f64, omega: f64) -> (HelmCommand, f64, f64) {
        let c = &self.exec.command;
        let map = &self.exec.actuator;
        match c.mode {
            CommandMode::Omp => {
                let motor = map.motor_for(v);
                let fin = map.fin_for(motor, omega);
                let command = HelmCommand::Primitive(Omp {
                    yaw_top: fin,
                    yaw_bottom: fin,
                    pitch_left: 0x80,
                    pitch_right: 0x80,
                    motor,
                    timeout_s: c.timeout_s,
                });
                (command, map.speed(motor), map.turn_rate(motor, fin))
            }
            CommandMode::Oms => {
                let v = v.max(0.0);
                let limit = map.turn.max_turn_rate(v);
                let omega = if omega.is_finite() {
                    omega.clamp(-limit, limit)
                } else {
                    0.0
                };
                let heading = own.pose.theta + omega * c.heading_lead_s;
                let command = HelmCommand::Servo(Oms {
                    heading_deg: yaw_to_compass(heading, self.declination_deg),
                    depth_ft: c.depth_ft,
                    max_pitch_deg: c.max_pitch_deg,
                    speed_kn: v * KNOTS_PER_MPS,
                    timeout_s: c.timeout_s,
                });
                (command, v, omega)
            }
        }
    }

    fn safe_command(&self, c: &SafeCommand) -> HelmCommand {
        let timeout_s = self.exec.command.timeout_s;
        match *c {
            SafeCommand::HeadingSpeed {
                heading_deg,
                depth_ft,
                max_pitch_deg,
                speed_kn,
            } => HelmCommand::Servo(Oms {
                heading_deg,
                depth_ft,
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

    /// Fix outliers the estimator refused so far.
    pub fn fixes_rejected(&self) -> u64 {
        self.fixes_rejected
    }
}

/// Steps every virtual vehicle once: each sees this vehicle (`own`) and the other virtual ones.
/// The controller's view of the vehicle from an estimate. The kinematics of eq. 2-4 are over
/// ground, so in a current it steers the course and speed over ground, not the heading and the
/// speed through the water.
fn own_state(now: f64, e: &estimation::motion::MotionEstimate) -> OwnState {
    let (course, ground_speed) = e.course_over_ground();
    OwnState {
        t: now,
        pose: Pose::new(e.x, e.y, course),
        v: ground_speed,
        omega: e.omega,
    }
}

/// A pose carried `dt` seconds along the unicycle arc of (v, omega); not backwards.
fn carried(pose: Pose, v: f64, omega: f64, dt: f64) -> Pose {
    if !(dt > 0.0 && v.is_finite() && omega.is_finite()) {
        return pose;
    }
    let (x, y, theta) = estimation::motion::arc(pose.x, pose.y, pose.theta, v, omega, dt);
    Pose::new(x, y, theta)
}

fn step_virtuals(
    virtuals: &mut [VirtualPeer],
    dt: f64,
    now: f64,
    own: Option<PeerState>,
    targets: &TargetSet,
    records: &mut Vec<Telemetry>,
) {
    if virtuals.is_empty() {
        return;
    }
    let mut seen: Vec<PeerState> = own.into_iter().collect();
    for vp in virtuals.iter() {
        if let Some(a) = vp.agent.assignment {
            seen.push(PeerState {
                id: vp.agent.id,
                cluster: a.cluster,
                order: a.order,
                pose: vp.pose,
                state: vp.agent.state(),
                t: now,
            });
        }
    }
    for vp in virtuals.iter_mut() {
        let state = OwnState {
            t: now,
            pose: vp.pose,
            v: vp.motion.0,
            omega: vp.motion.1,
        };
        let out = vp.agent.step(now, &state, &seen, targets);
        vp.motion = (out.v, out.omega);
        records.push(peer_record(
            &FleetReport {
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
            },
            tm::Direction::Rx,
            true,
        ));
        // Eq. 2-4, the same Euler step as the pure simulator.
        let p = vp.pose;
        vp.pose = Pose::new(
            p.x + out.v * p.theta.cos() * dt,
            p.y + out.v * p.theta.sin() * dt,
            p.theta + out.omega * dt,
        );
    }
}

fn estimator_name(exec: &ExecutiveConfig) -> &'static str {
    match exec.estimator {
        estimation::motion::EstimatorConfig::DecayingWeights(_) => "decaying_weights",
        estimation::motion::EstimatorConfig::Kalman(_) => "kalman",
    }
}

/// A fleet report as a log record.
pub fn peer_record(r: &FleetReport, direction: tm::Direction, simulated: bool) -> Telemetry {
    Telemetry::PeerReport(tm::PeerReport {
        direction,
        id: r.id.to_string(),
        t: r.t,
        x: r.x,
        y: r.y,
        yaw: r.yaw,
        v: r.v,
        omega: r.omega,
        order_index: r.order.map(|o| o as u32),
        state: r.state.into(),
        simulated,
    })
}

fn command_record(t: f64, helm: &HelmAction, v: f64, omega: f64) -> tm::Command {
    match helm {
        HelmAction::Hold(HelmCommand::Primitive(o)) => tm::Command {
            t,
            kind: tm::CommandKind::Omp,
            v,
            omega,
            omp: Some(tm::ActuatorBytes {
                yaw_top: o.yaw_top,
                yaw_bottom: o.yaw_bottom,
                pitch_left: o.pitch_left,
                pitch_right: o.pitch_right,
                motor: o.motor,
            }),
            oms: None,
            timeout_s: Some(o.timeout_s as f64),
        },
        HelmAction::Hold(HelmCommand::Servo(o)) => tm::Command {
            t,
            kind: tm::CommandKind::Oms,
            v,
            omega,
            omp: None,
            oms: Some(tm::OmsValues {
                heading_deg: o.heading_deg,
                depth_ft: o.depth_ft,
                max_pitch_deg: o.max_pitch_deg,
                speed_kn: o.speed_kn,
            }),
            timeout_s: Some(o.timeout_s as f64),
        },
        HelmAction::Release => tm::Command {
            t,
            kind: tm::CommandKind::Stop,
            v,
            omega,
            omp: None,
            oms: None,
            timeout_s: None,
        },
    }
}
