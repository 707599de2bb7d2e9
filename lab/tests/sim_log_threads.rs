//! A simulation's logs are written by writer threads: whatever their count, each vehicle's file
//! holds the same records in the same order as with one thread, and the logs are whole.

use std::path::Path;
use std::time::{Duration, UNIX_EPOCH};

use lab::sim_log::{RunStamp, SimLog, SimLogOptions, DEFAULT_ORIGIN};
use mission::config::MissionConfig;
use mission::sim;
use telemetry::read::read_all;
use telemetry::write::LogCompression;

/// (topic, sequence, log time, publish time, JSON) of each message of each vehicle's log, in
/// vehicle order.
type Records = Vec<Vec<(String, u32, u64, u64, Vec<u8>)>>;

/// Simulates `name` for `seconds` and logs it into `dir` with `options`; every log's records.
fn simulate(name: &str, seconds: f64, dir: &Path, options: SimLogOptions) -> Records {
    let path = format!("{}/../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let mut config = MissionConfig::from_toml_str(&text).unwrap();
    config.duration = seconds;
    let facts = config.check().unwrap();
    let mut log = SimLog::create(
        dir,
        &config,
        &text,
        &facts.allocation,
        DEFAULT_ORIGIN,
        &stamp(),
        options,
    )
    .unwrap();
    log.targets(0.0, &facts.targets).unwrap();
    let mut sim = sim::Simulation::new(&config).unwrap();
    while !sim.is_done() {
        sim.step();
        log.step(sim.rows(), sim.targets().targets()).unwrap();
    }
    let files = log.finish().unwrap();
    assert_eq!(files.len(), config.n(), "one log per vehicle");
    files
        .iter()
        .map(|f| {
            let (_, messages, report) = read_all(f).unwrap();
            assert!(report.is_clean(), "{}: {report:?}", f.display());
            messages
                .into_iter()
                .map(|m| {
                    let topic = m.topic.to_string();
                    (topic, m.sequence, m.log_time, m.publish_time, m.data)
                })
                .collect()
        })
        .collect()
}

/// A fixed run id and start, so the files are named alike and hold the same run.
fn stamp() -> RunStamp {
    RunStamp {
        run_id: "test-run".into(),
        start: UNIX_EPOCH + Duration::from_secs(1_800_000_000),
    }
}

fn options(threads: usize, compression: LogCompression) -> SimLogOptions {
    SimLogOptions {
        threads,
        compression,
    }
}

#[test]
fn any_thread_count_writes_the_same_records_in_the_same_order() {
    // Two clusters (peers by cluster order) and a moving cloud (target sets during the run).
    for (name, seconds) in [
        ("fig3-two-clusters", 30.0),
        ("fig3-moving-distribution", 20.0),
    ] {
        let one = tempfile::tempdir().unwrap();
        let reference = simulate(name, seconds, one.path(), options(1, LogCompression::None));
        let steps = (seconds / 0.1) as usize;
        for log in &reference {
            // Six own records a step, at least one peer report, the first target set.
            assert!(log.len() > 7 * steps, "{name}: {} records", log.len());
            assert_eq!(log[0].0, "/targets", "{name}");
        }
        for threads in [2, 3, 64] {
            let many = tempfile::tempdir().unwrap();
            let compression = if threads == 3 {
                LogCompression::Lz4
            } else {
                LogCompression::None
            };
            let records = simulate(name, seconds, many.path(), options(threads, compression));
            assert!(
                records == reference,
                "{name}: {threads} threads wrote other records than one"
            );
        }
    }
}

#[test]
fn the_default_is_uncompressed_on_at_most_a_thread_per_vehicle() {
    let options = SimLogOptions::for_fleet(1);
    assert_eq!(options.threads, 1);
    assert_eq!(options.compression, LogCompression::None);
    assert!(SimLogOptions::for_fleet(1000).threads >= 1);
}

#[test]
fn a_run_dropped_before_its_end_leaves_whole_logs() {
    let dir = tempfile::tempdir().unwrap();
    let path = format!(
        "{}/../configs/fig2-ten-robots.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap();
    let config = MissionConfig::from_toml_str(&text).unwrap();
    let facts = config.check().unwrap();
    let mut log = SimLog::create(
        dir.path(),
        &config,
        &text,
        &facts.allocation,
        DEFAULT_ORIGIN,
        &stamp(),
        options(3, LogCompression::None),
    )
    .unwrap();
    let mut sim = sim::Simulation::new(&config).unwrap();
    for _ in 0..50 {
        sim.step();
        log.step(sim.rows(), sim.targets().targets()).unwrap();
    }
    // As when the CSV fails mid-run and the error unwinds past the log.
    drop(log);
    let logs: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    assert_eq!(logs.len(), 10);
    for f in logs {
        let (_, messages, report) = read_all(&f).unwrap();
        assert!(report.is_clean(), "{}: {report:?}", f.display());
        let control = messages.iter().filter(|m| &*m.topic == "/control").count();
        assert_eq!(control, 50, "{}", f.display());
    }
}
