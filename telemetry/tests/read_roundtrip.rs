//! A log with many messages across all topics reads back identical, with its run info; the
//! reader streams (memory does not follow the file size); merged logs come out in time order.

use std::collections::BTreeSet;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use telemetry::read::{read_all, LogReader, MergedReader};
use telemetry::testing::*;
use telemetry::write::{LogCompression, LogConfig, LogWriter};
use telemetry::{topic_table, Record, Telemetry};

fn roundtrip(compression: LogCompression) {
    let dir = tempfile::tempdir().unwrap();
    let (summary, written) = write_log(config(dir.path(), compression), "auv1", 3000, 0.01);
    assert_eq!(summary.files.len(), 1);
    assert_eq!(
        summary.files[0].file_name().unwrap().to_str().unwrap(),
        "auv1_20261213T141500Z.mcap"
    );
    assert_eq!(summary.messages, 3000);

    let (info, read, report) = read_all(&summary.files[0]).unwrap();
    assert!(report.is_clean() && report.complete, "{report}");
    assert_eq!(report.messages, 3000);
    assert_eq!(read.len(), written.len());
    for (w, r) in written.iter().zip(&read) {
        assert_eq!(&*r.topic, w.topic);
        assert_eq!(r.log_time, w.log_time);
        assert_eq!(r.publish_time, w.publish_time);
        assert_eq!(r.data, w.json, "bytes of a {} message", w.topic);
        assert_eq!(r.telemetry().unwrap(), w.record);
    }
    // Schema names follow the topics' record types.
    let table: BTreeSet<(String, String)> = topic_table()
        .into_iter()
        .map(|(t, s)| (t.to_string(), s.to_string()))
        .collect();
    let seen: BTreeSet<(String, String)> = read
        .iter()
        .map(|m| (m.topic.to_string(), m.schema_name.to_string()))
        .collect();
    assert_eq!(seen, table, "every topic of the table was written and read");

    assert_eq!(info.vehicle.as_deref(), Some("auv1"));
    assert_eq!(info.start_utc.as_deref(), Some("2026-12-13T14:15:00Z"));
    assert_eq!(info.start_unix_ns, Some(START_UNIX_S * 1_000_000_000));
    assert_eq!(info.part, Some(0));
    assert_eq!(info.origin, Some(ORIGIN));
    assert_eq!(info.config_toml.as_deref(), Some(CONFIG_TOML));
    assert_eq!(info.profile, "circum");
}

#[test]
fn log_reads_back_identical_zstd() {
    roundtrip(LogCompression::Zstd);
}

#[test]
fn log_reads_back_identical_lz4() {
    roundtrip(LogCompression::Lz4);
}

#[test]
fn log_reads_back_identical_uncompressed() {
    roundtrip(LogCompression::None);
}

#[test]
fn typed_decode_of_one_topic() {
    let dir = tempfile::tempdir().unwrap();
    let (summary, written) = write_log(config(dir.path(), LogCompression::Zstd), "auv1", 300, 0.1);
    let reader = LogReader::open(&summary.files[0]).unwrap();
    let mut controls = Vec::new();
    for m in reader {
        let m = m.unwrap();
        if &*m.topic == telemetry::ControlState::TOPICS[0] {
            controls.push(m.decode::<telemetry::ControlState>().unwrap());
        }
    }
    let expected: Vec<_> = written
        .iter()
        .filter_map(|w| match &w.record {
            Telemetry::ControlState(c) => Some(c.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(expected.len(), 13, "300 records cycle through 23 types");
    assert_eq!(controls, expected);
}

/// A reader that counts how much of the source was taken.
struct Counting<'a> {
    bytes: &'a [u8],
    taken: Arc<AtomicU64>,
}

impl std::io::Read for Counting<'_> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.bytes.read(buf)?;
        self.taken.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

#[test]
fn reader_streams_instead_of_loading_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        chunk_bytes: 64 * 1024,
        ..config(dir.path(), LogCompression::None)
    };
    // 40 000 messages over 400 s: about 8 MB uncompressed.
    let (summary, _) = write_log(cfg, "auv1", 40_000, 0.01);
    let bytes = std::fs::read(&summary.files[0]).unwrap();
    assert!(bytes.len() > 6_000_000, "file is {} bytes", bytes.len());
    // End offset of each chunk (with its message indexes) by its time range, from the index.
    let index = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks: Vec<(u64, u64, u64)> = index
        .chunk_indexes
        .iter()
        .map(|c| {
            let end = c.chunk_start_offset + c.chunk_length + c.message_index_length;
            (c.message_start_time, c.message_end_time, end)
        })
        .collect();
    assert!(chunks.len() > 100, "{} chunks", chunks.len());
    let taken = Arc::new(AtomicU64::new(0));
    let mut reader = LogReader::new(
        "big",
        Counting {
            bytes: &bytes,
            taken: taken.clone(),
        },
    )
    .unwrap();
    // When a message is yielded, the reader has taken at most one read past the end of the
    // message's own chunk: it does not run ahead, whatever the file size.
    let mut count = 0u64;
    let mut max_ahead = 0i64;
    while let Some(m) = reader.next_message().unwrap() {
        count += 1;
        let &(_, _, chunk_end) = chunks
            .iter()
            .find(|(s, e, _)| *s <= m.log_time && m.log_time <= *e)
            .expect("message inside a chunk's time range");
        max_ahead = max_ahead.max(taken.load(Ordering::Relaxed) as i64 - chunk_end as i64);
    }
    assert_eq!(count, 40_000);
    assert_eq!(taken.load(Ordering::Relaxed), bytes.len() as u64);
    assert!(
        max_ahead <= 256 * 1024,
        "read {max_ahead} bytes past the chunk being yielded"
    );
}

#[test]
fn merge_orders_by_log_time_across_vehicles_with_shared_progress() {
    let dir = tempfile::tempdir().unwrap();
    // Vehicle a logs every 0.03 s, vehicle b every 0.02 s: their times interleave.
    let (sa, wa) = write_log(config(dir.path(), LogCompression::Zstd), "a", 500, 0.03);
    let (sb, wb) = write_log(config(dir.path(), LogCompression::Zstd), "b", 700, 0.02);
    let counter = Arc::new(AtomicU64::new(0));
    let readers = vec![
        LogReader::open(&sa.files[0])
            .unwrap()
            .with_progress(counter.clone()),
        LogReader::open(&sb.files[0])
            .unwrap()
            .with_progress(counter.clone()),
    ];
    let mut merged = MergedReader::new(readers).unwrap();
    let mut out = Vec::new();
    while let Some((i, m)) = merged.next_message().unwrap() {
        out.push((i, m));
    }
    assert_eq!(out.len(), 1200);
    assert!(out.windows(2).all(|w| w[0].1.log_time <= w[1].1.log_time));
    // Each source's messages keep their own order and are all there.
    let from_a: Vec<u64> = out
        .iter()
        .filter(|(i, _)| *i == 0)
        .map(|(_, m)| m.log_time)
        .collect();
    let from_b: Vec<u64> = out
        .iter()
        .filter(|(i, _)| *i == 1)
        .map(|(_, m)| m.log_time)
        .collect();
    assert_eq!(from_a, wa.iter().map(|w| w.log_time).collect::<Vec<_>>());
    assert_eq!(from_b, wb.iter().map(|w| w.log_time).collect::<Vec<_>>());
    // Equal times (t = 10.06 s, 10.12 s, ...) go to the log given first.
    for w in out.windows(2) {
        if w[0].1.log_time == w[1].1.log_time && w[0].0 != w[1].0 {
            assert_eq!((w[0].0, w[1].0), (0, 1));
        }
    }
    let total = std::fs::metadata(&sa.files[0]).unwrap().len()
        + std::fs::metadata(&sb.files[0]).unwrap().len();
    assert_eq!(counter.load(Ordering::Relaxed), total);
    assert_eq!(merged.bytes_read(), total);
    assert_eq!(merged.readers()[1].info().vehicle.as_deref(), Some("b"));
}

#[test]
fn rotated_parts_read_alone_and_merge_back_into_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        max_file_bytes: 30_000,
        chunk_bytes: 4096,
        ..config(dir.path(), LogCompression::Zstd)
    };
    let (summary, written) = write_log(cfg, "auv3", 2000, 0.01);
    assert!(summary.files.len() >= 3, "{} parts", summary.files.len());
    let mut total = 0;
    for (k, path) in summary.files.iter().enumerate() {
        let (info, messages, report) = read_all(path).unwrap();
        assert!(report.is_clean() && report.complete, "{report}");
        assert_eq!(info.part, Some(k as u32));
        assert_eq!(info.vehicle.as_deref(), Some("auv3"));
        assert_eq!(info.origin, Some(ORIGIN));
        assert_eq!(info.config_toml.as_deref(), Some(CONFIG_TOML));
        // Each part alone decodes: its schemas and channels are in it.
        for m in &messages {
            m.telemetry().unwrap();
        }
        total += messages.len();
    }
    assert_eq!(total, 2000);
    let mut merged = MergedReader::open(&summary.files).unwrap();
    let mut i = 0;
    while let Some((_, m)) = merged.next_message().unwrap() {
        assert_eq!(
            (m.log_time, &m.data),
            (written[i].log_time, &written[i].json)
        );
        i += 1;
    }
    assert_eq!(i, 2000);
}

#[test]
fn merge_interleaves_by_log_time_and_ties_go_to_the_log_given_first() {
    let dir = tempfile::tempdir().unwrap();
    let mut paths = Vec::new();
    for (vehicle, times) in [("a", [0.0, 2.0, 4.0]), ("b", [1.0, 2.0, 5.0])] {
        let sub = dir.path().join(vehicle);
        std::fs::create_dir_all(&sub).unwrap();
        let mut w =
            LogWriter::create(config(&sub, LogCompression::None), run_info(vehicle)).unwrap();
        for t in times {
            w.write(t, t, &heading(t, 0.0)).unwrap();
        }
        paths.push(finish_one(w));
    }
    let mut merged = MergedReader::open(&paths).unwrap();
    let mut order = Vec::new();
    while let Some((i, m)) = merged.next_message().unwrap() {
        order.push((i, m.log_time_s()));
    }
    assert_eq!(
        order,
        [(0, 0.0), (1, 1.0), (0, 2.0), (1, 2.0), (0, 4.0), (1, 5.0)]
    );
}

/// The borrowed path (`next_view`, what replay stats reads) gives the same messages in the same
/// order as the owned one, across logs of every compression merged.
#[test]
fn merged_views_match_merged_messages() {
    let dir = tempfile::tempdir().unwrap();
    let logs: Vec<_> = [
        ("z", LogCompression::Zstd, 0.03),
        ("l", LogCompression::Lz4, 0.02),
        ("n", LogCompression::None, 0.05),
    ]
    .into_iter()
    .map(|(name, c, dt)| write_log(config(dir.path(), c), name, 400, dt).0.files[0].clone())
    .collect();
    let mut owned = MergedReader::open(&logs).unwrap();
    let mut viewed = MergedReader::open(&logs).unwrap();
    let mut n = 0;
    while let Some((i, m)) = owned.next_message().unwrap() {
        let (j, v) = viewed
            .next_view()
            .unwrap()
            .expect("as many views as messages");
        assert_eq!((j, v.to_message()), (i, m));
        n += 1;
    }
    assert!(viewed.next_view().unwrap().is_none());
    assert_eq!(n, 1200);
}
