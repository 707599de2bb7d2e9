//! The envelope itself: each period's breaches, verdict, latch, abort and stale peers.

use std::collections::{BTreeMap, BTreeSet};

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{
    Breach, BreachKind, FrontseatStatus, OnBreach, OnPowerFault, OperatingRegion, PeerTransition,
    Resume, SafeCommand, SafetyConfig, SafetyConfigError, SafetyInputs, Transition,
};

/// What the backseat does this period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "verdict", content = "command", rename_all = "snake_case")]
pub enum Verdict {
    /// Command as the controller says.
    Command,
    /// Send nothing; the frontseat's own mission takes over.
    Release,
    /// Send this instead of the controller's command.
    SafeCommand(SafeCommand),
    /// Stop the frontseat's mission (`$OMSTOP` until acknowledged) and command nothing more.
    Abort,
}

/// One check's result, for the executive to act on and log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SafetyReport {
    pub verdict: Verdict,
    /// Every condition breached now, in [`BreachKind`] order.
    pub breaches: Vec<Breach>,
    /// Raised and cleared since the previous check, in [`BreachKind`] order.
    pub transitions: Vec<Transition>,
    /// Whether the first all-clear period has happened.
    pub armed: bool,
    /// When `resume = "never"` latched the breach action (then it holds until restart).
    pub latched_since: Option<f64>,
    /// When a breach in `abort_on` aborted the mission (then the verdict is `Abort` for good).
    pub aborted_since: Option<f64>,
    /// The breaches that aborted, when this check is the one that did.
    pub abort_cause: Vec<Breach>,
    /// Peers (of those given) silent for longer than `peer_stale_s`, ascending id.
    pub stale_peers: Vec<u32>,
    pub peer_transitions: Vec<PeerTransition>,
}

/// The envelope's state between checks: what is breached, armed, latched, and which peers are stale.
#[derive(Debug, Clone)]
pub struct SafetyEnvelope {
    config: SafetyConfig,
    /// None: the mission has no region.
    region: Option<OperatingRegion>,
    active: BTreeMap<BreachKind, Breach>,
    armed: bool,
    latched_since: Option<f64>,
    aborted_since: Option<f64>,
    stale_peers: BTreeSet<u32>,
}

impl SafetyEnvelope {
    pub fn new(config: SafetyConfig) -> Result<Self, SafetyConfigError> {
        config.validate()?;
        let region = if config.region.is_empty() {
            None
        } else {
            Some(OperatingRegion::new(&config.region)?)
        };
        Ok(Self {
            config,
            region,
            active: BTreeMap::new(),
            armed: false,
            latched_since: None,
            aborted_since: None,
            stale_peers: BTreeSet::new(),
        })
    }

    pub fn config(&self) -> &SafetyConfig {
        &self.config
    }

    pub fn region(&self) -> Option<&OperatingRegion> {
        self.region.as_ref()
    }

    /// The conditions breached by `inputs`, in [`BreachKind`] order, without changing any state.
    pub fn breaches(&self, inputs: &SafetyInputs) -> Vec<Breach> {
        let mut found = Vec::new();
        self.fix_breaches(inputs, &mut found);
        self.heading_breaches(inputs, &mut found);
        self.standoff_breach(inputs, &mut found);
        self.mission_time_breach(inputs, &mut found);
        frontseat_breaches(&inputs.frontseat, &mut found);
        found
    }

    /// Outside the region, stale or late; or no fix yet.
    fn fix_breaches(&self, inputs: &SafetyInputs, found: &mut Vec<Breach>) {
        let c = &self.config;
        match inputs.fix {
            Some(fix) => {
                let outside = self
                    .region
                    .as_ref()
                    .is_some_and(|r| !r.contains(fix.lat_deg, fix.lon_deg));
                if outside {
                    found.push(Breach::OutsideRegion {
                        lat_deg: fix.lat_deg,
                        lon_deg: fix.lon_deg,
                    });
                }
                let age_s = inputs.now - fix.received_t;
                if over(age_s, c.fix_stale_s) {
                    found.push(Breach::FixStale {
                        age_s,
                        limit_s: c.fix_stale_s,
                    });
                }
                let latency_s = fix.received_t - fix.t;
                if over(latency_s, c.max_fix_latency_s) {
                    found.push(Breach::FixLate {
                        latency_s,
                        limit_s: c.max_fix_latency_s,
                    });
                }
            }
            None => found.push(Breach::NoFix),
        }
    }

    /// A stale heading, or none yet.
    fn heading_breaches(&self, inputs: &SafetyInputs, found: &mut Vec<Breach>) {
        let c = &self.config;
        match inputs.heading_t {
            Some(t) => {
                let age_s = inputs.now - t;
                if over(age_s, c.heading_stale_s) {
                    found.push(Breach::HeadingStale {
                        age_s,
                        limit_s: c.heading_stale_s,
                    });
                }
            }
            None => found.push(Breach::NoHeading),
        }
    }

    /// The nearest target inside the standoff (none without our position).
    fn standoff_breach(&self, inputs: &SafetyInputs, found: &mut Vec<Breach>) {
        let c = &self.config;
        if let Some([e, n]) = inputs.own_enu {
            let nearest = inputs
                .targets
                .iter()
                .map(|&[te, tn]| (e - te).hypot(n - tn))
                .enumerate()
                .min_by(|a, b| a.1.total_cmp(&b.1));
            if let Some((target, distance_m)) = nearest {
                if under(distance_m, c.min_standoff_m) {
                    found.push(Breach::Standoff {
                        target,
                        distance_m,
                        min_m: c.min_standoff_m,
                    });
                }
            }
        }
    }

    /// Over the mission's time, when it has a limit.
    fn mission_time_breach(&self, inputs: &SafetyInputs, found: &mut Vec<Breach>) {
        if let Some(max_s) = self.config.max_mission_time_s {
            if over(inputs.mission_elapsed_s, max_s) {
                found.push(Breach::MissionTime {
                    elapsed_s: inputs.mission_elapsed_s,
                    max_s,
                });
            }
        }
    }

    /// One period's check: the verdict, what is breached, and what changed since the last call.
    pub fn check(&mut self, inputs: &SafetyInputs) -> SafetyReport {
        let now_active: BTreeMap<BreachKind, Breach> = self
            .breaches(inputs)
            .into_iter()
            .map(|b| (b.kind(), b))
            .collect();
        let mut transitions = Vec::new();
        for kind in self
            .active
            .keys()
            .chain(now_active.keys())
            .collect::<BTreeSet<_>>()
        {
            match (self.active.get(kind), now_active.get(kind)) {
                (None, Some(raised)) => transitions.push(Transition::Raised(raised.clone())),
                (Some(was), None) => transitions.push(Transition::Cleared(was.clone())),
                _ => {}
            }
        }
        self.active = now_active;

        if self.active.is_empty() && self.latched_since.is_none() {
            self.armed = true;
        }
        if !self.active.is_empty() && self.armed && self.config.resume == Resume::Never {
            self.latched_since.get_or_insert(inputs.now);
        }
        let abort_cause = self.abort_cause(inputs.now);
        let verdict = self.verdict();
        let (stale_peers, peer_transitions) = self.update_peers(inputs);
        SafetyReport {
            verdict,
            breaches: self.active.values().cloned().collect(),
            transitions,
            armed: self.armed,
            latched_since: self.latched_since,
            aborted_since: self.aborted_since,
            abort_cause,
            stale_peers,
            peer_transitions,
        }
    }

    /// Aborts (once) on a power fault under `on_power_fault = "abort"`, or when armed, no
    /// frontseat condition holds and a breach in `abort_on` does; the breaches that did it, when
    /// this call did.
    fn abort_cause(&mut self, now: f64) -> Vec<Breach> {
        if self.aborted_since.is_some() {
            return Vec::new();
        }
        if let Some(fault) = self.active.get(&BreachKind::PowerFault) {
            if self.config.on_power_fault == OnPowerFault::Abort {
                self.aborted_since = Some(now);
                return vec![fault.clone()];
            }
        }
        let frontseat = self.active.keys().any(|k| k.is_frontseat());
        if !self.armed || frontseat {
            return Vec::new();
        }
        let cause: Vec<Breach> = self
            .active
            .iter()
            .filter(|(k, _)| self.config.abort_on.contains(k))
            .map(|(_, b)| b.clone())
            .collect();
        if !cause.is_empty() {
            self.aborted_since = Some(now);
        }
        cause
    }

    fn verdict(&self) -> Verdict {
        if self.aborted_since.is_some() {
            return Verdict::Abort;
        }
        if self.active.is_empty() && self.latched_since.is_none() {
            return Verdict::Command;
        }
        let frontseat = self.active.keys().any(|k| k.is_frontseat());
        if !self.armed || frontseat {
            return Verdict::Release;
        }
        match (self.config.on_breach, &self.config.safe_command) {
            (OnBreach::SafeCommand, Some(command)) => Verdict::SafeCommand(command.clone()),
            _ => Verdict::Release,
        }
    }

    fn update_peers(&mut self, inputs: &SafetyInputs) -> (Vec<u32>, Vec<PeerTransition>) {
        let limit_s = self.config.peer_stale_s;
        let mut stale_now = BTreeSet::new();
        let mut transitions = Vec::new();
        for peer in inputs.peers {
            let age_s = inputs.now - peer.last_report_t;
            let stale = over(age_s, limit_s);
            let was_stale = self.stale_peers.contains(&peer.id);
            if stale {
                stale_now.insert(peer.id);
                if !was_stale {
                    transitions.push(PeerTransition::Stale {
                        id: peer.id,
                        age_s,
                        limit_s,
                    });
                }
            } else if was_stale {
                transitions.push(PeerTransition::Back { id: peer.id, age_s });
            }
        }
        // Peers no longer given are forgotten.
        self.stale_peers = stale_now;
        (self.stale_peers.iter().copied().collect(), transitions)
    }
}

/// `value` above `limit`, or NaN (unknown counts as breached).
fn over(value: f64, limit: f64) -> bool {
    value.is_nan() || value > limit
}

/// `value` below `limit`, or NaN.
fn under(value: f64, limit: f64) -> bool {
    value.is_nan() || value < limit
}

/// The frontseat's own conditions: link, data, mode, safety error and power fault.
fn frontseat_breaches(frontseat: &FrontseatStatus, found: &mut Vec<Breach>) {
    if !frontseat.link_up {
        found.push(Breach::FrontseatLinkDown);
    }
    if !frontseat.data_fresh {
        found.push(Breach::FrontseatDataStale);
    }
    if !frontseat.mode_allows_commands {
        found.push(Breach::FrontseatMode {
            mode: frontseat.mode.clone(),
        });
    }
    if let Some(error) = &frontseat.safety_error {
        found.push(Breach::FrontseatError {
            error: error.clone(),
        });
    }
    if let Some(fault) = &frontseat.power_fault {
        found.push(Breach::PowerFault {
            fault: fault.clone(),
        });
    }
}
