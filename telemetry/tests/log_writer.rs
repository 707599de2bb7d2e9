//! The writer's files, read with the mcap crate's own readers: fully indexed when finished,
//! chunks closed by age and size, rotation by size, and the errors it gives.

use telemetry::testing::{self, run_info, CONFIG_TOML, ORIGIN};
use telemetry::write::*;
use telemetry::*;

/// The control state logged at `t`, with values that show in the JSON.
fn control(t: f64) -> ControlState {
    ControlState {
        rho: Some(0.5),
        beta: Some(-0.125),
        v: 1.5,
        omega: 0.075,
        compute_us: 12.0,
        ..testing::control(t, MissionState::Circumnavigate, Some(1))
    }
}

fn config(dir: &std::path::Path) -> LogConfig {
    testing::config(dir, LogConfig::default().compression)
}

#[test]
fn finished_file_is_fully_indexed_for_the_mcap_crate() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = LogWriter::create(config(dir.path()), run_info("auv1")).unwrap();
    // 10 s at 20 Hz: control records and a fix each period, an event every second.
    let mut n = 0u64;
    for k in 0..200 {
        let t = 100.0 + k as f64 * 0.05;
        w.write_now(t, &control(t)).unwrap();
        w.write(t, t - 0.2, &LocationFix::new(t - 0.2, 41.5, -70.25, 0.0))
            .unwrap();
        n += 2;
        if k % 20 == 0 {
            w.write_now(t, &LogEvent::new(t, LogLevel::Info, "test", "tick", "tick"))
                .unwrap();
            n += 1;
        }
        w.maybe_flush(t).unwrap();
    }
    let summary = w.finish().unwrap();
    assert_eq!(summary.messages, n);
    assert_eq!(summary.per_topic["/control"], 200);
    assert_eq!(summary.per_topic["/gps/fix"], 200);
    assert_eq!(summary.per_topic["/events"], 10);
    let path = &summary.files[0];
    assert!(path.ends_with("auv1_20261213T141500Z.mcap"));

    let bytes = std::fs::read(path).unwrap();
    let index = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = index.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, n);
    assert_eq!(stats.channel_count, 3);
    assert_eq!(stats.schema_count, 3);
    assert_eq!(stats.message_start_time, 100_000_000_000);
    assert_eq!(stats.message_end_time, 109_950_000_000);
    assert_eq!(stats.attachment_count, 1);
    assert_eq!(stats.metadata_count, 1);
    // Chunks are closed every 0.5 s of log time: 10 s gives 20 of them, each spanning <= 0.5 s.
    assert_eq!(index.chunk_indexes.len(), 20);
    for c in &index.chunk_indexes {
        assert!(c.message_end_time - c.message_start_time <= 500_000_001);
        assert_eq!(c.compression, "lz4");
    }
    let mut topics: Vec<(String, String, String, String)> = index
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (
                c.topic.clone(),
                c.message_encoding.clone(),
                s.name.clone(),
                s.encoding.clone(),
            )
        })
        .collect();
    topics.sort();
    let j = |a: &str, b: &str| {
        (
            a.to_string(),
            "json".to_string(),
            b.to_string(),
            "jsonschema".to_string(),
        )
    };
    assert_eq!(
        topics,
        vec![
            j("/control", "circum.ControlState"),
            j("/events", "foxglove.Log"),
            j("/gps/fix", "foxglove.LocationFix"),
        ]
    );
    // The schema stored is the one generated from the type.
    let fix_schema = index
        .schemas
        .values()
        .find(|s| s.name == "foxglove.LocationFix")
        .unwrap();
    let stored: serde_json::Value = serde_json::from_slice(&fix_schema.data).unwrap();
    assert_eq!(stored, LocationFix::schema_json());

    let md = mcap::read::metadata(&bytes, &index.metadata_indexes[0]).unwrap();
    assert_eq!(md.name, "circum");
    assert_eq!(md.metadata["vehicle"], "auv1");
    assert_eq!(md.metadata["start_utc"], "2026-12-13T14:15:00Z");
    let stored = |key: &str| md.metadata[key].parse::<f64>().unwrap();
    assert_eq!(stored("origin_lat_deg"), ORIGIN.lat_deg);
    assert_eq!(stored("origin_lon_deg"), ORIGIN.lon_deg);
    assert_eq!(stored("origin_alt_m"), ORIGIN.alt_m);
    assert_eq!(md.metadata["part"], "0");
    let att = mcap::read::attachment(&bytes, &index.attachment_indexes[0]).unwrap();
    assert_eq!(att.name, "mission.toml");
    assert_eq!(&*att.data, CONFIG_TOML.as_bytes());

    // The crate's own message stream reads every message, in order, with our JSON.
    let messages: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(messages.len() as u64, n);
    assert!(messages.windows(2).all(|m| m[0].log_time <= m[1].log_time));
    let first: ControlState = serde_json::from_slice(&messages[0].data).unwrap();
    assert_eq!(first, control(100.0));
    let fix = messages
        .iter()
        .find(|m| m.channel.topic == "/gps/fix")
        .unwrap();
    assert_eq!(fix.publish_time, 99_800_000_000);
    assert_eq!(fix.sequence, 1);
}

#[test]
fn chunks_close_at_their_size_limit() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        chunk_bytes: 4096,
        compression: LogCompression::None,
        ..config(dir.path())
    };
    let mut w = LogWriter::create(cfg, run_info("auv1")).unwrap();
    // All at one time: only the size closes chunks.
    for _ in 0..1000 {
        w.write_now(5.0, &control(5.0)).unwrap();
    }
    let summary = w.finish().unwrap();
    let bytes = std::fs::read(&summary.files[0]).unwrap();
    let index = mcap::Summary::read(&bytes).unwrap().unwrap();
    let record = 9 + 22 + serde_json::to_vec(&control(5.0)).unwrap().len() as u64;
    // A chunk closes at the record that takes it to 4096 bytes or past.
    let expected = 1000u64.div_ceil(4096u64.div_ceil(record));
    let got = index.chunk_indexes.len() as u64;
    // The first chunk also carries the schema and channel, so it closes a little early.
    assert!(
        got == expected || got == expected + 1,
        "{got} chunks, about {expected} expected"
    );
    for c in &index.chunk_indexes {
        assert!(
            c.uncompressed_size <= 4096 + record + 2048,
            "chunk of {}",
            c.uncompressed_size
        );
    }
}

#[test]
fn rotation_by_size_makes_parts_each_complete() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = LogConfig {
        max_file_bytes: 20_000,
        chunk_bytes: 2048,
        compression: LogCompression::None,
        ..config(dir.path())
    };
    let mut w = LogWriter::create(cfg, run_info("auv2")).unwrap();
    for k in 0..1000 {
        let t = k as f64 * 0.1;
        w.write_now(t, &control(t)).unwrap();
    }
    let summary = w.finish().unwrap();
    assert!(summary.files.len() >= 4, "{} files", summary.files.len());
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names[0], "auv2_20261213T141500Z.mcap");
    assert_eq!(names[1], "auv2_20261213T141500Z_001.mcap");
    assert_eq!(names.len(), summary.files.len());

    let mut total = 0;
    let mut last_time = 0;
    for (part, path) in summary.files.iter().enumerate() {
        let bytes = std::fs::read(path).unwrap();
        // Each part stays near its limit: it is cut at the first chunk boundary past it.
        assert!(
            bytes.len() < 20_000 + 2048 + 4096,
            "part {part} is {} bytes",
            bytes.len()
        );
        let index = mcap::Summary::read(&bytes).unwrap().unwrap();
        let md = mcap::read::metadata(&bytes, &index.metadata_indexes[0]).unwrap();
        assert_eq!(md.metadata["part"], part.to_string());
        assert_eq!(md.metadata["vehicle"], "auv2");
        assert_eq!(index.attachment_indexes.len(), 1);
        let messages: Vec<_> = mcap::MessageStream::new(&bytes)
            .unwrap()
            .collect::<Result<_, _>>()
            .unwrap();
        assert_eq!(
            index.stats.as_ref().unwrap().message_count,
            messages.len() as u64
        );
        // Parts follow each other in time, without gaps or overlap.
        assert!(messages[0].log_time > last_time || part == 0);
        last_time = messages.last().unwrap().log_time;
        total += messages.len();
    }
    assert_eq!(total, 1000);
    assert_eq!(last_time, 99_900_000_000);
}

#[test]
fn bad_inputs_give_errors_that_name_them() {
    let dir = tempfile::tempdir().unwrap();
    let err = LogWriter::create(config(dir.path()), run_info("auv/1"))
        .err()
        .unwrap();
    assert!(
        matches!(err, LogError::BadVehicleId(ref id) if id == "auv/1"),
        "{err}"
    );
    let cfg = LogConfig {
        flush_interval_s: 0.0,
        ..config(dir.path())
    };
    let err = LogWriter::create(cfg, run_info("auv1")).err().unwrap();
    assert!(err.to_string().contains("flush_interval_s = 0"), "{err}");

    let mut w = LogWriter::create(config(dir.path()), run_info("auv1")).unwrap();
    let err = w.write_now(-1.0, &control(0.0)).unwrap_err();
    assert!(matches!(err, LogError::BadTime { t } if t == -1.0), "{err}");
    assert!(matches!(
        w.write(1.0, f64::NAN, &control(0.0)),
        Err(LogError::BadTime { .. })
    ));
    // A second run in the same second must not overwrite the first: it gets its own name.
    let second = LogWriter::create(config(dir.path()), run_info("auv1")).unwrap();
    let (first_path, second_path) = (w.files()[0].clone(), second.files()[0].clone());
    assert_ne!(first_path, second_path);
    assert!(
        second_path.to_string_lossy().ends_with("-1.mcap"),
        "{second_path:?}"
    );
    second.finish().unwrap();
    // A reservation dropped unused leaves no stub behind.
    let run = run_info("auv1");
    let reserved = LogWriter::reserve(&config(dir.path()), &run.vehicle, run.start).unwrap();
    let stub = reserved.path().to_path_buf();
    assert!(stub.exists());
    drop(reserved);
    assert!(!stub.exists());
    w.write_now(1.0, &control(1.0)).unwrap();
    assert_eq!(w.finish().unwrap().messages, 1);
}

#[test]
fn log_config_reads_from_toml_and_refuses_unknown_keys() {
    let cfg: LogConfig = toml::from_str(
        "dir = \"/var/log/circum\"\nflush_interval_s = 0.25\ncompression = \"lz4\"\n",
    )
    .unwrap();
    assert_eq!(cfg.dir, std::path::PathBuf::from("/var/log/circum"));
    assert_eq!(cfg.flush_interval_s, 0.25);
    assert_eq!(cfg.compression, LogCompression::Lz4);
    assert_eq!(cfg.chunk_bytes, LogConfig::default().chunk_bytes);
    let err = toml::from_str::<LogConfig>("flush_interval = 1.0\n").unwrap_err();
    assert!(err.to_string().contains("flush_interval"), "{err}");
}

#[test]
fn the_writer_can_move_into_a_logger_task() {
    fn assert_send<T: Send + 'static>() {}
    assert_send::<LogWriter>();
    assert_send::<LogError>();
}

/// A log file deleted under the writer (its directory removed mid-run) is an error at the next
/// flush, naming the file, not writes into an unlinked file that the run then reports as kept.
#[test]
fn a_file_deleted_while_written_fails_the_next_flush() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = LogWriter::create(config(dir.path()), run_info("auv1")).unwrap();
    w.write_now(100.0, &control(100.0)).unwrap();
    w.flush().unwrap();
    let path = w.current_path().unwrap().to_path_buf();
    std::fs::remove_file(&path).unwrap();
    w.write_now(100.05, &control(100.05)).unwrap();
    let err = w.flush().unwrap_err();
    assert!(
        matches!(&err, LogError::Deleted { path: p } if *p == path),
        "{err}"
    );
    assert!(
        err.to_string().contains("was deleted while it was written"),
        "{err}"
    );
}
