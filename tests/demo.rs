//! `circum demo` end to end: the real binary runs the whole lab demo (simulated frontseats, one
//! executive per vehicle, fleet link on loopback, replay) and must finish in time, print the
//! statistics, leave one readable log per vehicle, and leave nothing running or listening.

use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Read};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

mod common;

use telemetry::read::LogReader;
use telemetry::{Telemetry, TOPIC_FLEET_RX};

/// The built-in demo has three real vehicles, ids 0, 1 and 2.
const VEHICLES: [u32; 3] = [0, 1, 2];

/// A running `circum demo` whose stdout lines arrive on a channel.
struct Demo {
    child: Child,
    lines: mpsc::Receiver<String>,
    stderr: std::thread::JoinHandle<String>,
}

impl Demo {
    fn start(out: &Path, extra: &[&str]) -> Demo {
        let mut child = Command::new(env!("CARGO_BIN_EXE_circum"))
            .arg("demo")
            .arg("--out")
            .arg(out)
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start circum demo");
        let stdout = child.stdout.take().expect("stdout");
        let mut stderr = child.stderr.take().expect("stderr");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stderr = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = stderr.read_to_string(&mut text);
            text
        });
        Demo {
            child,
            lines,
            stderr,
        }
    }

    /// Waits for the exit within `limit`, collecting stdout; kills the demo and fails if late.
    fn finish(
        mut self,
        limit: Duration,
        mut seen: Vec<String>,
    ) -> (ExitStatus, Vec<String>, String) {
        let deadline = Instant::now() + limit;
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                break status;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("circum demo did not exit within {limit:?}; stdout so far: {seen:#?}");
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        // The reader thread ends with the pipe; bounded wait for the last lines.
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(5)) {
            seen.push(line);
        }
        let stderr = self.stderr.join().unwrap_or_default();
        (status, seen, stderr)
    }

    /// Stdout lines until one contains `needle` (within `limit`).
    fn wait_for_line(&self, needle: &str, limit: Duration) -> Vec<String> {
        let deadline = Instant::now() + limit;
        let mut seen = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    let found = line.contains(needle);
                    seen.push(line);
                    if found {
                        return seen;
                    }
                }
                Err(_) => panic!("no line with {needle:?} within {limit:?}; got {seen:#?}"),
            }
        }
    }
}

/// The frontseat TCP and fleet UDP addresses the demo says it used, per vehicle.
fn endpoints(stdout: &[String]) -> Vec<(SocketAddr, SocketAddr)> {
    let value = |line: &str, key: &str| -> Option<SocketAddr> {
        let start = line.find(key)? + key.len();
        line[start..].split_whitespace().next()?.parse().ok()
    };
    stdout
        .iter()
        .filter(|l| l.contains(": frontseat "))
        .map(|l| {
            (
                value(l, "tcp=").expect("tcp address"),
                value(l, "udp=").expect("udp address"),
            )
        })
        .collect()
}

/// Nothing the demo opened is still open, and no process it could have started is alive.
fn assert_cleaned_up(stdout: &[String], out: &Path) {
    let addresses = endpoints(stdout);
    assert_eq!(addresses.len(), VEHICLES.len(), "{stdout:#?}");
    for (tcp, udp) in addresses {
        assert!(
            TcpStream::connect_timeout(&tcp, Duration::from_millis(500)).is_err(),
            "the simulator still listens on {tcp}"
        );
        UdpSocket::bind(udp).unwrap_or_else(|e| panic!("fleet port {udp} still bound: {e}"));
    }
    // Any process started for the demo would carry its output directory on its command line.
    let needle = out.to_string_lossy().into_owned();
    let mut alive = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/proc") {
        for entry in entries.flatten() {
            if let Ok(cmdline) = std::fs::read(entry.path().join("cmdline")) {
                let cmdline = String::from_utf8_lossy(&cmdline).replace('\0', " ");
                if cmdline.contains(&needle) {
                    alive.push(cmdline);
                }
            }
        }
    }
    assert!(alive.is_empty(), "processes left behind: {alive:#?}");
}

/// Each vehicle's log: exactly one file, read whole, holding reports received from every other
/// vehicle (so the authenticated fleet link carried them).
fn assert_logs(out: &Path, min_messages: u64) {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out)
        .expect("out dir")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    assert_eq!(files.len(), VEHICLES.len(), "{files:?}");
    for id in VEHICLES {
        let prefix = format!("{id}_");
        let path = files
            .iter()
            .find(|p| {
                p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
            })
            .unwrap_or_else(|| panic!("no log for vehicle {id} in {files:?}"));
        let mut reader = LogReader::open(path).expect("open log");
        assert_eq!(
            reader.info().vehicle.as_deref(),
            Some(id.to_string().as_str())
        );
        let mut heard = BTreeSet::new();
        let mut messages = 0u64;
        while let Some(m) = reader.next_message().expect("read log") {
            messages += 1;
            if &*m.topic == TOPIC_FLEET_RX {
                if let Ok(Telemetry::PeerReport(p)) = m.telemetry() {
                    heard.insert(p.id);
                }
            }
        }
        let report = reader.report();
        assert!(report.is_clean() && report.complete, "{report}");
        assert!(
            messages >= min_messages,
            "vehicle {id}: only {messages} messages"
        );
        let others: BTreeSet<u32> = VEHICLES.iter().copied().filter(|&v| v != id).collect();
        assert_eq!(heard, others, "vehicle {id} heard from {heard:?}");
    }
}

/// The statistics rows (`demo <vehicle> <samples> <rho_avg> ...`), by vehicle.
fn stats_rows(stdout: &[String]) -> Vec<(u32, u64, f64, f64)> {
    stdout
        .iter()
        .filter_map(|l| {
            let cols: Vec<&str> = l.split_whitespace().collect();
            if cols.len() < 7 || cols[0] != "demo" {
                return None;
            }
            Some((
                cols[1].parse().ok()?,
                cols[2].parse().ok()?,
                cols[3].parse().ok()?,
                cols[4].parse().ok()?,
            ))
        })
        .collect()
}

#[test]
fn demo_runs_replays_and_cleans_up() {
    let out = tempfile::tempdir().expect("tempdir");
    let started = Instant::now();
    let demo = Demo::start(out.path(), &["--time-scale", "50", "--duration", "400"]);
    // 400 s at 50x is 8 s of mission; the rest is start-up, replay and a loaded machine.
    let (status, stdout, stderr) = demo.finish(Duration::from_secs(90), Vec::new());
    let wall = started.elapsed();
    assert!(
        status.success(),
        "exit {status}; stdout {stdout:#?}; stderr {stderr}"
    );
    assert!(
        wall >= Duration::from_secs(7),
        "400 mission s at 50x cannot take {wall:?}"
    );

    let header = stdout
        .iter()
        .find(|l| l.starts_with("Test "))
        .unwrap_or_else(|| panic!("no statistics header in {stdout:#?}"));
    for column in [
        "rho_avg (m)",
        "sigma_rho (m)",
        "beta_avg (rad)",
        "gamma_avg (rad)",
    ] {
        assert!(header.contains(column), "{header}");
    }
    let rows = stats_rows(&stdout);
    let ids: Vec<u32> = rows.iter().map(|r| r.0).collect();
    assert_eq!(ids, VEHICLES.to_vec(), "{stdout:#?}");
    for (id, samples, rho_avg, sigma_rho) in rows {
        // Circling at 8 m from a cloud of sigma 2 m: samples at ~1 Hz over minutes of
        // circumnavigation, and the radius error a few metres at most, not tens.
        assert!(samples > 60, "vehicle {id}: {samples} samples");
        assert!(rho_avg.abs() < 8.0, "vehicle {id}: rho_avg {rho_avg}");
        assert!(
            sigma_rho > 0.0 && sigma_rho < 8.0,
            "vehicle {id}: sigma_rho {sigma_rho}"
        );
    }
    // The ground-truth table: per vehicle, mean |rho| from the logs and from the simulator's
    // true positions; GPS noise (0.5 m) makes the logged one no smaller than about the true one.
    let truth_at = stdout
        .iter()
        .position(|l| l.starts_with("ground truth (simulator)"))
        .unwrap_or_else(|| panic!("no ground-truth table in {stdout:#?}"));
    for (i, id) in VEHICLES.iter().enumerate() {
        let cols: Vec<&str> = stdout[truth_at + 2 + i].split_whitespace().collect();
        assert_eq!(cols[0], id.to_string(), "{stdout:#?}");
        let logged: f64 = cols[2].parse().expect("mean |rho| logged");
        let truth: f64 = cols[3].parse().expect("mean |rho| true");
        assert!(
            truth.is_finite() && truth < 8.0,
            "vehicle {id}: true mean |rho| {truth}"
        );
        assert!(
            logged > 0.5 * truth,
            "vehicle {id}: logged {logged} vs true {truth}"
        );
    }
    let figures: Vec<&String> = stdout.iter().filter(|l| l.ends_with(".png")).collect();
    assert!(!figures.is_empty(), "{stdout:#?}");
    for f in figures {
        let bytes = std::fs::read(f.trim()).expect("figure");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{f}");
    }
    for id in VEHICLES {
        let truth = out.path().join(format!("auv{id}-truth.csv"));
        let text = std::fs::read_to_string(&truth).expect("ground truth");
        assert!(text.lines().count() > 1000, "{}", truth.display());
    }
    assert_logs(out.path(), 1000);
    assert_cleaned_up(&stdout, out.path());
}

#[cfg(unix)]
#[test]
fn demo_stops_cleanly_on_sigint() {
    let out = tempfile::tempdir().expect("tempdir");
    // 600 s at 10x would take a minute; the interrupt comes a few seconds in.
    let demo = Demo::start(out.path(), &["--time-scale", "10"]);
    let seen = demo.wait_for_line("vehicle 2: frontseat", Duration::from_secs(30));
    std::thread::sleep(Duration::from_secs(3));
    let pid = demo.child.id().to_string();
    let killed = Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .expect("kill -INT");
    assert!(killed.success());
    let interrupted = Instant::now();
    let (status, stdout, stderr) = demo.finish(Duration::from_secs(20), seen);
    assert!(
        interrupted.elapsed() < Duration::from_secs(10),
        "took {:?} to stop",
        interrupted.elapsed()
    );
    assert!(
        !status.success(),
        "an interrupted demo must not report success"
    );
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert!(
        !stdout.iter().any(|l| l.starts_with("Test ")),
        "no statistics after an interrupt: {stdout:#?}"
    );
    // 3 s at 10x: some 30 mission s, at least a few hundred records.
    assert_logs(out.path(), 200);
    assert_cleaned_up(&stdout, out.path());
}

/// `circum demo --virtual` with `extra` arguments in a fresh directory: (exit code, stdout,
/// stderr), bounded by 120 s.
fn virtual_demo(dir: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let args: Vec<&str> = ["demo", "--virtual", "--out", "d"]
        .into_iter()
        .chain(extra.iter().copied())
        .collect();
    common::circum_in(dir, &args, Duration::from_secs(120))
}

/// A run whose vehicles were never commanded is an error naming the breach that held each one
/// (here a standoff ring larger than the site, as a typo in feet would give), not "0 samples"
/// and exit 0; one that commanded but never circled says so with its last state.
#[test]
fn a_demo_that_never_circled_fails_with_the_reason() {
    let dir = tempfile::tempdir().expect("tempdir");
    let demo = std::fs::read_to_string("configs/demo.toml").expect("configs/demo.toml");
    let ring = demo.replace(
        "max_mission_time_s = 1800.0",
        "max_mission_time_s = 1800.0\nmin_standoff_m = 5000.0",
    );
    assert_ne!(ring, demo, "the demo's [executive.safety] table moved");
    std::fs::write(dir.path().join("ring.toml"), ring).expect("write");
    let (code, out, err) = virtual_demo(dir.path(), &["--config", "ring.toml", "--duration", "30"]);
    assert_eq!(code, Some(1), "stdout {out}\nstderr {err}");
    for id in VEHICLES {
        let said = format!("vehicle {id} never commanded in ");
        assert!(err.contains(&said), "{said:?} not in {err}");
    }
    assert!(
        err.contains("by the standoff breach (last: standoff: "),
        "{err}"
    );

    let dir = tempfile::tempdir().expect("tempdir");
    let (code, out, err) = virtual_demo(dir.path(), &["--duration", "4"]);
    assert_eq!(code, Some(1), "stdout {out}\nstderr {err}");
    assert!(
        err.contains("never reached circumnavigation: commanded "),
        "{err}"
    );
    assert!(err.contains("last state transit"), "{err}");
}

/// The lab under two behaviour profiles that differ on every open point (what a lapse does, a
/// repeated `$OMSTART`, how `$OSD` is read): each virtual demo names its profile, commands and
/// circles; a profile name that is none is refused naming the twelve there are.
#[test]
fn the_virtual_demo_circles_under_two_behaviour_profiles() {
    for profile in ["park_ignore_by_name", "hold_course_restart_by_position"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let (code, out, err) =
            virtual_demo(dir.path(), &["--uvc-profile", profile, "--duration", "400"]);
        assert_eq!(code, Some(0), "{profile}: stdout {out}\nstderr {err}");
        let said = format!("simulated UVC: profile {profile}, Remote Helm 5");
        assert!(out.contains(&said), "{said:?} not in {out}");
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let (code, _, err) = virtual_demo(dir.path(), &["--uvc-profile", "hold_restart"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("no behaviour profile is named \"hold_restart\"; the 12 profiles are"),
        "{err}"
    );
}
