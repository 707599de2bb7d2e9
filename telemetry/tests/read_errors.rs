//! Files that are not circum logs give clear typed errors, never a panic.

use std::io::Cursor;

use telemetry::read::{LogReader, MergedReader, ReadError};

#[test]
fn a_text_file_is_not_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mcap");
    std::fs::write(&path, "lat,lon\n41.5,-70.6\n").unwrap();
    let err = LogReader::open(&path).err().unwrap();
    assert!(matches!(err, ReadError::NotMcap { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("notes.mcap") && text.contains("magic"),
        "{text}"
    );
}

#[test]
fn empty_and_short_files_are_not_mcap() {
    for len in [0usize, 3, 8, 12] {
        let mut bytes = b"\x89MCAP0\r\n".to_vec();
        bytes.resize(len.max(8), 0);
        bytes.truncate(len);
        let err = LogReader::new("short", Cursor::new(bytes)).err().unwrap();
        assert!(
            matches!(err, ReadError::NotMcap { .. }),
            "{len} bytes: {err}"
        );
    }
}

#[test]
fn magic_then_garbage_is_not_mcap() {
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    // A "record" of opcode 0x05 (message) where the header should be.
    bytes.extend_from_slice(&[0x05, 4, 0, 0, 0, 0, 0, 0, 0, 1, 2, 3, 4]);
    let err = LogReader::new("garbage", Cursor::new(bytes)).err().unwrap();
    assert!(
        matches!(err, ReadError::NotMcap { ref detail, .. } if detail.contains("0x05")),
        "{err}"
    );
    // A length that claims exabytes.
    let mut bytes = b"\x89MCAP0\r\n".to_vec();
    bytes.extend_from_slice(&[0x01, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]);
    let err = LogReader::new("huge", Cursor::new(bytes)).err().unwrap();
    assert!(matches!(err, ReadError::NotMcap { .. }), "{err}");
}

fn foreign_mcap(profile: &str) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut w = mcap::WriteOptions::new()
            .profile(profile)
            .create(Cursor::new(&mut out))
            .unwrap();
        let schema = w
            .add_schema("std_msgs/String", "ros2msg", b"string data")
            .unwrap();
        let ch = w
            .add_channel(schema, "/chatter", "cdr", &Default::default())
            .unwrap();
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 1,
                log_time: 1,
                publish_time: 1,
            },
            b"\x00\x01\x00\x00\x05\x00\x00\x00hello",
        )
        .unwrap();
        w.finish().unwrap();
    }
    out
}

#[test]
fn an_mcap_file_from_elsewhere_is_foreign() {
    for profile in ["ros2", ""] {
        let err = LogReader::new("bag.mcap", Cursor::new(foreign_mcap(profile)))
            .err()
            .unwrap();
        match &err {
            ReadError::Foreign {
                profile: p,
                library,
                ..
            } => {
                assert_eq!(p, profile);
                assert!(library.starts_with("mcap-rust"), "{library}");
            }
            other => panic!("{other}"),
        }
        assert!(err.to_string().contains("not a circum log"), "{err}");
    }
}

#[test]
fn a_missing_file_names_its_path() {
    let err = MergedReader::open(&["/nonexistent/auv1.mcap"])
        .err()
        .unwrap();
    assert!(
        matches!(err, ReadError::Open { ref path, .. } if path == "/nonexistent/auv1.mcap"),
        "{err}"
    );
}
