//! Stats over damaged input: truncated logs still give stats (never fewer samples for a longer
//! prefix), a non-MCAP file and a foreign MCAP file give clean errors.

mod stats_support;

use std::collections::BTreeMap;
use std::f64::consts::FRAC_PI_2;

use replay::stats::{stats_from_logs, StatsError, StatsOptions};
use stats_support::*;

#[test]
fn truncated_copies_give_stats_and_longer_prefixes_never_give_fewer_samples() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_toml(8.0, FRAC_PI_2);
    // small chunks so the cut falls in many different chunks
    let log = CircleRun {
        vehicle: "iver-1",
        order: 0,
        radius: 6.5,
        phi0: 0.0,
        w: 0.08,
        seconds: 120,
        leader: None,
    }
    .write(dir.path(), &config, 2048, fix_at);
    let bytes = std::fs::read(&log).unwrap();
    let full = stats_from_logs(&[&log], &[], StatsOptions::default(), false).unwrap();
    let full_count = full.tests[0].1.rho.count;
    assert_eq!(full_count, 120);

    let cut = dir.path().join("cut.mcap");
    let mut last = 0;
    let mut seen_partial = false;
    // every 11th byte over the last 8 kB (the last several chunks and the summary), then a few early cuts
    let start = bytes.len().saturating_sub(8_000);
    let mut offsets: Vec<usize> = (start..=bytes.len()).step_by(11).collect();
    offsets.push(bytes.len());
    for len in offsets {
        std::fs::write(&cut, &bytes[..len]).unwrap();
        let found = stats_from_logs(&[&cut], &[], StatsOptions::default(), false)
            .unwrap_or_else(|e| panic!("prefix of {len} bytes: {e}"));
        let s = &found.tests[0].1;
        assert!(
            s.rho.count >= last,
            "prefix {len}: {} samples after {last}",
            s.rho.count
        );
        last = s.rho.count;
        if !found.reports[0].is_clean() {
            seen_partial = true;
            // what is there is still exact
            if s.rho.count > 0 {
                assert!((s.rho.mean().unwrap() - 1.5).abs() < 1e-6);
            }
        }
    }
    assert!(seen_partial, "some cut must have lost data");
    assert_eq!(last, full_count);
}

#[test]
fn a_file_that_is_not_mcap_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("notes.mcap");
    std::fs::write(&path, "t,x,y\n0,1,2\n").unwrap();
    let err = stats_from_logs(&[&path], &[], StatsOptions::default(), false).unwrap_err();
    assert!(matches!(err, StatsError::Read(_)), "{err:?}");
    assert!(err.to_string().contains("not an MCAP file"), "{err}");
}

#[test]
fn an_mcap_file_from_elsewhere_is_a_clean_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ros.mcap");
    let file = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros1")
        .create(file)
        .unwrap();
    let channel = w
        .add_channel(0, "/chatter", "json", &BTreeMap::new())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 1,
            log_time: 1,
            publish_time: 1,
        },
        b"{\"data\":1}",
    )
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let err = stats_from_logs(&[&path], &[], StatsOptions::default(), false).unwrap_err();
    assert!(err.to_string().contains("not a circum log"), "{err}");
}
