//! Messages per second through the MCAP log writer (control records, 100 Hz log time, chunks
//! closed every 0.5 s), with and without compression and fsync.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use std::time::{Duration, UNIX_EPOCH};

use telemetry::write::{GeoOrigin, LogCompression, LogConfig, LogWriter, RunInfo};
use telemetry::ControlState;

const MESSAGES: u64 = 20_000;

fn control(t: f64) -> ControlState {
    ControlState {
        t,
        state: "circumnavigate".into(),
        target_index: Some(0),
        rho: Some(0.123456789),
        beta: Some(-0.0271828),
        gamma: Some(1.25),
        e: Some(0.01),
        v: 1.5,
        omega: 0.0754,
        order_index: Some(1),
        compute_us: 42.0,
        e_next: None,
        cluster: None,
        guard: None,
    }
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("log_write");
    group.throughput(Throughput::Elements(MESSAGES));
    group.sample_size(10);
    let cases = [
        ("zstd", LogCompression::Zstd, false),
        ("lz4", LogCompression::Lz4, false),
        ("none", LogCompression::None, false),
        ("zstd_fsync", LogCompression::Zstd, true),
    ];
    for (name, compression, sync) in cases {
        group.bench_function(name, |b| {
            b.iter_batched(
                || tempfile::tempdir().unwrap(),
                |dir| {
                    let cfg = LogConfig {
                        dir: dir.path().to_path_buf(),
                        compression,
                        sync,
                        ..LogConfig::default()
                    };
                    let run = RunInfo {
                        vehicle: "bench".into(),
                        start: UNIX_EPOCH + Duration::from_secs(1_800_000_000),
                        config_toml: "[mission]\n".into(),
                        origin: GeoOrigin {
                            lat_deg: 41.5,
                            lon_deg: -70.6,
                            alt_m: 0.0,
                        },
                    };
                    let mut w = LogWriter::create(cfg, run).unwrap();
                    for k in 0..MESSAGES {
                        let t = k as f64 * 0.01;
                        w.write_now(t, &control(t)).unwrap();
                    }
                    w.finish().unwrap();
                    dir
                },
                BatchSize::PerIteration,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
