//! The live view under a flood of idle connections and a descriptor limit (issue 28, item 13).

use std::time::Duration;

use crate::common::live_demo::{live_counts, runtime, Demo, WITHIN};
use crate::support::Client;

/// With `ulimit -n 128` about 129 idle connections once killed the view's listener for the rest
/// of the run, with nothing said (issue 28). The front door relays at most what the limit leaves
/// ((128 - 64) / 3 = 21 clients) and closes the rest at once, counted, so the flood never takes
/// the descriptors the logs and the frontseat need, and a client that comes after it is served.
/// (With the door's bound at 256 the view survived too, its failed accepts retried, but the
/// process ran out of descriptors and nothing was refused: this test failed, "refused 0".)
#[test]
fn a_flood_of_idle_connections_under_a_descriptor_limit_leaves_the_view_open() {
    const FLOOD: usize = 300;
    let dir = tempfile::tempdir().unwrap();
    let mut demo = Demo::start_limited(&dir.path().join("flood"), 128, &["--duration", "600"]);
    let address = demo.live_address();
    let idle: Vec<std::net::TcpStream> = (0..FLOOD)
        .filter_map(|_| std::net::TcpStream::connect_timeout(&address, Duration::from_secs(1)).ok())
        .collect();
    assert!(
        idle.len() > 129,
        "only {} of {FLOOD} connections made",
        idle.len()
    );
    std::thread::sleep(Duration::from_millis(500));
    drop(idle);
    runtime().block_on(async {
        let mut client = Client::connect(address).await;
        assert!(
            client.wait_for_topics(&["/scene"], WITHIN).await,
            "no /scene advertised after the flood"
        );
    });
    let lines = demo.finish();
    let counts = live_counts(&lines);
    // Connected: the one client above; the flood's are relayed but never upgraded.
    assert!(counts.connected >= 1, "connected {}", counts.connected);
    let refused = counts.refused.expect("refused counted");
    assert!(refused > 100, "refused {refused} of {FLOOD}");
}
