//! The hostile suite: every bad invocation, file, peer, frontseat and bad day runs with a time
//! bound and must end with a clear error (exit 1, a message naming the value or the option),
//! never a panic (exit 101) and never a hang. This file holds the table-driven cases (the
//! classes of issues 16 and 28: bounded inputs, outputs never overwritten unasked, one executive
//! per vehicle, signals, `check` agreeing with `run`, short messages); the modules hold the
//! cases that need a world around them:
//! - `sweep`: an earlier sweep kept unless `--force`, the user's files kept even then, `--jobs`
//!   bounded (issue 28, items 2 and 12);
//! - `log_failure`: a log over `ulimit -f` or deleted mid-run ends the run and releases the helm
//!   (items 6 and 7);
//! - `frontseat_numbers`: a frontseat that sends NaN and infinity is NO-GO, counted (item 8);
//! - `target_feed`: forged, replayed, stale and implausible target sets are refused, said and
//!   move nothing (item 9), and no event shows Rust debug text (item 16);
//! - `live_flood`: a flood of idle connections under `ulimit -n` leaves the live view open
//!   (item 13).

#[path = "../common/mod.rs"]
mod common;
#[path = "../../live/tests/support/mod.rs"]
mod support;

mod frontseat_numbers;
mod live_flood;
mod log_failure;
mod sweep;
mod target_feed;

use std::io::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Proc, BIN};

/// Every case must end well within this (the slowest, a config check, takes well under 1 s).
const CASE_LIMIT: Duration = Duration::from_secs(30);

struct Case {
    args: Vec<String>,
    /// What the error text must contain (the value or the option).
    says: &'static str,
}

fn case(args: &[&str], says: &'static str) -> Case {
    Case {
        args: args.iter().map(|a| a.to_string()).collect(),
        says,
    }
}

/// Runs one case, returning (exit code, stderr).
fn run(dir: &Path, c: &Case) -> (Option<i32>, String) {
    let stderr_path = dir.join("stderr.txt");
    let child = Command::new(BIN)
        .args(&c.args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&stderr_path).expect("stderr file"))
        .spawn()
        .expect("start circum");
    let status = Proc(child).wait_for(CASE_LIMIT);
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    (status.code(), stderr)
}

fn assert_refused(cases: &[Case]) {
    let dir = tempfile::tempdir().expect("tempdir");
    assert_refused_in(dir.path(), cases);
}

/// [`assert_refused`] with `dir` as the working directory (cases that name files in it).
fn assert_refused_in(dir: &Path, cases: &[Case]) {
    let mut failures = Vec::new();
    for c in cases {
        let (code, stderr) = run(dir, c);
        // every refusal is the program's own (exit 1), none a usage error of clap's (2)
        let ok = code == Some(1) && stderr.contains(c.says);
        if !ok {
            failures.push(format!(
                "circum {}: exit {code:?}, wanted 1 and {:?} in:\n{stderr}",
                c.args.join(" "),
                c.says
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// The shipped lab config's operating region.
const LAB_REGION: &str =
    "[[40.3328, -74.6401], [40.3328, -74.6271], [40.3428, -74.6271], [40.3428, -74.6401]]";

/// Events are read by people: no Rust debug text in them (once `Stale { id: 0, age_s: 10.41.. }`,
/// and a mode as `"Park"` with its quotes; issue 28, item 16).
fn assert_no_debug_text<'a>(texts: impl Iterator<Item = &'a str>) {
    let mut n = 0;
    for text in texts {
        n += 1;
        for mark in ["{ ", " }", "Some(", "None", "\"", "Unknown(", "Other("] {
            assert!(
                !text.contains(mark),
                "debug text {mark:?} in the event {text:?}"
            );
        }
    }
    assert!(n > 0, "no events to read");
}

fn config(name: &str) -> String {
    format!("{}/configs/{name}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn out_of_range_numbers_are_refused_naming_the_flag() {
    let lab = config("lab-one-vehicle.toml");
    let lab = lab.as_str();
    assert_refused(&[
        case(&["demo", "--time-scale", "-1"], "--time-scale -1"),
        case(&["demo", "--time-scale", "1e-300"], "--time-scale"),
        case(&["demo", "--time-scale", "1e9"], "--time-scale 1000000000"),
        case(&["demo", "--time-scale", "nan"], "--time-scale NaN"),
        case(&["demo", "--duration", "-5"], "--duration -5"),
        case(&["demo", "--duration", "inf"], "--duration inf"),
        case(&["demo", "--settle", "nan"], "--settle NaN"),
        case(&["demo", "--settle", "1e6"], "--settle 1000000"),
        case(
            &["run", lab, "--vehicle", "0", "--time-scale", "1e9"],
            "--time-scale",
        ),
        case(
            &["run", lab, "--vehicle", "0", "--time-scale", "1e-300"],
            "--time-scale",
        ),
        case(
            &["run", lab, "--vehicle", "0", "--duration", "nan"],
            "--duration NaN",
        ),
        case(
            &["run", lab, "--vehicle", "0", "--duration", "-1"],
            "--duration -1",
        ),
        case(
            &["run", lab, "--vehicle", "0", "--epoch-unix", "-1"],
            "--epoch-unix -1",
        ),
        case(
            &["run", lab, "--vehicle", "0", "--epoch-unix", "1e300"],
            "--epoch-unix",
        ),
        case(&["uvc-sim", "--time-scale", "1e6"], "--time-scale 1000000"),
        case(&["uvc-sim", "--stop-after", "-1"], "--stop-after -1"),
        case(&["uvc-sim", "--stop-after", "1e300"], "--stop-after"),
        case(&["replay", "stats", "--from", "-3", "x.mcap"], "--from -3"),
        case(&["replay", "stats", "--to", "nan", "x.mcap"], "--to NaN"),
        case(&["calibrate", "--settle", "nan", "x.mcap"], "--settle NaN"),
        case(&["calibrate", "--settle", "-2", "x.mcap"], "--settle -2"),
    ]);
}

#[test]
fn errors_say_each_cause_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (code, stderr) = run(
        dir.path(),
        &case(
            &["run", &config("lab-one-vehicle.toml"), "--vehicle", "99"],
            "vehicle 99",
        ),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert_eq!(
        stderr.matches("vehicle 99").count(),
        1,
        "the cause is repeated: {stderr}"
    );
    assert!(!stderr.contains("\x1b["), "colour on a file: {stderr:?}");
}

#[test]
fn a_reader_that_goes_away_ends_the_output_quietly() {
    // `circum check` prints a page; a reader that takes one byte and leaves closes the pipe.
    let mut child = Command::new(BIN)
        .args(["check", &config("demo.toml")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start circum");
    drop(child.stdout.take());
    let out = child.wait_with_output().expect("wait");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && !stderr.contains("panicked"),
        "{:?}: {stderr}",
        out.status
    );
    // A full device is an error of its own, said once, not a panic.
    if Path::new("/dev/full").exists() {
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let out = Command::new(BIN)
            .args(["check", &config("demo.toml")])
            .stdout(full)
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{stderr}");
        assert!(
            stderr.contains("error: writing to standard output: No space left"),
            "{stderr}"
        );
    }
}

#[test]
fn check_refuses_what_run_refuses() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = std::fs::read_to_string(config("lab-one-vehicle.toml")).expect("config");
    let variants = [
        (
            "executive_typo",
            base.replace("[executive]", "[executive]\nfix_latncy_s = 1.0"),
            "fix_latncy_s",
        ),
        (
            "flush",
            base.replace("dir = \"logs\"", "dir = \"logs\"\nflush_interval_s = 5.0"),
            "flush_interval_s",
        ),
        (
            "latency",
            base.replace("fix_latency_s = 1.0", "fix_latency_s = -1.0"),
            "fix_latency_s",
        ),
        // Addresses `run` would retry forever.
        (
            "address",
            base.replace("127.0.0.1:5000", "not-an-address"),
            "\"not-an-address\"",
        ),
        (
            "port",
            base.replace("127.0.0.1:5000", "127.0.0.1:0"),
            "port \"0\"",
        ),
        (
            "serial",
            base.replace(
                "{ kind = \"tcp\", address = \"127.0.0.1:5000\" }",
                "{ kind = \"serial\", path = \"ttyUSB0\" }",
            ),
            "\"ttyUSB0\"",
        ),
        (
            "frontseat_timeout",
            base.replace(
                "address = \"127.0.0.1:5000\" },",
                "address = \"127.0.0.1:5000\" }, connect_timeout_s = -1.0,",
            ),
            "frontseat.connect_timeout_s = -1",
        ),
        (
            "origin",
            base.replace("lat_deg = 40.3378", "lat_deg = 140.3378"),
            "executive.origin",
        ),
        // Work bounded: a tau that would hang the simulation.
        (
            "tau",
            base.replace("tau = 0", "tau = 4000000000"),
            "formation.tau",
        ),
        // Waits bounded where read: a lag the prediction would step through for ever, a fix
        // stamped back past any staleness limit.
        (
            "lag",
            base.replace(
                "fix_latency_s = 1.0",
                "fix_latency_s = 1.0\nlag_compensation_s = 1e7",
            ),
            "executive.lag_compensation_s = 10000000 must be in [0, 60] s",
        ),
        (
            "fix_latency",
            base.replace("fix_latency_s = 1.0", "fix_latency_s = 1e6"),
            "executive.fix_latency_s = 1000000 must be in [0, 60] s",
        ),
        // The log's sizes: what the writer refused only once `run` or `demo` started, and a
        // part per chunk.
        (
            "chunk",
            base.replace("dir = \"logs\"", "dir = \"logs\"\nchunk_bytes = 0"),
            "executive.log.chunk_bytes = 0 must be in [1024, 67108864]",
        ),
        (
            "max_file_zero",
            base.replace("dir = \"logs\"", "dir = \"logs\"\nmax_file_bytes = 0"),
            "executive.log.max_file_bytes = 0 must be at least 1048576",
        ),
        (
            "max_file_one",
            base.replace("dir = \"logs\"", "dir = \"logs\"\nmax_file_bytes = 1"),
            "executive.log.max_file_bytes = 1 must be at least 1048576",
        ),
        // The region: one without area, one 111 km from the start.
        (
            "collinear",
            base.replace(LAB_REGION, "[[40.3328, -74.6401], [40.3378, -74.6336], [40.3428, -74.6271]]"),
            "safety.region is not a simple polygon: it encloses no area (its vertices lie on one line)",
        ),
        (
            "far_region",
            base.replace(LAB_REGION, &LAB_REGION.replace("[40.3", "[41.3")),
            "executive.safety.region: vehicles[0] (id 0) starts at (0, 0) m ENU = (40.337800, -74.633600), 110.5 km outside the region",
        ),
        // Targets no vehicle can reach.
        (
            "far_target",
            base.replace("points = [[20.0, 10.0]]", "points = [[1e300, 10.0]]"),
            "targets[0].points[0]: [1e300, 10] is more than 1000000 m from the origin",
        ),
        (
            "fast_target",
            base.replace(
                "points = [[20.0, 10.0]]",
                "points = [[20.0, 10.0]]\nmotion = { v = 1e300 }",
            ),
            "targets[0].motion.v: v = 1e300 must be in [-100, 100] m/s",
        ),
    ];
    let mut cases = Vec::new();
    for (name, text, says) in &variants {
        assert_ne!(
            text, &base,
            "{name}: the lab config changed; update this test"
        );
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::File::create(&path)
            .and_then(|mut f| f.write_all(text.as_bytes()))
            .expect("write variant");
        cases.push(Case {
            args: vec!["check".into(), path.display().to_string()],
            says,
        });
    }
    assert_refused(&cases);
}

/// A run whose log cannot be opened never connects: it fails at once, naming the directory,
/// and a run into a usable directory after it starts (no stub left behind).
#[test]
fn a_run_whose_log_cannot_open_fails_at_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("afile"), "x").expect("file");
    let lab = config("lab-one-vehicle.toml");
    let started = std::time::Instant::now();
    let (code, stderr) = run(
        dir.path(),
        &case(&["run", &lab, "--vehicle", "0", "--log-dir", "afile"], ""),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("afile"), "{stderr}");
    // No frontseat listens on 127.0.0.1:5000: a run that connected first would retry.
    assert!(started.elapsed() < Duration::from_secs(10), "{stderr}");
}

/// A simulator time scale the step cannot follow is refused with the numbers, not spun on.
#[test]
fn a_time_scale_the_simulator_cannot_keep_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let sim = dir.path().join("fast.toml");
    std::fs::write(
        &sim,
        "time_scale = 1e6\n[[vehicle]]\nname = \"a\"\nport = 0\n",
    )
    .expect("write");
    let (code, stderr) = run(
        dir.path(),
        &case(&["uvc-sim", sim.to_str().unwrap(), "--stop-after", "5"], ""),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("time scale 1000000") && stderr.contains("<= 5000"),
        "{stderr}"
    );
}

/// Starts `circum uvc-sim` with `args`, waits for its listening line (at most 10 s).
fn start_sim(dir: &Path, args: &[&str]) -> Proc {
    let mut child = Command::new(BIN)
        .arg("uvc-sim")
        .args(["--port", "0"])
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start uvc-sim");
    let stdout = child.stdout.take().expect("stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead as _;
        let mut line = String::new();
        let _ = std::io::BufReader::new(stdout).read_line(&mut line);
        let _ = tx.send(line);
    });
    let line = rx
        .recv_timeout(Duration::from_secs(10))
        .expect("a listening line");
    assert!(line.starts_with("listening"), "{line}");
    Proc(child)
}

/// Two simulators into one truth directory: the second is refused and the first's truth files
/// stay whole; SIGTERM closes them as Ctrl-C does (the MCAP readable to its end, the lock gone).
#[test]
fn one_run_per_output_directory_and_sigterm_closes_the_truth_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut first = start_sim(
        dir.path(),
        &[
            "--truth-dir",
            "out",
            "--truth-mcap",
            "out",
            "--stop-after",
            "20",
        ],
    );
    let (code, stderr) = run(
        dir.path(),
        &case(
            &[
                "uvc-sim",
                "--port",
                "0",
                "--truth-dir",
                "out",
                "--stop-after",
                "1",
            ],
            "",
        ),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("in use by another circum run"), "{stderr}");
    std::thread::sleep(Duration::from_millis(500));
    common::signal(first.pid(), "TERM");
    let status = first.wait_for(Duration::from_secs(10));
    assert!(status.success(), "{status}");
    let out = dir.path().join("out");
    assert!(!out.join(telemetry::lock::LOCK_FILE).exists());
    let csv = std::fs::read_to_string(out.join("auv1-truth.csv")).expect("truth csv");
    assert!(csv.lines().count() > 2, "{csv}");
    let mcap = std::fs::read_dir(&out)
        .expect("out")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
        .expect("a truth mcap");
    let (_, _, report) = telemetry::read::read_all(&mcap).expect("read truth");
    assert!(report.complete && report.is_clean(), "{report}");

    // A ground-truth MCAP given to replay stats is named as such.
    let (code, stderr) = run(
        dir.path(),
        &case(&["replay", "stats", mcap.to_str().unwrap()], ""),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("is a ground-truth log"), "{stderr}");
}

/// A mission a synthetic log stores, so replay finds its radius and phase gap.
const LOG_MISSION: &str = r#"duration = 600.0
[control]
k_rho = 0.1
k_beta = 0.4
k_gamma = 0.5
v_nom = 0.56
v_min = 0.3
v_max = 0.8
dt = 0.5
[formation]
radius = 8.0
rho_o = 3.0
[[targets]]
points = [[0.0, 0.0]]
[[vehicles]]
id = 1
"#;

/// The GPS fix at ENU (x, y) through the synthetic logs' origin.
fn fix_at(t: f64, x: f64, y: f64) -> telemetry::LocationFix {
    use estimation::geodesy::{Enu, Geodetic, LocalFrame};
    let origin = telemetry::testing::ORIGIN;
    let frame = LocalFrame::new(Geodetic::new(origin.lat_deg, origin.lon_deg, 0.0)).unwrap();
    let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
    telemetry::LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0)
}

/// A vehicle's 60 s on a circle, written into `dir` as part of run `run_id`.
fn circle_log(dir: &Path, vehicle: &'static str, run_id: &str) -> std::path::PathBuf {
    let run = telemetry::testing::CircleRun {
        vehicle,
        order: 0,
        radius: 8.0,
        phi0: 0.3,
        w: 0.08,
        seconds: 60,
        leader: None,
    };
    run.write_in_run(dir, LOG_MISSION, 4096, run_id, fix_at)
}

/// One log given twice is refused however its path is spelt, and so is a copy of it under
/// another name (the same run, vehicle and part); stats never count a log's samples twice.
#[test]
fn replay_stats_refuses_the_same_log_twice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let written = circle_log(dir.path(), "iver-1", "run-a");
    std::fs::rename(&written, dir.path().join("x.mcap")).expect("rename");
    std::fs::create_dir(dir.path().join("sub")).expect("sub");
    std::fs::copy(dir.path().join("x.mcap"), dir.path().join("copy.mcap")).expect("copy");
    assert_refused_in(
        dir.path(),
        &[
            case(
                &["replay", "stats", "x.mcap", "x.mcap"],
                "x.mcap is given twice (as x.mcap)",
            ),
            case(
                &["replay", "stats", "./x.mcap", "x.mcap"],
                "x.mcap is given twice (as ./x.mcap)",
            ),
            case(
                &["replay", "stats", "x.mcap", "sub/../x.mcap"],
                "sub/../x.mcap is given twice (as x.mcap)",
            ),
            case(
                &["replay", "stats", "x.mcap", "copy.mcap"],
                "copy.mcap is given twice (as x.mcap)",
            ),
        ],
    );
}

/// Logs of two runs are read, with a warning naming both run ids.
#[test]
fn replay_stats_warns_when_the_logs_come_from_different_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let a = circle_log(dir.path(), "iver-1", "run-a");
    let b = circle_log(dir.path(), "iver-2", "run-b");
    let (code, stderr) = run(
        dir.path(),
        &case(
            &["replay", "stats", a.to_str().unwrap(), b.to_str().unwrap()],
            "",
        ),
    );
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stderr.contains("2 different runs") && stderr.contains("run-a") && stderr.contains("run-b"),
        "{stderr}"
    );
    // Logs of one run say nothing of the kind.
    let c = circle_log(dir.path(), "iver-2", "run-a");
    let (code, stderr) = run(
        dir.path(),
        &case(
            &["replay", "stats", a.to_str().unwrap(), c.to_str().unwrap()],
            "",
        ),
    );
    assert_eq!(code, Some(0), "{stderr}");
    assert!(!stderr.contains("different runs"), "{stderr}");
}

/// A calibration log whose speeds do not follow the motor: four motor values by five fin
/// values, each held 60 s (commands at 2 Hz, compass at 4 Hz, fixes at 1 Hz), the vehicle's
/// speed in each a scrambled value, its turn rate proportional to fin deflection times speed.
fn scrambled_calibration_log(dir: &Path) -> std::path::PathBuf {
    use telemetry::{ActuatorBytes, Command, CommandKind};
    let mut w = telemetry::testing::writer(dir, "iver-cal", LOG_MISSION, 256 * 1024);
    let (mut x, mut y, mut yaw) = (0.0f64, 0.0f64, 0.0f64);
    let dt = 0.25;
    let mut step = 0u64;
    for (k, motor) in [150u8, 170, 190, 210].into_iter().enumerate() {
        for (j, fin) in [128u8, 108, 148, 98, 158].into_iter().enumerate() {
            // Speeds unrelated to the motor value: the speed fit's r^2 is near 0.
            let v = [1.4, 0.5, 1.1, 0.7, 0.9][(k * 3 + j * 2) % 5] - 0.1 * k as f64;
            let omega = 0.002 * (f64::from(fin) - 128.0) * v;
            for _ in 0..(60.0 / dt) as usize {
                let t = step as f64 * dt;
                if step % 2 == 0 {
                    let command = Command {
                        t,
                        kind: CommandKind::Omp,
                        v: 0.0,
                        omega: 0.0,
                        omp: Some(ActuatorBytes {
                            yaw_top: fin,
                            yaw_bottom: fin,
                            pitch_left: 128,
                            pitch_right: 128,
                            motor,
                        }),
                        oms: None,
                        timeout_s: Some(2.0),
                    };
                    w.write(t, t, &command).unwrap();
                }
                w.write(t, t, &telemetry::testing::heading(t, yaw)).unwrap();
                if step % 4 == 0 {
                    w.write(t, t, &fix_at(t, x, y)).unwrap();
                }
                x += v * yaw.cos() * dt;
                y += v * yaw.sin() * dt;
                yaw += omega * dt;
                step += 1;
            }
        }
    }
    telemetry::testing::finish_one(w)
}

/// A fit whose r^2 is below replay's MIN_R2 is refused with its r^2, and written only when
/// asked, flagged in the TOML and on stderr.
#[test]
fn calibrate_refuses_a_fit_with_a_low_r2_and_prints_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = scrambled_calibration_log(dir.path());
    let log = log.to_str().unwrap();
    let (code, stderr) = run(dir.path(), &case(&["calibrate", log], ""));
    assert_eq!(code, Some(1), "{stderr}");
    let floor = format!("< {}", replay::calibrate::MIN_R2);
    assert!(
        stderr.contains("the fit is too poor to use: motor = c0 + c1 v has r^2 = 0.")
            && stderr.contains(&floor),
        "{stderr}"
    );
    assert!(!dir.path().join("map.toml").exists());
    let (code, stderr) = run(
        dir.path(),
        &case(
            &["calibrate", log, "--accept-low-r2", "--out", "map.toml"],
            "",
        ),
    );
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stderr.contains("WARNING: writing a poor fit"), "{stderr}");
    let map = std::fs::read_to_string(dir.path().join("map.toml")).expect("map.toml");
    assert!(map.starts_with("# WARNING: a poor fit"), "{map}");
}

/// Numbers in errors at a sensible precision (no binary noise, no 301-digit integers) and long
/// input elided in the middle with its byte count, never echoed whole.
#[test]
fn messages_show_numbers_short_and_elide_long_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).expect("write config");
        path.display().to_string()
    };
    let fig2 = std::fs::read_to_string(config("fig2-ten-robots.toml")).expect("fig2");
    // a = K_rho v_max dt = 20 * 3 * 0.1, 6.000000000000001 in f64.
    let stiff = fig2.replace("k_rho = 0.3", "k_rho = 20.0");
    assert_ne!(stiff, fig2, "the fig2 config changed; update this test");
    let stiff = write("stiff.toml", &stiff);
    let lab = config("lab-one-vehicle.toml");
    assert_refused(&[
        case(&["check", &stiff], "a = 6 at v = 3 (eq. 17"),
        case(
            &["run", &lab, "--vehicle", "0", "--epoch-unix", "1e300"],
            "--epoch-unix 1e300 must",
        ),
        case(
            &["uvc-sim", "--stop-after", "1e300"],
            "--stop-after 1e300 must",
        ),
    ]);

    let long = "x".repeat(100_000);
    let base = std::fs::read_to_string(&lab).expect("lab config");
    let address = base.replace("127.0.0.1:5000", &long);
    assert_ne!(address, base, "the lab config changed; update this test");
    let cases = [
        // A value a check quotes.
        vec!["check".to_string(), write("address.toml", &address)],
        // A value the TOML parser quotes, with the line it is on.
        vec![
            "check".to_string(),
            write(
                "type.toml",
                &fig2.replacen("duration = 300.0", &format!("duration = \"{long}\""), 1),
            ),
        ],
        // A flag's value.
        vec!["demo".to_string(), "--live".to_string(), long.clone()],
    ];
    for args in cases {
        let c = Case { args, says: "" };
        let (code, stderr) = run(dir.path(), &c);
        let shown = &stderr[..stderr.len().min(400)];
        assert_eq!(code, Some(1), "circum {}: {shown}", c.args[0]);
        assert!(
            stderr.contains("bytes elided ...]") && stderr.len() < 3000,
            "circum {}: {} bytes of stderr: {shown}",
            c.args[0],
            stderr.len()
        );
    }
}

/// True when `text` holds a run of at least `n` ASCII digits (a huge number printed whole).
fn has_digit_run(text: &str, n: usize) -> bool {
    let mut run = 0;
    for b in text.bytes() {
        run = if b.is_ascii_digit() { run + 1 } else { 0 };
        if run >= n {
            return true;
        }
    }
    false
}

/// A huge number typed into a config file comes back in the error as typed (`1e300`), never as
/// its 301 digits: the safety envelope's, the simulator's animal, receiver and fault, and the
/// station's.
#[test]
fn config_numbers_in_errors_show_short() {
    let dir = tempfile::tempdir().expect("tempdir");
    let write = |name: &str, text: &str| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).expect("write config");
        path.display().to_string()
    };
    let lab = std::fs::read_to_string(config("lab-one-vehicle.toml")).expect("lab config");
    let limit = lab.replace("max_mission_time_s = 1800.0", "max_mission_time_s = -1e300");
    let vertex = lab.replacen("[[40.3328, -74.6401],", "[[1e300, -74.6401],", 1);
    for variant in [&limit, &vertex] {
        assert_ne!(variant, &lab, "the lab config changed; update this test");
    }
    let sim = "[[vehicle]]\nname = \"a\"\nport = 0\n";
    let station = format!(
        "mission = {:?}\nsilent_after_s = -1e300\n",
        config("demo.toml")
    );
    let cases = [
        case(
            &["check", &write("limit.toml", &limit)],
            "safety.max_mission_time_s = -1e300: must be finite and > 0",
        ),
        case(
            &["check", &write("vertex.toml", &vertex)],
            "safety.region[0] = [1e300, -74.6401]: latitude outside [-90, 90]",
        ),
        case(
            &[
                "uvc-sim",
                &write(
                    "animal.toml",
                    &format!("{sim}[[animal]]\nmax_speed = 1e300\n"),
                ),
                "--stop-after",
                "1",
            ],
            "animal `max_speed` = 1e300 is out of range [0, 20]",
        ),
        case(
            &[
                "uvc-sim",
                &write(
                    "receiver.toml",
                    &format!("{sim}[vehicle.receiver]\nmax_range_m = 1e300\n"),
                ),
                "--stop-after",
                "1",
            ],
            "receiver model `max_range_m` = 1e300 is out of range [1, 100000]",
        ),
        case(
            &[
                "uvc-sim",
                &write("fault.toml", sim),
                "--fault",
                "{kind = \"gps_dropout\", start_s = 1e300, end_s = 45.0}",
                "--stop-after",
                "1",
            ],
            "window [1e300, 45] is empty or not finite",
        ),
        case(
            &[
                "station",
                &write("station.toml", &station),
                "--duration",
                "1",
            ],
            "station: silent_after_s = -1e300 must be finite and > 0",
        ),
    ];
    assert_refused(&cases);
    for c in &cases {
        let (_, stderr) = run(dir.path(), c);
        assert!(
            !has_digit_run(&stderr, 40),
            "circum {}: a number printed whole:\n{stderr}",
            c.args.join(" ")
        );
    }
}

/// Runs `circum` with `args` in `dir`, for at most [`CASE_LIMIT`]; returns (exit code, stdout,
/// stderr).
fn output(dir: &Path, args: &[&str]) -> (Option<i32>, String, String) {
    let out_path = dir.join("stdout.txt");
    let err_path = dir.join("stderr.txt");
    let child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&out_path).expect("stdout file"))
        .stderr(std::fs::File::create(&err_path).expect("stderr file"))
        .spawn()
        .expect("start circum");
    let status = Proc(child).wait_for(CASE_LIMIT);
    (
        status.code(),
        std::fs::read_to_string(&out_path).unwrap_or_default(),
        std::fs::read_to_string(&err_path).unwrap_or_default(),
    )
}

/// Every `--out` refuses to write over one of its inputs (even with --force) and over a file
/// that exists (unless --force), before it writes anything: calibrate's file, and the files
/// `replay export` and `sim` write into a directory.
#[test]
fn an_output_never_replaces_an_input_or_an_existing_file_unasked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = scrambled_calibration_log(dir.path());
    std::fs::rename(&log, dir.path().join("cal.mcap")).expect("rename");
    let before = std::fs::read(dir.path().join("cal.mcap")).expect("log");
    assert_refused_in(
        dir.path(),
        &[
            case(
                &[
                    "calibrate",
                    "cal.mcap",
                    "--accept-low-r2",
                    "--out",
                    "cal.mcap",
                ],
                "--out cal.mcap is the input cal.mcap: writing it would destroy it",
            ),
            case(
                &[
                    "calibrate",
                    "cal.mcap",
                    "--accept-low-r2",
                    "--out",
                    "./cal.mcap",
                    "--force",
                ],
                "--out ./cal.mcap is the input cal.mcap: writing it would destroy it",
            ),
        ],
    );
    assert_eq!(
        std::fs::read(dir.path().join("cal.mcap")).expect("log"),
        before,
        "the input log was changed"
    );
    std::fs::write(dir.path().join("map.toml"), "# mine\n").expect("map");
    let (code, _, stderr) = output(
        dir.path(),
        &[
            "calibrate",
            "cal.mcap",
            "--accept-low-r2",
            "--out",
            "map.toml",
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr
            .contains("error: --out map.toml exists; give another path, or --force to replace it"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("map.toml")).unwrap(),
        "# mine\n"
    );
    let (code, _, stderr) = output(
        dir.path(),
        &[
            "calibrate",
            "cal.mcap",
            "--accept-low-r2",
            "--out",
            "map.toml",
            "--force",
        ],
    );
    assert_eq!(code, Some(0), "{stderr}");
    let map = std::fs::read_to_string(dir.path().join("map.toml")).unwrap();
    assert!(map.contains("[actuator.speed]"), "{map}");

    // A directory's files: the second export is refused, naming what it would replace.
    let circle = circle_log(dir.path(), "iver-1", "run-a");
    let circle = circle.to_str().unwrap();
    let (code, _, stderr) = output(dir.path(), &["replay", "export", circle, "--out", "csv"]);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, _, stderr) = output(dir.path(), &["replay", "export", circle, "--out", "csv"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("error: --out csv already holds ")
            && stderr.contains("gps_fix.csv")
            && stderr.contains("give another directory, or --force to replace them"),
        "{stderr}"
    );
    let (code, _, stderr) = output(
        dir.path(),
        &["replay", "export", circle, "--out", "csv", "--force"],
    );
    assert_eq!(code, Some(0), "{stderr}");

    // `circum sim` into a directory of an earlier run, or with its config where it writes.
    std::fs::write(dir.path().join("m.toml"), LOG_MISSION).expect("mission");
    let sim = ["sim", "m.toml", "--out", "sim", "--no-figures", "--no-log"];
    let (code, _, stderr) = output(dir.path(), &sim);
    assert_eq!(code, Some(0), "{stderr}");
    let (code, _, stderr) = output(dir.path(), &sim);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("error: --out sim already holds trajectory.csv, summary.json;"),
        "{stderr}"
    );
    std::fs::copy(
        dir.path().join("m.toml"),
        dir.path().join("sim/summary.json"),
    )
    .unwrap();
    let (code, _, stderr) = output(
        dir.path(),
        &[
            "sim",
            "sim/summary.json",
            "--out",
            "sim",
            "--no-figures",
            "--force",
        ],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "error: --out sim: summary.json there is the input sim/summary.json: writing it would destroy it"
        ),
        "{stderr}"
    );
}

/// A reader that leaves after the first line does not stop the demo: it runs to its end and
/// writes the figures, and the command ends well (the reader's going is no failure).
#[test]
fn a_demo_whose_reader_leaves_still_writes_its_figures() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut child = Command::new(BIN)
        .args(["demo", "--virtual", "--duration", "60", "--out", "demo"])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start circum demo");
    let stdout = child.stdout.take().expect("stdout");
    let mut first = String::new();
    use std::io::BufRead as _;
    std::io::BufReader::new(stdout)
        .read_line(&mut first)
        .expect("the first line");
    assert!(first.starts_with("circum demo: 3 vehicles"), "{first}");
    // The reader goes away, as `| head -1` does.
    let status = Proc(child).wait_for(CASE_LIMIT);
    assert_eq!(status.code(), Some(0), "{status}");
    let figures = dir.path().join("demo/figures");
    for name in [
        "all_trajectories.png",
        "all_errors.png",
        "demo_0_errors.png",
    ] {
        assert!(figures.join(name).exists(), "{name} not written");
    }
}

/// Free bytes for an unprivileged user where `dir` is.
fn free_bytes(dir: &Path) -> u64 {
    let s = nix::sys::statvfs::statvfs(dir).expect("statvfs");
    s.blocks_available() as u64 * s.fragment_size() as u64
}

/// A run whose outputs would not fit is refused before it writes anything, with the estimate
/// and the free space: `sim` (trajectory and logs) and `demo --virtual` (logs and ground truth).
#[test]
fn a_run_whose_outputs_would_fill_the_disk_is_refused_with_both_numbers() {
    let dir = tempfile::tempdir().expect("tempdir");
    // 1e8 steps of 10 vehicles: about 2 TB of trajectory and logs.
    let mut huge = LOG_MISSION.replace("duration = 600.0", "duration = 1e7");
    huge = huge.replace("dt = 0.5", "dt = 0.1");
    for id in 2..=10 {
        huge.push_str(&format!(
            "[[vehicles]]\nid = {id}\npose = {{ x = {}.0, y = 0.0 }}\n",
            10 * id
        ));
    }
    std::fs::write(dir.path().join("huge.toml"), &huge).expect("mission");
    let free = free_bytes(dir.path());
    assert!(
        free < 2_000_000_000_000,
        "{free} bytes free: this test needs a disk with less than 2 TB free"
    );
    let (code, _, stderr) = output(dir.path(), &["sim", "huge.toml", "--out", "sim"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "error: --out sim: the run would write about 2.1 TB (100000000 steps x 10 vehicle(s) x 2075 B) and "
        ) && stderr.contains(" is free there; shorten it or free some space"),
        "{stderr}"
    );
    assert!(!dir.path().join("sim").exists(), "sim wrote its directory");

    // The built-in demo's three vehicles for 1e7 s: about 260 GB.
    assert!(
        free < 259_000_000_000,
        "{free} bytes free: this test needs a disk with less than 259 GB free"
    );
    let (code, _, stderr) = output(
        dir.path(),
        &["demo", "--virtual", "--duration", "1e7", "--out", "demo"],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "error: --out demo: the run would write about 259.5 GB (3 vehicle(s) x 10000000 s x 8650 B/s of log and ground truth) and "
        ),
        "{stderr}"
    );
    assert!(
        !dir.path().join("demo").exists(),
        "demo wrote its directory"
    );
}

/// `run` and `demo` refuse what `check` refuses, in the same words: one validation.
#[test]
fn run_and_demo_refuse_a_log_size_as_check_does() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = std::fs::read_to_string(config("lab-one-vehicle.toml")).expect("config");
    let text = base.replace("dir = \"logs\"", "dir = \"logs\"\nmax_file_bytes = 1");
    assert_ne!(text, base, "the lab config changed; update this test");
    std::fs::write(dir.path().join("small.toml"), text).expect("variant");
    let says = "executive.log.max_file_bytes = 1 must be at least 1048576";
    assert_refused_in(
        dir.path(),
        &[
            case(&["check", "small.toml"], says),
            case(&["run", "small.toml", "--vehicle", "0"], says),
            case(
                &["demo", "--virtual", "--config", "small.toml", "--out", "d"],
                says,
            ),
        ],
    );
    assert!(!dir.path().join("d").exists() && !dir.path().join("logs").exists());
}

/// The shipped lab config with a fleet link whose key is `key_file`.
fn fleet_key_config(dir: &Path, key_file: &Path) -> std::path::PathBuf {
    let base = std::fs::read_to_string(config("lab-one-vehicle.toml")).expect("config");
    let frontseat = "frontseat = { transport = { kind = \"tcp\"";
    assert!(base.contains(frontseat), "the lab config changed");
    let text = base.replacen(
        frontseat,
        &format!("fleet_address = \"127.0.0.1:7461\"\n{frontseat}"),
        1,
    ) + &format!(
        "\n[executive.fleet]\nkey_file = {:?}\n",
        key_file.display().to_string()
    );
    let path = dir.join("fleet.toml");
    std::fs::write(&path, text).expect("config");
    path
}

/// A key file others may read is refused by `run`, at once and in preflight's words; a key path
/// that is a directory is said to be one, with no chmod advice.
#[test]
fn run_refuses_the_key_file_preflight_calls_no_go() {
    use std::os::unix::fs::PermissionsExt as _;
    let dir = tempfile::tempdir().expect("tempdir");
    let key = dir.path().join("fleet.key");
    std::fs::write(&key, "0123456789abcdef0123456789abcdef\n").expect("key");
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o666)).expect("chmod");
    let config = fleet_key_config(dir.path(), &key);
    let config = config.to_str().unwrap();
    let started = std::time::Instant::now();
    let shown = key.display().to_string();
    let (code, stderr) = run(
        dir.path(),
        &case(&["run", config, "--vehicle", "0", "--log-dir", "logs"], ""),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains(&format!(
            "key_file {shown} has mode 0666: group or others may read or write it (chmod 600 {shown})"
        )),
        "{stderr}"
    );
    assert!(started.elapsed() < Duration::from_secs(10), "{stderr}");

    let as_dir = fleet_key_config(dir.path(), dir.path());
    let as_dir = as_dir.to_str().unwrap();
    let (code, stderr) = run(
        dir.path(),
        &case(&["run", as_dir, "--vehicle", "0", "--log-dir", "logs"], ""),
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("is a directory, not a file holding the key") && !stderr.contains("chmod"),
        "{stderr}"
    );
    let (code, stdout, stderr) = output(
        dir.path(),
        &[
            "preflight",
            as_dir,
            "--vehicle",
            "0",
            "--frontseat-wait-s",
            "0",
            "--log-dir",
            "logs",
        ],
    );
    assert_eq!(code, Some(1), "{stdout}\n{stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains("fleet key"))
        .unwrap_or_default();
    assert!(
        line.starts_with("NO-GO")
            && line.contains("is a directory, not a file holding the key")
            && !line.contains("chmod"),
        "{stdout}"
    );
}

/// Messages: huge numbers short, an unknown key with its table and line, and flags checked
/// before anything is written.
#[test]
fn messages_name_the_table_and_line_and_flags_are_checked_before_writing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let base = std::fs::read_to_string(config("lab-one-vehicle.toml")).expect("config");
    let typo = base.replace(
        "max_mission_time_s = 1800.0",
        "max_mission_time_s = 1800.0\nmax_mision_time_s = 1.0",
    );
    let huge = base.replacen("duration = 600.0", "duration = 1e300", 1);
    let seed = base.replacen("seed = 1", "seed = 1e300", 1);
    let calibration = std::fs::read_to_string(config("calibration.toml")).expect("calibration");
    let hold = calibration.replacen("hold_s = 45.0", "hold_s = -1e300", 1);
    assert_ne!(
        hold, calibration,
        "the calibration config changed; update this test"
    );
    std::fs::write(dir.path().join("seed.toml"), &seed).expect("seed");
    std::fs::write(dir.path().join("hold.toml"), &hold).expect("hold");
    for variant in [&typo, &huge, &seed] {
        assert_ne!(variant, &base, "the lab config changed; update this test");
    }
    let line = typo
        .lines()
        .position(|l| l.starts_with("max_mision_time_s"))
        .unwrap()
        + 1;
    std::fs::write(dir.path().join("typo.toml"), &typo).expect("typo");
    std::fs::write(dir.path().join("huge.toml"), &huge).expect("huge");
    let at = format!(
        "executive: line {line}, column 1 in [executive.safety]: unknown field `max_mision_time_s`"
    );
    let at: &'static str = Box::leak(at.into_boxed_str());
    let circle = circle_log(dir.path(), "iver-1", "run-a");
    let circle = circle.to_str().unwrap();
    let cases = [
        case(&["check", "typo.toml"], at),
        case(&["run", "typo.toml", "--vehicle", "0"], at),
        case(
            &["check", "huge.toml"],
            "duration: duration = 1e300 must be at most 10000000 s",
        ),
        // A number serde prints whole, in a parse error.
        case(
            &["check", "seed.toml"],
            "invalid type: floating point `1e300`, expected u64",
        ),
        case(
            &["check", "hold.toml"],
            "calibration.hold_s = -1e300 must be in [20, 3600] s",
        ),
        case(
            &[
                "preflight",
                "huge.toml",
                "--vehicle",
                "0",
                "--frontseat-wait-s",
                "1e300",
            ],
            "--frontseat-wait-s 1e300 must be a number of seconds in [0, 600]",
        ),
        case(
            &[
                "replay",
                "tracking",
                circle,
                "--truth",
                "truth.csv",
                "--cloud-every",
                "nan",
                "--out",
                "figs",
            ],
            "--cloud-every NaN must be a number of seconds in (0, 10000000]",
        ),
    ];
    assert_refused_in(dir.path(), &cases);
    for c in &cases {
        let (_, stderr) = run(dir.path(), c);
        assert!(
            !has_digit_run(&stderr, 40),
            "circum {}: a number printed whole:\n{stderr}",
            c.args.join(" ")
        );
    }
    assert!(
        !dir.path().join("figs").exists(),
        "tracking wrote before refusing"
    );
}

/// A clock that leaves 2000-2100 at any time of the mission is refused before anything runs
/// (`--epoch-unix 0 --time-scale 40` once put every log time in the year 4249, and replay then
/// found 0 samples with exit 0): `run` and `station` alike, with the year it would read.
#[test]
fn a_clock_outside_2000_to_2100_is_refused_with_its_year() {
    let lab = config("lab-one-vehicle.toml");
    let station = config("station.toml");
    let run = ["run", lab.as_str(), "--vehicle", "0", "--time-scale", "40"];
    let refused = |extra: &[&str], says: &'static str, base: &[&str]| {
        let mut args: Vec<&str> = base.to_vec();
        args.extend_from_slice(extra);
        case(&args, says)
    };
    assert_refused(&[
        refused(
            &["--epoch-unix", "0"],
            "--epoch-unix 0 with --time-scale 40: the clock would read",
            &run,
        ),
        refused(
            &["--epoch-unix", "0"],
            "at the mission's end; it must stay within 2000-2100 UTC",
            &run,
        ),
        refused(
            &["--epoch-unix", "0", "--time-scale", "40"],
            "it must stay within 2000-2100 UTC",
            &["station", station.as_str()],
        ),
    ]);
}

/// One executive per frontseat: a second `circum run` against the frontseat a first one holds is
/// refused at once, naming the holder, whatever vehicle id it was given; a lock whose holder is
/// dead is taken over. The frontseat is a listener that never answers (no other test's).
#[test]
fn a_second_run_against_one_frontseat_is_refused_and_a_dead_holders_lock_is_taken_over() {
    let dir = tempfile::tempdir().expect("tempdir");
    let locks = dir.path().join("locks");
    std::fs::create_dir(&locks).unwrap();
    let silent = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = silent.local_addr().unwrap().to_string();
    let lab = std::fs::read_to_string(config("lab-one-vehicle.toml")).unwrap();
    let text = lab.replace("127.0.0.1:5000", &address);
    assert_ne!(text, lab, "the lab config's frontseat address moved");
    std::fs::write(dir.path().join("m.toml"), text).unwrap();
    let start = |log: &str| {
        Command::new(BIN)
            .args(["run", "m.toml", "--vehicle", "0", "--log-dir", log])
            .env("CIRCUM_LOCK_DIR", &locks)
            .current_dir(dir.path())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start circum run")
    };
    let lock = locks.join(format!(
        "circum-frontseat-{}.lock",
        address.replace(['.', ':'], "_")
    ));
    let first = Proc(start("a"));
    let until = std::time::Instant::now() + Duration::from_secs(20);
    while !lock.exists() {
        assert!(std::time::Instant::now() < until, "no lock file {lock:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    // A run refused (exit 1) because `holder` has the frontseat it names as `named`.
    let refused = |mut run: Proc, named: &str, holder: u32| {
        let status = run.wait_for(CASE_LIMIT);
        let mut stderr = String::new();
        use std::io::Read as _;
        let _ = run.0.stderr.take().unwrap().read_to_string(&mut stderr);
        assert_eq!(status.code(), Some(1), "{stderr}");
        let said = format!(
            "the frontseat tcp {named} (vehicle 0 of this mission) is in use by another circum run (process {holder}"
        );
        assert!(stderr.contains(&said), "{said:?} not in {stderr}");
    };
    refused(Proc(start("b")), &address, first.pid());
    drop(first);

    // The killed holder's lock stays behind; the next run takes it over and runs.
    std::fs::write(&lock, format!("{}\n", u32::MAX - 1)).unwrap();
    let mut third = Proc(start("c"));
    std::thread::sleep(Duration::from_secs(2));
    assert!(
        third.0.try_wait().expect("try_wait").is_none(),
        "the third run ended"
    );
    assert_eq!(
        std::fs::read_to_string(&lock).unwrap().trim(),
        third.pid().to_string()
    );

    // The same frontseat by another name is the same lock: localhost reaches 127.0.0.1.
    let port = address.rsplit(':').next().unwrap();
    let by_name = lab.replace("127.0.0.1:5000", &format!("localhost:{port}"));
    std::fs::write(dir.path().join("m.toml"), by_name).unwrap();
    refused(Proc(start("d")), &format!("localhost:{port}"), third.pid());
}

/// A file over `ulimit -f` is a failed write, said as one, not a silent death by SIGXFSZ (exit
/// 153, the directory's lock left behind): `sim`, `demo` and `uvc-sim` (`run` is in
/// `log_failure`). The shell sets the limit and leaves SIGXFSZ as it is: each binary must ignore
/// it itself.
#[test]
fn a_file_over_the_size_limit_is_an_error_that_names_it() {
    let sim = format!("sim {} --out o", config("fig2-ten-robots.toml"));
    let cases = [
        (
            sim.as_str(),
            "o",
            &["error: writing o/trajectory.csv: File too large"][..],
        ),
        (
            "demo --virtual --out o --duration 200",
            "o",
            &[
                "error: vehicle 0: log write failed: writing log file o/0_",
                "File too large",
                "the helm was released and the run stopped",
            ][..],
        ),
        (
            "uvc-sim --port 0 --start-in-mission --time-scale 40 --stop-after 20 --truth-dir t",
            "t",
            &["-truth.csv: File too large (os error 27)"][..],
        ),
    ];
    for (args, out, says) in cases {
        let dir = tempfile::tempdir().expect("tempdir");
        let child = Command::new("sh")
            .args(["-c", &format!("ulimit -f 16; exec {BIN} {args}")])
            .current_dir(dir.path())
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.path().join("stderr.txt")).unwrap())
            .spawn()
            .expect("start sh");
        let status = Proc(child).wait_for(CASE_LIMIT);
        let stderr = std::fs::read_to_string(dir.path().join("stderr.txt")).unwrap();
        assert_eq!(status.code(), Some(1), "circum {args}: {stderr}");
        for s in says {
            assert!(
                stderr.contains(s),
                "circum {args}: wanted {s:?} in {stderr}"
            );
        }
        let lock = dir.path().join(out).join(telemetry::lock::LOCK_FILE);
        assert!(!lock.exists(), "circum {args}: lock left");
    }
}

/// SIGHUP (a dropped SSH session) stops `circum run` as SIGTERM does: the log is closed whole
/// and the frontseat's lock released (it once killed the run with exit 129, the lock left).
#[test]
fn sighup_stops_a_run_as_sigterm_does() {
    let dir = tempfile::tempdir().expect("tempdir");
    let silent = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = silent.local_addr().unwrap().to_string();
    let lab = std::fs::read_to_string(config("lab-one-vehicle.toml")).unwrap();
    std::fs::write(
        dir.path().join("m.toml"),
        lab.replace("127.0.0.1:5000", &address),
    )
    .unwrap();
    let locks = dir.path().join("locks");
    std::fs::create_dir(&locks).unwrap();
    let logs = dir.path().join("logs");
    let child = Command::new(BIN)
        .args(["run", "m.toml", "--vehicle", "0", "--log-dir", "logs"])
        .env("CIRCUM_LOCK_DIR", &locks)
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(dir.path().join("stderr.txt")).unwrap())
        .spawn()
        .expect("start circum run");
    let mut run = Proc(child);
    let until = std::time::Instant::now() + Duration::from_secs(20);
    let has_log = || {
        std::fs::read_dir(&logs)
            .map(|d| {
                d.flatten()
                    .any(|e| e.path().extension().is_some_and(|x| x == "mcap"))
            })
            .unwrap_or(false)
    };
    while !has_log() {
        assert!(std::time::Instant::now() < until, "no log in {logs:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    common::signal(run.pid(), "HUP");
    let status = run.wait_for(CASE_LIMIT);
    let stderr = std::fs::read_to_string(dir.path().join("stderr.txt")).unwrap();
    // Stopped before it ever commanded (no frontseat answers): the run says so.
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("vehicle 0: never commanded in "),
        "{stderr}"
    );
    let (_, report) = common::read_log(&logs);
    assert!(report.complete, "the log was not closed: {report:?}");
    let left: Vec<_> = std::fs::read_dir(&locks).unwrap().flatten().collect();
    assert!(left.is_empty(), "locks left: {left:?}");
}

/// Every long-running command stops on SIGHUP and SIGTERM alike, releasing its directory lock
/// (a dropped SSH session once killed uvc-sim and demo with exit 129, their locks left): the
/// simulator ends as at `--stop-after` (exit 0, its truth written), a demo says it was
/// interrupted and exits 1, in wall time and in virtual time (a 100 000 s virtual mission is
/// stopped where it is, not run out). Each is bounded: it must exit within 15 s of the signal.
#[test]
fn sighup_and_sigterm_stop_the_simulator_and_the_demo_and_release_their_locks() {
    use std::io::BufRead as _;
    let dir = tempfile::tempdir().expect("tempdir");
    // Starts `circum ARGS` and waits (at most 30 s) for a stdout line containing `ready`.
    let start = |args: &[&str], ready: &str| {
        let mut child = Command::new(BIN)
            .args(args)
            .current_dir(dir.path())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(dir.path().join(format!("{}.err", args[0]))).unwrap())
            .spawn()
            .expect("start circum");
        let stdout = child.stdout.take().expect("stdout");
        let proc = Proc(child);
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                let _ = tx.send(line);
            }
        });
        let until = std::time::Instant::now() + Duration::from_secs(30);
        loop {
            let left = until.saturating_duration_since(std::time::Instant::now());
            let line = rx
                .recv_timeout(left)
                .unwrap_or_else(|_| panic!("circum {args:?}: no {ready:?} line in 30 s"));
            if line.contains(ready) {
                return proc;
            }
        }
    };
    let stop = |mut proc: Proc, signal: &str| {
        std::thread::sleep(Duration::from_secs(1));
        common::signal(proc.pid(), signal);
        let signalled = std::time::Instant::now();
        let status = proc.wait_for(Duration::from_secs(15));
        (status.code(), signalled.elapsed())
    };

    let sim = start(
        &[
            "uvc-sim",
            "--port",
            "0",
            "--truth-dir",
            "truth",
            "--time-scale",
            "10",
        ],
        "listening",
    );
    let (code, took) = stop(sim, "HUP");
    let err = std::fs::read_to_string(dir.path().join("uvc-sim.err")).unwrap();
    assert_eq!(code, Some(0), "uvc-sim on SIGHUP ({took:?}): {err}");
    assert!(
        !dir.path().join("truth/.circum.lock").exists(),
        "uvc-sim left its lock"
    );

    for (args, signal) in [
        (
            &[
                "demo",
                "--time-scale",
                "10",
                "--live",
                "off",
                "--out",
                "wall",
            ][..],
            "HUP",
        ),
        (
            &[
                "demo",
                "--virtual",
                "--duration",
                "100000",
                "--out",
                "virtual",
            ][..],
            "TERM",
        ),
    ] {
        let demo = start(args, "circum demo:");
        let (code, took) = stop(demo, signal);
        let err = std::fs::read_to_string(dir.path().join("demo.err")).unwrap();
        assert_eq!(code, Some(1), "{args:?} on SIG{signal} ({took:?}): {err}");
        assert!(
            err.contains("circum demo: interrupted; stopping every vehicle"),
            "{args:?}: {err}"
        );
        let out = args[args.len() - 1];
        assert!(
            !dir.path().join(out).join(".circum.lock").exists(),
            "{args:?} left its lock"
        );
    }
}
