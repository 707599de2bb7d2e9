//! A log that cannot be written ends the run: `circum run` under a file-size limit (`ulimit -f`
//! in a `sh -c` wrapper, SIGXFSZ ignored so the write fails with EFBIG) against `circum uvc-sim`
//! at time scale 40. It must release the helm at once, say why on stderr, and exit non-zero:
//! it never runs on unlogged.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::*;

const SCALE: f64 = 40.0;

/// The executive's file-size limit, in the 512-byte blocks of dash's `ulimit -f` (checked:
/// `ulimit -f 1` lets 512 bytes through). 160 KiB: measured over three runs, the log reaches it
/// 4.63 to 4.69 wall seconds in (about 185 mission seconds at scale 40), long after commanding
/// starts and long before the 600 s duration (15 wall seconds).
const LIMIT_BLOCKS: u64 = 320;

/// The simulator's truth as (t, mode) from its CSV.
fn truth_modes(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).expect("truth csv");
    let mut rows = text.lines();
    let header: Vec<&str> = rows.next().expect("header").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (ct, cm) = (col("t"), col("mode"));
    rows.filter_map(|l| {
        let f: Vec<&str> = l.split(',').collect();
        Some((f.get(ct)?.parse().ok()?, f.get(cm)?.to_string()))
    })
    .collect()
}

/// One simulated vehicle at time scale 40 and the lab mission against it (the whole region
/// allowed, staleness 2 s), written to `dir/mission.toml`.
fn lab_mission(dir: &Path) -> (Proc, Vec<SimVehicle>, PathBuf) {
    let (sim, vehicles) = spawn_sim(1, SCALE, 60.0, dir, &[]);
    let config = lab_config(
        "",
        VEHICLE_0,
        &safety_table(REGION_ALL, 2.0, "auto"),
        &real_vehicle(0, &vehicles[0].tcp, None),
    );
    let path = dir.join("mission.toml");
    std::fs::write(&path, config).expect("write config");
    (sim, vehicles, path)
}

/// The child's stderr, read to its end on a thread of its own.
fn stderr_reader(child: &mut std::process::Child) -> std::thread::JoinHandle<String> {
    let mut pipe = child.stderr.take().expect("stderr");
    std::thread::spawn(move || {
        let mut text = String::new();
        let _ = pipe.read_to_string(&mut text);
        text
    })
}

fn mcap_in(dir: &Path) -> Option<PathBuf> {
    std::fs::read_dir(dir)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
}

/// The log hits the file-size limit mid-run: `circum run` exits 1 long before its duration,
/// stderr names the log error (EFBIG, "File too large") and says the helm was released, and the
/// frontseat's last `$OMP` came no later than the failure (the simulator's override lapses
/// `timeout_s` = 5 s after the last one it got, and it never takes the helm again).
#[test]
fn a_log_write_failure_releases_the_helm_and_exits_non_zero() {
    let dir = tempfile::tempdir().expect("tempdir");
    let duration = 600.0;
    let (mut sim, vehicles, path) = lab_mission(dir.path());
    let logs = dir.path().join("logs");
    let epoch = unix_now();
    // stdout goes nowhere: a file there would be under the limit too.
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f {LIMIT_BLOCKS}; exec \"$0\" \"$@\""
        ))
        .arg(BIN)
        .arg("run")
        .arg(&path)
        .args(["--vehicle", "0", "--time-scale", &SCALE.to_string()])
        .args(["--duration", &duration.to_string()])
        .arg("--log-dir")
        .arg(&logs)
        .args(["--epoch-unix", &format!("{epoch:.6}")])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn sh -c circum run");
    let reader = stderr_reader(&mut child);
    let mut run = Proc(child);
    let started = Instant::now();
    // When the file reached the limit (the write that fails fills it up to the limit first).
    let limit_bytes = LIMIT_BLOCKS * 512;
    let mut full_at = None;
    let status = loop {
        if let Some(status) = run.0.try_wait().expect("try_wait") {
            break status;
        }
        let size = mcap_in(&logs)
            .and_then(|p| std::fs::metadata(p).ok())
            .map_or(0, |m| m.len());
        if full_at.is_none() && size >= limit_bytes {
            full_at = Some((unix_now(), started.elapsed()));
        }
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "circum run still running after 20 s (log at {size} bytes)"
        );
        std::thread::sleep(Duration::from_millis(2));
    };
    let exited = started.elapsed();
    let stderr = reader.join().expect("stderr reader");
    let (full_unix, full_after) = full_at.expect("the log never reached the limit");
    eprintln!(
        "log full after {:.2} s, exit after {:.2} s: {status:?}",
        full_after.as_secs_f64(),
        exited.as_secs_f64()
    );
    assert_eq!(status.code(), Some(1), "stderr: {stderr}");
    // Measured: exit 0.20 to 0.21 s after the file was full (the 200 ms drain of the link).
    assert!(
        exited < full_after + Duration::from_secs(2),
        "exited {:.2} s after the log was full",
        (exited - full_after).as_secs_f64()
    );
    assert!(
        stderr.contains("File too large") && stderr.contains("writing log file"),
        "stderr names no log error: {stderr}"
    );
    assert!(
        stderr.contains("log write failed") && stderr.contains("commanding released"),
        "stderr does not say the helm was released: {stderr}"
    );

    // The simulator's side, after a while without the executive.
    std::thread::sleep(Duration::from_millis(1500));
    signal(sim.pid(), "INT");
    assert!(sim.wait_for(Duration::from_secs(20)).success());
    let (messages, _) = read_log(&logs);
    // Mission time minus simulation time; the failure in simulation time.
    let offset = sim_offset(&messages);
    let full_sim = lab_utc_at(epoch, SCALE, full_unix) - offset;
    let truth = truth_modes(&vehicles[0].truth);
    let commanded: Vec<f64> = truth
        .iter()
        .filter(|(_, m)| m == "M")
        .map(|(t, _)| *t)
        .collect();
    let first = *commanded.first().expect("never commanded");
    let last = *commanded.last().expect("never commanded");
    let last_omp = last - 5.0;
    eprintln!(
        "commanded {first:.1}..{last:.1} s (last $OMP about {last_omp:.1}), log full at {full_sim:.1} s"
    );
    assert!(full_sim - first > 20.0, "failed before commanding for long");
    // The last $OMP is estimated from the override's lapse 5 s later (low by at most the 0.05 s
    // simulation step); the link re-sends an unchanged command every 2.5 s. Measured over three
    // runs: 1.0 to 1.1 simulation seconds before the file was full. A command after the failure
    // would be later than it by more than 0.25 s (10 ms of wall time at scale 40) only if the
    // release took that long; it takes microseconds.
    assert!(
        last_omp <= full_sim + 0.25,
        "an $OMP {:.1} s after the log failed",
        last_omp - full_sim
    );
    let end = truth.last().expect("rows").0;
    assert!(
        end - last > 30.0,
        "the truth ends {:.1} s after the override",
        end - last
    );
}

/// `lab_utc` at a given Unix time.
fn lab_utc_at(epoch: f64, scale: f64, unix: f64) -> f64 {
    epoch + (unix - epoch) * scale
}

/// The log directory removed mid-run (it once went on commanding 9 s, exited 0 and reported
/// messages in a file that no longer existed): the next flush finds the file unlinked, the helm
/// is released and the run exits 1 naming the file.
#[test]
fn a_log_deleted_mid_run_releases_the_helm_and_exits_non_zero() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_sim, _vehicles, path) = lab_mission(dir.path());
    let logs = dir.path().join("logs");
    let mut child = Command::new(BIN)
        .arg("run")
        .arg(&path)
        .args(["--vehicle", "0", "--time-scale", &SCALE.to_string()])
        .args(["--duration", "600", "--log-dir"])
        .arg(&logs)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn circum run");
    let reader = stderr_reader(&mut child);
    let mut run = Proc(child);
    let started = Instant::now();
    while mcap_in(&logs).is_none() {
        assert!(started.elapsed() < Duration::from_secs(20), "no log");
        std::thread::sleep(Duration::from_millis(10));
    }
    // 3 wall s: 120 mission s, commanding well under way.
    std::thread::sleep(Duration::from_secs(3));
    std::fs::remove_dir_all(&logs).expect("remove the log directory");
    let removed = Instant::now();
    let status = run.wait_for(Duration::from_secs(20));
    let stderr = reader.join().expect("stderr reader");
    eprintln!(
        "exit {:.2} s after the removal: {status:?}",
        removed.elapsed().as_secs_f64()
    );
    assert_eq!(status.code(), Some(1), "stderr: {stderr}");
    // A flush every second at most (flush_interval_s), then the 200 ms drain of the link.
    assert!(removed.elapsed() < Duration::from_secs(3), "{stderr}");
    assert!(
        stderr.contains("was deleted while it was written"),
        "stderr names no deletion: {stderr}"
    );
    assert!(
        stderr.contains("commanding released"),
        "stderr does not say the helm was released: {stderr}"
    );
}
