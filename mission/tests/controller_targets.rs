//! Nearest-target search (sec. 2.4): the k-d tree and the Delaunay walk agree with brute force;
//! groups, centroids, the tau look-ahead.

use mission::geometry::Pose;
use mission::targets::{nearest_brute_force, Target, TargetSet, BRUTE_FORCE_MAX};
use proptest::prelude::*;

fn d2(t: &Target, x: f64, y: f64) -> f64 {
    (t.x - x).powi(2) + (t.y - y).powi(2)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// The walk from the last answer (or from any target, or none) finds the nearest target:
    /// along a path of queries as a vehicle makes, over clouds with duplicate points, points on
    /// a line and a coarse grid (ties), in two groups.
    #[test]
    fn the_walk_from_any_hint_agrees_with_brute_force(
        pts in prop::collection::vec((-50.0f64..50.0, -50.0f64..50.0), 65..400),
        shape in 0usize..4,
        start in (-80.0f64..80.0, -80.0f64..80.0),
        step in (-3.0f64..3.0, -3.0f64..3.0),
        hints in prop::collection::vec(any::<Option<u16>>(), 40),
    ) {
        let targets: Vec<Target> = pts
            .iter()
            .enumerate()
            .map(|(k, &(x, y))| match shape {
                0 => Target::at(x, y),
                1 => Target::at(x.round(), y.round()),    // a grid: duplicates and ties
                2 => Target::at(x, 0.5 * x),              // all on one line
                _ => if k % 3 == 0 { Target::at(1.0, 2.0) } else { Target::at(x, y) },
            })
            .collect();
        let even: Vec<usize> = (0..targets.len()).step_by(2).collect();
        let odd: Vec<usize> = (1..targets.len()).step_by(2).collect();
        let all: Vec<usize> = (0..targets.len()).collect();
        for (set, groups) in [
            (TargetSet::with_walks(targets.clone(), std::slice::from_ref(&all)), vec![all.clone()]),
            (TargetSet::with_walks(targets.clone(), &[even.clone(), odd.clone()]), vec![even, odd]),
        ] {
            for (g, members) in groups.iter().enumerate() {
                let mut last = None;
                for (k, hint) in hints.iter().enumerate() {
                    let (qx, qy) = (start.0 + step.0 * k as f64, start.1 + step.1 * k as f64);
                    // every other query from the last answer, the rest from an arbitrary index
                    let from = if k % 2 == 0 { last } else { hint.map(usize::from) };
                    let j = set.nearest_from(g, qx, qy, from).unwrap();
                    prop_assert!(members.contains(&j));
                    let b = nearest_brute_force(&targets, members, qx, qy).unwrap();
                    prop_assert_eq!(d2(&targets[j], qx, qy), d2(&targets[b], qx, qy));
                    let fresh = set.nearest_from(g, qx, qy, None).unwrap();
                    prop_assert_eq!(d2(&targets[fresh], qx, qy), d2(&targets[b], qx, qy));
                    last = Some(j);
                }
            }
        }
        // non-finite queries find nothing, as with the tree
        let set = TargetSet::with_walks(targets.clone(), std::slice::from_ref(&all));
        prop_assert_eq!(set.nearest_from(0, f64::NAN, 0.0, Some(0)), None);
    }

    #[test]
    fn index_agrees_with_brute_force(
        pts in prop::collection::vec((-500.0f64..500.0, -500.0f64..500.0), 1..400),
        queries in prop::collection::vec((-600.0f64..600.0, -600.0f64..600.0), 1..20),
    ) {
        let targets: Vec<Target> = pts.iter().map(|&(x, y)| Target::at(x, y)).collect();
        let all: Vec<usize> = (0..targets.len()).collect();
        let set = TargetSet::new(targets.clone());
        for &(qx, qy) in &queries {
            let j = set.nearest(0, qx, qy).unwrap();
            let b = nearest_brute_force(&targets, &all, qx, qy).unwrap();
            // Ties may pick different indices; the distances must agree exactly.
            prop_assert_eq!(d2(&targets[j], qx, qy), d2(&targets[b], qx, qy));
        }
    }

    #[test]
    fn grouped_index_stays_in_its_group(
        pts in prop::collection::vec((-100.0f64..100.0, -100.0f64..100.0), 2..300),
        q in (-100.0f64..100.0, -100.0f64..100.0),
    ) {
        let targets: Vec<Target> = pts.iter().map(|&(x, y)| Target::at(x, y)).collect();
        let even: Vec<usize> = (0..targets.len()).step_by(2).collect();
        let odd: Vec<usize> = (1..targets.len()).step_by(2).collect();
        let set = TargetSet::with_groups(targets.clone(), &[even.clone(), odd.clone()]);
        let j = set.nearest(1, q.0, q.1).unwrap();
        prop_assert!(j % 2 == 1);
        let b = nearest_brute_force(&targets, &odd, q.0, q.1).unwrap();
        prop_assert_eq!(d2(&targets[j], q.0, q.1), d2(&targets[b], q.0, q.1));
    }
}

#[test]
fn large_sets_use_the_tree_and_still_agree() {
    // A deterministic spiral of 5000 points, well above the brute-force threshold.
    let n = 5000;
    assert!(n > BRUTE_FORCE_MAX);
    let targets: Vec<Target> = (0..n)
        .map(|k| {
            let a = k as f64 * 0.37;
            let r = 0.02 * k as f64;
            Target::at(r * a.cos(), r * a.sin())
        })
        .collect();
    let all: Vec<usize> = (0..n).collect();
    let set = TargetSet::new(targets.clone());
    for k in 0..200 {
        let (qx, qy) = (-120.0 + 1.2 * k as f64, 50.0 - 0.5 * k as f64);
        let j = set.nearest(0, qx, qy).unwrap();
        let b = nearest_brute_force(&targets, &all, qx, qy).unwrap();
        assert_eq!(d2(&targets[j], qx, qy), d2(&targets[b], qx, qy));
    }
}

#[test]
fn tau_look_ahead_picks_the_target_ahead() {
    // Robot at the origin heading east at 2 m/s, dt = 0.5: tau = 10 predicts (10, 0).
    // Target A at (-1, 0) is nearest now, B at (9, 0) is nearest the prediction.
    let set = TargetSet::new(vec![Target::at(-1.0, 0.0), Target::at(9.0, 0.0)]);
    let pose = Pose::new(0.0, 0.0, 0.0);
    assert_eq!(set.nearest_predicted(0, &pose, 2.0, 0.0, 0.5, 0), Some(0));
    assert_eq!(set.nearest_predicted(0, &pose, 2.0, 0.0, 0.5, 10), Some(1));
    // The prediction turns with omega: a quarter turn over 10 steps of 0.5 s bends the path
    // north, away from B.
    let p = pose.predict(2.0, std::f64::consts::PI / 10.0, 0.5, 10);
    assert!(p.y > 3.0 && p.x < 8.0, "{p:?}");
}

#[test]
fn centroids_unknown_groups_and_bad_data() {
    let set = TargetSet::with_groups(
        vec![
            Target::at(0.0, 0.0),
            Target::at(2.0, 4.0),
            Target::at(f64::NAN, 1.0),
            Target::at(10.0, 0.0),
        ],
        &[vec![0, 1, 2], vec![3, 99]],
    );
    // The NaN target is left out of the centroid and of searches; index 99 is ignored.
    assert_eq!(set.centroid(0), Some((1.0, 2.0)));
    assert_eq!(set.members(1), &[3]);
    assert_eq!(set.nearest(0, 5.0, 5.0), Some(1));
    // An unknown group falls back to every (finite) target.
    assert_eq!(set.nearest(7, 9.0, 0.0), Some(3));
    assert_eq!(set.nearest(0, f64::NAN, 0.0), None);
    assert_eq!(TargetSet::new(vec![]).nearest(0, 0.0, 0.0), None);
}
