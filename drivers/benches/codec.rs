//! Decode throughput of the framing codec (lines per second) on a realistic frontseat stream.

use bytes::BytesMut;
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use drivers::codec::SentenceCodec;
use drivers::sentence::frame;
use std::hint::black_box;
use tokio_util::codec::Decoder;

/// One poll cycle as a UVC answers it, plus an ACK and an NMEA line.
fn cycle() -> Vec<String> {
    vec![
        frame("OSI,8080A0807F,M,3,43.1234567,-70.7654321,2.35,120.5,N,33.2,P12.0,-15.25,mission1.mis,600"),
        "$C82.8P-3.89R-2.63T20.3D3.2*78\r\n".to_string(),
        frame("OPI,87.5,512.0,35.2,15.10,-2.33,145,D,0"),
        "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W*6A\r\n".to_string(),
        "$ACK,10,0,0*64\r\n".to_string(),
    ]
}

fn decode(c: &mut Criterion) {
    let lines: Vec<String> = (0..200).flat_map(|_| cycle()).collect();
    let stream: Vec<u8> = lines.concat().into_bytes();
    let n = lines.len() as u64;
    let mut group = c.benchmark_group("decode");
    group.throughput(Throughput::Elements(n));
    group.bench_function("clean_stream_lines", |b| {
        b.iter(|| {
            let mut codec = SentenceCodec::new();
            let mut buf = BytesMut::from(&stream[..]);
            let mut count = 0u64;
            while let Some(item) = codec.decode(&mut buf).unwrap() {
                count += u64::from(item.result.is_ok());
            }
            assert_eq!(count, n);
            black_box(count)
        })
    });
    // the same stream with every fifth line's checksum broken and noise between lines
    let noisy: Vec<u8> = lines
        .iter()
        .enumerate()
        .flat_map(|(i, l)| {
            let mut l = l.clone().into_bytes();
            if i % 5 == 0 {
                let star = l.iter().rposition(|&b| b == b'*').unwrap();
                l[star + 1] = if l[star + 1] == b'0' { b'1' } else { b'0' };
            }
            l.extend_from_slice(b"\x00~");
            l
        })
        .collect();
    group.bench_function("noisy_stream_lines", |b| {
        b.iter(|| {
            let mut codec = SentenceCodec::new();
            let mut buf = BytesMut::from(&noisy[..]);
            while codec.decode(&mut buf).unwrap().is_some() {}
            black_box(codec.counters().sentences)
        })
    });
    group.finish();
}

criterion_group!(benches, decode);
criterion_main!(benches);
