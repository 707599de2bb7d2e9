//! The targets over time: the configured points moving by eq. 27 and jumping at given times.
//! Shared by the pure simulator and the executive so both see the same targets at the same time.

use crate::targets::{Target, TargetSet};

/// A scheduled jump: at `t`, the targets of file group `group` move so their centroid is at `to`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jump {
    pub t: f64,
    pub group: usize,
    pub to: [f64; 2],
}

/// The configured targets, advanced in time.
#[derive(Debug)]
pub struct TargetSchedule {
    set: TargetSet,
    /// For each target, its group in the file (jumps move a group).
    file_group: Vec<usize>,
    /// The clusters of the allocation, for the search structure.
    clusters: Vec<Vec<usize>>,
    jumps: Vec<Jump>,
    next_jump: usize,
    moving: bool,
    /// Stationary sets get walk graphs ([`TargetSchedule::with_walks`]).
    walks: bool,
    time: f64,
}

/// The search structure for `targets`: with `walks`, a stationary set (kept until a jump) also
/// gets the walk graphs for queries from the last answer; a moving one is rebuilt every step,
/// which they would not repay.
fn built(walks: bool, moving: bool, targets: Vec<Target>, clusters: &[Vec<usize>]) -> TargetSet {
    if walks && !moving {
        TargetSet::with_walks(targets, clusters)
    } else {
        TargetSet::with_groups(targets, clusters)
    }
}

impl TargetSchedule {
    /// Targets at time `t0`, with the file groups they came from, the allocation's clusters and
    /// the jumps (any order).
    pub fn new(
        t0: f64,
        targets: Vec<Target>,
        file_group: Vec<usize>,
        clusters: Vec<Vec<usize>>,
        mut jumps: Vec<Jump>,
    ) -> Self {
        jumps.sort_by(|a, b| a.t.total_cmp(&b.t).then(a.group.cmp(&b.group)));
        let moving = targets.iter().any(|t| t.v != 0.0 || t.omega != 0.0);
        let set = TargetSet::with_groups(targets, &clusters);
        TargetSchedule {
            set,
            file_group,
            clusters,
            jumps,
            next_jump: 0,
            moving,
            walks: false,
            time: t0,
        }
    }

    /// The same schedule, its stationary sets with walk graphs ([`TargetSet::with_walks`]): for
    /// a fleet simulated together, where every vehicle queries the same set every step. (An
    /// executive makes one query a period, which does not repay the graph.)
    pub fn with_walks(mut self) -> Self {
        self.walks = true;
        if !self.moving {
            self.set.add_walks();
        }
        self
    }

    /// The targets now.
    pub fn set(&self) -> &TargetSet {
        &self.set
    }

    /// The time the targets are at.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Applies the jumps due by `now + slack` (slack: half a step, so a jump at t lands on the
    /// step nearest t). Returns true if any target moved.
    pub fn apply_jumps(&mut self, now: f64, slack: f64) -> bool {
        let mut changed = false;
        while let Some(&jump) = self.jumps.get(self.next_jump) {
            if jump.t > now + slack {
                break;
            }
            self.next_jump += 1;
            let mut points: Vec<Target> = self.set.targets().to_vec();
            let members: Vec<usize> = (0..points.len())
                .filter(|&j| self.file_group.get(j) == Some(&jump.group))
                .collect();
            if members.is_empty() {
                continue;
            }
            let n = members.len() as f64;
            let cx = members.iter().map(|&j| points[j].x).sum::<f64>() / n;
            let cy = members.iter().map(|&j| points[j].y).sum::<f64>() / n;
            for &j in &members {
                points[j].x += jump.to[0] - cx;
                points[j].y += jump.to[1] - cy;
            }
            self.set = built(self.walks, self.moving, points, &self.clusters);
            changed = true;
        }
        changed
    }

    /// Moves every target by eq. 27 kinematics over `dt`. Returns true if any moved.
    pub fn step(&mut self, dt: f64) -> bool {
        self.time += dt;
        if !self.moving || dt <= 0.0 {
            return false;
        }
        let mut points = self.set.targets().to_vec();
        for t in &mut points {
            t.step(dt);
        }
        self.set = TargetSet::with_groups(points, &self.clusters);
        true
    }

    /// Jumps due by `now`, then motion up to `now` (for a clock that is not a fixed step).
    pub fn advance_to(&mut self, now: f64) -> bool {
        let jumped = self.apply_jumps(now, 0.0);
        let moved = self.step(now - self.time);
        jumped || moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_jump_moves_its_group_centroid_and_nothing_else() {
        let targets = vec![
            Target::at(0.0, 0.0),
            Target::at(2.0, 0.0),
            Target::at(50.0, 50.0),
        ];
        let mut s = TargetSchedule::new(
            0.0,
            targets,
            vec![0, 0, 1],
            vec![vec![0, 1], vec![2]],
            vec![Jump {
                t: 10.0,
                group: 0,
                to: [101.0, 20.0],
            }],
        );
        assert!(!s.advance_to(9.9));
        assert!(s.advance_to(10.0));
        let p = s.set().targets();
        assert_eq!((p[0].x, p[0].y), (100.0, 20.0));
        assert_eq!((p[1].x, p[1].y), (102.0, 20.0));
        assert_eq!((p[2].x, p[2].y), (50.0, 50.0));
        assert!(!s.advance_to(20.0), "a jump applies once");
    }

    #[test]
    fn moving_targets_follow_eq_27() {
        let t = Target {
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.5,
            omega: 0.0,
        };
        let mut s = TargetSchedule::new(0.0, vec![t], vec![0], vec![vec![0]], vec![]);
        for _ in 0..10 {
            s.step(1.0);
        }
        let p = s.set().targets()[0];
        assert!((p.x - 5.0).abs() < 1e-12 && p.y.abs() < 1e-12, "{p:?}");
        assert!((s.time() - 10.0).abs() < 1e-12);
    }
}
