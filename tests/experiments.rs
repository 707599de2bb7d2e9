//! The paper's experiments in the lab: each shipped config of Table 2, Table 3 and Fig. 5 runs
//! unchanged through `circum demo` against the simulated Iver2, and the result is checked from
//! the logs it wrote (replay's statistics) and from the simulator's ground truth.
//!
//! True values use the simulator's positions and the targets worked out here from the config
//! (eq. 27, jumps), not from anything the executive logged. `--nocapture` prints the numbers.

mod common;

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{read_truth, Proc, TruthRow, BIN};
use mission::config::MissionConfig;
use replay::stats::{
    stats_from_logs, Convention, Sample, StatsOptions, TestRow, VehicleStats, Window,
};

/// Wall time one demo may take: 600 mission s at 40x is 15 s, plus start-up and replay, on a
/// loaded 2-core machine (measured 15.4-16 s alone).
const DEMO_LIMIT: Duration = Duration::from_secs(120);

/// The mission time from which the Table 2/3 runs count as settled (s): they reach the circle
/// by about 120 s.
const SETTLED_FROM: f64 = 300.0;

/// One real vehicle's run: replay's view of its log and the simulator's truth.
struct VehicleRun {
    id: u32,
    r_des: f64,
    stats: VehicleStats,
    row: TestRow,
    truth: Vec<TruthRow>,
}

/// A finished `circum demo` of one shipped config.
struct Experiment {
    mission: MissionConfig,
    vehicles: Vec<VehicleRun>,
    /// The logs and the truth, kept until the checks are done.
    out: tempfile::TempDir,
}

fn config_path(stem: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(format!("{stem}.toml"))
}

/// Runs `circum demo --config configs/STEM.toml [EXTRA...]` (bounded, killed on drop) and reads
/// what it left.
fn run_experiment(stem: &str, extra: &[&str]) -> Experiment {
    let path = config_path(stem);
    let text = std::fs::read_to_string(&path).expect("shipped config");
    let mission = MissionConfig::from_toml_str(&text).expect("shipped config parses");
    let out = tempfile::tempdir().expect("tempdir");
    let console = tempfile::tempdir().expect("tempdir");
    let stdout_path = console.path().join("stdout.txt");
    let stderr_path = console.path().join("stderr.txt");
    // Files, not pipes: nothing can block on a full pipe while we wait.
    let child = Command::new(BIN)
        .arg("demo")
        .arg("--config")
        .arg(&path)
        .arg("--out")
        .arg(out.path())
        .args(extra)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::from(
            std::fs::File::create(&stdout_path).expect("stdout file"),
        ))
        .stderr(Stdio::from(
            std::fs::File::create(&stderr_path).expect("stderr file"),
        ))
        .spawn()
        .expect("start circum demo");
    let status = Proc(child).wait_for(DEMO_LIMIT);
    let stdout = std::fs::read_to_string(&stdout_path).unwrap_or_default();
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    assert!(
        status.success(),
        "{stem}: exit {status}\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );

    let exec = executive::ExecutiveConfig::from_mission(&mission)
        .expect("a valid [executive] table")
        .expect("an [executive] table");
    let ids = lab::demo::real_vehicle_ids(&exec);
    let logs: Vec<PathBuf> = ids.iter().map(|&id| log_of(out.path(), id)).collect();
    let options = StatsOptions {
        keep_samples: true,
        ..StatsOptions::default()
    };
    let found = stats_from_logs(&logs, &[stem.to_string()], options, false).expect("replay");
    for report in &found.reports {
        assert!(report.is_clean() && report.complete, "{report}");
    }
    assert_eq!(found.undecodable, 0, "{stem}: undecodable records");
    let mut vehicles = Vec::new();
    for (&id, (_, stats)) in ids.iter().zip(found.tests) {
        assert_eq!(stats.name, id.to_string());
        let index = mission
            .vehicles
            .iter()
            .position(|v| v.id == id)
            .expect("vehicle in [[vehicles]]");
        let r_des = mission.vehicle_radius(index);
        assert_eq!(stats.r_des, r_des, "replay read another R_des from the log");
        let truth = read_truth(&out.path().join(format!("auv{id}-truth.csv")));
        let row = TestRow::new(stem, &stats);
        vehicles.push(VehicleRun {
            id,
            r_des,
            stats,
            row,
            truth,
        });
    }
    let experiment = Experiment {
        mission,
        vehicles,
        out,
    };
    experiment.print(stem);
    experiment
}

/// The one log vehicle `id` wrote in `dir` (`<id>_<start>.mcap`).
fn log_of(dir: &Path, id: u32) -> PathBuf {
    let prefix = format!("{id}_");
    let found: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("out dir")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
        })
        .collect();
    assert_eq!(found.len(), 1, "vehicle {id}: logs {found:?}");
    found[0].clone()
}

/// The true position at `t`, linear between the truth rows around it.
fn true_position(truth: &[TruthRow], t: f64) -> Option<(f64, f64)> {
    let i = truth.partition_point(|r| r.t < t);
    let after = truth.get(i)?;
    let before = truth.get(i.checked_sub(1)?)?;
    let s = (t - before.t) / (after.t - before.t);
    Some((
        before.x + s * (after.x - before.x),
        before.y + s * (after.y - before.y),
    ))
}

/// Mean and population standard deviation.
fn mean_sd(values: &[f64]) -> (f64, f64) {
    assert!(!values.is_empty(), "no values to average");
    common::mean_sd(values)
}

impl Experiment {
    /// Where the targets truly are at mission time `t`, from the config alone: eq. 27 straight
    /// motion (omega = 0) from the given points, or the group moved so its centroid is at the
    /// last jump's place.
    fn true_targets(&self, t: f64) -> Vec<(f64, f64)> {
        let mut all = Vec::new();
        for group in &self.mission.targets {
            let points = group.points.as_ref().expect("given points");
            let (mut dx, mut dy) = (0.0, 0.0);
            if let Some(m) = group.motion {
                assert_eq!(m.omega, 0.0, "only straight motion is worked out here");
                dx = m.v * t * m.theta.cos();
                dy = m.v * t * m.theta.sin();
            }
            if let Some(jump) = group
                .jumps
                .iter()
                .filter(|j| j.t <= t)
                .max_by(|a, b| a.t.total_cmp(&b.t))
            {
                assert!(group.motion.is_none(), "jumps of a moving group");
                let n = points.len() as f64;
                dx = jump.to[0] - points.iter().map(|p| p[0]).sum::<f64>() / n;
                dy = jump.to[1] - points.iter().map(|p| p[1]).sum::<f64>() / n;
            }
            all.extend(points.iter().map(|p| (p[0] + dx, p[1] + dy)));
        }
        all
    }

    fn vehicle(&self, id: u32) -> &VehicleRun {
        self.vehicles
            .iter()
            .find(|v| v.id == id)
            .unwrap_or_else(|| panic!("no vehicle {id}"))
    }

    /// The true radius error at each logged sample: the simulator's position at the fix's time,
    /// to the nearest true target, less R_des. (Sample times count from the log's first record;
    /// logged fixes lie closest to the truth with no shift, within 0.2 s, so the clocks agree.)
    fn true_rho(&self, v: &VehicleRun) -> Vec<(Sample, f64)> {
        v.stats
            .samples
            .iter()
            .filter_map(|s| {
                let (x, y) = true_position(&v.truth, s.t)?;
                let distance = self
                    .true_targets(s.t)
                    .iter()
                    .map(|&(tx, ty)| (x - tx).hypot(y - ty))
                    .fold(f64::INFINITY, f64::min);
                Some((*s, distance - v.r_des))
            })
            .collect()
    }

    /// True mean |rho| and sigma_rho over the circumnavigation window (replay's samples).
    fn true_circling(&self, v: &VehicleRun) -> (f64, f64) {
        let rho = self.true_rho(v);
        let circling: Vec<f64> = rho
            .iter()
            .filter(|(s, _)| s.circumnavigating)
            .map(|(_, r)| *r)
            .collect();
        let abs: Vec<f64> = circling.iter().map(|r| r.abs()).collect();
        (mean_sd(&abs).0, mean_sd(&circling).1)
    }

    /// The true rho of the samples in mission time [from, to).
    fn true_rho_between(&self, v: &VehicleRun, from: f64, to: f64) -> Vec<f64> {
        self.true_rho(v)
            .into_iter()
            .filter(|(s, _)| (from..to).contains(&s.t))
            .map(|(_, r)| r)
            .collect()
    }

    /// Replay's row and the true numbers, for the report (`--nocapture` shows them).
    fn print(&self, stem: &str) {
        for v in &self.vehicles {
            let (mean_abs, sigma) = self.true_circling(v);
            let f = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.3}"));
            let r = &v.row;
            eprintln!(
                "{stem} vehicle {}: samples {} rho_avg {} sigma_rho {} beta_avg {} sigma_beta {} gamma_avg {} sigma_gamma {} | true mean|rho| {mean_abs:.3} sigma {sigma:.3} | reached {}",
                v.id,
                r.samples,
                f(r.rho_avg),
                f(r.sigma_rho),
                f(r.beta_avg),
                f(r.sigma_beta),
                f(r.gamma_avg),
                f(r.sigma_gamma),
                f(first_circling(v)),
            );
            let e = phase_errors(v, SETTLED_FROM, f64::INFINITY);
            if !e.is_empty() {
                let (mean, sd) = mean_sd(&e);
                eprintln!(
                    "{stem} vehicle {}: settled e mean {mean:.3} sd {sd:.3} max |e| {:.3}",
                    v.id,
                    max_abs(&e)
                );
            }
        }
    }
}

/// When the vehicle first circumnavigated (mission s), from its logged control state.
fn first_circling(v: &VehicleRun) -> Option<f64> {
    v.stats
        .samples
        .iter()
        .find(|s| s.circumnavigating)
        .map(|s| s.t)
}

/// What a one-vehicle experiment (Table 2, Table 3) must show, in mission seconds and metres.
struct CircleBounds {
    /// The vehicle circumnavigates by then (s), and from then on it stays so.
    reach_by: f64,
    /// Replay's |rho_avg| and sigma_rho over the circumnavigation window (logged fixes).
    rho_avg: f64,
    sigma_rho: f64,
    /// True mean |rho| and sigma_rho at the same samples.
    true_mean_abs_rho: f64,
    true_sigma_rho: f64,
    /// The true path once settled (from [`SETTLED_FROM`]).
    settled: Settled,
}

/// How the true path keeps to R_des in a window where it has settled (m).
struct Settled {
    /// Range of the mean true rho (signed): the circle flown less R_des.
    mean: (f64, f64),
    /// Largest true |rho|.
    max: f64,
}

/// Vehicle `v` flies a circle of radius R_des about the true target in mission time [from, to).
fn assert_on_circle(ex: &Experiment, v: &VehicleRun, from: f64, to: f64, b: &Settled) {
    let rho = ex.true_rho_between(v, from, to);
    let (mean, _) = mean_sd(&rho);
    let max = max_abs(&rho);
    let (id, r_des) = (v.id, v.r_des);
    eprintln!("vehicle {id}: {from}-{to} s: true rho mean {mean:.3} m, max |rho| {max:.3} m");
    assert!(
        (b.mean.0..b.mean.1).contains(&mean),
        "vehicle {id}: in {from}-{to} s it circles at {} m, not R_des = {r_des} m",
        r_des + mean
    );
    assert!(
        max < b.max,
        "vehicle {id}: in {from}-{to} s true |rho| up to {max} m"
    );
}

/// Replay's gamma over the circumnavigation window and once settled (rad), Table 3.
struct PhaseBounds {
    /// |gamma_avg - Delta gamma_des| and sigma_gamma, over the circumnavigation window.
    gamma_avg: f64,
    sigma_gamma: f64,
    /// Largest |e| once settled.
    settled_max_e: f64,
}

/// Table 2 and 3: vehicle 0 reaches the circle and keeps to it, in the log and in truth.
fn check_circling(ex: &Experiment, v: &VehicleRun, b: &CircleBounds) {
    let id = v.id;
    let reached = first_circling(v).unwrap_or_else(|| panic!("vehicle {id} never circled"));
    assert!(
        reached < b.reach_by,
        "vehicle {id} circled only at {reached} s"
    );
    let after: Vec<&Sample> = v
        .stats
        .samples
        .iter()
        .filter(|s| s.t > b.reach_by)
        .collect();
    let left = after.iter().filter(|s| !s.circumnavigating).count();
    assert_eq!(
        left, 0,
        "vehicle {id} left the circumnavigate state at {left} samples after {} s",
        b.reach_by
    );
    // GPS at 1 Hz: about one sample a second of circling, a few lost at most.
    let circling_s = ex.mission.duration - b.reach_by;
    assert!(
        v.row.samples as f64 > 0.9 * circling_s,
        "vehicle {id}: {} samples",
        v.row.samples
    );

    let rho_avg = v.row.rho_avg.expect("rho_avg");
    let sigma_rho = v.row.sigma_rho.expect("sigma_rho");
    assert!(rho_avg.abs() < b.rho_avg, "vehicle {id}: rho_avg {rho_avg}");
    assert!(
        sigma_rho < b.sigma_rho,
        "vehicle {id}: sigma_rho {sigma_rho}"
    );
    let (true_abs, true_sigma) = ex.true_circling(v);
    assert!(
        true_abs < b.true_mean_abs_rho,
        "vehicle {id}: true mean |rho| {true_abs}"
    );
    assert!(
        true_sigma < b.true_sigma_rho,
        "vehicle {id}: true sigma_rho {true_sigma}"
    );
    assert_on_circle(ex, v, SETTLED_FROM, f64::INFINITY, &b.settled);
}

/// Table 3: the phase gap to the (virtual) predecessor holds at Delta gamma_des.
fn check_phase(ex: &Experiment, v: &VehicleRun, b: &PhaseBounds) {
    let id = v.id;
    let wanted = ex.mission.formation.phase_offset.expect("phase_offset");
    let gamma_avg = v
        .row
        .gamma_avg
        .unwrap_or_else(|| panic!("vehicle {id} has no gamma"));
    let sigma_gamma = v.row.sigma_gamma.expect("sigma_gamma");
    assert!(
        (gamma_avg - wanted).abs() < b.gamma_avg,
        "vehicle {id}: gamma_avg {gamma_avg}"
    );
    assert!(
        sigma_gamma < b.sigma_gamma,
        "vehicle {id}: sigma_gamma {sigma_gamma}"
    );
    let settled = max_abs(&phase_errors(v, SETTLED_FROM, f64::INFINITY));
    assert!(
        settled < b.settled_max_e,
        "vehicle {id}: settled |e| up to {settled}"
    );
}

/// The phase errors e of the samples in mission time [from, to).
fn phase_errors(v: &VehicleRun, from: f64, to: f64) -> Vec<f64> {
    v.stats
        .samples
        .iter()
        .filter(|s| (from..to).contains(&s.t))
        .filter_map(|s| s.e)
        .collect()
}

fn max_abs(values: &[f64]) -> f64 {
    assert!(!values.is_empty(), "no values");
    values.iter().fold(0.0, |m, v| v.abs().max(m))
}

/// The experiment's own facts, as the issue states them: R_des and Delta gamma_des.
fn assert_setup(ex: &Experiment, radii: &[f64], phase_offset: Option<f64>) {
    let own: Vec<f64> = (0..ex.mission.vehicles.len())
        .map(|i| ex.mission.vehicle_radius(i))
        .collect();
    assert_eq!(own, radii, "the config's R_des");
    assert_eq!(
        ex.mission.formation.phase_offset, phase_offset,
        "the config's Delta gamma_des"
    );
}

/// Table 2 and 3: runs one of the one-vehicle experiments (R_des = 8 m; Table 3 adds a virtual
/// peer at Delta gamma_des = pi / 2, with its phase bounds) and checks vehicle 0.
fn one_vehicle_experiment(
    stem: &str,
    pace: &[&str],
    moving: bool,
    circle: &CircleBounds,
    phase: Option<&PhaseBounds>,
) {
    let ex = run_experiment(stem, pace);
    match phase {
        None => assert_setup(&ex, &[8.0], None),
        Some(_) => assert_setup(&ex, &[8.0, 8.0], Some(FRAC_PI_2)),
    }
    let has_motion = ex.mission.targets.iter().any(|g| g.motion.is_some());
    assert_eq!(has_motion, moving, "{stem}: a moving target or not");
    let v = ex.vehicle(0);
    check_circling(&ex, v, circle);
    if let Some(phase) = phase {
        check_phase(&ex, v, phase);
    }
    if moving {
        assert_follows_moving_target(&ex, v);
    }
}

// Bounds: each comment gives the spread measured over 7 runs, 4 of them two tests at once (the
// harness default on 2 cores) and 3 with all six at once (a loaded machine: the wall-clock
// delays, scaled 40x, push the circle out by up to 0.4 m). The simulator is seeded, so the
// spread comes from timing alone. The settled mean catches a circle 1 m off R_des either way
// (checked by shifting R_des 1 m in the truth: every test fails).
//
// One test per experiment runs on the wall clock at 40x (table2_single_target,
// table3_stationary, fig5_two_vehicles, the lag experiment); the others run `circum demo
// --virtual` (in-memory links, paused clock: the same code, a second of wall time, the same
// numbers every run; "virtual:" in a comment is that run's value).

/// `circum demo`'s pace: the wall clock at its default 40x, or virtual time.
const WALL: &[&str] = &[];
const VIRTUAL: &[&str] = &["--virtual"];

#[test]
fn table2_single_target() {
    let bounds = CircleBounds {
        reach_by: 120.0,        // 58.0-60.1 s
        rho_avg: 1.0,           // -0.32 to -0.41 m
        sigma_rho: 2.0,         // 1.31-1.45 m
        true_mean_abs_rho: 1.0, // 0.40-0.47 m (0.66 once, loaded)
        true_sigma_rho: 2.0,    // 1.20-1.37 m
        settled: Settled {
            mean: (-0.5, 0.8), // 0.04-0.09 m (to 0.32 loaded)
            max: 1.0,          // 0.22-0.29 m (to 0.52 loaded)
        },
    };
    one_vehicle_experiment("table2-single-target", WALL, false, &bounds, None);
}

#[test]
fn table2_three_targets() {
    // The nearest target changes round the triangle: the path has corners the vehicle cuts.
    let bounds = CircleBounds {
        reach_by: 120.0,        // 75.0-77.1 s; virtual 75.0
        rho_avg: 1.5,           // -0.72 to -0.88 m; virtual -0.717
        sigma_rho: 3.0,         // 2.24-2.39 m; virtual 2.325
        true_mean_abs_rho: 2.2, // 1.40-1.60 m; virtual 1.462
        true_sigma_rho: 3.0,    // 2.17-2.33 m; virtual 2.252
        settled: Settled {
            mean: (-0.4, 1.0), // 0.23-0.41 m; virtual 0.246
            max: 5.0,          // 3.23-3.79 m; virtual 3.497
        },
    };
    one_vehicle_experiment("table2-three-targets", VIRTUAL, false, &bounds, None);
}

#[test]
fn table2_moving_target() {
    let bounds = CircleBounds {
        reach_by: 120.0,        // 57.0-58.2 s; virtual 57.0
        rho_avg: 1.0,           // -0.28 to -0.44 m; virtual -0.267
        sigma_rho: 2.0,         // 1.32-1.35 m; virtual 1.350
        true_mean_abs_rho: 1.1, // 0.69-0.70 m; virtual 0.689
        true_sigma_rho: 2.0,    // 1.22-1.25 m; virtual 1.259
        settled: Settled {
            mean: (-0.5, 0.8), // -0.02 to 0.17 m; virtual -0.015
            max: 1.5,          // 0.91-1.03 m; virtual 0.836
        },
    };
    one_vehicle_experiment("table2-moving-target", VIRTUAL, true, &bounds, None);
}

/// The settled check measured distance to the moving target; had the vehicle stayed where the
/// target started, it would be tens of metres off (the target drifts 0.1 m/s, 60 m in all).
fn assert_follows_moving_target(ex: &Experiment, v: &VehicleRun) {
    let start = ex.true_targets(0.0)[0];
    let off_start: Vec<f64> = v
        .stats
        .samples
        .iter()
        .filter(|s| s.t > SETTLED_FROM)
        .filter_map(|s| true_position(&v.truth, s.t))
        .map(|(x, y)| ((x - start.0).hypot(y - start.1) - v.r_des).abs())
        .collect();
    let off = mean_sd(&off_start).0;
    assert!(
        off > 15.0,
        "vehicle {}: only {off} m off a circle about the target's start",
        v.id
    );
}

#[test]
fn table3_stationary() {
    let circle = CircleBounds {
        reach_by: 120.0,        // 28.0-29.1 s
        rho_avg: 1.0,           // -0.09 to -0.16 m
        sigma_rho: 1.5,         // 0.64-0.67 m
        true_mean_abs_rho: 0.6, // 0.17-0.21 m (0.37 once, loaded)
        true_sigma_rho: 1.2,    // 0.37-0.41 m
        settled: Settled {
            mean: (-0.5, 0.8), // 0.03-0.14 m (0.28 once, loaded)
            max: 1.0,          // 0.27-0.54 m
        },
    };
    let phase = PhaseBounds {
        gamma_avg: 0.2,     // gamma_avg 1.564-1.573 rad
        sigma_gamma: 0.5,   // 0.251-0.256 rad
        settled_max_e: 0.6, // 0.20-0.30 rad
    };
    one_vehicle_experiment("table3-stationary", WALL, false, &circle, Some(&phase));
}

#[test]
fn table3_moving() {
    let circle = CircleBounds {
        reach_by: 120.0,        // 28.0-30.0 s; virtual 29.0
        rho_avg: 1.0,           // -0.15 to -0.30 m; virtual -0.098
        sigma_rho: 1.5,         // 0.75-0.79 m; virtual 0.732
        true_mean_abs_rho: 1.0, // 0.45-0.50 m; virtual 0.378
        true_sigma_rho: 1.2,    // 0.58-0.62 m; virtual 0.547
        settled: Settled {
            mean: (-0.5, 0.8), // 0.13-0.38 m; virtual 0.064
            max: 1.6,          // 0.84-1.12 m; virtual 0.667
        },
    };
    // With the target moving, e settles 0.14-0.27 rad off zero (mean over the settled part;
    // virtual 0.025).
    let phase = PhaseBounds {
        gamma_avg: 0.35,    // gamma_avg 1.43-1.54 rad; virtual 1.702
        sigma_gamma: 0.8,   // 0.458-0.485 rad; virtual 0.535
        settled_max_e: 1.0, // 0.42-0.64 rad; virtual 0.220
    };
    one_vehicle_experiment("table3-moving", VIRTUAL, true, &circle, Some(&phase));
}

/// Fig. 5: settled before the jump from this mission time (s); they circle from about 60 s.
const FIG5_SETTLED_FROM: f64 = 150.0;
/// Fig. 5: the "before" windows end this long before the jump (s): a sample is stamped with its
/// fix's time, which trails the controller's clock by the GPS delay plus up to a period of lateness,
/// so on a loaded 2-core CI machine a post-jump |e| of 2.16 rad was stamped before the jump.
const FIG5_JUMP_GUARD_S: f64 = 5.0;
/// Fig. 5: how long after the jump the circles and the phase have settled again (s).
const FIG5_RESETTLE_S: f64 = 150.0;

#[test]
fn fig5_two_vehicles() {
    let ex = run_experiment("fig5-two-vehicles", &[]);
    assert_setup(&ex, &[10.0, 12.0], Some(PI));
    let jumps = &ex.mission.targets[0].jumps;
    assert_eq!(jumps.len(), 1, "one jump");
    let jump = jumps[0].t;
    let before_jump = jump - FIG5_JUMP_GUARD_S;
    // Each at its own radius, before the jump and after it: the other's radius is 2 m away.
    let circle = Settled {
        mean: (-0.5, 0.8), // -0.00 to 0.16 m (to 0.45 loaded)
        max: 1.2,          // 0.21-0.42 m (to 0.67 loaded)
    };
    for v in &ex.vehicles {
        let reached = first_circling(v).unwrap_or(f64::INFINITY);
        // Measured 59.0-61.1 s.
        assert!(
            reached < 120.0,
            "vehicle {} circled only at {reached} s",
            v.id
        );
        assert_on_circle(&ex, v, FIG5_SETTLED_FROM, before_jump, &circle);
        assert_on_circle(&ex, v, jump + FIG5_RESETTLE_S, f64::INFINITY, &circle);
    }

    // The chain has one follower: the vehicle with a predecessor, hence a phase error.
    let followers: Vec<&VehicleRun> = ex
        .vehicles
        .iter()
        .filter(|v| v.stats.samples.iter().any(|s| s.e.is_some()))
        .collect();
    assert_eq!(followers.len(), 1, "one vehicle follows the other in phase");
    let f = followers[0];
    let gamma_before: Vec<f64> = f
        .stats
        .samples
        .iter()
        .filter(|s| (FIG5_SETTLED_FROM..before_jump).contains(&s.t))
        .filter_map(|s| s.gamma)
        .collect();
    let gamma_before = mean_sd(&gamma_before).0;
    // Measured 3.162-3.177 rad.
    assert!(
        (gamma_before - PI).abs() < 0.2,
        "gamma {gamma_before} before the jump"
    );
    let e_before = max_abs(&phase_errors(f, FIG5_SETTLED_FROM, before_jump));
    let e_jump = max_abs(&phase_errors(f, jump, jump + 60.0));
    let e_end = max_abs(&phase_errors(f, jump + FIG5_RESETTLE_S, f64::INFINITY));
    eprintln!(
        "vehicle {}: gamma {gamma_before:.3} before the jump; max |e| {e_before:.3} before, \
         {e_jump:.3} after, {e_end:.3} at the end",
        f.id
    );
    // Measured |e| up to 0.14-0.17 rad before, 2.15-2.21 just after, 0.17-0.20 at the end.
    assert!(e_before < 0.4, "|e| up to {e_before} before the jump");
    assert!(
        e_jump > 1.0 && e_jump > 3.0 * e_before,
        "|e| only up to {e_jump} after the jump (before: {e_before})"
    );
    assert!(e_end < 0.4, "|e| up to {e_end} at the end");
}

/// The lag experiment counts from this mission time (s): both runs circle from about 30 s and
/// have settled by 150 s; the first approach's transient is not what compensation is about.
const LAG_SETTLED_FROM: f64 = 200.0;

/// Vehicle 0's logged samples from `from` s against the simulator's truth (more than 300 of them).
fn settled_truth(ex: &Experiment, from: f64) -> replay::truth::TruthComparison {
    let v = &ex.vehicles[0];
    let truth =
        replay::truth::TruthTrack::read_csv(&ex.out.path().join(format!("auv{}-truth.csv", v.id)))
            .expect("truth");
    let c = replay::truth::compare(&v.stats, &truth, from);
    assert!(
        c.true_abs_rho.count > 300,
        "only {} samples from {from} s",
        c.true_abs_rho.count
    );
    c
}

/// Lag compensation against the paper-faithful executive, side by side on the same simulated
/// field conditions (`configs/uvc-sim-model-field.toml`: 3 s actuation lag, 1 Hz GPS 1 s late
/// with 0.5 m noise, a 0.1 m/s current), one Iver2 and a virtual peer at pi / 2, judged at
/// replay's samples against the simulator's ground truth. The aim: a mean true |rho| at least
/// three times lower. Measured: paper-faithful 0.60-0.62 m, compensated 0.10-0.11 m (5.6-6x);
/// sigma_rho 0.53 against 0.11 m; mean |beta| 0.15 against 0.09 rad; mean |e| 0.06 both.
#[test]
fn lag_compensation_beats_the_paper_faithful_run_threefold() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/uvc-sim-model-field.toml");
    let model = model.to_str().expect("a UTF-8 path");
    let field = ["--sim-model", model];
    let (faithful, compensated) = std::thread::scope(|s| {
        let faithful = s.spawn(|| run_experiment("lag-paper-faithful", &field));
        let compensated = s.spawn(|| run_experiment("lag-compensated", &field));
        (
            faithful.join().expect("paper-faithful run"),
            compensated.join().expect("compensated run"),
        )
    });
    let judged = |ex: &Experiment| {
        let c = settled_truth(ex, LAG_SETTLED_FROM);
        let m = |x: &replay::stats::Moments| x.mean().expect("samples");
        (
            m(&c.true_abs_rho),
            c.true_rho.std_population().expect("samples"),
            m(&c.true_abs_beta),
            m(&c.abs_phase_error),
        )
    };
    let (rho_f, sigma_f, beta_f, e_f) = judged(&faithful);
    let (rho_c, sigma_c, beta_c, e_c) = judged(&compensated);
    eprintln!(
        "lag experiment from {LAG_SETTLED_FROM} s: mean |rho| true {rho_f:.3} -> {rho_c:.3} m ({:.1}x), sigma_rho {sigma_f:.3} -> {sigma_c:.3} m, mean |beta| {beta_f:.3} -> {beta_c:.3} rad, mean |e| {e_f:.3} -> {e_c:.3} rad",
        rho_f / rho_c
    );
    assert!(
        rho_c * 3.0 <= rho_f,
        "compensated mean true |rho| {rho_c:.3} m is not a third of the paper-faithful {rho_f:.3} m"
    );
    assert!(
        sigma_c < sigma_f && beta_c < beta_f,
        "sigma_rho {sigma_c:.3} vs {sigma_f:.3} m, mean |beta| {beta_c:.3} vs {beta_f:.3} rad"
    );
    // The phase holds in both (the chain is the same); 0.15 rad is over twice what was measured.
    assert!(
        e_f < 0.15 && e_c < 0.15,
        "mean |e| {e_f:.3} (paper-faithful), {e_c:.3} (compensated)"
    );
}

/// The paper's Tables 2 and 3 on the simulated field of
/// `configs/uvc-sim-model-field-paper.toml` (4 s GPS latency, 12 deg compass deviation, 3 s
/// actuation lags, 0.05 m/s current, 0.2 m GPS noise), with the executive as the paper's
/// (`--paper-faithful`), from this mission time on: the phase has settled by then (sigma_gamma
/// from 60 s was 0.26 rad, from 200 s 0.03, the same from 400 s, at 0.25 m of GPS noise).
const FIELD_FROM: f64 = 200.0;

/// The bands of issue 15 for the paper's field figures (its |rho_avg| 2.0-2.7 m, beta_avg
/// 0.42-0.47 rad) and, for sigma, the paper's order of magnitude.
struct PaperBands {
    rho_avg: (f64, f64),
    beta_avg: (f64, f64),
    /// sigma_rho and sigma_beta at most (the paper's: 0.33-1.53 m, 0.10-0.56 rad; ours 0.30-1.74 m,
    /// 0.07-0.35 rad, the three targets' corners the largest).
    sigma_rho: f64,
    sigma_beta: f64,
}

const PAPER_BANDS: PaperBands = PaperBands {
    rho_avg: (2.0, 3.3),
    beta_avg: (0.35, 0.55),
    sigma_rho: 2.5,
    sigma_beta: 0.6,
};

/// Runs `configs/STEM.toml` in virtual time on the field model with the paper-faithful executive
/// and returns vehicle 0's row as the paper would print it (`--convention paper`, from
/// [`FIELD_FROM`]), checked against [`PAPER_BANDS`].
fn paper_faithful_on_the_field(stem: &str) -> TestRow {
    let ex = on_the_field(stem, true);
    let row = paper_row(&ex, stem);
    check_paper_bands(stem, &row);
    row
}

/// `configs/STEM.toml` in virtual time on `configs/uvc-sim-model-field-paper.toml`, the executive
/// as written or as the paper's.
fn on_the_field(stem: &str, paper_faithful: bool) -> Experiment {
    let model =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/uvc-sim-model-field-paper.toml");
    let model = model.to_str().expect("a UTF-8 path");
    let mut args = vec!["--virtual", "--sim-model", model];
    if paper_faithful {
        args.push("--paper-faithful");
    }
    run_experiment(stem, &args)
}

/// Vehicle 0's row as the paper prints it (`--convention paper`), from [`FIELD_FROM`].
fn paper_row(ex: &Experiment, stem: &str) -> TestRow {
    let log = log_of(ex.out.path(), 0);
    let options = StatsOptions {
        window: Window::CircumnavigatingBetween {
            from: FIELD_FROM,
            to: f64::INFINITY,
        },
        convention: Convention::Paper,
        ..StatsOptions::default()
    };
    let found = stats_from_logs(&[log], &[stem.to_string()], options, false).expect("replay");
    let (_, stats) = found.tests.first().expect("vehicle 0's statistics");
    let row = TestRow::new(stem, stats);
    let f = |x: Option<f64>| x.map_or("-".into(), |x| format!("{x:.4}"));
    eprintln!(
        "{stem} on configs/uvc-sim-model-field-paper.toml, as the paper prints it from {FIELD_FROM} s: samples {} rho_avg {} sigma_rho {} beta_avg {} sigma_beta {} gamma_avg {} sigma_gamma {}",
        row.samples,
        f(row.rho_avg),
        f(row.sigma_rho),
        f(row.beta_avg),
        f(row.sigma_beta),
        f(row.gamma_avg),
        f(row.sigma_gamma)
    );
    assert!(row.samples > 300, "{stem}: only {} samples", row.samples);
    row
}

/// The row within [`PAPER_BANDS`].
fn check_paper_bands(stem: &str, row: &TestRow) {
    let b = &PAPER_BANDS;
    let value = |x: Option<f64>, what: &str| x.unwrap_or_else(|| panic!("{stem}: no {what}"));
    let rho = value(row.rho_avg, "rho_avg");
    let beta = value(row.beta_avg, "beta_avg");
    assert!(
        (b.rho_avg.0..=b.rho_avg.1).contains(&rho),
        "{stem}: rho_avg {rho:.3} m outside {:?}",
        b.rho_avg
    );
    assert!(
        (b.beta_avg.0..=b.beta_avg.1).contains(&beta),
        "{stem}: beta_avg {beta:.3} rad outside {:?}",
        b.beta_avg
    );
    let sigma_rho = value(row.sigma_rho, "sigma_rho");
    let sigma_beta = value(row.sigma_beta, "sigma_beta");
    assert!(
        sigma_rho <= b.sigma_rho && sigma_beta <= b.sigma_beta,
        "{stem}: sigma_rho {sigma_rho:.3} m, sigma_beta {sigma_beta:.3} rad"
    );
}

/// Table 3's phase as the paper prints it: gamma_avg near -pi/2 and sigma_gamma of the paper's
/// order (its 0.028-0.030 rad).
fn assert_paper_phase(stem: &str, row: &TestRow, sigma_gamma_max: f64) {
    let gamma = row.gamma_avg.expect("gamma_avg");
    let sigma = row.sigma_gamma.expect("sigma_gamma");
    assert!(
        (gamma + FRAC_PI_2).abs() < 0.1,
        "{stem}: gamma_avg {gamma:.4} rad, not -pi/2 (the paper's sign)"
    );
    assert!(
        sigma <= sigma_gamma_max,
        "{stem}: sigma_gamma {sigma:.4} rad > {sigma_gamma_max}"
    );
}

// Virtual time: the same numbers every run. Each comment: the shipped config's run, then the
// spread over seeds 21-23 (bench/field-model/run: `circum sweep --paper-faithful --convention
// paper --settle 200`), then the paper's row (rho_avg, sigma_rho, beta_avg, sigma_beta[,
// gamma_avg, sigma_gamma]).

#[test]
fn table2_single_target_paper_faithful_on_the_field() {
    // 2.214, 0.354, 0.514, 0.085; seeds 2.213-2.220, 0.310-0.354, 0.513-0.515, 0.072-0.085;
    // paper 2.707, 1.533, 0.468, 0.560
    paper_faithful_on_the_field("table2-single-target");
}

#[test]
fn table2_three_targets_paper_faithful_on_the_field() {
    // 2.257, 1.701, 0.535, 0.348; seeds 2.191-2.257, 1.691-1.735, 0.508-0.535, 0.341-0.348;
    // paper 2.624, 0.483, 0.447, 0.139
    paper_faithful_on_the_field("table2-three-targets");
}

#[test]
fn table2_moving_target_paper_faithful_on_the_field() {
    // 2.204, 0.324, 0.513, 0.077; seeds 2.194-2.204, 0.324-0.361, 0.511-0.513, 0.077-0.090;
    // paper 2.651, 0.850, 0.447, 0.268
    paper_faithful_on_the_field("table2-moving-target");
}

#[test]
fn table3_stationary_paper_faithful_on_the_field() {
    // 2.246, 0.302, 0.521, 0.072, -1.558, 0.024; seeds 2.230-2.241, 0.330-0.353, 0.518-0.520,
    // 0.081-0.093, -1.558, sigma_gamma 0.024-0.026; paper 2.177, 0.520, 0.467, 0.148, -1.580, 0.030
    let row = paper_faithful_on_the_field("table3-stationary");
    assert_paper_phase("table3-stationary", &row, 0.06);
}

#[test]
fn table3_moving_paper_faithful_on_the_field() {
    // 2.233, 0.348, 0.520, 0.087, -1.558, 0.026; seeds 2.218-2.228, 0.335-0.340, 0.516-0.519,
    // 0.084-0.088, -1.558, sigma_gamma 0.026-0.028; paper 2.008, 0.334, 0.422, 0.104, -1.551, 0.028
    let row = paper_faithful_on_the_field("table3-moving");
    assert_paper_phase("table3-moving", &row, 0.06);
}

/// Beating the paper's field without being told it: configs/table3-field-compensated.toml takes
/// its latency and lag from a calibration run on the field model (4.01 and 3.01 s; the model's
/// 4.0 and 3.0) and lets the EKF find the compass deviation, the current and the command gains.
/// Against the paper-faithful executive on the same field, judged from [`FIELD_FROM`] at replay's samples
/// against the simulator's truth: the true mean |rho| at least 3x lower, and sigma_gamma as the
/// paper prints it at most its 0.03 rad. Measured in the shipped seed: true mean |rho| 0.056
/// against 2.236 m (40x); sigma_gamma 0.0249 rad (paper-faithful 0.0242); over seeds 21-23
/// (bench/field-model/robustness) 0.072-0.077 against 2.238-2.248 m, sigma_gamma 0.025-0.026.
/// Both sigma_gamma are the GPS noise over R_des (0.2 m / 8 m = 0.025 rad), not the controller.
#[test]
fn the_calibrated_executive_beats_the_paper_faithful_one_on_the_field_threefold() {
    let (faithful, compensated) = std::thread::scope(|s| {
        let faithful = s.spawn(|| on_the_field("table3-stationary", true));
        let compensated = s.spawn(|| on_the_field("table3-field-compensated", false));
        (
            faithful.join().expect("paper-faithful run"),
            compensated.join().expect("compensated run"),
        )
    });
    let judged = |ex: &Experiment| {
        let c = settled_truth(ex, FIELD_FROM);
        let m = |x: &replay::stats::Moments| x.mean().expect("samples");
        (m(&c.true_abs_rho), m(&c.abs_phase_error))
    };
    let (rho_f, e_f) = judged(&faithful);
    let (rho_c, e_c) = judged(&compensated);
    let sigma_gamma = paper_row(&compensated, "table3-field-compensated")
        .sigma_gamma
        .expect("sigma_gamma");
    eprintln!(
        "field model from {FIELD_FROM} s: mean |rho| true {rho_f:.3} -> {rho_c:.3} m ({:.1}x), mean |e| true {e_f:.3} -> {e_c:.3} rad, compensated sigma_gamma {sigma_gamma:.4} rad",
        rho_f / rho_c
    );
    assert!(
        rho_c * 3.0 <= rho_f,
        "compensated mean true |rho| {rho_c:.3} m is not a third of the paper-faithful {rho_f:.3} m"
    );
    assert!(
        sigma_gamma <= 0.03,
        "sigma_gamma {sigma_gamma:.4} rad > 0.03"
    );
    // The phase holds in both; the compensated one is a little looser (0.028 against 0.022 rad
    // in the shipped seeds), so this is twice what was measured, not a comparison.
    assert!(
        e_c < 0.06,
        "mean |e| {e_c:.3} rad (compensated), {e_f:.3} (paper-faithful)"
    );
}
