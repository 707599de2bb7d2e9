//! The shell on tokio's paused time against a frontseat on 127.0.0.1 that floods it: the events
//! the frontseat client had to drop (its channel to the shell full) are counted on
//! `/link/counters` (link "frontseat", key "dropped_events") and in the run's report.

use std::sync::Arc;

use executive::{ExecutiveConfig, RunOptions, TokioClock};
use mission::config::MissionConfig;
use tokio::io::{AsyncReadExt, AsyncWriteExt};

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");

/// Lines the frontseat writes at once, each an event for the shell (and its parsed `$ACK` one
/// more), into a channel of 16.
const BURST: usize = 4000;

#[tokio::test(start_paused = true)]
async fn events_the_frontseat_client_dropped_are_counted_on_link_counters() {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let address = listener.local_addr().expect("address");
    let frontseat = tokio::spawn(async move {
        let (mut socket, _) = listener.accept().await.expect("accept");
        let burst = "$ACK,8,0,0*5D\r\n".repeat(BURST);
        socket.write_all(burst.as_bytes()).await.expect("burst");
        // Read (and drop) the polls until the executive hangs up at its end.
        let mut buf = [0u8; 4096];
        while let Ok(n) = socket.read(&mut buf).await {
            if n == 0 {
                break;
            }
        }
    });
    let text = LAB.replace(
        "frontseat = { transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }, link = { \
         remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" } }",
        &format!(
            "frontseat = {{ transport = {{ kind = \"tcp\", address = \"{address}\" }}, \
             link = {{ remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" }}, \
             event_capacity = 16 }}"
        ),
    );
    assert_ne!(text, LAB, "the frontseat's address was not replaced");
    let mission = MissionConfig::from_toml_str(&text).expect("lab config");
    let exec = ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    let dir = tempfile::tempdir().expect("tempdir");
    let options = RunOptions {
        vehicle: 0,
        time_scale: 1.0,
        duration: Some(25.0),
        log_dir: Some(dir.path().to_path_buf()),
        config_text: text.clone(),
        clock: Arc::new(TokioClock::starting_at(1.8e9, 1.0)),
        run_id: "flood".into(),
        start_mission: None,
        live: None,
        datagrams: executive::run::Datagrams::Udp,
    };
    let report = executive::run(&mission, &exec, options, std::future::pending())
        .await
        .expect("run");
    frontseat.await.expect("frontseat task");
    let dropped = report.frontseat_events_dropped;
    assert!(
        dropped > 0,
        "nothing dropped from a burst of {BURST} into 16"
    );

    let path = report.log.files.last().expect("a log file");
    let (_, messages, read) = telemetry::read::read_all(path).expect("read log");
    assert!(read.complete, "{read:?}");
    let counts: Vec<serde_json::Value> = messages
        .iter()
        .filter(|m| &*m.topic == "/link/counters")
        .filter_map(|m| m.decode::<serde_json::Value>().ok())
        .filter(|v| v["link"] == "frontseat")
        .map(|v| v["counts"].clone())
        .collect();
    let last = counts.last().expect("no frontseat /link/counters");
    assert_eq!(
        last["dropped_events"].as_u64(),
        Some(dropped),
        "the last record holds the client's count: {counts:?}"
    );
    // Every line the shell did not get is among the dropped (each line is two events). Measured
    // over three runs (deterministic on paused time): 8 lines reached the core, 7984 dropped.
    let lines = last["lines"].as_u64().expect("lines");
    eprintln!("burst {BURST}: {lines} lines reached the core, {dropped} events dropped");
    assert!(
        lines + dropped >= BURST as u64 && dropped <= 2 * BURST as u64 + 16,
        "{lines} lines and {dropped} dropped of {BURST}"
    );
    // The drops are said once as an event, with the count.
    let said: Vec<f64> = messages
        .iter()
        .filter(|m| &*m.topic == "/events")
        .map(|m| m.decode::<telemetry::LogEvent>().expect("an event"))
        .filter(|e| e.kind == "events_dropped")
        .filter_map(|e| e.number("total"))
        .collect();
    // Said with the running total, which ends at the count /link/counters gives.
    assert_eq!(said.last(), Some(&(dropped as f64)), "{said:?}");
}
