//! The pure statistics engine: time-ordered [`Input`]s of one or many vehicles in, rho, beta and
//! gamma moments (and, if asked, every sample) out. It reads no files and keeps only a few
//! seconds of history, so memory does not grow with the log.
//!
//! Time alignment. Every sample is taken at a fix's own time of validity `t`:
//! - the heading is interpolated to `t` (shortest way round) between the headings just before and
//!   just after it, if both lie within `heading_max_gap_s`; a heading that exists on one side only
//!   is used if within `heading_hold_s`; otherwise the fix is skipped (counted as `no_heading`);
//! - the neighbour's position is interpolated linearly to `t` between its positions just before and
//!   just after (within `peer_max_gap_s`), or held if one side only and within `peer_hold_s`;
//!   otherwise that sample has no gamma;
//! - the target set is the latest logged before `t`, each target moved to `t` by eq. 27 kinematics;
//! - the control state (is the vehicle circumnavigating, its order) is the latest logged before `t`.
//!
//! A fix is evaluated once the merged log clock has passed `t + horizon_s`, so headings and peer
//! reports that arrive late (GPS lags the compass) are still used.

use std::collections::{HashMap, VecDeque};
use std::sync::Arc;

use mission::allocation::clusters;
pub use mission::geometry::Direction;
use mission::geometry::{self, Pose};
use mission::targets::{Target, TargetSet};

mod align;

use align::{interpolate, lerp_angle, lerp_point, History};

/// Which part of the log counts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Window {
    /// Only while the logged control state says the vehicle is circumnavigating (default).
    Circumnavigating,
    /// While circumnavigating, from `from` to `to` seconds after the start of the log, inclusive
    /// (the settled part of a run, without the first approach's transient): `replay stats --from
    /// --to` and `demo --settle` alike.
    CircumnavigatingBetween { from: f64, to: f64 },
    /// Seconds from the start of the vehicle's log, inclusive, whatever the state
    /// (`replay stats --from --to --any-state`).
    Range { from: f64, to: f64 },
    /// Everything.
    All,
}

/// How Table 2/3's columns are signed before they are averaged. Samples (plots) always keep the
/// signed values of [`Sample`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Convention {
    /// Ours: signed rho (R_des - r, positive inside the circle) and beta (positive pointing
    /// inwards); gamma is the gap to the predecessor along the motion, Delta gamma_des - e, so it
    /// reads +pi/2 on station at a pi/2 offset.
    #[default]
    Signed,
    /// Every column over absolute values (`replay stats --abs`).
    Absolute,
    /// As the paper's Tables 2 and 3 print them. rho and beta over absolute values: every row of
    /// both tables is positive, yet eq. 16 in a steady turn balances K_beta beta + K_rho rho near
    /// 0 with both gains positive, so signed means of eq. 8 and 9 would have opposite signs.
    /// gamma signed but flipped, gamma_(i-1) - gamma_i = e - Delta gamma_des: Table 3 reads -1.58
    /// for its pi/2 offset.
    Paper,
}

impl Convention {
    pub fn rho(self, rho: f64) -> f64 {
        match self {
            Convention::Signed => rho,
            Convention::Absolute | Convention::Paper => rho.abs(),
        }
    }

    pub fn beta(self, beta: f64) -> f64 {
        self.rho(beta)
    }

    /// `gamma` is ours (Delta gamma_des - e).
    pub fn gamma(self, gamma: f64) -> f64 {
        match self {
            Convention::Signed => gamma,
            Convention::Absolute => gamma.abs(),
            Convention::Paper => -gamma,
        }
    }
}

/// How statistics are taken and samples aligned.
#[derive(Debug, Clone, PartialEq)]
pub struct StatsOptions {
    pub window: Window,
    /// How the averaged values are signed.
    pub convention: Convention,
    /// Longest gap between the two headings a fix is interpolated between (s).
    pub heading_max_gap_s: f64,
    /// Longest time a heading on one side only is held (s).
    pub heading_hold_s: f64,
    /// Longest gap between the two neighbour positions interpolated between (s).
    pub peer_max_gap_s: f64,
    /// Longest time a neighbour position on one side only is held (s).
    pub peer_hold_s: f64,
    /// How long after a fix's time it is evaluated, waiting for late data (s).
    pub horizon_s: f64,
    /// Keep every sample (for plots); statistics alone need none.
    pub keep_samples: bool,
}

impl Default for StatsOptions {
    fn default() -> Self {
        StatsOptions {
            window: Window::Circumnavigating,
            convention: Convention::Signed,
            heading_max_gap_s: 3.0,
            heading_hold_s: 1.0,
            peer_max_gap_s: 5.0,
            peer_hold_s: 2.0,
            horizon_s: 5.0,
            keep_samples: false,
        }
    }
}

/// Fixed facts about a vehicle, from its log's stored config.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// The vehicle's name (peer reports name their sender by it).
    pub name: String,
    /// Desired standoff radius R_des (m).
    pub r_des: f64,
    /// Desired phase gap to the preceding vehicle, Delta gamma_des (rad).
    pub delta_gamma_des: f64,
    pub direction: Direction,
}

/// One logged datum of a vehicle, in ENU metres and radians, at its own time of validity `t` (s).
#[derive(Debug, Clone, PartialEq)]
pub enum Input {
    Fix {
        t: f64,
        x: f64,
        y: f64,
    },
    Heading {
        t: f64,
        yaw: f64,
    },
    Targets {
        t: f64,
        targets: Vec<Target>,
    },
    /// The controller's state: circumnavigating or not, and the vehicle's cluster and place in
    /// its order.
    Control {
        t: f64,
        circumnavigating: bool,
        order: Option<usize>,
        cluster: Option<u32>,
    },
    /// A neighbour's reported position and place in the order (its cluster, when the report
    /// carries it).
    Peer {
        t: f64,
        name: String,
        x: f64,
        y: f64,
        order: Option<usize>,
        cluster: Option<u32>,
    },
}

/// One evaluated sample of a vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Seconds from the start of the vehicle's log.
    pub t: f64,
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub rho: f64,
    pub beta: f64,
    /// Phase difference to the preceding vehicle (rad): Delta gamma_des - e, so it sits around the
    /// desired gap with no seam there.
    pub gamma: Option<f64>,
    /// Phase error e (eq. 10, wrapped to (-pi, pi]).
    pub e: Option<f64>,
    /// The tracked (nearest) target's position.
    pub target: (f64, f64),
    pub circumnavigating: bool,
}

/// Mean and standard deviation, accumulated in one pass (Welford).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Moments {
    pub count: u64,
    mean: f64,
    m2: f64,
}

impl Moments {
    pub fn push(&mut self, value: f64) {
        self.count += 1;
        let delta = value - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (value - self.mean);
    }

    /// The mean, `None` without samples.
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then_some(self.mean)
    }

    /// Population standard deviation (divides by N), `None` without samples.
    pub fn std_population(&self) -> Option<f64> {
        (self.count > 0).then(|| (self.m2 / self.count as f64).max(0.0).sqrt())
    }
}

/// Why fixes gave no sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Skipped {
    pub no_heading: u64,
    pub no_targets: u64,
    pub outside_window: u64,
    /// Samples without a neighbour position (no gamma) although the vehicle has a predecessor.
    pub no_neighbour: u64,
}

/// The result for one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleStats {
    pub name: String,
    pub rho: Moments,
    pub beta: Moments,
    pub gamma: Moments,
    pub skipped: Skipped,
    /// Every sample, if [`StatsOptions::keep_samples`].
    pub samples: Vec<Sample>,
    /// The first and the last target set seen (positions), for figures.
    pub first_targets: Vec<(f64, f64)>,
    pub last_targets: Vec<(f64, f64)>,
    /// The vehicle's R_des.
    pub r_des: f64,
    /// Its circling direction.
    pub direction: Direction,
}

/// A logged target set made ready for lookups: a search structure (the controller's), each
/// target's cluster (links < 2 R_des, sec. 2.5), and per cluster its centroid and mean velocity,
/// so the centroid at a later time is one Euler step away (exact for eq. 2-4 targets).
#[derive(Debug)]
struct PreparedTargets {
    set: TargetSet,
    cluster_of: Vec<usize>,
    /// (centroid x, centroid y, mean vx, mean vy) per cluster.
    clusters: Vec<(f64, f64, f64, f64)>,
}

impl PreparedTargets {
    fn new(targets: Vec<Target>, r_des: f64) -> Self {
        let groups = clusters(&targets, r_des);
        let mut cluster_of = vec![usize::MAX; targets.len()];
        let mut info = Vec::with_capacity(groups.len());
        for (c, members) in groups.iter().enumerate() {
            let (mut sx, mut sy, mut svx, mut svy) = (0.0, 0.0, 0.0, 0.0);
            for &j in members {
                cluster_of[j] = c;
                let t = &targets[j];
                sx += t.x;
                sy += t.y;
                svx += t.v * t.theta.cos();
                svy += t.v * t.theta.sin();
            }
            let n = members.len().max(1) as f64;
            info.push((sx / n, sy / n, svx / n, svy / n));
        }
        PreparedTargets {
            set: TargetSet::new(targets),
            cluster_of,
            clusters: info,
        }
    }

    /// The target nearest to (x, y) moved `dt` ahead, and its cluster's centroid then.
    /// The search runs on the logged positions: sets are logged every few periods, so `dt` is small.
    fn tracked(&self, x: f64, y: f64, dt: f64) -> Option<(Target, (f64, f64))> {
        let index = self.set.nearest(0, x, y)?;
        let mut target = *self.set.targets().get(index)?;
        target.step(dt);
        let centre = match self
            .cluster_of
            .get(index)
            .and_then(|&c| self.clusters.get(c))
        {
            Some(&(cx, cy, vx, vy)) => (cx + vx * dt, cy + vy * dt),
            None => (target.x, target.y),
        };
        Some((target, centre))
    }
}

#[derive(Debug, Clone, Copy)]
struct ControlState {
    circumnavigating: bool,
    order: Option<usize>,
    cluster: Option<u32>,
}

/// A vehicle's latest known place: its order index, and its cluster when its own log or its
/// reports say (reports logged before they carried it do not).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Place {
    order: usize,
    cluster: Option<u32>,
}

/// The vehicle at order index `k` of `cluster`. Order indices restart in each cluster, so a
/// vehicle known to be of another cluster is never it. One known to be of this cluster first;
/// else one whose cluster is unknown (older logs): of several, the one `distance` puts nearest
/// (to the follower's cluster centre: each cluster circles its own), ties by name, never the
/// hash map's order.
fn predecessor_of(
    orders: &HashMap<String, Place>,
    k: usize,
    cluster: Option<u32>,
    distance: impl Fn(&str) -> f64,
) -> Option<&str> {
    let at_k = || orders.iter().filter(move |(_, p)| p.order == k);
    if let Some((name, _)) = at_k().find(|(_, p)| p.cluster.is_some() && p.cluster == cluster) {
        return Some(name.as_str());
    }
    at_k()
        .filter(|(_, p)| p.cluster.is_none() || cluster.is_none())
        .map(|(name, _)| (distance(name), name.as_str()))
        .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(b.1)))
        .map(|(_, name)| name)
}

/// Whether a fix `since_start` s into its log, `circumnavigating` or not, is inside `window`.
fn in_window(window: Window, circumnavigating: bool, since_start: f64) -> bool {
    match window {
        Window::Circumnavigating => circumnavigating,
        Window::CircumnavigatingBetween { from, to } => {
            circumnavigating && (from..=to).contains(&since_start)
        }
        Window::Range { from, to } => (from..=to).contains(&since_start),
        Window::All => true,
    }
}

/// Per-vehicle state of the engine.
#[derive(Debug)]
struct VehicleState {
    params: VehicleParams,
    start: Option<f64>,
    pending: VecDeque<(f64, f64, f64)>,
    headings: History<f64>,
    /// Shared between consecutive sets that hold the same targets (a stationary set is logged
    /// every second; preparing it again was a twentieth of replay's time).
    targets: History<Arc<PreparedTargets>>,
    control: History<ControlState>,
    stats: VehicleStats,
}

/// Streaming statistics over the time-merged records of one or many vehicles.
#[derive(Debug)]
pub struct StatsEngine {
    options: StatsOptions,
    vehicles: Vec<VehicleState>,
    /// Where each vehicle (by name) is, from its own fixes when its log is given, else peer reports.
    positions: HashMap<String, History<(f64, f64)>>,
    /// Each vehicle's latest known place in the order, by name.
    orders: HashMap<String, Place>,
    clock: f64,
}

impl StatsEngine {
    pub fn new(options: StatsOptions) -> Self {
        StatsEngine {
            options,
            vehicles: Vec::new(),
            positions: HashMap::new(),
            orders: HashMap::new(),
            clock: f64::NEG_INFINITY,
        }
    }

    /// Registers a vehicle with a log; returns its index for [`StatsEngine::push`].
    /// Register every vehicle before pushing, so peer reports about a vehicle whose own log is
    /// given are ignored in favour of its own fixes.
    pub fn add_vehicle(&mut self, params: VehicleParams) -> usize {
        self.vehicles.push(VehicleState {
            stats: VehicleStats {
                name: params.name.clone(),
                rho: Moments::default(),
                beta: Moments::default(),
                gamma: Moments::default(),
                skipped: Skipped::default(),
                samples: Vec::new(),
                first_targets: Vec::new(),
                last_targets: Vec::new(),
                r_des: params.r_des,
                direction: params.direction,
            },
            params,
            start: None,
            pending: VecDeque::new(),
            headings: History::default(),
            targets: History::default(),
            control: History::default(),
        });
        self.vehicles.len() - 1
    }

    fn has_log(&self, name: &str) -> bool {
        self.vehicles.iter().any(|v| v.params.name == name)
    }

    /// Feeds one record of vehicle `vehicle`, logged at `log_time` (s). Records must come in
    /// `log_time` order across all vehicles (merge the logs by time); their own times may lag.
    pub fn push(&mut self, vehicle: usize, log_time: f64, input: Input) {
        let Some(state) = self.vehicles.get_mut(vehicle) else {
            return;
        };
        if state.start.is_none() {
            state.start = Some(log_time);
        }
        match input {
            Input::Fix { t, x, y } => {
                state.pending.push_back((t, x, y));
                let name = state.params.name.clone();
                self.positions.entry(name).or_default().push(t, (x, y));
            }
            Input::Heading { t, yaw } => state.headings.push(t, yaw),
            Input::Targets { t, targets } => {
                let points: Vec<(f64, f64)> = targets.iter().map(|p| (p.x, p.y)).collect();
                if state.stats.first_targets.is_empty() {
                    state.stats.first_targets = points.clone();
                }
                state.stats.last_targets = points;
                let prepared = match state.targets.latest() {
                    Some(last) if last.set.targets() == &targets[..] => Arc::clone(last),
                    _ => Arc::new(PreparedTargets::new(targets, state.params.r_des)),
                };
                state.targets.push(t, prepared);
            }
            Input::Control {
                t,
                circumnavigating,
                order,
                cluster,
            } => {
                state.control.push(
                    t,
                    ControlState {
                        circumnavigating,
                        order,
                        cluster,
                    },
                );
                if let Some(order) = order {
                    let name = state.params.name.clone();
                    self.orders.insert(name, Place { order, cluster });
                }
            }
            Input::Peer {
                t,
                name,
                x,
                y,
                order,
                cluster,
            } => {
                if !self.has_log(&name) {
                    if let Some(order) = order {
                        self.orders.insert(name.clone(), Place { order, cluster });
                    }
                    self.positions.entry(name).or_default().push(t, (x, y));
                }
            }
        }
        if log_time > self.clock {
            self.clock = log_time;
            self.evaluate_until(self.clock - self.options.horizon_s);
        }
    }

    /// Evaluates every pending fix up to time `until`, then forgets history no longer needed.
    fn evaluate_until(&mut self, until: f64) {
        for index in 0..self.vehicles.len() {
            while let Some(&(t, x, y)) = self.vehicles[index].pending.front() {
                if t > until {
                    break;
                }
                self.vehicles[index].pending.pop_front();
                self.evaluate(index, t, x, y);
            }
        }
        let keep = until
            - self
                .options
                .peer_max_gap_s
                .max(self.options.heading_max_gap_s);
        for state in &mut self.vehicles {
            let oldest = state.pending.front().map_or(keep, |p| p.0.min(keep));
            state.headings.prune_before(oldest);
            state.targets.prune_before(oldest);
            state.control.prune_before(oldest);
        }
        for track in self.positions.values_mut() {
            track.prune_before(keep);
        }
    }

    fn evaluate(&mut self, index: usize, t: f64, x: f64, y: f64) {
        let options = &self.options;
        let state = &self.vehicles[index];
        let start = state.start.unwrap_or(t);
        let control = state.control.bracket(t).0.map(|(_, c)| *c);
        let circumnavigating = control.is_some_and(|c| c.circumnavigating);
        let inside = in_window(options.window, circumnavigating, t - start);
        let heading = interpolate(
            t,
            state.headings.bracket(t),
            options.heading_max_gap_s,
            options.heading_hold_s,
            lerp_angle,
        );
        let tracked = state
            .targets
            .bracket(t)
            .0
            .and_then(|(t_set, set)| set.tracked(x, y, t - t_set));
        let params = state.params.clone();
        let centre = tracked.as_ref().map(|(_, centre)| *centre);
        let (predecessor, neighbour) = self.predecessor_at(t, control, centre);

        let stats = &mut self.vehicles[index].stats;
        let Some(yaw) = heading else {
            stats.skipped.no_heading += 1;
            return;
        };
        let Some((target, centre)) = tracked else {
            stats.skipped.no_targets += 1;
            return;
        };
        let pose = Pose { x, y, theta: yaw };
        let errors =
            geometry::circle_errors(&pose, target.x, target.y, params.r_des, params.direction);
        let e = neighbour.map(|(nx, ny)| {
            let own_bearing = geometry::bearing(centre.0, centre.1, x, y);
            let prev_bearing = geometry::bearing(centre.0, centre.1, nx, ny);
            geometry::phase_error(
                own_bearing,
                prev_bearing,
                params.delta_gamma_des,
                params.direction,
            )
        });
        let gamma = e.map(|e| params.delta_gamma_des - e);
        if !inside {
            stats.skipped.outside_window += 1;
        } else {
            let convention = options.convention;
            stats.rho.push(convention.rho(errors.rho));
            stats.beta.push(convention.beta(errors.beta));
            if let Some(gamma) = gamma {
                stats.gamma.push(convention.gamma(gamma));
            } else if predecessor.is_some() {
                stats.skipped.no_neighbour += 1;
            }
        }
        if options.keep_samples {
            stats.samples.push(Sample {
                t: t - start,
                x,
                y,
                yaw,
                rho: errors.rho,
                beta: errors.beta,
                gamma,
                e,
                target: (target.x, target.y),
                circumnavigating,
            });
        }
    }

    /// The vehicle ahead in the order of `control` (its order index less one, in its cluster)
    /// and where it was at `t`, when its track reaches that far.
    fn predecessor_at(
        &self,
        t: f64,
        control: Option<ControlState>,
        centre: Option<(f64, f64)>,
    ) -> (Option<String>, Option<(f64, f64)>) {
        let options = &self.options;
        let own_order = control.and_then(|c| c.order);
        let own_cluster = control.and_then(|c| c.cluster);
        let distance_to_centre = |name: &str| {
            let (Some((cx, cy)), Some(track)) = (centre, self.positions.get(name)) else {
                return f64::INFINITY;
            };
            let (before, after) = track.bracket(t);
            before
                .or(after)
                .map_or(f64::INFINITY, |&(_, (px, py))| (px - cx).hypot(py - cy))
        };
        let predecessor = own_order
            .and_then(|k| k.checked_sub(1))
            .and_then(|k| predecessor_of(&self.orders, k, own_cluster, distance_to_centre))
            .map(str::to_string);
        let neighbour = predecessor.as_ref().and_then(|name| {
            let track = self.positions.get(name)?;
            interpolate(
                t,
                track.bracket(t),
                options.peer_max_gap_s,
                options.peer_hold_s,
                lerp_point,
            )
        });
        (predecessor, neighbour)
    }

    /// Evaluates what is still pending and returns each vehicle's statistics, in registration order.
    pub fn finish(mut self) -> Vec<VehicleStats> {
        self.evaluate_until(f64::INFINITY);
        self.vehicles.into_iter().map(|v| v.stats).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_match_hand_computation() {
        let mut m = Moments::default();
        for v in [1.0, 2.0, 3.0, 4.0] {
            m.push(v);
        }
        assert_eq!(m.mean(), Some(2.5));
        // population variance of 1..4 = 1.25
        assert!((m.std_population().unwrap() - 1.25f64.sqrt()).abs() < 1e-12);
    }
}
