//! Messages per second through the MCAP log writer (control records, 100 Hz log time, chunks
//! closed every 0.5 s), with and without compression and fsync.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};

use telemetry::testing;
use telemetry::write::{LogCompression, LogConfig, LogWriter};
use telemetry::{ControlState, MissionState};

const MESSAGES: u64 = 20_000;

fn control(t: f64) -> ControlState {
    ControlState {
        rho: Some(0.123456789),
        beta: Some(-0.0271828),
        gamma: Some(1.25),
        e: Some(0.01),
        v: 1.5,
        omega: 0.0754,
        order_index: Some(1),
        compute_us: 42.0,
        ..testing::control(t, MissionState::Circumnavigate, Some(1))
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
                        sync,
                        ..testing::config(dir.path(), compression)
                    };
                    let mut w = LogWriter::create(cfg, testing::run_info("bench")).unwrap();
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
