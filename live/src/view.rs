//! What the live view knows of the fleet, kept up from the records as they are logged (pure: each
//! record comes with its mission time). The scene, the status rows and the map fixes are read
//! from it ([`crate::scene`], [`crate::status`]).

use std::collections::{BTreeMap, VecDeque};

use telemetry::{Direction, MissionState, Telemetry};

/// A planar pose at a mission time (ENU, yaw counter-clockwise from east).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarPose {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

/// The controller's numbers of the last period.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlView {
    pub t: f64,
    pub state: MissionState,
    pub target_index: Option<u32>,
    pub rho: Option<f64>,
    pub beta: Option<f64>,
    pub e: Option<f64>,
}

/// One vehicle as last seen.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct VehicleView {
    pub pose: Option<PlanarPose>,
    /// Oldest first, at most the configured number of points.
    pub trail: VecDeque<[f64; 2]>,
    trail_t: Option<f64>,
    pub control: Option<ControlView>,
    /// The peer reports' mission state, for a vehicle seen only through them.
    pub reported_state: Option<MissionState>,
    pub frontseat_link: Option<String>,
    pub frontseat_mode: Option<String>,
    pub frontseat_error: Option<String>,
    pub battery_percent: Option<f64>,
    pub leak: Option<bool>,
    pub last_fix_t: Option<f64>,
    /// Last peer report this vehicle received (or, shore side, that came from it).
    pub last_peer_t: Option<f64>,
    /// Last time anything came from or about it.
    pub last_heard_t: Option<f64>,
    /// Conditions raised and not yet cleared (the safety envelope's and the tracker's), by
    /// kind (`/conditions`), each in its words when raised.
    pub safety: BTreeMap<String, String>,
    /// The tracker's particle cloud as last logged (`/tracker/particles`), ENU x, y, whole.
    pub particles: Vec<[f64; 2]>,
}

/// The fleet as the live view draws it.
#[derive(Debug, Clone)]
pub struct FleetView {
    trail_points: usize,
    trail_spacing_s: f64,
    pub vehicles: BTreeMap<u32, VehicleView>,
    /// ENU target points in use (with the tracker on: the points it draws from its cloud).
    pub targets: Vec<[f64; 2]>,
    /// Set when `targets` changed since [`FleetView::take_targets_changed`].
    targets_changed: bool,
    /// Set when a vehicle's particle cloud came since [`FleetView::take_particles_changed`].
    particles_changed: bool,
    /// Newest mission time of any record.
    pub latest_t: f64,
}

impl FleetView {
    pub fn new(trail_points: usize, trail_spacing_s: f64) -> FleetView {
        FleetView {
            trail_points,
            trail_spacing_s,
            vehicles: BTreeMap::new(),
            targets: Vec::new(),
            targets_changed: false,
            particles_changed: false,
            latest_t: f64::NEG_INFINITY,
        }
    }

    /// Takes in one record `vehicle`'s executive logged (or, shore side, received) at `t`.
    pub fn ingest(&mut self, vehicle: u32, t: f64, record: &Telemetry) {
        if t.is_finite() {
            self.latest_t = self.latest_t.max(t);
        }
        match record {
            Telemetry::PoseInFrame(p) => {
                let pose = PlanarPose {
                    t: p.timestamp.as_secs(),
                    x: p.pose.position.x,
                    y: p.pose.position.y,
                    yaw: p.pose.orientation.yaw(),
                };
                self.set_pose(vehicle, pose, t);
            }
            Telemetry::PeerReport(r) if r.direction == Direction::Rx && !r.simulated => {
                let id = r.id;
                let pose = PlanarPose {
                    t: r.t,
                    x: r.x,
                    y: r.y,
                    yaw: r.yaw,
                };
                self.set_pose(id, pose, t);
                self.vehicles.entry(id).or_default().reported_state = Some(r.state);
                // Shore side a vehicle's own report is what "heard from" means.
                self.vehicles.entry(vehicle).or_default().last_peer_t = Some(t);
            }
            Telemetry::ControlState(c) => {
                let v = self.heard(vehicle, t);
                v.control = Some(ControlView {
                    t: c.t,
                    state: c.state,
                    target_index: c.target_index,
                    rho: c.rho,
                    beta: c.beta,
                    e: c.e,
                });
            }
            Telemetry::TargetSet(s) => self.set_targets(s),
            Telemetry::EnuFix(f) => {
                self.heard(vehicle, t).last_fix_t = Some(f.t);
            }
            Telemetry::LinkState(l) if l.link == "frontseat" => {
                self.heard(vehicle, t).frontseat_link = Some(l.state.clone());
            }
            Telemetry::Condition(c) => {
                let v = self.heard(vehicle, t);
                if c.raised {
                    v.safety.insert(c.kind.clone(), c.text.clone());
                } else {
                    v.safety.remove(&c.kind);
                }
            }
            Telemetry::FrontseatState(s) => {
                let v = self.heard(vehicle, t);
                v.frontseat_mode = Some(s.mode.clone());
                v.frontseat_error = Some(s.fault.clone().unwrap_or_else(|| "none".into()));
                v.battery_percent = s.battery_percent;
                v.leak = s.leak;
            }
            Telemetry::PointCloud(cloud) => self.set_particles(vehicle, t, cloud),
            _ => {}
        }
    }

    /// A cloud's points in ENU (its pose applied in the plane); one that does not decode is
    /// ignored, the last one kept.
    fn set_particles(&mut self, vehicle: u32, t: f64, cloud: &telemetry::PointCloud) {
        let Some(points) = cloud.xy() else {
            return;
        };
        let p = &cloud.pose;
        let (sin, cos) = p.orientation.yaw().sin_cos();
        let (dx, dy) = (p.position.x, p.position.y);
        self.heard(vehicle, t).particles = points
            .into_iter()
            .map(|[x, y]| [dx + cos * x - sin * y, dy + sin * x + cos * y])
            .collect();
        self.particles_changed = true;
    }

    /// True once after any vehicle's cloud came (the scene re-sends the clouds then).
    pub fn take_particles_changed(&mut self) -> bool {
        std::mem::take(&mut self.particles_changed)
    }

    /// Takes in a record that is no one vehicle's (the station's own): only a target set counts.
    pub fn ingest_shared(&mut self, t: f64, record: &Telemetry) {
        if t.is_finite() {
            self.latest_t = self.latest_t.max(t);
        }
        if let Telemetry::TargetSet(s) = record {
            self.set_targets(s);
        }
    }

    fn set_targets(&mut self, set: &telemetry::TargetSet) {
        let targets: Vec<[f64; 2]> = set.targets.iter().map(|p| [p.x, p.y]).collect();
        if targets != self.targets {
            self.targets = targets;
            self.targets_changed = true;
        }
    }

    /// True once after the target set changed (the scene re-sends the targets then).
    pub fn take_targets_changed(&mut self) -> bool {
        std::mem::take(&mut self.targets_changed)
    }

    fn heard(&mut self, vehicle: u32, t: f64) -> &mut VehicleView {
        let v = self.vehicles.entry(vehicle).or_default();
        if t.is_finite() {
            v.last_heard_t = Some(v.last_heard_t.map_or(t, |h| h.max(t)));
        }
        v
    }

    fn set_pose(&mut self, vehicle: u32, pose: PlanarPose, t: f64) {
        let (points, spacing) = (self.trail_points, self.trail_spacing_s);
        let v = self.heard(vehicle, t);
        // A peer's report can be older than the vehicle's own estimate: keep the newest.
        if v.pose.is_some_and(|p| p.t > pose.t) {
            return;
        }
        v.pose = Some(pose);
        if v.trail_t.is_none_or(|at| pose.t - at >= spacing) {
            v.trail_t = Some(pose.t);
            v.trail.push_back([pose.x, pose.y]);
            while v.trail.len() > points {
                v.trail.pop_front();
            }
        }
    }
}

/// A mission state as the scene labels it (the log's word for it).
pub fn state_word(state: MissionState) -> &'static str {
    match state {
        MissionState::Transit => "transit",
        MissionState::Wait => "wait",
        MissionState::Circumnavigate => "circumnavigate",
        MissionState::Hold => "hold",
        MissionState::Abort => "abort",
    }
}
