//! Crash safety: a log copied mid-run (no `finish`) and a log whose writer process was killed
//! with SIGKILL both read back everything older than the flush interval.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use telemetry::read::read_all;
use telemetry::testing::*;
use telemetry::write::{LogCompression, LogConfig, LogWriter};
use telemetry::{secs_to_ns, ControlState, MissionState};

#[test]
fn a_copy_taken_mid_run_has_everything_older_than_the_flush_interval() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        sync: true,
        flush_interval_s: 0.5,
        ..config(dir.path(), LogCompression::Zstd)
    };
    let mut w = LogWriter::create(cfg, run_info("auv1")).unwrap();
    // 10.00 s .. 12.99 s at 100 Hz.
    let written = write_records(&mut w, 300, 0.01, 0);
    let now = 12.99;
    let live = w.current_path().unwrap().to_path_buf();
    let copy = dir.path().join("copy.mcap");
    std::fs::copy(&live, &copy).unwrap();

    let (info, got, report) = read_all(&copy).unwrap();
    assert_eq!(info.config_toml.as_deref(), Some(CONFIG_TOML));
    assert!(!report.complete, "{report}");
    // The file ends between chunks: nothing half-written to skip.
    assert!(report.skipped.is_empty(), "{report}");
    let older = written
        .iter()
        .filter(|w| w.log_time <= secs_to_ns(now - 0.5))
        .count();
    assert!(got.len() >= older, "{} of {older} old messages", got.len());
    // And only the open chunk (under 0.5 s of records) is missing.
    assert!(got.len() < written.len());
    assert!(written[got.len()..]
        .iter()
        .all(|w| w.log_time > secs_to_ns(now - 0.5)));
    for (w, g) in written.iter().zip(&got) {
        assert_eq!((g.log_time, &g.data), (w.log_time, &w.json));
    }

    // The writer goes on and finishes normally.
    let summary = w.finish().unwrap();
    let (_, all, report) = read_all(&summary.files[0]).unwrap();
    assert!(report.complete && report.is_clean());
    assert_eq!(all.len(), 300);
}

const CHILD_DIR: &str = "CIRCUM_LOG_CRASH_DIR";
const FLUSH_S: f64 = 0.2;

/// The child side of the SIGKILL test: writes until killed (at most 10 s), printing each
/// record's time after writing it. Does nothing unless run by the test below.
#[test]
fn crash_child_writer() {
    let Ok(dir) = std::env::var(CHILD_DIR) else {
        return;
    };
    let cfg = LogConfig {
        sync: true,
        flush_interval_s: FLUSH_S,
        ..config(std::path::Path::new(&dir), LogCompression::Zstd)
    };
    let mut w = LogWriter::create(cfg, run_info("crash")).unwrap();
    let start = Instant::now();
    let mut k = 0u32;
    while start.elapsed() < Duration::from_secs(10) {
        let t = start.elapsed().as_secs_f64();
        let rec = ControlState {
            target_index: Some(k),
            v: 1.0,
            ..control(t, MissionState::Circumnavigate, None)
        };
        w.write_now(t, &rec).unwrap();
        w.maybe_flush(t).unwrap();
        println!("wrote {k} {t:?}");
        k += 1;
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn a_writer_killed_with_sigkill_loses_at_most_the_flush_interval() {
    let dir = tempfile::tempdir().unwrap();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "crash_child_writer",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_DIR, dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let stdout = BufReader::new(child.stdout.take().unwrap());
    // Read the child's progress until it has written for 1.5 s, then kill it.
    let mut printed: Vec<(u32, f64)> = Vec::new();
    for line in stdout.lines() {
        let line = line.unwrap();
        let Some(rest) = line.strip_prefix("wrote ") else {
            continue;
        };
        let mut parts = rest.split(' ');
        let k: u32 = parts.next().unwrap().parse().unwrap();
        let t: f64 = parts.next().unwrap().parse().unwrap();
        printed.push((k, t));
        if t >= 1.5 {
            break;
        }
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let &(last_k, last_t) = printed.last().expect("the child wrote");
    assert!(last_t >= 1.5, "the child stopped early at {last_t} s");

    let files: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1);
    let (_, got, report) = read_all(&files[0]).unwrap();
    assert!(!report.complete, "{report}");
    // Records come back in order, none missing before the last one read.
    for (i, m) in got.iter().enumerate() {
        let c: ControlState = m.decode().unwrap();
        assert_eq!(c.target_index, Some(i as u32));
    }
    // When the child printed record `last_k` (written at `last_t`), every record older than the
    // flush interval was in the file; it was killed later still.
    let must_have = printed
        .iter()
        .filter(|(_, t)| *t <= last_t - FLUSH_S - 1e-6)
        .count();
    assert!(must_have > 100, "only {must_have} records were old enough");
    assert!(
        got.len() >= must_have,
        "{} records read; the {must_have} written before {} s must survive (killed after record {last_k} at {last_t} s): {report}",
        got.len(),
        last_t - FLUSH_S
    );
}
