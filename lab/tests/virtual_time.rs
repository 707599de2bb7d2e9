//! The lab's virtual-time mode (in-memory links on tokio's paused clock) against its wall-clock
//! one (loopback sockets at 40x): the same shipped config gives the same statistics within the
//! spread of repeated runs, a virtual run is repeatable for a seed, and the fleet link and the
//! receiver work over the in-memory links. `--nocapture` prints the numbers.

use std::path::{Path, PathBuf};
use std::sync::Once;
use std::time::{Duration, Instant};

use lab::demo::{run_fleet, run_virtual, Demo, Outcome, Pace};
use lab::sweep::{run_stats, RunStats};
use mission::config::MissionConfig;
use replay::stats::Convention;

/// Statistics from this mission time on (s): the Table 2 runs reach the circle by about 120 s
/// (as tests/experiments.rs).
const SETTLE_S: f64 = 300.0;

fn config(stem: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../configs")
        .join(format!("{stem}.toml"));
    std::fs::read_to_string(path).expect("shipped config")
}

/// The fleet key, once for every test of this binary (they run on threads of one process).
fn fleet_key(mission: &MissionConfig) {
    static KEY: Once = Once::new();
    let exec = executive::ExecutiveConfig::from_mission(mission)
        .expect("valid [executive]")
        .expect("an [executive] table");
    if let Some(name) = exec.fleet.and_then(|f| f.key_env) {
        KEY.call_once(|| std::env::set_var(name, lab::demo::random_key()));
    }
}

/// A finished lab run of a shipped config.
struct Run {
    outcome: Outcome,
    stats: Vec<RunStats>,
    wall_s: f64,
    _out: tempfile::TempDir,
}

fn run(stem: &str, pace: Pace, duration: Option<f64>) -> Run {
    let (mission, facts) = MissionConfig::load(&config(stem)).expect("mission");
    fleet_key(&mission);
    let duration = duration.unwrap_or(mission.duration);
    let demo = Demo::with_pace(mission, &facts, pace, Default::default()).expect("demo");
    let out = tempfile::tempdir().expect("tempdir");
    let started = Instant::now();
    let outcome = match pace {
        Pace::Virtual => run_virtual(demo, out.path(), duration, |_| {}, std::future::pending()),
        Pace::Wall { .. } => tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime")
            .block_on(run_fleet(
                demo,
                out.path(),
                duration,
                |_| {},
                std::future::pending(),
            )),
    }
    .expect("lab run");
    let wall_s = started.elapsed().as_secs_f64();
    outcome.check_pace().expect("kept its pace");
    let stats = run_stats(
        stem,
        SETTLE_S,
        Convention::Signed,
        &outcome.logs(),
        &outcome.truth,
    )
    .expect("replay");
    eprintln!("{stem} {pace:?}: {wall_s:.2} wall s; {stats:?}");
    Run {
        outcome,
        stats,
        wall_s,
        _out: out,
    }
}

fn value(v: Option<f64>, what: &str) -> f64 {
    v.unwrap_or_else(|| panic!("no {what}"))
}

/// Table 2's single target, 600 s, once at 40x on the wall clock and once in virtual time.
/// Measured at load 4-8 (2 cores shared with other builds): the virtual run gives the same
/// numbers every time (rho_avg -0.028 m, sigma_rho 0.526 m, beta_avg 0.0027 rad, sigma_beta
/// 0.0714 rad, true mean |rho| 0.084 m); five wall runs gave rho_avg -0.054 to -0.207 m,
/// sigma_rho 0.525-0.535 m, beta_avg 0.008-0.031 rad, sigma_beta 0.0685-0.0709 rad, true mean
/// |rho| 0.086-0.190 m (the loaded wall runs are the worse ones: at 40x a millisecond of
/// scheduling delay is 40 mission ms of latency). Largest |virtual - wall|: 0.18 m, 0.009 m,
/// 0.028 rad, 0.0027 rad, 0.106 m; the bounds are about 1.5-2x those.
#[test]
fn virtual_time_gives_the_wall_clock_statistics_of_table2_single_target() {
    let stem = "table2-single-target";
    let wall = run(stem, Pace::Wall { time_scale: 40.0 }, None);
    let virt = run(stem, Pace::Virtual, None);
    let (w, v) = (&wall.stats[0], &virt.stats[0]);
    // 1 Hz fixes for the 300 s from SETTLE_S on; the wall run logs a few more while it stops
    // (its 200 ms shutdown drain is 8 mission s at 40x, 0.2 s in virtual time): 306 against 300.
    assert!(
        w.row.samples >= v.row.samples
            && w.row.samples - v.row.samples <= 10
            && v.row.samples >= 295,
        "samples: virtual {} wall {}",
        v.row.samples,
        w.row.samples
    );
    let close = |what: &str, a: Option<f64>, b: Option<f64>, bound: f64| {
        let (a, b) = (value(a, what), value(b, what));
        assert!(
            (a - b).abs() <= bound,
            "{what}: virtual {a:.4} wall {b:.4}, beyond {bound}"
        );
    };
    close("rho_avg", v.row.rho_avg, w.row.rho_avg, 0.3);
    close("sigma_rho", v.row.sigma_rho, w.row.sigma_rho, 0.02);
    close("beta_avg", v.row.beta_avg, w.row.beta_avg, 0.05);
    close("sigma_beta", v.row.sigma_beta, w.row.sigma_beta, 0.005);
    close(
        "true mean |rho|",
        v.true_abs_rho_avg,
        w.true_abs_rho_avg,
        0.2,
    );
    // Neither falls behind: virtual time has no late periods at all.
    let report = &virt.outcome.reports[0].1;
    assert_eq!((report.missed, report.overruns), (0, 0), "{report:?}");
    assert!(
        virt.wall_s < wall.wall_s / 5.0,
        "virtual {:.2} s, wall {:.2} s",
        virt.wall_s,
        wall.wall_s
    );
}

/// Two virtual runs of one config and seed give the very same statistics.
#[test]
fn a_virtual_run_is_repeatable_for_a_seed() {
    let stem = "table2-single-target";
    let a = run(stem, Pace::Virtual, None);
    let b = run(stem, Pace::Virtual, None);
    assert_eq!(a.stats, b.stats);
}

/// Two vehicles with the fleet link between them (Fig. 5): over the in-memory bus each hears
/// the other, so the follower has a phase to its predecessor, near the configured pi (virtual:
/// 3.169 rad from 300 s on; tests/experiments.rs measured 3.162-3.177 on the wall clock before
/// the jump, and bounds it at 0.2 too).
#[test]
fn the_fleet_link_works_over_the_in_memory_bus() {
    let run = run("fig5-two-vehicles", Pace::Virtual, None);
    assert_eq!(run.stats.len(), 2);
    let followers: Vec<&RunStats> = run
        .stats
        .iter()
        .filter(|s| s.row.gamma_avg.is_some())
        .collect();
    assert_eq!(followers.len(), 1, "{:?}", run.stats);
    let gamma = value(followers[0].row.gamma_avg, "gamma");
    assert!((gamma - std::f64::consts::PI).abs() < 0.2, "gamma {gamma}");
}

/// The calibration mission polls its frontseat every 0.2 s: its third poll's deadline, three
/// times 0.2 s added up, is past 0.6 s by an ulp, and slept to the nanosecond it rounds to, the
/// frontseat task woke at 0.6 s forever on the paused clock (the demo spun at full CPU and did
/// not stop on SIGTERM). Bounded: a run not ended in 120 s fails (60 mission s take 0.07 s).
#[test]
fn a_deadline_between_two_nanoseconds_does_not_stop_the_paused_clock() {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let (mission, facts) = MissionConfig::load(&config("calibration")).expect("mission");
        fleet_key(&mission);
        let demo = Demo::with_pace(mission, &facts, Pace::Virtual, Default::default()).unwrap();
        let out = tempfile::tempdir().expect("tempdir");
        let outcome = run_virtual(demo, out.path(), 60.0, |_| {}, std::future::pending());
        let _ = tx.send(outcome.expect("lab run").logs().len());
    });
    let logs = rx
        .recv_timeout(std::time::Duration::from_secs(120))
        .expect("the calibration mission's virtual run ended within 120 s");
    assert_eq!(logs, 1);
}

/// The tracking config's receiver is served in memory: the executive hears the animal's pings,
/// and its estimate converges on the animal (replay's tracking against the animal's truth;
/// virtual: 1172 estimates, converged at 442 s).
#[test]
fn the_receiver_works_over_an_in_memory_link() {
    let run = run("track-one-vehicle", Pace::Virtual, None);
    let animal = run
        .outcome
        .animal_truth
        .clone()
        .expect("the animal's truth");
    let logs: Vec<PathBuf> = run.outcome.logs();
    let tracks = replay::tracking::track_logs(&logs, &animal, run.outcome.sim_epoch_unix)
        .expect("tracking replay");
    let converged = tracks[0].converged_t;
    eprintln!(
        "track-one-vehicle: {} estimates, converged at {converged:?}",
        tracks[0].estimates.len()
    );
    assert!(converged.is_some(), "the estimate never converged");
}

#[test]
fn each_pace_has_its_own_entry_point_and_virtual_time_has_no_live_view() {
    let (mission, facts) = MissionConfig::load(&config("table2-single-target")).expect("mission");
    let out = tempfile::tempdir().expect("tempdir");
    let virt = Demo::with_pace(mission.clone(), &facts, Pace::Virtual, Default::default()).unwrap();
    let wall = Demo::new(mission, &facts, 40.0, Default::default()).unwrap();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    let err = runtime
        .block_on(run_fleet(
            virt.clone(),
            out.path(),
            10.0,
            |_| {},
            std::future::pending(),
        ))
        .unwrap_err();
    assert!(err.to_string().contains("run_virtual"), "{err}");
    let err = run_virtual(wall, out.path(), 10.0, |_| {}, std::future::pending()).unwrap_err();
    assert!(err.to_string().contains("run_fleet"), "{err}");
    let mut live = virt;
    live.live = Some(live::LiveConfig::new("127.0.0.1:0".parse().unwrap()));
    let started = Instant::now();
    let err = run_virtual(live, out.path(), 10.0, |_| {}, std::future::pending()).unwrap_err();
    assert!(err.to_string().contains("live view"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(10));
}
