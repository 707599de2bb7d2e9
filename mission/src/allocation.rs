//! Clusters of targets (links closer than 2 R_des), sharing vehicles among clusters, and the
//! ordering of Alg. 1 (boundary points, order by bearing).

use crate::geometry::{wrap_two_pi, Direction};
use crate::targets::Target;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::f64::consts::{SQRT_2, TAU};

/// One cluster of targets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cluster {
    /// Indices into the target list, ascending.
    pub members: Vec<usize>,
    /// X_o: the mean of the members (Alg. 1 line 2).
    pub centroid: (f64, f64),
    /// r_max = max_j |X_j - X_o| + R_des (Alg. 1 line 3).
    pub r_max: f64,
}

/// What Alg. 1 gives one vehicle; fixed for the whole mission.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Assignment {
    /// Index into `Allocation::clusters` (and the group of `TargetSet::with_groups`).
    pub cluster: usize,
    /// Order index 0..cluster_size-1 within the cluster (the phase chain).
    pub order: usize,
    /// n_c: vehicles in this cluster.
    pub cluster_size: usize,
    /// The boundary point this vehicle drives to before circling.
    pub boundary_point: (f64, f64),
}

/// The result of clustering and allocation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Allocation {
    pub clusters: Vec<Cluster>,
    /// One entry per vehicle, in the order given; None when no cluster got this vehicle
    /// (only when there are no targets).
    pub assignments: Vec<Option<Assignment>>,
}

impl Allocation {
    /// The member lists of the clusters, ready for `TargetSet::with_groups`.
    pub fn groups(&self) -> Vec<Vec<usize>> {
        self.clusters.iter().map(|c| c.members.clone()).collect()
    }
}

/// Groups at least this large get a k-d tree for the cell-to-cell link test.
const TREE_MIN: usize = 64;

/// Connected components of the targets, two targets linked when closer than 2 r_des.
/// A grid with cells of diagonal 2 r_des (every pair inside a cell is linked) and a
/// nearest-neighbour test between nearby cells keeps this near O(p log p).
/// Clusters are ordered by their lowest member index; non-finite targets are left out.
pub fn clusters(targets: &[Target], r_des: f64) -> Vec<Vec<usize>> {
    let finite: Vec<usize> = (0..targets.len())
        .filter(|&j| targets[j].x.is_finite() && targets[j].y.is_finite())
        .collect();
    if !(r_des > 0.0 && r_des.is_finite()) {
        return finite.into_iter().map(|j| vec![j]).collect();
    }
    let link = 2.0 * r_des;
    // Shrunk by a hair so that rounding can never make a same-cell pair exactly 2 r_des apart.
    let side = link / SQRT_2 * (1.0 - 1e-12);
    let mut cells: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for &j in &finite {
        let key = (
            (targets[j].x / side).floor() as i64,
            (targets[j].y / side).floor() as i64,
        );
        cells.entry(key).or_default().push(j);
    }
    let mut keys: Vec<(i64, i64)> = cells.keys().copied().collect();
    keys.sort_unstable();
    let slot: HashMap<(i64, i64), usize> = keys.iter().enumerate().map(|(i, k)| (*k, i)).collect();
    let mut uf = UnionFind::new(keys.len());
    let mut trees: HashMap<usize, ImmutableKdTree<f64, 2>> = HashMap::new();
    for (a, key) in keys.iter().enumerate() {
        for dx in -2i64..=2 {
            for dy in -2i64..=2 {
                // Cells 2 apart on both axes are at least 2 r_des apart: never linked.
                if (dx.abs() == 2 && dy.abs() == 2) || (dx, dy) <= (0, 0) {
                    continue;
                }
                let Some(&b) = slot.get(&(key.0 + dx, key.1 + dy)) else {
                    continue;
                };
                if uf.find(a) == uf.find(b) {
                    continue;
                }
                if cells_linked(targets, &cells[key], &cells[&keys[b]], b, link, &mut trees) {
                    uf.union(a, b);
                }
            }
        }
    }
    let mut by_root: HashMap<usize, Vec<usize>> = HashMap::new();
    for &j in &finite {
        let key = (
            (targets[j].x / side).floor() as i64,
            (targets[j].y / side).floor() as i64,
        );
        let root = uf.find(slot[&key]);
        by_root.entry(root).or_default().push(j);
    }
    let mut out: Vec<Vec<usize>> = by_root.into_values().collect();
    for c in &mut out {
        c.sort_unstable();
    }
    out.sort_unstable_by_key(|c| c[0]);
    out
}

/// Whether some target of `a` is closer than `link` to some target of cell `b`.
fn cells_linked(
    targets: &[Target],
    a: &[usize],
    b: &[usize],
    b_slot: usize,
    link: f64,
    trees: &mut HashMap<usize, ImmutableKdTree<f64, 2>>,
) -> bool {
    let link2 = link * link;
    if b.len() >= TREE_MIN {
        if let std::collections::hash_map::Entry::Vacant(slot) = trees.entry(b_slot) {
            let pts: Vec<[f64; 2]> = b.iter().map(|&j| [targets[j].x, targets[j].y]).collect();
            if let Ok(tree) = ImmutableKdTree::new_from_slice(&pts) {
                slot.insert(tree);
            }
        }
        if let Some(tree) = trees.get(&b_slot) {
            return a.iter().any(|&i| {
                let found = tree
                    .query(&[targets[i].x, targets[i].y])
                    .nearest_one::<SquaredEuclidean<f64>>()
                    .execute();
                found.distance < link2
            });
        }
    }
    a.iter().any(|&i| {
        b.iter().any(|&j| {
            (targets[i].x - targets[j].x).powi(2) + (targets[i].y - targets[j].y).powi(2) < link2
        })
    })
}

struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        Self {
            parent: (0..n).collect(),
        }
    }

    fn find(&mut self, mut i: usize) -> usize {
        while self.parent[i] != i {
            self.parent[i] = self.parent[self.parent[i]];
            i = self.parent[i];
        }
        i
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }
}

/// Vehicles per cluster, n_c, for cluster sizes p_c and n vehicles.
/// C <= n: proportional to size, every cluster at least one, largest-remainder rounding
/// (ties: larger cluster, then lower index). C > n: one each for the n largest clusters.
pub fn vehicle_counts(sizes: &[usize], n: usize) -> Vec<usize> {
    let c = sizes.len();
    let mut counts = vec![0usize; c];
    if c == 0 || n == 0 {
        return counts;
    }
    // Clusters by size, largest first; ties by lower index.
    let mut by_size: Vec<usize> = (0..c).collect();
    by_size.sort_by(|&a, &b| sizes[b].cmp(&sizes[a]).then(a.cmp(&b)));
    if c > n {
        for &k in by_size.iter().take(n) {
            counts[k] = 1;
        }
        return counts;
    }
    let total: usize = sizes.iter().sum();
    let quota: Vec<f64> = sizes
        .iter()
        .map(|&s| {
            if total == 0 {
                n as f64 / c as f64
            } else {
                n as f64 * s as f64 / total as f64
            }
        })
        .collect();
    for k in 0..c {
        counts[k] = (quota[k].floor() as usize).max(1);
    }
    let mut assigned: usize = counts.iter().sum();
    // Too many (the minimum of one pushed some up): take from the smallest remainders.
    while assigned > n {
        let pick = (0..c).filter(|&k| counts[k] > 1).min_by(|&a, &b| {
            let ra = quota[a] - counts[a] as f64;
            let rb = quota[b] - counts[b] as f64;
            ra.total_cmp(&rb)
                .then(sizes[a].cmp(&sizes[b]))
                .then(b.cmp(&a))
        });
        let Some(k) = pick else { break };
        counts[k] -= 1;
        assigned -= 1;
    }
    // Too few: give to the largest remainders.
    while assigned < n {
        let pick = (0..c).max_by(|&a, &b| {
            let ra = quota[a] - counts[a] as f64;
            let rb = quota[b] - counts[b] as f64;
            ra.total_cmp(&rb)
                .then(sizes[a].cmp(&sizes[b]))
                .then(b.cmp(&a))
        });
        let Some(k) = pick else { break };
        counts[k] += 1;
        assigned += 1;
    }
    counts
}

/// X_o and r_max of a set of targets (Alg. 1 lines 2-3). None for an empty set.
pub fn cluster_circle(
    targets: &[Target],
    members: &[usize],
    r_des: f64,
) -> Option<((f64, f64), f64)> {
    let pts: Vec<&Target> = members.iter().filter_map(|&j| targets.get(j)).collect();
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f64;
    let xo = pts.iter().map(|t| t.x).sum::<f64>() / n;
    let yo = pts.iter().map(|t| t.y).sum::<f64>() / n;
    let spread = pts
        .iter()
        .map(|t| (t.x - xo).hypot(t.y - yo))
        .fold(0.0, f64::max);
    Some(((xo, yo), spread + r_des))
}

/// The n_c boundary points on circle O, at angles 2 k pi / n_c for k = 0..n_c-1
/// (Alg. 1 lines 4-6; the paper's k = 1..n gives the same set).
pub fn boundary_points(centroid: (f64, f64), r_max: f64, n_c: usize) -> Vec<(f64, f64)> {
    (0..n_c)
        .map(|k| {
            let a = TAU * k as f64 / n_c as f64;
            (centroid.0 + r_max * a.cos(), centroid.1 + r_max * a.sin())
        })
        .collect()
}

/// Alg. 1 lines 7-15 for one cluster: vehicles sorted by bearing kappa about X_o, in [0, 2pi)
/// ascending from theta = 0 (ties by input index), the k-th of them matched to boundary point k
/// (angle 2 k pi / n_c), so paths do not cross. Returns per vehicle (input order) its
/// (order index, boundary point).
///
/// The order index makes the phase chain of eq. 10 start at e = 0 and converge: clockwise,
/// e_i uses gamma_i - gamma_{i-1}, so order i must sit 2 pi / n_c counter-clockwise of order i-1:
/// order = k. Counter-clockwise (mirrored gap gamma_{i-1} - gamma_i): order = (n_c - k) mod n_c.
pub fn find_order(
    vehicles: &[(f64, f64)],
    centroid: (f64, f64),
    r_max: f64,
    direction: Direction,
) -> Vec<(usize, (f64, f64))> {
    let n_c = vehicles.len();
    let points = boundary_points(centroid, r_max, n_c);
    let kappa: Vec<f64> = vehicles
        .iter()
        .map(|&(x, y)| {
            let k = wrap_two_pi((y - centroid.1).atan2(x - centroid.0));
            if k.is_nan() {
                0.0
            } else {
                k
            }
        })
        .collect();
    let mut sorted: Vec<usize> = (0..n_c).collect();
    sorted.sort_by(|&a, &b| kappa[a].total_cmp(&kappa[b]).then(a.cmp(&b)));
    let mut out = vec![(0usize, (0.0, 0.0)); n_c];
    for (k, &i) in sorted.iter().enumerate() {
        let order = match direction {
            Direction::Clockwise => k,
            Direction::CounterClockwise => (n_c - k) % n_c,
        };
        out[i] = (order, points[k]);
    }
    out
}

/// Clusters the targets, shares the vehicles (given by position, in order) among clusters,
/// and orders each cluster by Alg. 1. Vehicles go to clusters greedily by distance to X_o
/// (nearest vehicle-cluster pair first), within each cluster's n_c.
pub fn allocate(
    vehicles: &[(f64, f64)],
    targets: &[Target],
    r_des: f64,
    direction: Direction,
) -> Allocation {
    let groups = clusters(targets, r_des);
    let clusters: Vec<Cluster> = groups
        .into_iter()
        .filter_map(|members| {
            let (centroid, r_max) = cluster_circle(targets, &members, r_des)?;
            Some(Cluster {
                members,
                centroid,
                r_max,
            })
        })
        .collect();
    let sizes: Vec<usize> = clusters.iter().map(|c| c.members.len()).collect();
    let mut capacity = vehicle_counts(&sizes, vehicles.len());
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (i, &(x, y)) in vehicles.iter().enumerate() {
        for (c, cl) in clusters.iter().enumerate() {
            if capacity[c] > 0 {
                let d = (x - cl.centroid.0).hypot(y - cl.centroid.1);
                pairs.push((if d.is_nan() { f64::INFINITY } else { d }, i, c));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut cluster_of: Vec<Option<usize>> = vec![None; vehicles.len()];
    for (_, i, c) in pairs {
        if cluster_of[i].is_none() && capacity[c] > 0 {
            cluster_of[i] = Some(c);
            capacity[c] -= 1;
        }
    }
    let mut assignments: Vec<Option<Assignment>> = vec![None; vehicles.len()];
    for (c, cl) in clusters.iter().enumerate() {
        let idx: Vec<usize> = (0..vehicles.len())
            .filter(|&i| cluster_of[i] == Some(c))
            .collect();
        let pos: Vec<(f64, f64)> = idx.iter().map(|&i| vehicles[i]).collect();
        let orders = find_order(&pos, cl.centroid, cl.r_max, direction);
        for (&i, &(order, boundary_point)) in idx.iter().zip(orders.iter()) {
            assignments[i] = Some(Assignment {
                cluster: c,
                order,
                cluster_size: idx.len(),
                boundary_point,
            });
        }
    }
    Allocation {
        clusters,
        assignments,
    }
}
