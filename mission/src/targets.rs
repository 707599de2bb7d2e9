//! Targets (eq. 27) moving with their own (v, omega), and nearest-target search (sec. 2.4)
//! over groups of targets (clusters), by a k-d tree (kiddo) once a group is large.

use crate::geometry::Pose;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};

/// One target point (eq. 27): position, heading, speed and turn rate.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Target {
    pub x: f64,
    pub y: f64,
    #[serde(default)]
    pub theta: f64,
    #[serde(default)]
    pub v: f64,
    #[serde(default)]
    pub omega: f64,
}

impl From<&Target> for telemetry::TargetPoint {
    fn from(p: &Target) -> Self {
        telemetry::TargetPoint {
            x: p.x,
            y: p.y,
            theta: p.theta,
            v: p.v,
            omega: p.omega,
        }
    }
}

impl From<&telemetry::TargetPoint> for Target {
    fn from(p: &telemetry::TargetPoint) -> Self {
        Target {
            x: p.x,
            y: p.y,
            theta: p.theta,
            v: p.v,
            omega: p.omega,
        }
    }
}

/// The `/targets` record of `targets`, in use from `t` on, from `source`.
pub fn target_set_record(
    t: f64,
    source: telemetry::TargetOrigin,
    targets: &[Target],
) -> telemetry::TargetSet {
    telemetry::TargetSet::new(t, source, targets.iter().map(telemetry::TargetPoint::from))
}

impl Target {
    /// A stationary target.
    pub fn at(x: f64, y: f64) -> Self {
        Self {
            x,
            y,
            ..Self::default()
        }
    }

    /// One Euler step with the same kinematics as the vehicles (eq. 2-4).
    pub fn step(&mut self, dt: f64) {
        let p = Pose::new(self.x, self.y, self.theta).step(self.v, self.omega, dt);
        (self.x, self.y, self.theta) = (p.x, p.y, p.theta);
    }

    fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// Groups at most this large are searched by brute force (faster than a tree for few points).
pub const BRUTE_FORCE_MAX: usize = 64;

/// The nearest-neighbour structure of one group.
enum Search {
    Brute,
    Tree(Box<ImmutableKdTree<f64, 2>>),
}

/// One group of targets (a cluster): member indices into the target list, centroid, search.
struct Group {
    members: Vec<usize>,
    centroid: Option<(f64, f64)>,
    search: Search,
    /// The Delaunay graph of a large group of a set that stays (see [`TargetSet::with_walks`]).
    walk: Option<Walk>,
}

/// A target as a vertex of the Delaunay graph.
struct Site {
    position: spade::Point2<f64>,
    target: usize,
}

impl spade::HasPosition for Site {
    type Scalar = f64;
    fn position(&self) -> spade::Point2<f64> {
        self.position
    }
}

/// The Delaunay triangulation of a group's targets, for nearest-target queries that start from
/// the last answer. A vertex that is not the nearest to a point always has a Delaunay neighbour
/// nearer to it, so walking to ever nearer neighbours ends at the nearest target; a vehicle moves
/// little between steps, so the walk is a step or two where the k-d tree descends anew.
struct Walk {
    graph: spade::DelaunayTriangulation<Site>,
    /// The vertex of each target index (None: not in the group, or a duplicate position merged).
    vertex_of: Vec<Option<spade::handles::FixedVertexHandle>>,
}

impl Walk {
    fn new(targets: &[Target], members: &[usize]) -> Option<Walk> {
        use spade::Triangulation;
        let sites = members
            .iter()
            .map(|&j| Site {
                position: spade::Point2::new(targets[j].x, targets[j].y),
                target: j,
            })
            .collect();
        let graph = spade::DelaunayTriangulation::<Site>::bulk_load(sites).ok()?;
        let mut vertex_of = vec![None; targets.len()];
        for v in graph.vertices() {
            vertex_of[v.data().target] = Some(v.fix());
        }
        Some(Walk { graph, vertex_of })
    }

    /// The nearest target to (x, y), walking from target `hint` when it is a vertex.
    fn nearest(&self, x: f64, y: f64, hint: Option<usize>) -> Option<usize> {
        use spade::Triangulation;
        let q = spade::Point2::new(x, y);
        let start = hint.and_then(|j| self.vertex_of.get(j).copied().flatten());
        let mut at = match start {
            Some(v) => self.graph.vertex(v),
            None => self.graph.nearest_neighbor(q)?,
        };
        let mut best = at.position().distance_2(q);
        loop {
            let nearer = at
                .out_edges()
                .map(|e| e.to())
                .map(|w| (w, w.position().distance_2(q)))
                .filter(|&(_, d)| d < best)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match nearer {
                Some((w, d)) => (at, best) = (w, d),
                None => return Some(at.data().target),
            }
        }
    }
}

impl Group {
    fn new(targets: &[Target], candidates: &[usize]) -> Self {
        // Non-finite coordinates (bad external data) are left out of every search.
        let members: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&j| targets.get(j).is_some_and(Target::is_finite))
            .collect();
        let centroid = if members.is_empty() {
            None
        } else {
            let n = members.len() as f64;
            let (sx, sy) = members.iter().fold((0.0, 0.0), |(sx, sy), &j| {
                (sx + targets[j].x, sy + targets[j].y)
            });
            Some((sx / n, sy / n))
        };
        let search = if members.len() <= BRUTE_FORCE_MAX {
            Search::Brute
        } else {
            let points: Vec<[f64; 2]> = members
                .iter()
                .map(|&j| [targets[j].x, targets[j].y])
                .collect();
            match ImmutableKdTree::new_from_slice(&points) {
                Ok(tree) => Search::Tree(Box::new(tree)),
                Err(_) => Search::Brute,
            }
        };
        Self {
            members,
            centroid,
            search,
            walk: None,
        }
    }

    fn nearest(&self, targets: &[Target], x: f64, y: f64) -> Option<usize> {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        match &self.search {
            Search::Brute => nearest_brute_force(targets, &self.members, x, y),
            Search::Tree(tree) => {
                let found = tree
                    .query(&[x, y])
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute();
                self.members.get(found.item as usize).copied()
            }
        }
    }
}

/// The brute-force nearest of `members` to (x, y) (ties: the lowest position in `members`).
pub fn nearest_brute_force(targets: &[Target], members: &[usize], x: f64, y: f64) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for &j in members {
        let Some(t) = targets.get(j) else { continue };
        let d2 = (t.x - x).powi(2) + (t.y - y).powi(2);
        if d2.is_finite() && best.is_none_or(|(_, b)| d2 < b) {
            best = Some((j, d2));
        }
    }
    best.map(|(j, _)| j)
}

/// A target list with one search structure per group (cluster). Build it once per step after
/// the targets moved; every vehicle then queries it.
pub struct TargetSet {
    targets: Vec<Target>,
    groups: Vec<Group>,
    /// All targets as one group, built on first use (the fallback for an unknown group).
    all: std::sync::OnceLock<Group>,
}

impl std::fmt::Debug for TargetSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TargetSet")
            .field("targets", &self.targets.len())
            .field("groups", &self.groups.len())
            .finish()
    }
}

impl TargetSet {
    /// All targets in one group (group 0).
    pub fn new(targets: Vec<Target>) -> Self {
        let all_idx: Vec<usize> = (0..targets.len()).collect();
        Self::with_groups(targets, &[all_idx])
    }

    /// Targets split into groups (e.g. the clusters of `allocation::clusters`), by index.
    /// Out-of-range indices are ignored.
    pub fn with_groups(targets: Vec<Target>, groups: &[Vec<usize>]) -> Self {
        let groups = groups.iter().map(|g| Group::new(&targets, g)).collect();
        Self {
            targets,
            groups,
            all: std::sync::OnceLock::new(),
        }
    }

    /// [`TargetSet::with_groups`] for a set that stays for many queries (stationary targets):
    /// each group searched by tree also gets its Delaunay graph, so that
    /// [`TargetSet::nearest_from`] walks from the caller's last answer (a few neighbours, not a
    /// tree descent). Building the graph costs a few times the tree, once.
    pub fn with_walks(targets: Vec<Target>, groups: &[Vec<usize>]) -> Self {
        let mut set = Self::with_groups(targets, groups);
        set.add_walks();
        set
    }

    /// Gives this set the walk graphs of [`TargetSet::with_walks`] (no-op for groups that have
    /// them or are searched by brute force).
    pub fn add_walks(&mut self) {
        for g in &mut self.groups {
            if g.walk.is_none() && matches!(g.search, Search::Tree(_)) {
                g.walk = Walk::new(&self.targets, &g.members);
            }
        }
    }

    pub fn targets(&self) -> &[Target] {
        &self.targets
    }

    pub fn len(&self) -> usize {
        self.targets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    pub fn group_count(&self) -> usize {
        self.groups.len()
    }

    fn group(&self, group: usize) -> &Group {
        // An unknown group (targets replaced by a new set) falls back to all targets.
        match self.groups.get(group) {
            Some(g) => g,
            None => self.all.get_or_init(|| {
                let all_idx: Vec<usize> = (0..self.targets.len()).collect();
                Group::new(&self.targets, &all_idx)
            }),
        }
    }

    /// Index (into `targets()`) of the target of `group` nearest to (x, y).
    pub fn nearest(&self, group: usize, x: f64, y: f64) -> Option<usize> {
        self.group(group).nearest(&self.targets, x, y)
    }

    /// [`TargetSet::nearest`], starting from target `hint` (the caller's last answer) where the
    /// set has a walk graph ([`TargetSet::with_walks`]); the same target either way (ties aside).
    pub fn nearest_from(&self, group: usize, x: f64, y: f64, hint: Option<usize>) -> Option<usize> {
        let g = self.group(group);
        match &g.walk {
            Some(walk) if x.is_finite() && y.is_finite() => walk.nearest(x, y, hint),
            _ => g.nearest(&self.targets, x, y),
        }
    }

    /// The target of `group` nearest to the pose predicted `tau` steps ahead at constant
    /// (v, omega) (sec. 2.4).
    pub fn nearest_predicted(
        &self,
        group: usize,
        pose: &Pose,
        v: f64,
        omega: f64,
        dt: f64,
        tau: u32,
    ) -> Option<usize> {
        self.nearest_predicted_from(group, pose, v, omega, dt, tau, None)
    }

    /// [`TargetSet::nearest_predicted`] by [`TargetSet::nearest_from`] from `hint`.
    #[allow(clippy::too_many_arguments)]
    pub fn nearest_predicted_from(
        &self,
        group: usize,
        pose: &Pose,
        v: f64,
        omega: f64,
        dt: f64,
        tau: u32,
        hint: Option<usize>,
    ) -> Option<usize> {
        let p = pose.predict(v, omega, dt, tau);
        self.nearest_from(group, p.x, p.y, hint)
    }

    /// The centroid of `group`'s targets (X_o of Alg. 1, recomputed as targets move).
    pub fn centroid(&self, group: usize) -> Option<(f64, f64)> {
        self.group(group).centroid
    }

    /// Member indices of `group`.
    pub fn members(&self, group: usize) -> &[usize] {
        &self.group(group).members
    }
}
