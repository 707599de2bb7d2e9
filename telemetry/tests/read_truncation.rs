//! A log cut off at any byte (a power loss) reads up to its last whole chunk without panicking,
//! a longer prefix never gives fewer messages, and what was lost is reported exactly.
//! Corrupt chunks are skipped and reported; the rest of the file is still read.

use telemetry::read::{LogMessage, LogReader, ReadError, SkipReason};
use telemetry::testing::*;
use telemetry::write::{LogCompression, LogConfig};

struct Fixture {
    bytes: Vec<u8>,
    messages: Vec<LogMessage>,
    /// (start offset, end offset, last log time) of every chunk.
    chunks: Vec<(u64, u64, u64)>,
}

fn fixture(compression: LogCompression) -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        chunk_bytes: 1024,
        ..config(dir.path(), compression)
    };
    let (summary, _) = write_log(cfg, "auv1", 300, 0.01);
    let bytes = std::fs::read(&summary.files[0]).unwrap();
    let index = mcap::Summary::read(&bytes).unwrap().unwrap();
    let chunks = index
        .chunk_indexes
        .iter()
        .map(|c| {
            (
                c.chunk_start_offset,
                c.chunk_start_offset + c.chunk_length,
                c.message_end_time,
            )
        })
        .collect();
    let messages = read_prefix(&bytes, bytes.len()).0;
    assert_eq!(messages.len(), 300);
    Fixture {
        bytes,
        messages,
        chunks,
    }
}

fn read_prefix(bytes: &[u8], cut: usize) -> (Vec<LogMessage>, telemetry::read::ReadReport) {
    let mut reader = LogReader::new(format!("cut at {cut}"), &bytes[..cut])
        .unwrap_or_else(|e| panic!("cut at {cut}: {e}"));
    let mut out = Vec::new();
    while let Some(m) = reader.next_message().unwrap() {
        out.push(m);
    }
    (out, reader.report().clone())
}

fn every_cut_of_the_last_chunks(compression: LogCompression) {
    let f = fixture(compression);
    assert!(f.chunks.len() > 30, "{} chunks", f.chunks.len());
    let from = f.chunks[f.chunks.len() - 3].0 as usize;
    // The summary starts right after the DataEnd record.
    let summary_start = mcap::read::footer(&f.bytes).unwrap().summary_start as usize;
    // Every byte of the last three chunks, their indexes and DataEnd; in the summary (which
    // holds no messages) every 13th byte and the last 64.
    let cuts = (from..=summary_start)
        .chain((summary_start..f.bytes.len()).step_by(13))
        .chain(f.bytes.len() - 64..=f.bytes.len());
    let mut previous = 0;
    for cut in cuts {
        let (got, report) = read_prefix(&f.bytes, cut);
        // Exactly the messages of the chunks wholly inside the prefix.
        let last_time = f
            .chunks
            .iter()
            .filter(|c| c.1 as usize <= cut)
            .map(|c| c.2)
            .max()
            .unwrap();
        let expected = f
            .messages
            .iter()
            .filter(|m| m.log_time <= last_time)
            .count();
        assert_eq!(got.len(), expected, "cut at {cut}");
        assert!(
            got.len() >= previous,
            "cut at {cut}: fewer messages than a shorter prefix"
        );
        previous = got.len();
        assert_eq!(got[..], f.messages[..got.len()], "cut at {cut}");
        // The report says where reading stopped and how much was left.
        assert_eq!(report.bytes_read, cut as u64);
        assert_eq!(report.messages, got.len() as u64);
        if cut == f.bytes.len() {
            assert!(report.complete && report.is_clean(), "{report}");
        } else {
            assert!(!report.complete, "cut at {cut}");
            assert!(report.skipped.len() <= 1, "cut at {cut}: {report}");
            let lost: u64 = report.skipped.iter().map(|s| s.bytes).sum();
            assert_eq!(
                report.good_bytes + lost,
                cut as u64,
                "cut at {cut}: {report}"
            );
            for s in &report.skipped {
                assert_eq!(s.offset, report.good_bytes);
                assert_eq!(s.reason, SkipReason::Truncated, "cut at {cut}: {report}");
                assert_eq!(s.records, 1);
            }
            assert_eq!(report.data_end_seen, cut >= summary_start, "cut at {cut}");
            assert!(report.to_string().contains("not closed cleanly"));
        }
    }
    assert_eq!(previous, 300);
}

#[test]
fn every_cut_of_the_last_chunks_zstd() {
    every_cut_of_the_last_chunks(LogCompression::Zstd);
}

#[test]
fn every_cut_of_the_last_chunks_lz4() {
    every_cut_of_the_last_chunks(LogCompression::Lz4);
}

#[test]
fn every_cut_of_the_last_chunks_uncompressed() {
    every_cut_of_the_last_chunks(LogCompression::None);
}

#[test]
fn cuts_in_the_file_head_give_an_error_or_nothing_never_a_panic() {
    let f = fixture(LogCompression::Zstd);
    let first_chunk = f.chunks[0].0 as usize;
    let mut opened = false;
    for cut in 0..first_chunk {
        match LogReader::new("head", &f.bytes[..cut]) {
            Ok(mut r) => {
                opened = true;
                assert!(r.next_message().unwrap().is_none());
                let info = r.info();
                // The config is the last thing before the first chunk.
                assert!(info.config_toml.is_none() || cut == first_chunk);
            }
            Err(ReadError::NotMcap { .. }) => {
                assert!(
                    !opened,
                    "cut at {cut}: a longer head failed after a shorter one opened"
                )
            }
            Err(e) => panic!("cut at {cut}: {e}"),
        }
    }
    assert!(opened);
    // With the whole head, the run info is all there.
    let r = LogReader::new("head", &f.bytes[..first_chunk]).unwrap();
    assert_eq!(r.info().config_toml.as_deref(), Some(CONFIG_TOML));
    assert_eq!(r.info().origin, Some(ORIGIN));
}

fn corrupt_chunk(
    compression: LogCompression,
    which: usize,
) -> (Fixture, telemetry::read::ReadReport, Vec<LogMessage>) {
    let mut f = fixture(compression);
    let (start, end, _) = f.chunks[which];
    let mid = ((start + end) / 2) as usize;
    f.bytes[mid] ^= 0x5a;
    let mut reader = LogReader::new("corrupt", &f.bytes[..]).unwrap();
    let mut got = Vec::new();
    while let Some(m) = reader.next_message().unwrap() {
        got.push(m);
    }
    let report = reader.report().clone();
    (f, report, got)
}

#[test]
fn a_corrupt_chunk_is_skipped_and_the_rest_read() {
    for compression in [
        LogCompression::Zstd,
        LogCompression::Lz4,
        LogCompression::None,
    ] {
        let which = 30;
        let (f, report, got) = corrupt_chunk(compression, which);
        let (start, end, last) = f.chunks[which];
        let first = f.chunks[which - 1].2;
        let lost: Vec<_> = f
            .messages
            .iter()
            .filter(|m| m.log_time > first && m.log_time <= last)
            .collect();
        assert!(!lost.is_empty());
        assert_eq!(got.len(), 300 - lost.len(), "{report}");
        assert!(got.iter().all(|m| m.log_time <= first || m.log_time > last));
        assert_eq!(report.skipped.len(), 1, "{report}");
        let s = &report.skipped[0];
        assert_eq!((s.offset, s.offset + s.bytes), (start, end));
        assert!(matches!(s.reason, SkipReason::BadChunk(_)), "{report}");
        assert!(report.complete);
        assert!(!report.is_clean());
        assert!(
            report.to_string().contains(&format!("at offset {start}")),
            "{report}"
        );
    }
}

#[test]
fn losing_the_chunk_that_defines_the_channels_is_reported() {
    let (f, report, got) = corrupt_chunk(LogCompression::Zstd, 0);
    assert_eq!(report.skipped.len(), 1);
    let in_first = f
        .messages
        .iter()
        .filter(|m| m.log_time <= f.chunks[0].2)
        .count() as u64;
    // The first chunk holds the first record and its channel; later records on that channel
    // cannot be attributed, and are counted.
    assert!(report.unknown_channel_messages > 0, "{report}");
    assert_eq!(
        got.len() as u64 + report.unknown_channel_messages + in_first,
        300,
        "{report}"
    );
}
