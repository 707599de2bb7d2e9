//! Hostile input, table-driven: every bad invocation runs with a time bound and must end with a
//! clear error (exit 1 or 2, a message naming the value or the option), never a panic (exit 101)
//! and never a hang. The cases are the classes of issue 16; each row is one way to be wrong.

mod common;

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
    let mut failures = Vec::new();
    for c in cases {
        let (code, stderr) = run(dir.path(), c);
        let ok = matches!(code, Some(1) | Some(2)) && stderr.contains(c.says);
        if !ok {
            failures.push(format!(
                "circum {}: exit {code:?}, wanted 1 or 2 and {:?} in:\n{stderr}",
                c.args.join(" "),
                c.says
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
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
        assert!(stderr.contains("No space left"), "{stderr}");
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
                "address = \"127.0.0.1:5000\" } }",
                "address = \"127.0.0.1:5000\" }, connect_timeout_s = -1.0 }",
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
