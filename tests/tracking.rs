//! Tracking the tagged animal end to end (issue 13): `circum demo` runs each shipped
//! `configs/track-*.toml` against the simulator (its animal, its receivers), every executive
//! runs the particle filter on its own and its peers' detections and circles the cloud, and the
//! estimate is judged against the simulator's animal truth, by replay's tracking statistics.
//!
//! Bounds come from measured spreads (2-core machine, 2026-12-25: `bench/tracking 3 20 20`'s
//! three wall-clock release runs per config, 20 draws of chance in virtual time and the zoo's 20
//! draws per animal and fleet, with the shipped bearing_sigma = 0.45); `--nocapture` prints the
//! numbers. The virtual-time draws are deterministic: a debug build gives the release's numbers.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Proc, BIN};
use replay::tracking::{track_logs, VehicleTracking};
use telemetry::read::LogReader;
use telemetry::Telemetry;

/// Wall time one demo may take: 600 mission s at 40x is 15 s, plus start-up and replay, on a
/// loaded 2-core machine (measured 16.9-17.5 s alone).
const DEMO_LIMIT: Duration = Duration::from_secs(150);

/// One test of this file at a time: a wall-clock demo keeps its pace only with the cores to
/// itself (2026-12-25 CI: beside a virtual-time draw on 2 cores, the three vehicles' estimate
/// never came under 10 m, mean 37.04 m; alone it did at 10.2-10.4 s, mean 29.31 m).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// This file's lock (a test that panicked while holding it leaves it usable).
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// Statistics count from this time of the truth (s): the first detections come at 2-30 s, and
/// the filter's first minute is its start from the release box.
const FROM_S: f64 = 60.0;

struct TrackingRun {
    tracks: Vec<VehicleTracking>,
    logs: Vec<PathBuf>,
    /// UTC of the truth's time 0 (s), as the demo printed it.
    epoch: f64,
    out: tempfile::TempDir,
}

/// Runs `circum demo --config configs/STEM.toml` and reads its logs against the animal truth.
fn run_tracking(stem: &str) -> TrackingRun {
    run_demo(stem, &["--live", "off"])
}

/// [`run_tracking`] with `args` for the demo instead of `--live off`.
fn run_demo(stem: &str, args: &[&str]) -> TrackingRun {
    let config = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("configs")
        .join(format!("{stem}.toml"));
    let out = tempfile::tempdir().expect("tempdir");
    let stdout_path = out.path().join("stdout.txt");
    // Files, not pipes: nothing can block on a full pipe while we wait.
    let child = Command::new(BIN)
        .arg("demo")
        .args(args)
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(out.path())
        .env("RUST_LOG", "warn")
        .stdout(Stdio::from(
            std::fs::File::create(&stdout_path).expect("stdout file"),
        ))
        .stderr(Stdio::null())
        .spawn()
        .expect("start circum demo");
    let status = Proc(child).wait_for(DEMO_LIMIT);
    let stdout = std::fs::read_to_string(&stdout_path).unwrap_or_default();
    assert!(status.success(), "{stem}: exit {status}\n{stdout}");
    let epoch: f64 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("simulated UTC at the truth's time 0: "))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{stem}: no simulated UTC epoch printed\n{stdout}"));
    let mut logs: Vec<PathBuf> = std::fs::read_dir(out.path())
        .expect("out dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .filter(|p| !p.to_string_lossy().contains("truth"))
        .collect();
    logs.sort();
    let truth = out.path().join("animal1-truth.csv");
    let tracks = track_logs(&logs, &truth, epoch).expect("tracking statistics");
    for t in &tracks {
        let s = t.spread(FROM_S).expect("estimates after the settling time");
        eprintln!(
            "{stem} vehicle {}: mean {:.2} median {:.2} p95 {:.2} m, in ellipse {:.3}, first <10 m {:?} s, closest {:?}",
            t.vehicle,
            s.mean,
            s.median,
            s.p95,
            t.inside_fraction().unwrap_or(0.0),
            t.converged_t,
            t.closest
        );
    }
    TrackingRun {
        tracks,
        logs,
        epoch,
        out,
    }
}

/// Every vehicle's errors from [`FROM_S`] on, pooled.
fn pooled_mean(run: &TrackingRun) -> f64 {
    let errors: Vec<f64> = run
        .tracks
        .iter()
        .flat_map(|t| t.errors.iter().filter(|e| e.0 >= FROM_S).map(|e| e.1))
        .collect();
    assert!(!errors.is_empty(), "no estimates");
    errors.iter().sum::<f64>() / errors.len() as f64
}

/// (own, peer) detections a log applied, and the tracker-sourced target sets it logged.
fn detections_and_sets(log: &Path) -> (usize, usize, usize) {
    let mut reader = LogReader::open(log).expect("log");
    let (mut own, mut peer, mut sets) = (0, 0, 0);
    while let Some(m) = reader.next_message().expect("readable log") {
        match m.telemetry() {
            Ok(Telemetry::TagDetection(d)) => match d.origin {
                telemetry::DetectionOrigin::Own => own += 1,
                telemetry::DetectionOrigin::Peer => peer += 1,
            },
            Ok(Telemetry::TargetSet(s)) if s.source == telemetry::TargetOrigin::Tracker => {
                sets += 1
            }
            _ => {}
        }
    }
    (own, peer, sets)
}

#[test]
fn three_vehicles_share_detections_and_track_the_animal() {
    let _one = one_at_a_time();
    let run = run_tracking("track-three-vehicles");
    assert_eq!(run.tracks.len(), 3);
    let mean = pooled_mean(&run);
    eprintln!("three vehicles: pooled mean error {mean:.2} m");
    // Measured pooled mean from 60 s with the multiple-model motion: 28.30-36.55 m in three
    // bench/tracking runs at load 5-6 (2026-12-25), 37.26 m in virtual time for the shipped seed
    // (18.46 m the mean of 20 draws); with the random walk to 0.6 m/s the configs named before,
    // 16.64-18.24 m and 22.26 m. The bound is the worst seen and 15 %.
    assert!(mean < 42.8, "mean error {mean:.2} m");
    for t in &run.tracks {
        // The truth lay inside the 95 % ellipse in 89.8-100 % of the estimates (alone: 1.000,
        // 0.987, 1.000 on 2026-12-25 16:20 UTC; 0.898 in that day's CI run, whose wall-clock
        // draw was a worse one, mean 37.89 m). The floor is issue 25's: 0.85, not overconfident.
        let inside = t.inside_fraction().unwrap_or(0.0);
        assert!(
            inside > 0.85,
            "vehicle {}: in the ellipse {inside}",
            t.vehicle
        );
        // First under 10 m at 10.2-10.4 s alone (2026-12-25; 4.0-7.0 s with the random walk).
        let first = t.converged_t.unwrap_or(f64::INFINITY);
        assert!(
            first < 60.0,
            "vehicle {}: first <10 m at {first}",
            t.vehicle
        );
        // Never within the configured standoff (min_distance_m = 10 m) of the true animal:
        // closest 40.60-40.79 m (least vehicle) in three runs (34.23-39.02 m with the random walk).
        let closest = t.closest.map_or(f64::INFINITY, |(_, r)| r);
        assert!(
            closest > 10.0,
            "vehicle {}: {closest} m from the animal",
            t.vehicle
        );
    }
    for log in &run.logs {
        let (own, peer, sets) = detections_and_sets(log);
        // Each vehicle applies its own detections and its two peers' (measured 41-58 own,
        // 97-114 peer with the old stream). The sets are drawn from the cloud every 5 s and logged each period as
        // they move with the estimate (1109-1117 records).
        assert!(
            own > 10 && peer > own,
            "{}: own {own} peer {peer}",
            log.display()
        );
        assert!(sets > 500, "{}: {sets} tracker target sets", log.display());
    }
}

#[test]
fn two_vehicles_share_their_detections() {
    let _one = one_at_a_time();
    // How well two track is judged against one and three on the same draws (below); here, on
    // the wall clock, that both share their detections.
    let run = run_tracking("track-two-vehicles");
    assert_eq!(run.tracks.len(), 2);
    for log in &run.logs {
        let (own, peer, _) = detections_and_sets(log);
        assert!(
            own > 10 && peer > 10,
            "{}: own {own} peer {peer}",
            log.display()
        );
    }
}

/// Draws of chance per config (`--seed-offset` 0 ..), in virtual time: deterministic per draw.
const DRAWS: u64 = 6;

#[test]
fn over_draws_of_chance_every_vehicle_keeps_the_standoff_and_more_vehicles_track_better() {
    let _one = one_at_a_time();
    let stems = [
        "track-one-vehicle",
        "track-two-vehicles",
        "track-three-vehicles",
    ];
    // One run at a time: the wall-clock tests beside this one must keep their pace.
    let means: Vec<Vec<f64>> = stems
        .iter()
        .map(|stem| draws_of(stem, None, DRAWS))
        .collect();
    let [one, two, three] = [0, 1, 2].map(|i| average(&means[i]));
    eprintln!("over {DRAWS} draws: one {one:.2} m, two {two:.2} m, three {three:.2} m");
    // Each draw is deterministic: bench/tracking's runs of these six (2026-12-25, 2 cores, the
    // multiple-model motion) gave one 45.28 m (27.26-70.16 per draw), two 33.59 m
    // (23.08-43.06), three 20.81 m (13.49-37.26), one over three 2.18; over its 20 draws one
    // 39.44, two 27.54, three 18.46 m. The bounds let the draws move by a sixth before a change
    // counts as a regression.
    assert!(three < 24.3, "three vehicles' mean error {three:.2} m");
    assert!(
        two < one && three < two,
        "one {one:.2} m, two {two:.2} m, three {three:.2} m"
    );
    assert!(one / three > 1.8, "one {one:.2} m over three {three:.2} m");
}

/// The standoff the shipped track configs keep (`min_distance_m`).
const STANDOFF_M: f64 = 10.0;

fn average(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

/// `stem`'s pooled mean error on each of `draws` draws (against `animal`'s file from
/// configs/animals/ when given), every vehicle checked to stay farther than [`STANDOFF_M`] from
/// the animal.
fn draws_of(stem: &str, animal: Option<&str>, draws: u64) -> Vec<f64> {
    let animal = animal.map(|a| {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("configs/animals")
            .join(format!("{a}.toml"))
            .to_string_lossy()
            .into_owned()
    });
    (0..draws)
        .map(|k| {
            let k = k.to_string();
            let mut args = vec!["--virtual", "--seed-offset", &k];
            if let Some(a) = &animal {
                args.extend(["--animal", a]);
            }
            let run = run_demo(stem, &args);
            for t in &run.tracks {
                let closest = t.closest.map_or(f64::INFINITY, |(_, r)| r);
                assert!(
                    closest > STANDOFF_M,
                    "{stem} {animal:?} draw {k} vehicle {}: {closest:.2} m from the animal",
                    t.vehicle
                );
            }
            pooled_mean(&run)
        })
        .collect()
}

/// Draws per animal of the zoo in these tests (bench/tracking runs 20).
const ZOO_DRAWS: u64 = 3;

#[test]
fn three_vehicles_keep_clear_of_animals_that_do_not_swim_like_the_filter_s_model() {
    let _one = one_at_a_time();
    // Three vehicles on the zoo's first three draws (bench/tracking, 2026-12-25, the
    // multiple-model motion): resting 13.92, 14.29, 12.41 m, turning
    // 15.26, 19.73, 23.14 m, stop-and-go 17.99, 23.70, 19.98 m, waypoints 50.04, 44.48, 41.58 m;
    // the closest approach 35.72, 33.04, 35.38 and 17.20 m at the least of the three draws.
    // The bounds are the three draws' mean and a sixth. With the random walk the configs named
    // before, three vehicles came within the standoff of the waypoints animal in 20 of 20 draws
    // (to 0.16 m), and of the stop-and-go animal in 3 of 20.
    for (animal, bound) in [
        ("resting", 16.0),
        ("turning", 23.0),
        ("stop-and-go", 24.0),
        ("waypoints", 53.0),
    ] {
        let three = draws_of("track-three-vehicles", Some(animal), ZOO_DRAWS);
        let mean = average(&three);
        eprintln!("{animal}, three vehicles: {three:.2?} m, mean {mean:.2} m");
        assert!(
            mean < bound,
            "{animal}: three vehicles' mean error {mean:.2} m"
        );
    }
}

#[test]
fn a_seed_offset_that_cannot_be_taken_is_refused_with_its_numbers() {
    let _one = one_at_a_time();
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/track-one-vehicle.toml");
    let out = tempfile::tempdir().expect("tempdir");
    let demo = |offset: &str| {
        Command::new(BIN)
            .args(["demo", "--virtual", "--seed-offset", offset, "--config"])
            .arg(&config)
            .arg("--out")
            .arg(out.path())
            .output()
            .expect("run circum demo")
    };
    let past = demo("9223372036854775800");
    let stderr = String::from_utf8_lossy(&past.stderr);
    assert!(!past.status.success(), "{stderr}");
    assert!(
        stderr.contains("--seed-offset: the mission's seed 13 + offset 9223372036854775800 is beyond TOML's integers"),
        "{stderr}"
    );
    let negative = demo("-3");
    let stderr = String::from_utf8_lossy(&negative.stderr);
    assert_eq!(negative.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("invalid value '-3' for '--seed-offset"),
        "{stderr}"
    );
    assert!(
        std::fs::read_dir(out.path()).unwrap().next().is_none(),
        "nothing written"
    );
}

#[test]
fn replay_tracking_prints_each_vehicle_s_closest_approach_and_the_error_then() {
    let _one = one_at_a_time();
    let run = run_demo("track-one-vehicle", &["--virtual", "--duration", "120"]);
    let output = Command::new(BIN)
        .args(["replay", "tracking"])
        .args(&run.logs)
        .arg("--truth")
        .arg(run.out.path())
        .args(["--epoch-unix", &run.epoch.to_string(), "--from", "60"])
        .output()
        .expect("run circum replay tracking");
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(output.status.success(), "{stdout}");
    let row: Vec<&str> = stdout
        .lines()
        .find(|l| l.starts_with("0 "))
        .unwrap_or_else(|| panic!("no row for vehicle 0:\n{stdout}"))
        .split_whitespace()
        .collect();
    // vehicle, samples, mean, median, p95, ellipse, first, closest, error then (sigmas)
    assert_eq!(row.len(), 10, "{row:?}");
    let closest: f64 = row[7].parse().expect("closest m");
    let track = &run.tracks[0];
    assert!(
        (closest - track.closest.expect("a closest approach").1).abs() < 0.01,
        "{row:?}"
    );
    let (error, sigmas) = track.error_at_closest().expect("an estimate then");
    assert_eq!(row[8], format!("{error:.2}"), "{row:?}");
    assert_eq!(row[9], format!("({sigmas:.1})"), "{row:?}");
    assert!(stdout.lines().any(|l| l.starts_with("all ")), "{stdout}");
}

/// The shipped tracking missions run the multiple-model motion. They once named the random
/// walk's speed keys (`cruise_speed`, `min_speed`, `max_speed` to 0.6 m/s), which made the
/// reader keep the walk: the zoo was measured on a filter that could not swim faster than
/// 0.6 m/s, and three vehicles came within the standoff of the waypoints animal in 20 of 20
/// draws (0 of 6 with the regimes).
#[test]
fn the_shipped_tracking_missions_run_the_multiple_model_motion() {
    let _one = one_at_a_time();
    for stem in [
        "track-one-vehicle",
        "track-two-vehicles",
        "track-three-vehicles",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("configs/{stem}.toml"));
        let text = std::fs::read_to_string(&path).expect("read the config");
        let mission = mission::config::MissionConfig::from_toml_str(&text).expect("mission");
        let exec = executive::ExecutiveConfig::from_mission(&mission)
            .expect("executive table")
            .expect("an [executive] table");
        let tracker = &exec.targets.as_ref().expect("[executive.targets]").tracker;
        assert_eq!(
            tracker.motion,
            estimation::tracker::MotionModel::Regimes,
            "{stem}"
        );
        assert!(
            tracker.speed_bound() >= 1.5,
            "{stem}: {}",
            tracker.speed_bound()
        );
    }
}
