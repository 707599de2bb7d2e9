//! What a checked mission derives: the seeded target and vehicle placement, the allocation and
//! the stability margins ([`Facts`]).

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{
    ConfigError, DistributionConfig, MissionConfig, MotionConfig, TargetGroupConfig,
    MAX_GROUP_POINTS,
};
use crate::agent::{AgentConfig, StartWhen, VehicleAgent};
use crate::allocation::{allocate, Allocation};
use crate::geometry::Pose;
use crate::stability::{self, ChainReport, LoopReport};
use crate::targets::Target;
use message_text::Num;

impl MissionConfig {
    /// The initial target points of every group, in order (seeded by `seed` and the group index).
    pub fn initial_target_points(&self) -> Vec<Vec<[f64; 2]>> {
        self.targets
            .iter()
            .enumerate()
            .map(|(i, g)| g.initial_points(self.seed, i as u64))
            .collect()
    }
}

impl TargetGroupConfig {
    /// The group's points at time 0; distributions are drawn from ChaCha8(seed), stream = group index.
    pub fn initial_points(&self, seed: u64, group: u64) -> Vec<[f64; 2]> {
        if let Some(points) = &self.points {
            return points.clone();
        }
        let Some(d) = &self.distribution else {
            return Vec::new();
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(group);
        d.sample(&mut rng)
    }
}

impl DistributionConfig {
    /// Number of points drawn.
    pub fn count(&self) -> usize {
        match self {
            DistributionConfig::Gaussian { count, .. }
            | DistributionConfig::Disc { count, .. }
            | DistributionConfig::Ring { count, .. }
            | DistributionConfig::Line { count, .. } => *count,
        }
    }

    /// Draws the points (values must have passed validation; bad ones give an empty list).
    pub fn sample(&self, rng: &mut impl Rng) -> Vec<[f64; 2]> {
        let n = self.count().min(MAX_GROUP_POINTS);
        let mut out = Vec::with_capacity(n);
        match *self {
            DistributionConfig::Gaussian { center, sigma, .. } => {
                let (Ok(nx), Ok(ny)) = (Normal::new(0.0, sigma[0]), Normal::new(0.0, sigma[1]))
                else {
                    return out;
                };
                for _ in 0..n {
                    out.push([center[0] + nx.sample(rng), center[1] + ny.sample(rng)]);
                }
            }
            DistributionConfig::Disc { center, radius, .. } => {
                for _ in 0..n {
                    // sqrt makes the density uniform over the area.
                    let r = radius * rng.random::<f64>().sqrt();
                    let a = 2.0 * PI * rng.random::<f64>();
                    out.push([center[0] + r * a.cos(), center[1] + r * a.sin()]);
                }
            }
            DistributionConfig::Ring {
                center,
                radius,
                width,
                ..
            } => {
                for _ in 0..n {
                    let r = radius + width * (rng.random::<f64>() - 0.5);
                    let a = 2.0 * PI * rng.random::<f64>();
                    out.push([center[0] + r * a.cos(), center[1] + r * a.sin()]);
                }
            }
            DistributionConfig::Line {
                from, to, jitter, ..
            } => {
                let (dx, dy) = (to[0] - from[0], to[1] - from[1]);
                let len = dx.hypot(dy);
                let (nx, ny) = if len > 0.0 {
                    (-dy / len, dx / len)
                } else {
                    (0.0, 0.0)
                };
                let Ok(side) = Normal::new(0.0, jitter) else {
                    return out;
                };
                for _ in 0..n {
                    let s = rng.random::<f64>();
                    let o = side.sample(rng);
                    out.push([from[0] + s * dx + o * nx, from[1] + s * dy + o * ny]);
                }
            }
        }
        out
    }
}

/// What `check` derives from a valid mission: allocation, stability margins, warnings, agents.
#[derive(Debug, Clone)]
pub struct Facts {
    /// Number of vehicles n.
    pub n: usize,
    /// Every target at time 0 (groups concatenated in file order), with its motion.
    pub targets: Vec<Target>,
    /// For each target, the index of its `[[targets]]` group in the file.
    pub target_group: Vec<usize>,
    /// The initial pose of every vehicle (given, or placed with the seed).
    pub initial_poses: Vec<Pose>,
    /// Which vehicles were placed with the seed (no `pose` in the file).
    pub placed: Vec<bool>,
    /// Clusters and the Alg. 1 assignment of every vehicle (fixed for the mission).
    pub allocation: Allocation,
    /// The (rho, beta) loop's margins over [v_min, v_max].
    pub loop_report: LoopReport,
    /// The phase chain's margins for each cluster size in use.
    pub chains: Vec<ChainReport>,
    /// Things that are allowed but worth knowing (eq. 21, clusters without vehicles, ...).
    pub warnings: Vec<String>,
    /// One agent configuration per vehicle.
    pub agent_configs: Vec<AgentConfig>,
}

impl Facts {
    /// The agents, one per vehicle, in file order.
    pub fn agents(&self, config: &MissionConfig) -> Vec<VehicleAgent> {
        config
            .vehicles
            .iter()
            .zip(&self.agent_configs)
            .zip(&self.allocation.assignments)
            .map(|((v, c), a)| VehicleAgent::new(v.id, *c, *a))
            .collect()
    }

    /// The stability margins, one line each: the (rho, beta) loop's exact bounds and spectral
    /// radius, eq. 21's real-eigenvalue speed bound, and each phase chain's spectral radius.
    /// `circum check` prints them and `circum preflight` reports them.
    pub fn stability_lines(&self, config: &MissionConfig) -> Vec<String> {
        let c = &config.control;
        let l = &self.loop_report;
        let mut lines = vec![
            format!(
                "(rho, beta) loop: a = K_rho v dt in [{:.4}, {:.4}]; exact bounds 0 < a < K_beta = {}, a > K_beta - 2 = {}, a > 2 K_beta - 4 = {}; spectral radius {:.4} (margin {:.4})",
                l.a_min,
                l.a_max,
                Num(c.k_beta),
                Num(c.k_beta - 2.0),
                Num(2.0 * c.k_beta - 4.0),
                l.spectral_radius,
                1.0 - l.spectral_radius
            ),
            format!(
                "eq. 21 real-eigenvalue bound: v <= K_beta^2 / (4 K_rho dt) = {} m/s (v_max = {})",
                Num(c.k_beta * c.k_beta / (4.0 * c.k_rho * c.dt)),
                Num(c.v_max)
            ),
        ];
        for ch in &self.chains {
            lines.push(format!(
                "phase chain, n_c = {}: K_gamma = {}, spectral radius {:.4} (margin {:.4})",
                ch.n,
                Num(c.k_gamma),
                ch.spectral_radius,
                1.0 - ch.spectral_radius
            ));
        }
        lines
    }
}

/// Seed stream for placing vehicles without a pose (distinct from every target group's stream).
const PLACEMENT_STREAM: u64 = u64::MAX;

impl MissionConfig {
    /// Parses, checks values and stability, and derives the facts, in one call.
    pub fn load(text: &str) -> Result<(Self, Facts), ConfigError> {
        let config = Self::from_toml_str(text)?;
        let facts = config.check()?;
        Ok((config, facts))
    }

    /// Every target at time 0 with its group's motion, and the group index of each.
    pub fn initial_targets(&self) -> (Vec<Target>, Vec<usize>) {
        let mut targets = Vec::new();
        let mut group = Vec::new();
        for (i, (g, points)) in self
            .targets
            .iter()
            .zip(self.initial_target_points())
            .enumerate()
        {
            let m = g.motion.unwrap_or(MotionConfig {
                v: 0.0,
                theta: 0.0,
                omega: 0.0,
            });
            for [x, y] in points {
                targets.push(Target {
                    x,
                    y,
                    theta: m.theta,
                    v: m.v,
                    omega: m.omega,
                });
                group.push(i);
            }
        }
        (targets, group)
    }

    /// Initial poses: as given, or drawn with the seed in the annulus between r_max + R_des and
    /// r_max + 3 R_des around the centroid of all targets (r_max = spread + R_des, as Alg. 1),
    /// heading uniform. Returns the poses and which were drawn.
    pub fn initial_poses(&self, targets: &[Target]) -> (Vec<Pose>, Vec<bool>) {
        let r_des = self.formation.radius;
        let n = targets.len().max(1) as f64;
        let cx = targets.iter().map(|t| t.x).sum::<f64>() / n;
        let cy = targets.iter().map(|t| t.y).sum::<f64>() / n;
        let spread = targets
            .iter()
            .map(|t| (t.x - cx).hypot(t.y - cy))
            .fold(0.0, f64::max);
        let r_max = spread + r_des;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(PLACEMENT_STREAM);
        self.vehicles
            .iter()
            .map(|v| match v.pose {
                Some(p) => (Pose::new(p.x, p.y, p.theta), false),
                None => {
                    let r = r_max + r_des + 2.0 * r_des * rng.random::<f64>();
                    let a = 2.0 * PI * rng.random::<f64>();
                    let th = 2.0 * PI * rng.random::<f64>() - PI;
                    (Pose::new(cx + r * a.cos(), cy + r * a.sin(), th), true)
                }
            })
            .unzip()
    }

    /// Under sec. 2.5's start test, one warning per cluster whose boundary points (r_max from its
    /// centre) lie beyond R_des + rho_o of some member: waiting there never passes the test, so
    /// only `wait_timeout` starts that cluster.
    fn unreachable_start_warnings(&self, allocation: &Allocation) -> Vec<String> {
        let rho_o = self.formation.rho_o;
        allocation
            .clusters
            .iter()
            .enumerate()
            .filter_map(|(k, cl)| {
                let reach = allocation
                    .assignments
                    .iter()
                    .enumerate()
                    .filter(|(_, a)| a.is_some_and(|a| a.cluster == k))
                    .map(|(i, _)| self.vehicle_radius(i) + rho_o)
                    .reduce(f64::min)?;
                (cl.r_max >= reach).then(|| {
                    format!(
                        "formation.start_when = \"all_close_to_centre\": cluster {k}'s boundary points lie r_max = {} m from its centre, not closer than R_des + rho_o = {} m: only wait_timeout ({} s) starts it",
                        Num(cl.r_max),
                        Num(reach),
                        Num(self.formation.wait_timeout)
                    )
                })
            })
            .collect()
    }

    /// Validates stability and derives allocation, margins, warnings and agent configurations.
    /// Assumes `value_problems()` is empty (as after `from_toml_str`).
    pub fn check(&self) -> Result<Facts, ConfigError> {
        let problems = self.value_problems();
        if !problems.is_empty() {
            return Err(ConfigError::Invalid(problems));
        }
        let f = &self.formation;
        let (targets, target_group) = self.initial_targets();
        let (initial_poses, placed) = self.initial_poses(&targets);
        let positions: Vec<(f64, f64)> = initial_poses.iter().map(|p| (p.x, p.y)).collect();
        let allocation = allocate(&positions, &targets, f.radius, f.direction);

        let sizes = cluster_sizes(&allocation);
        let (loop_report, chains) = stability::check(&self.control, &sizes)?;

        let mut warnings: Vec<String> =
            loop_report.warnings.iter().map(|w| w.to_string()).collect();
        warnings.extend(self.allocation_warnings(&allocation));
        warnings.extend(self.formation_warnings(&allocation, &sizes, targets.len()));
        let agent_configs = self.agent_configs(&allocation);

        Ok(Facts {
            n: self.n(),
            targets,
            target_group,
            initial_poses,
            placed,
            allocation,
            loop_report,
            chains,
            warnings,
            agent_configs,
        })
    }

    /// One warning per cluster that gets no vehicle and per vehicle that gets no cluster.
    fn allocation_warnings(&self, allocation: &Allocation) -> Vec<String> {
        let mut warnings = Vec::new();
        let mut served = vec![false; allocation.clusters.len()];
        for a in allocation.assignments.iter().flatten() {
            if let Some(s) = served.get_mut(a.cluster) {
                *s = true;
            }
        }
        for (c, cl) in allocation.clusters.iter().enumerate() {
            if !served[c] {
                warnings.push(format!(
                    "cluster {c} ({} targets around ({:.1}, {:.1})) gets no vehicle: {} clusters, {} vehicles",
                    cl.members.len(),
                    cl.centroid.0,
                    cl.centroid.1,
                    allocation.clusters.len(),
                    self.n()
                ));
            }
        }
        for (i, a) in allocation.assignments.iter().enumerate() {
            if a.is_none() {
                warnings.push(format!(
                    "vehicles[{i}] (id {}) has no cluster and will hold where it starts",
                    self.vehicles[i].id
                ));
            }
        }
        warnings
    }

    /// The warnings about `[formation]` settings that are allowed but work against the mission,
    /// given the cluster sizes in use and the number of targets.
    fn formation_warnings(
        &self,
        allocation: &Allocation,
        sizes: &[usize],
        target_count: usize,
    ) -> Vec<String> {
        let f = &self.formation;
        let mut warnings = Vec::new();
        if let Some(offset) = f.phase_offset {
            for &n_c in sizes {
                if offset * n_c as f64 > 2.0 * PI + 1e-9 {
                    warnings.push(format!(
                        "formation.phase_offset = {offset:.4} times {n_c} vehicles of a cluster exceeds 2 pi: the chain cannot close evenly"
                    ));
                }
            }
        }
        let c = &self.control;
        let alias_rate = PI / c.dt;
        if f.omega_max.is_none_or(|w| w >= alias_rate) {
            // Eq. 16's K_rho rho / dt term alone reaches pi / dt at |rho| = pi / K_rho; beyond it
            // the Euler step turns by more than half a revolution and can lock into a spurious
            // orbit (omega dt near -2 pi) far outside the circle.
            warnings.push(format!(
                "formation.omega_max is not set below pi / dt = {alias_rate:.2} rad/s: eq. 16 exceeds it once |rho| > pi / K_rho = {:.2} m, and the Euler model then aliases the turn",
                PI / c.k_rho
            ));
        }
        if f.start_when == StartWhen::AllCloseToCentre {
            warnings.extend(self.unreachable_start_warnings(allocation));
        }
        if f.tau == Some(0) && target_count > 1 {
            warnings.push(format!(
                "formation.tau = 0 with {target_count} targets: the tracked target may switch abruptly (sec. 2.4 predicts tau steps ahead)"
            ));
        }
        warnings
    }

    /// One agent configuration per vehicle, from the formation settings and its assignment.
    fn agent_configs(&self, allocation: &Allocation) -> Vec<AgentConfig> {
        let f = &self.formation;
        self.vehicles
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let n_c = allocation.assignments[i].map_or(1, |a| a.cluster_size);
                let r_des = self.vehicle_radius(i);
                let mut c = AgentConfig::new(self.control, r_des, n_c);
                if let Some(offset) = f.phase_offset {
                    c.delta_gamma = offset;
                }
                c.direction = f.direction;
                c.tau = self.tau();
                c.rho_o = f.rho_o;
                c.start_timeout = f.wait_timeout;
                c.start_when = f.start_when;
                c.wait_mode = f.wait_mode;
                if let Some(s) = f.transit_speed {
                    c.transit_speed = s;
                }
                c.omega_max = f.omega_max;
                if let Some(d) = f.min_standoff {
                    c.min_standoff = d;
                }
                c.start = v.start;
                c
            })
            .collect()
    }
}

/// The distinct cluster sizes in use, smallest first.
fn cluster_sizes(allocation: &Allocation) -> Vec<usize> {
    let mut sizes: Vec<usize> = allocation
        .assignments
        .iter()
        .flatten()
        .map(|a| a.cluster_size)
        .collect();
    sizes.sort_unstable();
    sizes.dedup();
    sizes
}
