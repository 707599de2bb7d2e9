//! Messages per second of `replay stats` (read, decode, align, recompute) over a log of over a
//! million messages, and the peak resident memory while it runs (VmHWM, reset before each run via
//! /proc/self/clear_refs), for a log and one four times smaller: memory must not grow with the log.
//! The logs are in the writer's default compression (lz4); one pass over the large log written in
//! zstd is timed beside it. With `CIRCUM_BENCH_LOG_DIR` set, the large log is written there and kept, so bench/run can time
//! `circum replay stats` and the Python baseline over the same file.

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use replay::stats::{stats_from_logs, StatsOptions};
use telemetry::testing;
use telemetry::write::{LogCompression, LogConfig, LogWriter};
use telemetry::*;

const CONFIG: &str = r#"duration = 40000.0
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
[[vehicles]]
id = 2
"#;

/// A vehicle circling for `seconds`: compass and frontseat rx at 10 Hz, control, command and peer
/// reports at 2 Hz, a fix and a target set at 1 Hz: 27 messages a second.
fn write_log(dir: &Path, seconds: usize, compression: LogCompression) -> (PathBuf, u64) {
    let origin = testing::ORIGIN;
    let frame = LocalFrame::new(Geodetic::new(origin.lat_deg, origin.lon_deg, 0.0)).unwrap();
    let cfg = LogConfig {
        max_file_bytes: u64::MAX / 2,
        ..testing::config(dir, compression)
    };
    let mut w = LogWriter::create(cfg, testing::run_info_with("iver-2", CONFIG)).unwrap();
    let circling = MissionState::Circumnavigate;
    for k in 0..seconds * 10 {
        let t = k as f64 * 0.1;
        let phi = -0.08 * t;
        let r = 7.0 + 0.5 * (0.01 * t).sin();
        let (x, y, yaw) = (r * phi.cos(), r * phi.sin(), phi - FRAC_PI_2);
        w.write(t, t, &testing::heading(t, yaw)).unwrap();
        w.write(
            t,
            t,
            &FrontseatSentence {
                direction: Direction::Rx,
                text: "$C123.4P0.1R0.2T20.5D0.0*3A".into(),
            },
        )
        .unwrap();
        if k % 5 == 0 {
            let control = ControlState {
                rho: Some(1.0),
                beta: Some(0.1),
                gamma: Some(1.5),
                e: Some(0.05),
                v: 0.56,
                omega: -0.08,
                compute_us: 3.0,
                ..testing::control(t, circling, Some(1))
            };
            w.write(t, t, &control).unwrap();
            let command = Command {
                t,
                kind: CommandKind::Omp,
                v: 0.56,
                omega: -0.08,
                omp: Some(ActuatorBytes {
                    yaw_top: 120,
                    yaw_bottom: 120,
                    pitch_left: 128,
                    pitch_right: 128,
                    motor: 150,
                }),
                oms: None,
                timeout_s: Some(2.0),
            };
            w.write(t, t, &command).unwrap();
            let (px, py) = (r * (phi + FRAC_PI_2).cos(), r * (phi + FRAC_PI_2).sin());
            let peer = PeerReport {
                v: 0.56,
                omega: -0.08,
                simulated: false,
                ..testing::peer(t, 1, px, py, 0)
            };
            w.write(t, t, &peer).unwrap();
        }
        if k % 10 == 0 {
            let g = frame.to_geodetic(&Enu { e: x, n: y, u: 0.0 });
            w.write(t + 0.3, t, &LocationFix::new(t, g.lat_deg, g.lon_deg, 0.0))
                .unwrap();
            w.write(t, t, &testing::targets_at_origin(t)).unwrap();
        }
    }
    let summary = w.finish().unwrap();
    (summary.files[0].clone(), summary.messages)
}

/// Peak resident set (kB) since the last reset.
fn vm_hwm_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn reset_hwm() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn bench_stats(c: &mut Criterion) {
    let dir = tempfile::tempdir().unwrap();
    let small_dir = dir.path().join("small");
    let large_dir = std::env::var_os("CIRCUM_BENCH_LOG_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| dir.path().join("large"));
    std::fs::create_dir_all(&small_dir).unwrap();
    std::fs::create_dir_all(&large_dir).unwrap();
    // the default compression (lz4), and the same large log in zstd beside it
    let default = LogConfig::default().compression;
    let (small, small_n) = write_log(&small_dir, 10_000, default);
    let (large, large_n) = write_log(&large_dir, 40_000, default);
    let zstd_dir = dir.path().join("zstd");
    std::fs::create_dir_all(&zstd_dir).unwrap();
    let (large_zstd, _) = write_log(&zstd_dir, 40_000, LogCompression::Zstd);
    assert!(large_n >= 1_000_000, "{large_n} messages");
    for (path, n, compression) in [
        (&small, small_n, default),
        (&large, large_n, default),
        (&large_zstd, large_n, LogCompression::Zstd),
    ] {
        let bytes = std::fs::metadata(path).unwrap().len();
        let reset = reset_hwm();
        let before = vm_hwm_kb().unwrap_or(0);
        let t0 = std::time::Instant::now();
        let found = stats_from_logs(&[path], &[], StatsOptions::default(), false).unwrap();
        let took = t0.elapsed().as_secs_f64();
        let after = vm_hwm_kb().unwrap_or(0);
        println!(
            "stats over {n} messages ({:.1} MB {compression:?}): {:.0} msg/s, {} samples, peak RSS {} kB (at start {} kB{})",
            bytes as f64 / 1e6,
            n as f64 / took,
            found.tests[0].1.rho.count,
            after,
            before,
            if reset { "" } else { ", VmHWM reset unavailable" }
        );
        // The line bench/run puts in its summary; the RSS before shows how much is the run's own.
        println!(
            "bench-figure: replay: stats peak RSS over a {:.2}M-message {compression:?} log | {:.1} MiB (process before the run: {:.1} MiB){}",
            n as f64 / 1e6,
            after as f64 / 1024.0,
            before as f64 / 1024.0,
            if reset {
                ""
            } else {
                " (VmHWM not reset: peak of the whole process)"
            }
        );
        if n == large_n {
            println!(
                "bench-figure: replay: stats, one pass over the {:.2}M-message {compression:?} log | {:.2} M msg/s ({:.1} MB)",
                n as f64 / 1e6,
                n as f64 / took / 1e6,
                bytes as f64 / 1e6
            );
        }
    }
    let mut group = c.benchmark_group("stats");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(60));
    group.throughput(Throughput::Elements(large_n));
    group.bench_function("stats_from_logs_1M", |b| {
        b.iter(|| stats_from_logs(&[&large], &[], StatsOptions::default(), false).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench_stats);
criterion_main!(benches);
