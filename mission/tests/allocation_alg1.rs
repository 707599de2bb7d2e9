//! Clusters, the sharing of vehicles among clusters and Alg. 1 on hand-made cases.

use mission::allocation::{
    allocate, boundary_points, cluster_circle, clusters, find_order, vehicle_counts,
};
use mission::geometry::Direction;
use mission::targets::Target;
use proptest::prelude::*;

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-9
}

fn polar(r: f64, deg: f64) -> (f64, f64) {
    let a = deg.to_radians();
    (r * a.cos(), r * a.sin())
}

#[test]
fn clusters_link_below_two_r_des_transitively() {
    // R_des = 8: links need distance < 16. 0-1 are 15 apart (linked), 1-2 exactly 16 (not),
    // 3-4-5 form a chain 10 apart (3 and 5 are 20 apart but linked through 4), 6 is alone.
    let t = [
        Target::at(0.0, 0.0),
        Target::at(15.0, 0.0),
        Target::at(31.0, 0.0),
        Target::at(100.0, 100.0),
        Target::at(110.0, 100.0),
        Target::at(120.0, 100.0),
        Target::at(-50.0, -50.0),
    ];
    assert_eq!(
        clusters(&t, 8.0),
        vec![vec![0, 1], vec![2], vec![3, 4, 5], vec![6]]
    );
}

#[test]
fn clusters_skip_non_finite_targets() {
    let t = [
        Target::at(0.0, 0.0),
        Target::at(f64::NAN, 0.0),
        Target::at(1.0, 1.0),
    ];
    assert_eq!(clusters(&t, 8.0), vec![vec![0, 2]]);
}

fn brute_force_components(t: &[Target], r_des: f64) -> Vec<Vec<usize>> {
    let n = t.len();
    let mut label: Vec<usize> = (0..n).collect();
    // Repeated relaxation to the smallest linked label: O(n^3) worst case, fine for a test.
    loop {
        let mut changed = false;
        for i in 0..n {
            for j in 0..n {
                let d = (t[i].x - t[j].x).hypot(t[i].y - t[j].y);
                if d < 2.0 * r_des && label[j] < label[i] {
                    label[i] = label[j];
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    let mut out: Vec<Vec<usize>> = Vec::new();
    for l in 0..n {
        let c: Vec<usize> = (0..n).filter(|&i| label[i] == l).collect();
        if !c.is_empty() {
            out.push(c);
        }
    }
    out.sort_by_key(|c| c[0]);
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn clusters_agree_with_brute_force(
        pts in prop::collection::vec((-120.0f64..120.0, -120.0f64..120.0), 1..160),
        r_des in 2.0f64..12.0,
    ) {
        let t: Vec<Target> = pts.iter().map(|&(x, y)| Target::at(x, y)).collect();
        prop_assert_eq!(clusters(&t, r_des), brute_force_components(&t, r_des));
    }
}

#[test]
fn clusters_dense_cells_use_the_tree_path() {
    // Two dense blobs (200 points each, more than the tree threshold per cell) 16.5 m apart at
    // their closest, and a third blob 15.5 m from the second: two clusters.
    let mut t = Vec::new();
    for k in 0..200 {
        let f = k as f64 / 200.0;
        t.push(Target::at(f * 2.0, (f * 37.0).sin()));
    }
    for k in 0..200 {
        let f = k as f64 / 200.0;
        t.push(Target::at(18.5 + f * 2.0, (f * 53.0).cos()));
    }
    for k in 0..200 {
        let f = k as f64 / 200.0;
        t.push(Target::at(36.0 + f * 2.0, 0.0));
    }
    let c = clusters(&t, 8.0);
    let brute = brute_force_components(&t, 8.0);
    assert_eq!(c, brute);
    assert_eq!(
        c.len(),
        2,
        "{:?}",
        c.iter().map(Vec::len).collect::<Vec<_>>()
    );
}

#[test]
fn vehicle_counts_proportional_with_largest_remainder() {
    assert_eq!(vehicle_counts(&[60, 30, 10], 10), vec![6, 3, 1]);
    // Quotas 3.5, 3.5, 3.0 for n = 10 -> floors 3, 3, 3; the spare goes to the largest
    // remainder; ties by size then index: cluster 0.
    assert_eq!(vehicle_counts(&[7, 7, 6], 10), vec![4, 3, 3]);
    // Every cluster at least one: quotas 4.85, 0.1, 0.05 -> 4, 1, 1 = 6 > 5 -> 3, 1, 1.
    assert_eq!(vehicle_counts(&[97, 2, 1], 5), vec![3, 1, 1]);
    // Equal sizes, 4 vehicles for 3 clusters: the lowest index gets the spare.
    assert_eq!(vehicle_counts(&[5, 5, 5], 4), vec![2, 1, 1]);
    // C = n: one each.
    assert_eq!(vehicle_counts(&[100, 1, 1], 3), vec![1, 1, 1]);
    // Counts always add to n when C <= n.
    for n in 3..20 {
        assert_eq!(vehicle_counts(&[13, 1, 40], n).iter().sum::<usize>(), n);
    }
}

#[test]
fn vehicle_counts_more_clusters_than_vehicles() {
    // C = 4 > n = 2: only the two largest (sizes 10 and 7) get one.
    assert_eq!(vehicle_counts(&[3, 10, 7, 1], 2), vec![0, 1, 1, 0]);
    // Ties in size go to the lower index.
    assert_eq!(vehicle_counts(&[2, 5, 5, 5], 2), vec![0, 1, 1, 0]);
    assert_eq!(vehicle_counts(&[1, 2], 0), vec![0, 0]);
}

#[test]
fn alg1_circle_and_boundary_points() {
    // Targets (0, 0), (2, 0), (1, 3): X_o = (1, 1); farthest is (1, 3) at 2: r_max = 2 + 8 = 10.
    let t = [
        Target::at(0.0, 0.0),
        Target::at(2.0, 0.0),
        Target::at(1.0, 3.0),
    ];
    let (c, r_max) = cluster_circle(&t, &[0, 1, 2], 8.0).unwrap();
    assert!(close(c.0, 1.0) && close(c.1, 1.0) && close(r_max, 10.0));
    // Four boundary points at 0, 90, 180, 270 degrees.
    let b = boundary_points((1.0, 1.0), 10.0, 4);
    let want = [(11.0, 1.0), (1.0, 11.0), (-9.0, 1.0), (1.0, -9.0)];
    for (p, w) in b.iter().zip(want) {
        assert!(close(p.0, w.0) && close(p.1, w.1), "{b:?}");
    }
}

#[test]
fn alg1_matches_sorted_bearings_to_boundary_points() {
    // Vehicles (input order) at bearings 190, 10, 280, 100 degrees about the origin.
    // Sorted by bearing in [0, 360): 10 (#1), 100 (#3), 190 (#0), 280 (#2) -> boundary points
    // 0, 90, 180, 270 degrees respectively.
    let v = [
        polar(30.0, 190.0),
        polar(30.0, 10.0),
        polar(30.0, 280.0),
        polar(30.0, 100.0),
    ];
    let cw = find_order(&v, (0.0, 0.0), 8.0, Direction::Clockwise);
    let want_point = [
        polar(8.0, 180.0),
        polar(8.0, 0.0),
        polar(8.0, 270.0),
        polar(8.0, 90.0),
    ];
    for (i, ((_, p), w)) in cw.iter().zip(want_point).enumerate() {
        assert!(
            close(p.0, w.0) && close(p.1, w.1),
            "vehicle {i}: {p:?} vs {w:?}"
        );
    }
    // Clockwise: order index = rank k, so order i sits 2 pi / n counter-clockwise of i - 1.
    assert_eq!(cw.iter().map(|o| o.0).collect::<Vec<_>>(), vec![2, 0, 3, 1]);
    // Counter-clockwise: order = (n - k) mod n, same boundary points.
    let ccw = find_order(&v, (0.0, 0.0), 8.0, Direction::CounterClockwise);
    assert_eq!(
        ccw.iter().map(|o| o.0).collect::<Vec<_>>(),
        vec![2, 0, 1, 3]
    );
    for (a, b) in cw.iter().zip(&ccw) {
        assert_eq!(a.1, b.1);
    }
}

#[test]
fn alg1_bearing_is_measured_from_zero_not_from_minus_pi() {
    // Bearings -10 degrees (= 350) and +10: ascending from theta = 0, +10 comes first.
    let v = [polar(20.0, -10.0), polar(20.0, 10.0)];
    let o = find_order(&v, (0.0, 0.0), 8.0, Direction::Clockwise);
    assert_eq!((o[0].0, o[1].0), (1, 0));
}

#[test]
fn allocate_two_clusters_by_size_and_distance() {
    // Cluster A: 3 targets near (0, 0); cluster B: 1 target at (100, 0). n = 4: quotas 3 and 1.
    let t = [
        Target::at(0.0, 0.0),
        Target::at(1.0, 0.0),
        Target::at(0.0, 1.0),
        Target::at(100.0, 0.0),
    ];
    // Vehicle 0 is nearest B; the others near A.
    let v = [(90.0, 10.0), (-20.0, 0.0), (0.0, -20.0), (10.0, 20.0)];
    let a = allocate(&v, &t, 8.0, Direction::Clockwise);
    assert_eq!(a.clusters.len(), 2);
    assert_eq!(a.groups(), vec![vec![0, 1, 2], vec![3]]);
    let asg: Vec<_> = a.assignments.iter().map(|x| x.unwrap()).collect();
    assert_eq!(asg[0].cluster, 1);
    assert_eq!((asg[0].order, asg[0].cluster_size), (0, 1));
    for x in &asg[1..] {
        assert_eq!((x.cluster, x.cluster_size), (0, 3));
    }
    let mut orders: Vec<usize> = asg[1..].iter().map(|x| x.order).collect();
    orders.sort_unstable();
    assert_eq!(orders, vec![0, 1, 2]);
    // B's single vehicle goes to angle 0 on r_max = 0 + 8 about (100, 0).
    assert!(close(asg[0].boundary_point.0, 108.0) && close(asg[0].boundary_point.1, 0.0));
}

#[test]
fn allocate_more_clusters_than_vehicles() {
    // Five clusters of sizes 1, 4, 2, 3, 1 (far apart) and 3 vehicles: sizes 4, 3, 2 get one.
    let mut t = Vec::new();
    let sizes = [1usize, 4, 2, 3, 1];
    for (c, &s) in sizes.iter().enumerate() {
        for k in 0..s {
            t.push(Target::at(200.0 * c as f64 + k as f64, 0.0));
        }
    }
    let v = [(0.0, 50.0), (400.0, 50.0), (800.0, 50.0)];
    let a = allocate(&v, &t, 8.0, Direction::Clockwise);
    assert_eq!(a.clusters.len(), 5);
    let mut got: Vec<usize> = a.assignments.iter().map(|x| x.unwrap().cluster).collect();
    got.sort_unstable();
    assert_eq!(got, vec![1, 2, 3]);
    for x in a.assignments.iter().flatten() {
        assert_eq!((x.order, x.cluster_size), (0, 1));
    }
}

#[test]
fn allocate_without_targets_assigns_nothing() {
    let a = allocate(&[(0.0, 0.0), (1.0, 1.0)], &[], 8.0, Direction::Clockwise);
    assert!(a.clusters.is_empty());
    assert_eq!(a.assignments, vec![None, None]);
}
