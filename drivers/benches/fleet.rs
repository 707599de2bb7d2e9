//! Cost of encoding and verifying one fleet datagram carrying a vehicle-report-sized payload.

use criterion::{criterion_group, criterion_main, Criterion};
use drivers::fleet::{FleetKey, Receiver, Sender};
use serde::{Deserialize, Serialize};
use std::hint::black_box;

/// About the size of a vehicle report (id, time, pose, v, omega, order index, state).
#[derive(Serialize, Deserialize)]
struct Report {
    id: u32,
    t: f64,
    x: f64,
    y: f64,
    theta: f64,
    v: f64,
    omega: f64,
    order: usize,
    state: String,
}

fn report(t: f64) -> Report {
    Report {
        id: 1,
        t,
        x: 123.456,
        y: -78.9,
        theta: 1.234,
        v: 1.5,
        omega: 0.05,
        order: 2,
        state: "Circumnavigate".into(),
    }
}

fn bench(c: &mut Criterion) {
    let key = FleetKey::new(vec![7u8; 32]).expect("32-byte key");
    let mut group = c.benchmark_group("fleet");
    {
        let mut sender = Sender::new(1, 1, &key);
        group.bench_function("encode", |b| {
            b.iter(|| {
                sender
                    .encode(black_box(10.0), black_box(&report(10.0)))
                    .expect("encodes")
            })
        });
    }
    {
        let mut sender = Sender::new(1, 1, &key);
        let mut receiver = Receiver::new(2, &key, 5.0);
        group.bench_function("encode_and_accept", |b| {
            b.iter(|| {
                let bytes = sender.encode(10.0, &report(10.0)).expect("encodes");
                receiver
                    .accept::<Report>(black_box(&bytes), 10.0)
                    .expect("accepted")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
