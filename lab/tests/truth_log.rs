//! The simulated frontseat's ground truth, logged as MCAP through the server's truth channel.

use lab::truth::TruthLog;
use telemetry::Truth;
use uvc_sim::{ServeOptions, Server, SimConfig};

#[tokio::test]
async fn every_truth_row_of_the_server_reaches_the_mcap_log() {
    let dir = tempfile::tempdir().unwrap();
    let config = SimConfig {
        time_scale: 40.0,
        ..SimConfig::default()
    };
    let mut log =
        TruthLog::create(dir.path(), &config, std::time::SystemTime::now(), 20.0).unwrap();
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
    let options = ServeOptions {
        port: Some(0),
        truth_tx: Some(tx),
        ..ServeOptions::default()
    };
    let server = Server::start(config, options).await.unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    server.shutdown().await.unwrap();
    let mut rows = 0u64;
    let mut last_t = 0.0;
    while let Ok(Some((index, row))) =
        tokio::time::timeout(std::time::Duration::from_secs(2), rx.recv()).await
    {
        assert_eq!(index, 0);
        assert!(row.state.t > last_t, "rows in time order");
        last_t = row.state.t;
        log.write(index, &row).unwrap();
        rows += 1;
    }
    // 0.3 s of wall time at 40x is 12 s of simulation: about 240 steps of 0.05 s.
    assert!(rows > 100, "only {rows} truth rows");
    let summary = log.finish().unwrap();
    assert_eq!(summary.len(), 1);
    assert_eq!(summary[0].messages, rows);
    let bytes = std::fs::read(&summary[0].files[0]).unwrap();
    let mut read = 0u64;
    let mut prev = 0.0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert_eq!(message.channel.topic, "/truth");
        let truth: Truth = serde_json::from_slice(&message.data).unwrap();
        assert_eq!(truth.vehicle, "auv1");
        assert!(truth.t > prev);
        prev = truth.t;
        read += 1;
    }
    assert_eq!(read, rows, "every row is in the file");
    assert!((prev - last_t).abs() < 1e-9);
}
