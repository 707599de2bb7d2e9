//! Fig. 3-like scenarios (particle cloud, two clusters, moving distribution, ring, line): after
//! convergence no robot comes closer than R_des minus a small margin to any particle, and the
//! phase errors settle.

use mission::agent::MissionState;
use mission::config::MissionConfig;
use mission::geometry::{bearing, phase_error};
use mission::sim::Simulation;

/// How much closer than R_des a robot may come after convergence. When the tracked particle
/// switches (sec. 2.4), the new one can be nearer than the old by about the spacing of the
/// cloud's outer particles, and the robot needs a few steps to back off; one metre (R_des / 8)
/// bounds that in every scenario while still failing a robot that cuts into the cloud.
const MARGIN: f64 = 1.0;
/// The phase errors settle within this (rad, about 5.7 degrees; config `tolerances.e`).
const E_TOL: f64 = 0.1;
/// ... and do so by this time (s) of the 300 s runs.
const SETTLE_BY: f64 = 120.0;
/// After the phase settles, rho gets this long (s) to recover from the start of circling.
const GRACE: f64 = 20.0;

struct Outcome {
    /// The time after which every robot circles with |e| <= E_TOL to the end.
    phase_settled: f64,
    /// Smallest distance from any robot to any particle after phase_settled + GRACE.
    closest_after: f64,
    /// Largest |e| recomputed from positions after phase_settled.
    worst_e_after: f64,
}

fn run(name: &str) -> (MissionConfig, Outcome) {
    let path = format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let config = MissionConfig::from_toml_str(&text).unwrap();
    assert_eq!(
        config.tolerances.e, E_TOL,
        "{name}: config and test agree on e"
    );
    let mut sim = Simulation::new(&config).unwrap();
    let dt = config.control.dt;
    let n = config.n();
    let assignments = sim.allocation().assignments.clone();
    let deltas: Vec<f64> = sim
        .facts()
        .agent_configs
        .iter()
        .map(|c| c.delta_gamma)
        .collect();
    // Per step: the smallest robot-particle distance (brute force, independent of the sim's
    // index) and the largest |e| recomputed from positions about each cluster's centroid.
    let mut closest = Vec::new();
    let mut worst_e = Vec::new();
    let mut last_bad_phase = 0.0f64;
    while !sim.is_done() {
        let targets = sim.targets().targets().to_vec();
        let centroids: Vec<(f64, f64)> = (0..sim.targets().group_count())
            .map(|g| sim.targets().centroid(g).unwrap())
            .collect();
        let rows = sim.step().to_vec();
        let t = rows[0].t;
        let mut d_min = f64::INFINITY;
        for r in &rows {
            for p in &targets {
                d_min = d_min.min((p.x - r.x).hypot(p.y - r.y));
            }
        }
        closest.push((t, d_min));
        let mut e_max: f64 = 0.0;
        let mut bad = false;
        for (i, r) in rows.iter().enumerate() {
            let a = assignments[i].unwrap();
            bad |= r.state != MissionState::Circumnavigate;
            if a.order == 0 {
                continue;
            }
            let prev = (0..n)
                .find(|&k| {
                    assignments[k].is_some_and(|b| b.cluster == a.cluster && b.order + 1 == a.order)
                })
                .unwrap();
            let c = centroids[a.cluster];
            let g = bearing(c.0, c.1, r.x, r.y);
            let gp = bearing(c.0, c.1, rows[prev].x, rows[prev].y);
            let e = phase_error(g, gp, deltas[i], config.formation.direction);
            e_max = e_max.max(e.abs());
        }
        worst_e.push((t, e_max));
        if bad || e_max > E_TOL {
            last_bad_phase = t + dt;
        }
    }
    let closest_after = closest
        .iter()
        .filter(|(t, _)| *t >= last_bad_phase + GRACE)
        .map(|&(_, d)| d)
        .fold(f64::INFINITY, f64::min);
    let worst_e_after = worst_e
        .iter()
        .filter(|(t, _)| *t >= last_bad_phase)
        .map(|&(_, e)| e)
        .fold(0.0, f64::max);
    // The summary's own account agrees on when the phase settled (within a step).
    let summary = sim.summary();
    let e_settled = summary
        .vehicles
        .iter()
        .map(|v| v.e_settled_at.unwrap())
        .fold(0.0, f64::max);
    assert!(
        e_settled <= last_bad_phase + 1e-9,
        "{name}: summary says e settled at {e_settled}, positions say {last_bad_phase}"
    );
    (
        config,
        Outcome {
            phase_settled: last_bad_phase,
            closest_after,
            worst_e_after,
        },
    )
}

fn check(name: &str) {
    let (config, o) = run(name);
    let r_des = config.formation.radius;
    eprintln!(
        "{name}: phase settled at {:.1} s, worst |e| after {:.4} rad, closest approach after {:.3} m",
        o.phase_settled, o.worst_e_after, o.closest_after
    );
    assert!(
        o.phase_settled < SETTLE_BY,
        "{name}: phase errors settled only at {} s",
        o.phase_settled
    );
    assert!(
        o.worst_e_after <= E_TOL,
        "{name}: |e| {} after settling",
        o.worst_e_after
    );
    assert!(
        o.closest_after >= r_des - MARGIN,
        "{name}: a robot came within {:.3} m of a particle (R_des {r_des}, margin {MARGIN})",
        o.closest_after
    );
    // ... and the robots really circle the distribution, not far outside it.
    assert!(
        o.closest_after <= r_des + MARGIN,
        "{name}: closest approach {:.3} m: robots are not on the R_des loop",
        o.closest_after
    );
}

#[test]
fn stationary_cloud() {
    check("fig3-stationary-cloud");
}

#[test]
fn two_clusters() {
    let (config, _) = run("fig3-two-clusters");
    let sim = Simulation::new(&config).unwrap();
    let a = sim.allocation();
    assert_eq!(a.clusters.len(), 2);
    let per_cluster: Vec<usize> = (0..2)
        .map(|c| {
            a.assignments
                .iter()
                .flatten()
                .filter(|s| s.cluster == c)
                .count()
        })
        .collect();
    assert_eq!(
        per_cluster,
        [4, 2],
        "400 and 200 particles share 6 robots as 4 and 2"
    );
    check("fig3-two-clusters");
}

#[test]
fn moving_distribution() {
    check("fig3-moving-distribution");
}

#[test]
fn ring() {
    check("fig3-ring");
}

#[test]
fn line() {
    check("fig3-line");
}
