//! The live view end to end: `circum demo --live 127.0.0.1:0` with a real Foxglove WebSocket
//! client (tokio-tungstenite, Foxglove's v1 protocol; the SDK names it `foxglove.sdk.v1`, the
//! protocol once named `foxglove.websocket.v1`). The server's info and advertisements (topics,
//! schema names, the schema bytes the log stores), `/auv0/control` and `/scene` frames decoded and
//! `/auv0/control` byte for byte against vehicle 0's MCAP log at the same times; and clients that
//! stop reading do not cost the demo control periods, and are counted (connects, the SDK's
//! slow-client episodes) in the printed counts and each vehicle's log (a flood of idle
//! connections is in the hostile suite, `tests/hostile/live_flood.rs`). Loopback only, every
//! wait bounded.

mod common;
#[path = "../live/tests/support/mod.rs"]
mod support;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use common::live_demo::{live_counts, runtime, Demo, WITHIN};
use support::{Client, SUBPROTOCOL};
use telemetry::live::{SceneUpdate, VehicleStatus};
use telemetry::read::read_all;
use telemetry::{ControlState, LocationFix, Record};

/// `vehicle N: P control periods (O overruns), M messages logged to FILE` lines.
fn periods(lines: &[String]) -> BTreeMap<u32, (u64, u64, PathBuf)> {
    let mut out = BTreeMap::new();
    for line in lines {
        let Some(rest) = line.strip_prefix("vehicle ") else {
            continue;
        };
        let Some((id, rest)) = rest.split_once(": ") else {
            continue;
        };
        let Some((p, rest)) = rest.split_once(" control periods (") else {
            continue;
        };
        let (o, rest) = rest.split_once(" late, ").unwrap();
        let (_missed, rest) = rest.split_once(" missed)").unwrap();
        let file = rest.rsplit(" logged to ").next().unwrap();
        out.insert(
            id.parse().unwrap(),
            (p.parse().unwrap(), o.parse().unwrap(), PathBuf::from(file)),
        );
    }
    out
}

#[test]
fn a_client_sees_the_fleet_with_the_logs_schemas_and_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let mut demo = Demo::start(dir.path(), &["--duration", "160"]);
    let address = demo.live_address();
    let rt = runtime();
    let (client, frames) = rt.block_on(async {
        let mut client = Client::connect(address).await;
        let topics = ["/auv0/control", "/scene", "/auv0/status", "/auv0/location"];
        assert!(
            client.wait_for_topics(&topics, WITHIN).await,
            "advertised: {:?}",
            client.channels.keys().collect::<Vec<_>>()
        );
        client.subscribe("/auv0/control").await;
        client.subscribe("/scene").await;
        // Until the demo closes the connection, or enough of both.
        let frames = client.collect(400, Duration::from_secs(30)).await;
        (client, frames)
    });
    let lines = demo.finish();

    let info = client.server_info.as_ref().expect("serverInfo");
    assert_eq!(info["name"], "circum demo");
    for v in 0..3 {
        assert!(
            client.channels.contains_key(&format!("/auv{v}/control")),
            "auv{v}"
        );
    }
    let control = &client.channels["/auv0/control"];
    assert_eq!(control.schema_name, ControlState::SCHEMA_NAME);
    assert_eq!(control.schema_encoding, "jsonschema");
    assert_eq!(control.encoding, "json");
    assert_eq!(control.schema, ControlState::schema_json().to_string());
    assert_eq!(
        client.channels["/scene"].schema_name,
        SceneUpdate::SCHEMA_NAME
    );
    assert_eq!(
        client.channels["/auv0/status"].schema_name,
        VehicleStatus::SCHEMA_NAME
    );
    assert_eq!(
        client.channels["/auv0/location"].schema_name,
        LocationFix::SCHEMA_NAME
    );
    // Raw sentences are off unless asked for.
    assert!(!client.channels.contains_key("/auv0/frontseat/rx"));
    assert_eq!(SUBPROTOCOL, "foxglove.sdk.v1");

    let controls: Vec<_> = frames
        .iter()
        .filter(|(t, _)| t == "/auv0/control")
        .collect();
    let scenes: Vec<_> = frames.iter().filter(|(t, _)| t == "/scene").collect();
    assert!(
        controls.len() >= 5,
        "{} /auv0/control frames",
        controls.len()
    );
    assert!(!scenes.is_empty());
    let scene: SceneUpdate = serde_json::from_slice(&scenes.last().unwrap().1.payload).unwrap();
    for v in 0..3 {
        assert!(
            scene
                .entities
                .iter()
                .any(|e| e.id == format!("vehicle/{v}")),
            "{v}"
        );
    }

    // The same bytes as vehicle 0's log, at the same log times.
    let runs = periods(&lines);
    let (_, _, log) = &runs[&0];
    let (_, messages, report) = read_all(log).unwrap();
    assert!(report.is_clean(), "{report}");
    let logged: BTreeMap<u64, &[u8]> = messages
        .iter()
        .filter(|m| &*m.topic == "/control")
        .map(|m| (m.log_time, m.data.as_slice()))
        .collect();
    for (_, frame) in &controls {
        let bytes = logged
            .get(&frame.log_time_ns)
            .unwrap_or_else(|| panic!("no logged /control at {} ns", frame.log_time_ns));
        assert_eq!(*bytes, frame.payload.as_slice());
    }
}

#[test]
fn clients_that_stop_reading_do_not_cost_control_periods() {
    const MISSION_S: &str = "240";
    let dir = tempfile::tempdir().unwrap();
    let config = unthrottled_config(dir.path());
    let config = config.to_str().unwrap();
    let alone = Demo::start(
        &dir.path().join("alone"),
        &["--duration", MISSION_S, "--config", config],
    )
    .finish();

    let mut demo = Demo::start(
        &dir.path().join("stalled"),
        &[
            "--duration",
            MISSION_S,
            "--live-raw-sentences",
            "--config",
            config,
        ],
    );
    let address = demo.live_address();
    let rt = runtime();
    // Three clients with a tiny receive window subscribe to everything, then never read again.
    let stalled = rt.block_on(async {
        let mut clients = Vec::new();
        for _ in 0..3 {
            let mut c = Client::connect_small_window(address, 4096).await;
            assert!(
                c.wait_for_topics(&["/auv0/control", "/auv0/frontseat/rx", "/scene"], WITHIN)
                    .await
            );
            c.subscribe_all().await;
            clients.push(c);
        }
        clients
    });
    let watched = demo.finish();
    drop(stalled);

    let (a, b) = (periods(&alone), periods(&watched));
    assert_eq!(a.len(), 3, "{alone:#?}");
    assert_eq!(b.len(), 3, "{watched:#?}");
    for (id, (p_alone, o_alone, _)) in &a {
        let (p_watched, o_watched, _) = &b[id];
        // A period every 0.5 mission s either way; a lost period would show as a shortfall.
        assert!(
            *p_watched as f64 >= *p_alone as f64 * 0.97,
            "vehicle {id}: {p_watched} periods with stalled clients, {p_alone} without"
        );
        // Late periods (started > 1/4 period late) are scheduling jitter on a loaded machine:
        // measured 0-30 alone vs 9-28 watched of about 470 (3 runs, load 3-4), watched at most
        // 9 more for one vehicle; allow 5 % of the periods more.
        assert!(
            *o_watched <= o_alone + p_alone / 20,
            "vehicle {id}: late periods {o_watched} with stalled clients vs {o_alone} without"
        );
    }
    // The server counted the three clients. Since the live view serves through its front door
    // (a relay to the SDK's server for both subprotocol names), the stalled clients' backlog sits
    // first in the relay's two sockets' kernel buffers, so the SDK's own slow-client warning may
    // not come within this 6 s run (0 in the one run after the relay landed; 1 in each run before
    // it): the count is printed, not asserted; live/tests/server.rs checks the warning's count.
    let counts = live_counts(&watched);
    assert_eq!(counts.connected, 3, "{watched:#?}");
    let alone_counts = live_counts(&alone);
    assert_eq!(
        (alone_counts.connected, alone_counts.slow_episodes),
        (0, 0),
        "{alone:#?}"
    );
    // Each vehicle's log ends with the live view's counts (link "live") as they were then.
    for (id, (_, _, log)) in &b {
        let (_, messages, _) = read_all(log).unwrap();
        let last_live = messages
            .iter()
            .rev()
            .filter(|m| &*m.topic == "/link/counters")
            .filter_map(|m| m.decode::<telemetry::LinkCounters>().ok())
            .find(|c| c.link == "live")
            .unwrap_or_else(|| panic!("vehicle {id}: no live counters in its log"));
        assert_eq!(last_live.counts.get("connects"), Some(&3), "{last_live:?}");
        assert!(
            last_live.counts.contains_key("slow_client_episodes"),
            "{last_live:?}"
        );
    }
}

/// The demo's mission with a live view that passes most records at 1000 Hz a topic: about
/// 13 600 messages in this run, where the default limits pass about 1300 (measured), which a
/// stalled client's loopback socket takes whole (one took 3 MB before it blocked, with Linux's
/// default 4 MB send buffer). So the stalled clients' sockets fill, then their backlogs (256
/// messages), and the SDK drops their oldest messages.
fn unthrottled_config(dir: &Path) -> PathBuf {
    let text = format!(
        "{}\n[executive.live]\nbind = \"127.0.0.1:0\"\ndefault_rate_hz = 1000.0\n",
        include_str!("../configs/demo.toml")
    );
    let path = dir.join("demo-unthrottled.toml");
    std::fs::write(&path, text).unwrap();
    path
}
