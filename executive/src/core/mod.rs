//! The executive's pure core: frontseat data, peer reports and target sets in; helm commands,
//! fleet reports and log records out. No tokio, no clock: `now` is UTC (Unix seconds, see [`clock`]), given.
//!
//! A control period is a pipeline of named stages ([`ExecutiveCore::period`]); each stage owns
//! its slice of the state and lives in the submodule of its group.

pub mod calibration;
pub mod clock;
mod frontseat;
mod helm;
mod perception;
mod plausible;
pub mod progress;
mod report;
mod scheduler;
mod targets;
mod tracking;
mod verdict;

use std::collections::BTreeMap;

use estimation::geodesy::LocalFrame;
use serde::{Deserialize, Serialize};

use crate::config::ExecutiveConfig;
use crate::safety::SafetyEnvelope;
use crate::vehicle::iver2::Iver2;
use crate::vehicle::Frontseat;
use mission::agent::{MissionState, VehicleAgent};
use mission::config::{Facts, MissionConfig};
use mission::targets::Target;
use telemetry::{event, LogEvent, LogLevel, Telemetry};

use self::frontseat::{FrontseatView, Navigation};
use self::helm::{Controlled, HelmInput, HelmTrack};
use self::perception::{EstimateInput, VirtualPeer, VirtualsInput};
use self::report::{ReportCadence, ReportInput};
use self::targets::TargetTrack;
use self::verdict::SafetyView;

pub use self::clock::{Clock, ManualClock, ScaledUtc, SystemUtc};
pub use self::helm::{AbortProgress, HelmState};
pub use self::report::peer_record;
pub use self::scheduler::{Lateness, PeriodScheduler, Trigger};
pub use self::tracking::{FleetPayload, SharedDetection, TrackCondition};

/// The 10 s cadence: the frontseat's counters are logged (when they changed) at most this often,
/// the target set in use (moved or not) at least this often.
pub const RECORD_CADENCE_S: f64 = 10.0;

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
pub enum HelmAction<C = <Iver2 as Frontseat>::Command> {
    /// Hold the vehicle's command `C`.
    Hold(C),
    Release,
    /// Stop the frontseat's mission: release the helm and send the protocol's stop until
    /// acknowledged (the Iver2's `$OMSTOP`). New to the frontseat once per run.
    Abort,
}

/// One control period's result. Its control record's `compute_us` is the shell's measure of the
/// period, handed in with [`Period::timed`].
#[derive(Debug, Clone)]
pub struct Period<C = <Iver2 as Frontseat>::Command> {
    pub helm: HelmAction<C>,
    /// Whether `helm` differs from what was last given to the frontseat (or the link dropped
    /// since): only then does the shell send it.
    pub helm_changed: bool,
    /// This vehicle's report for the fleet (absent until it has an estimate).
    pub report: Option<FleetReport>,
    /// The report to send on the fleet link now, at its rate (its record is in `records`).
    pub send_report: Option<FleetReport>,
    /// Everything to log, in order.
    pub records: Vec<Telemetry>,
    /// Own detections stamped this period, for the peers (tracking only).
    pub share: Vec<SharedDetection>,
}

impl<C> Period<C> {
    /// The period as it took `compute` to run (the shell times [`ExecutiveCore::period`]):
    /// its control record carries that time.
    pub fn timed(mut self, compute: std::time::Duration) -> Self {
        let compute_us = compute.as_secs_f64() * 1e6;
        for r in &mut self.records {
            if let Telemetry::ControlState(c) = r {
                c.compute_us = compute_us;
            }
        }
        self
    }
}

/// Why the mission ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissionEnd {
    /// The run's duration (the mission's, or `--duration`) is up.
    DurationReached,
}

impl MissionEnd {
    /// What the log and the run's report say.
    pub fn reason(self) -> &'static str {
        match self {
            MissionEnd::DurationReached => "mission duration reached",
        }
    }
}

/// Why the executive cannot start.
#[derive(Debug, thiserror::Error)]
pub enum CoreError {
    #[error("vehicle {id} is not in the mission (known: {known:?})")]
    UnknownVehicle { id: u32, known: Vec<u32> },
    #[error("{0}")]
    Config(String),
}

/// Who this executive is and what it was configured with; fixed for the run.
struct Identity {
    me: u32,
    dt: f64,
    start_t: f64,
    /// Seconds from `start_t` to the end of the run.
    duration_s: f64,
    /// The controller's standoff as configured (raised to `min_distance_m` when tracking); the
    /// tracking stage raises it further while a vehicle is too close to the animal's region.
    standoff_m: f64,
    exec: ExecutiveConfig,
}

/// The executive of one vehicle, driving its frontseat through the seam `F`.
pub struct ExecutiveCore<F: Frontseat = Iver2> {
    id: Identity,
    agent: VehicleAgent,
    /// The frontseat's protocol: observations out, commands for intents.
    vehicle: F,
    nav: Navigation,
    frontseat: FrontseatView,
    targets: TargetTrack,
    peers: BTreeMap<u32, FleetReport>,
    virtuals: Vec<VirtualPeer>,
    safety: SafetyEnvelope,
    helm: HelmTrack<F::Command>,
    reports: ReportCadence,
    /// The tracker, when `[executive.targets] source = "tracker"`.
    tracking: Option<tracking::Tracking>,
    /// This vehicle's report of the last period that had one.
    last_report: Option<FleetReport>,
    /// The calibration run's schedule, replacing the controller's commands (`--calibration`).
    calibration: Option<calibration::CalibrationRun>,
    /// Whether the run commanded and circled, and what held it when not.
    progress: progress::Progress,
    /// Peer reports and feed sets refused as implausible.
    peer_refusals: plausible::Refusals,
    feed_refusals: plausible::Refusals,
}

/// A condition raised or cleared, as two records: the event people read (`breach: X`,
/// `cleared: X`, of kind `X_raised`/`X_cleared`) and the typed record readers key on.
fn condition_change(
    now: f64,
    source: &str,
    kind: &str,
    raised: bool,
    numbers: BTreeMap<String, f64>,
    text: String,
) -> [Telemetry; 2] {
    let (level, verb, change) = if raised {
        (LogLevel::Error, "breach", "raised")
    } else {
        (LogLevel::Info, "cleared", "cleared")
    };
    let event_kind = format!("{kind}_{change}");
    let mut e = LogEvent::new(now, level, source, &event_kind, format!("{verb}: {text}"));
    e.numbers.clone_from(&numbers);
    let record = telemetry::Condition {
        t: now,
        source: source.into(),
        kind: kind.into(),
        raised,
        numbers,
        text,
    };
    [Telemetry::LogEvent(e), Telemetry::Condition(record)]
}

fn config_error(e: impl std::fmt::Display) -> CoreError {
    CoreError::Config(e.to_string())
}

impl ExecutiveCore<Iver2> {
    /// The executive of vehicle `me` on an Iver2 for a checked mission, starting at mission
    /// time `t0` and running for the mission's duration (see [`Self::run_for`]).
    pub fn new(
        mission: &MissionConfig,
        facts: &Facts,
        exec: &ExecutiveConfig,
        me: u32,
        t0: f64,
    ) -> Result<Self, CoreError> {
        ExecutiveCore::with_frontseat(mission, facts, exec, me, t0, Iver2::new(exec, me))
    }
}

impl<F: Frontseat> ExecutiveCore<F> {
    /// The executive of vehicle `me`, driving `vehicle`'s frontseat.
    pub fn with_frontseat(
        mission: &MissionConfig,
        facts: &Facts,
        exec: &ExecutiveConfig,
        me: u32,
        t0: f64,
        vehicle: F,
    ) -> Result<Self, CoreError> {
        let turn_neutral = vehicle.turn_neutral();
        let agents = facts.agents(mission);
        let Some(index) = agents.iter().position(|a| a.id == me) else {
            let known = agents.iter().map(|a| a.id).collect();
            return Err(CoreError::UnknownVehicle { id: me, known });
        };
        let mut agent = agents[index].clone();
        agent.config.turn_rate_speed = exec.turn_rate_speed;
        let tracking = tracking_of(exec, me, agent.config.r_des)?;
        if let Some(t) = &tracking {
            // The controller's standoff escape is what keeps a vehicle off the estimate.
            agent.config.min_standoff = agent.config.min_standoff.max(t.min_distance_m());
        }
        let virtuals = perception::virtual_peers(&agents, facts, &exec.virtual_ids(), me);
        let frame = exec
            .origin
            .map(LocalFrame::new)
            .transpose()
            .map_err(config_error)?;
        let estimator = exec.estimator.build().map_err(config_error)?;
        // Always an envelope: without a [safety] table, the staleness limits' defaults.
        let safety =
            SafetyEnvelope::new(exec.safety.clone().unwrap_or_default()).map_err(config_error)?;
        Ok(ExecutiveCore {
            id: Identity {
                me,
                dt: mission.control.dt,
                start_t: t0,
                duration_s: mission.duration,
                standoff_m: agent.config.min_standoff,
                exec: exec.clone(),
            },
            agent,
            vehicle,
            nav: Navigation::new(
                frame,
                estimator,
                exec.fix_latency_s,
                exec.fix_time_tolerance_s,
            )
            .with_compass_deviation(exec.compass_deviation_deg)
            .tracking_latency(exec.fix_latency_estimate.as_ref().map(|s| s.options()))
            .map_err(config_error)?,
            frontseat: FrontseatView::default(),
            targets: TargetTrack::configured(mission, facts, t0),
            peers: BTreeMap::new(),
            virtuals,
            safety,
            helm: HelmTrack::default(),
            reports: ReportCadence::new(exec.fleet_link(me).map(|fc| 1.0 / fc.rate_hz.max(1e-3))),
            tracking,
            last_report: None,
            calibration: exec
                .calibration
                .as_ref()
                .map(|c| calibration::CalibrationRun::new(c, turn_neutral)),
            progress: progress::Progress::default(),
            peer_refusals: plausible::Refusals::default(),
            feed_refusals: plausible::Refusals::default(),
        })
    }

    pub fn id(&self) -> u32 {
        self.id.me
    }

    /// How far the run got so far: periods commanded and circling, and what held the others.
    pub fn progress(&self) -> &progress::Progress {
        &self.progress
    }

    /// Why the run fell short, if it did: never commanded, or (unless calibrating, which never
    /// circles) never circled.
    pub fn shortfall(&self) -> Option<progress::Shortfall> {
        self.progress.shortfall(self.calibration.is_none())
    }

    /// Runs for `duration_s` from the start instead of the mission's duration (`--duration`).
    pub fn run_for(mut self, duration_s: f64) -> Self {
        self.id.duration_s = duration_s;
        self
    }

    /// Mission time (UTC) when the run's duration is up: the shell wakes then to ask [`Self::end`].
    pub fn end_t(&self) -> f64 {
        self.id.start_t + self.id.duration_s
    }

    /// Whether the mission is over at `now`, and why: the shell stops then.
    pub fn end(&self, now: f64) -> Option<MissionEnd> {
        (now - self.id.start_t >= self.id.duration_s).then_some(MissionEnd::DurationReached)
    }

    /// The GPS latency fixes are stamped back by now (s): the configured one, or the online
    /// estimate once it identified one.
    pub fn fix_latency_s(&self) -> f64 {
        self.nav.fix_latency_s()
    }

    /// The ENU frame, once known.
    pub fn frame(&self) -> Option<&LocalFrame> {
        self.nav.frame.as_ref()
    }

    pub fn state(&self) -> MissionState {
        self.agent.state()
    }

    /// Who had the helm after the last period.
    pub fn helm_state(&self) -> HelmState {
        self.helm.state
    }

    /// How the safety envelope's abort went, if it aborted.
    pub fn abort_progress(&self) -> AbortProgress {
        self.helm.abort
    }

    /// The run is ending at `now`: what to log of what is left undone (counters changed since
    /// last logged, an abort whose stop was never acknowledged).
    pub fn on_end(&mut self, now: f64) -> Vec<Telemetry> {
        let mut out = self.vehicle.flush(now);
        out.extend(self.helm.on_end(now, F::STOP));
        if let Some(short) = self.shortfall() {
            out.push(event(
                now,
                LogLevel::Error,
                "run.shortfall",
                short.kind(),
                &short.numbers(),
                short.to_string(),
            ));
        }
        out
    }

    /// How many events the frontseat client has dropped so far (its channel to the shell was
    /// full): counted on `/link/counters` and said as an event at the counters' cadence.
    pub fn on_frontseat_dropped(&mut self, total: u64) {
        self.vehicle.take_dropped(total);
    }

    /// The executive stops before its mission's end (its log failed): the agent aborts, and the
    /// fleet's last word of this vehicle is its last report in state abort (none if it never had
    /// an estimate).
    pub fn stop_report(&mut self) -> Option<FleetReport> {
        self.agent.abort();
        self.last_report.map(|r| FleetReport {
            state: MissionState::Abort,
            ..r
        })
    }

    /// Whether the last period commanded the helm.
    pub fn is_commanding(&self) -> bool {
        self.helm.state.is_commanding()
    }

    /// Fix outliers the estimator refused so far.
    pub fn fixes_rejected(&self) -> u64 {
        self.nav.fixes_rejected
    }

    /// A peer's report (from the fleet link) at mission time `now`.
    pub fn on_peer_report(&mut self, now: f64, report: FleetReport) -> Vec<Telemetry> {
        if report.id == self.id.me {
            return Vec::new();
        }
        if let Some(problem) = plausible::peer_problem(&report) {
            let what = format!(
                "vehicle {}'s report refused: {problem}; its last good report stays until it goes stale",
                report.id
            );
            return self
                .peer_refusals
                .refuse(now, "fleet.refused", what)
                .into_iter()
                .collect();
        }
        self.peers.insert(report.id, report);
        vec![peer_record(&report, telemetry::Direction::Rx, false)]
    }

    /// A target set from the shore station's feed; replaces the configured targets. Its
    /// targets are where they were at `feed.t` and move from there by eq. 27 (their v, theta,
    /// omega), like the configured ones; a `t` after `now` or not finite is taken as `now`.
    pub fn on_target_set(&mut self, now: f64, feed: FeedTargets) -> Vec<Telemetry> {
        let max_age_s = self
            .id
            .exec
            .target_feed
            .as_ref()
            .map_or(f64::INFINITY, |f| f.max_age_s);
        if let Some(problem) = plausible::feed_problem(&feed, now, max_age_s) {
            let what = format!(
                "target set refused: {problem}; the targets in use stay (as for a stale feed)"
            );
            return self
                .feed_refusals
                .refuse(now, "feed.refused", what)
                .into_iter()
                .collect();
        }
        vec![self.targets.take_feed(now, self.id.dt, feed)]
    }

    /// Peer reports and feed sets refused as implausible so far.
    pub fn refused(&self) -> (u64, u64) {
        (self.peer_refusals.total, self.feed_refusals.total)
    }

    /// A line from this vehicle's acoustic receiver at `now` (ignored without a tracker).
    pub fn on_receiver_line(
        &mut self,
        now: f64,
        line: &drivers::receiver::ReceivedLine,
    ) -> Vec<Telemetry> {
        match &mut self.tracking {
            Some(t) => t.on_line(now, line),
            None => Vec::new(),
        }
    }

    /// A peer's detection from the fleet link (ignored without a tracker).
    pub fn on_peer_detection(&mut self, _now: f64, shared: SharedDetection) -> Vec<Telemetry> {
        match &mut self.tracking {
            Some(t) => t.on_peer(shared),
            None => Vec::new(),
        }
    }

    /// One control period at mission time `now`: the stages in order, each on its own state.
    pub fn period(&mut self, now: f64) -> Period<F::Command> {
        let mut records = Vec::new();
        records.extend(self.vehicle.cadence(now));
        records.extend(self.targets.advance(now));
        let mut seen = self.perceive(now);
        records.append(&mut seen.records);
        let mut tracked = self.track(now, &seen);
        records.append(&mut tracked.records);
        self.agent.config.min_standoff = tracked.standoff_m.unwrap_or(self.id.standoff_m);
        let mut checked = self.check_safety(now, &seen);
        records.append(&mut checked.records);
        let track_lost = matches!(tracked.condition, Some(tracking::TrackCondition::Lost(_)));
        if track_lost && checked.verdict == crate::safety::Verdict::Command {
            // A lost track is a breach too: the frontseat takes over.
            checked.verdict = crate::safety::Verdict::Release;
        }
        if checked.verdict == crate::safety::Verdict::Abort {
            // Terminal: the fleet is told (the report's state) and the agent steers no more.
            self.agent.abort();
        }
        let targets = self.targets.set();
        let control = seen.estimate.ahead.map(|own| Controlled {
            own,
            out: self.agent.step(now, &own, &seen.peers, targets),
        });
        let mut decision = helm::decide(&HelmInput {
            vehicle: &self.vehicle,
            control: control.as_ref(),
            verdict: &checked.verdict,
        });
        if let Some(run) = &mut self.calibration {
            decision = helm::calibrating(&self.vehicle, decision, run, now);
        }
        self.tally(&decision.action, &checked, control.is_none(), track_lost);
        helm::fuse(self.helm.state, &decision).tell(now, self.nav.estimator.as_mut());
        let helm_changed = self.helm.settle(&decision);
        let input = ReportInput {
            me: self.id.me,
            now,
            control: control.as_ref(),
            decision: &decision,
            present: seen.estimate.present,
        };
        let mut reported = report::report::<F>(&mut self.reports, &input);
        records.append(&mut reported.records);
        self.last_report = reported.report.or(self.last_report);
        Period {
            helm: decision.action,
            helm_changed,
            report: reported.report,
            send_report: reported.send,
            records,
            share: tracked.share,
        }
    }

    /// The period in the run's progress: commanded or not, and if not, every reason why.
    fn tally(
        &mut self,
        action: &HelmAction<F::Command>,
        checked: &verdict::Checked,
        no_estimate: bool,
        lost: bool,
    ) {
        use progress::HoldReason;
        let commanded = matches!(action, HelmAction::Hold(_));
        let mut held_by = Vec::new();
        if !commanded {
            held_by.clone_from(&checked.breaches);
            if no_estimate {
                held_by.push((HoldReason::NoEstimate, "no position estimate yet".into()));
            }
            if lost {
                held_by.push((HoldReason::TrackLost, "the tracker lost the animal".into()));
            }
            if held_by.is_empty() {
                held_by.push((
                    HoldReason::Other,
                    "the helm was not the controller's".into(),
                ));
            }
        }
        self.progress.tally(&progress::PeriodProgress {
            commanded,
            state: self.agent.state(),
            held_by: &held_by,
        });
    }

    /// The tracking stage: the cloud becomes the target set in use.
    fn track(&mut self, now: f64, seen: &Perceived) -> tracking::Tracked {
        let Some(t) = &mut self.tracking else {
            return tracking::Tracked {
                targets: None,
                condition: None,
                standoff_m: None,
                share: Vec::new(),
                records: Vec::new(),
            };
        };
        let input = tracking::TrackingInput {
            now,
            pose: seen
                .estimate
                .present
                .map(|o| estimation::tracker::ObserverPose {
                    x: o.pose.x,
                    y: o.pose.y,
                    yaw: o.pose.theta,
                }),
            frame: self.nav.frame.as_ref(),
        };
        let mut out = t.period(&input);
        if let Some(targets) = &out.targets {
            let feed = FeedTargets {
                t: now,
                targets: targets.clone(),
            };
            // Each draw is logged: replay's rho is against the set the controller circled.
            let source = telemetry::TargetOrigin::Tracker;
            let record = self.targets.take_set(now, self.id.dt, feed, source);
            out.records.push(record);
        }
        out
    }

    /// The estimate, peer-view and virtuals stages: what the controller sees.
    fn perceive(&mut self, now: f64) -> Perceived {
        let lag = self.id.exec.lag_compensation_s;
        let input = EstimateInput {
            now,
            lag,
            estimator: perception::estimator_name(&self.id.exec),
            fix_latency_s: self.nav.tracked_latency(),
            fixes_rejected: self.nav.fixes_rejected,
        };
        let mut estimate = perception::estimate(self.nav.estimator.as_ref(), &input);
        let mut records = std::mem::take(&mut estimate.records);
        let mut peers = perception::peer_view(&self.peers, now, lag);
        // What the others see of us (reports, virtual peers) is the pose now.
        let own = estimate
            .present
            .and_then(|own| perception::agent_peer(&self.agent, own.pose, now));
        let input = VirtualsInput {
            dt: self.id.dt,
            now,
            lag,
            own,
            targets: self.targets.set(),
        };
        let mut stepped = perception::step_virtuals(&mut self.virtuals, &input);
        records.append(&mut stepped.records);
        peers.append(&mut stepped.seen);
        Perceived {
            estimate,
            peers,
            records,
        }
    }

    /// The safety stage on what was perceived.
    fn check_safety(&mut self, now: f64, seen: &Perceived) -> verdict::Checked {
        let view = SafetyView {
            now,
            elapsed_s: now - self.id.start_t,
            fix: self.nav.fix,
            heading_t: self.nav.heading_t,
            own_enu: seen.estimate.ahead.map(|own| [own.pose.x, own.pose.y]),
            targets: self.targets.set(),
            reports: &self.peers,
            frontseat: self.frontseat.status(),
            stop: F::STOP,
        };
        verdict::check(Some(&mut self.safety), &view)
    }
}

/// What the controller sees this period.
struct Perceived {
    estimate: perception::Estimate,
    /// Real peers and virtual ones, carried by the lag.
    peers: Vec<mission::agent::PeerState>,
    records: Vec<Telemetry>,
}

/// The tracker of vehicle `me`, when the executive's targets come from it.
fn tracking_of(
    exec: &ExecutiveConfig,
    me: u32,
    r_des: f64,
) -> Result<Option<tracking::Tracking>, CoreError> {
    let Some(settings) = exec.targets.clone().filter(|s| s.tracks()) else {
        return Ok(None);
    };
    settings.validate(r_des).map_err(config_error)?;
    tracking::Tracking::new(me, r_des, settings)
        .map(Some)
        .map_err(CoreError::Config)
}
