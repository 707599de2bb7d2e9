//! Both names of Foxglove's v1 WebSocket subprotocol, on loopback: one client offering only the
//! published spec's `foxglove.websocket.v1` and one offering only the SDK's `foxglove.sdk.v1`,
//! connected to one live view at once. Each is answered with the name it offered, subscribes to
//! `/scene`, a vehicle's `/control` and `/status`, and validates what arrives (JSON, the schema
//! the channel advertised, and for `/scene` Foxglove's published `SceneUpdate` too); the two see
//! the same channels and the same bytes at the same times. A name neither knows is refused. Every
//! wait is bounded in count and time.

mod support;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use live::scene::SceneConfig;
use live::status::LinkSource;
use live::{LiveConfig, LiveOptions, LiveServer, LiveTx};
use serde_json::Value;
use support::{Client, Frame, SUBPROTOCOL, SUBPROTOCOL_LEGACY};
use telemetry::{ControlState, PoseInFrame, Record, TargetPoint, TargetSet, Telemetry};

const WITHIN: Duration = Duration::from_secs(10);
const TOPICS: [&str; 3] = ["/scene", "/auv1/control", "/auv1/status"];

fn options() -> LiveOptions {
    let mut config = LiveConfig::new("127.0.0.1:0".parse().unwrap());
    config.default_rate_hz = 1000.0;
    config
        .rate_hz
        .insert("/control".into(), live::config::RateSetting::Hz(1000.0));
    LiveOptions {
        config,
        name: "circum subprotocols".into(),
        scene: SceneConfig {
            radius: 8.0,
            ..SceneConfig::default()
        },
        origin: None,
        link: LinkSource::Frontseat,
        vehicles: vec![1],
        clock: None,
    }
}

fn control(t: f64) -> Telemetry {
    Telemetry::ControlState(ControlState {
        t,
        state: telemetry::MissionState::Circumnavigate,
        target_index: Some(0),
        rho: Some(0.1 * t),
        beta: Some(0.0),
        gamma: Some(0.5),
        e: Some(0.0),
        e_next: None,
        cluster: Some(0),
        guard: None,
        v: 0.5,
        omega: 0.06,
        order_index: Some(0),
        compute_us: 3.0,
    })
}

/// A target and a pose, so the scene and the status row have something to show.
fn seed(tx: &LiveTx) {
    let target = TargetPoint {
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        v: 0.0,
        omega: 0.0,
    };
    tx.publish(
        Some(1),
        0.0,
        Telemetry::TargetSet(TargetSet::new(
            0.0,
            telemetry::TargetOrigin::Config,
            [target],
        )),
    );
    tx.publish(
        Some(1),
        0.5,
        Telemetry::PoseInFrame(PoseInFrame::enu(0.5, 8.0, 0.0, 1.57)),
    );
    tx.publish(Some(1), 0.5, control(0.5));
}

/// A client offering only `name`, answered with `name`, subscribed to [`TOPICS`].
async fn subscribed(server: &LiveServer, name: &str) -> Client {
    let (mut client, agreed) = Client::connect_offering(server.address(), name)
        .await
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(agreed.as_deref(), Some(name));
    let advertised = client.wait_for_topics(&TOPICS, WITHIN).await;
    assert!(advertised, "{name}: {:?}", client.channels.keys());
    for topic in TOPICS {
        client.subscribe(topic).await;
    }
    client
}

fn has_every_topic(frames: &[(String, Frame)]) -> bool {
    TOPICS
        .iter()
        .all(|t| frames.iter().any(|(topic, _)| topic == t))
}

/// Publishes control records until every client has frames on every topic: at most 200 rounds
/// and [`WITHIN`].
async fn frames_for(tx: &LiveTx, clients: &mut [Client]) -> Vec<Vec<(String, Frame)>> {
    let mut got = vec![Vec::new(); clients.len()];
    let started = Instant::now();
    let mut t = 1.0;
    for _ in 0..200 {
        if started.elapsed() > WITHIN || got.iter().all(|g| has_every_topic(g)) {
            break;
        }
        tx.publish(Some(1), t, control(t));
        t += 0.5;
        for (client, frames) in clients.iter_mut().zip(&mut got) {
            frames.extend(client.collect(50, Duration::from_millis(100)).await);
        }
    }
    got
}

fn foxglove_scene_schema() -> Value {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/foxglove/SceneUpdate.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_valid(schema: &Value, instance: &Value, what: &str) {
    let validator = jsonschema::validator_for(schema).unwrap();
    let errors: Vec<String> = validator
        .iter_errors(instance)
        .map(|e| format!("{e} at {}", e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "{what}: {errors:#?}");
}

/// Every frame is JSON valid against its channel's advertised schema (and `/scene` against
/// Foxglove's); every topic has frames.
fn check_frames(name: &str, client: &Client, frames: &[(String, Frame)]) {
    assert!(has_every_topic(frames), "{name}: {} frames", frames.len());
    let scene_schema = foxglove_scene_schema();
    for (topic, frame) in frames {
        let channel = &client.channels[topic];
        assert_eq!(
            (channel.encoding.as_str(), channel.schema_encoding.as_str()),
            ("json", "jsonschema")
        );
        let schema: Value = serde_json::from_str(&channel.schema).unwrap();
        let json: Value = serde_json::from_slice(&frame.payload)
            .unwrap_or_else(|e| panic!("{name} {topic}: not JSON: {e}"));
        assert_valid(&schema, &json, &format!("{name} {topic}"));
        if topic == "/scene" {
            assert_valid(&scene_schema, &json, &format!("{name} /scene vs Foxglove"));
        }
    }
    let control = &client.channels["/auv1/control"];
    assert_eq!(control.schema_name, ControlState::SCHEMA_NAME);
    assert_eq!(control.schema, ControlState::schema_json().to_string());
}

/// Topic -> (encoding, schema name, schema): what a client was told of the channels.
fn advertised(client: &Client) -> BTreeMap<String, (String, String, String)> {
    client
        .channels
        .values()
        .map(|c| {
            let what = (c.encoding.clone(), c.schema_name.clone(), c.schema.clone());
            (c.topic.clone(), what)
        })
        .collect()
}

/// `/auv1/control` payloads by log time.
fn controls(frames: &[(String, Frame)]) -> BTreeMap<u64, Vec<u8>> {
    frames
        .iter()
        .filter(|(topic, _)| topic == "/auv1/control")
        .map(|(_, f)| (f.log_time_ns, f.payload.clone()))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_of_either_name_alone_gets_the_same_channels_and_messages() {
    let server = LiveServer::start(options()).await.unwrap();
    let tx = server.tx();
    seed(&tx);
    let names = [SUBPROTOCOL_LEGACY, SUBPROTOCOL];
    assert_eq!(names, ["foxglove.websocket.v1", "foxglove.sdk.v1"]);
    let mut clients = Vec::new();
    for name in names {
        clients.push(subscribed(&server, name).await);
    }
    let got = frames_for(&tx, &mut clients).await;
    for ((name, client), frames) in names.iter().zip(&clients).zip(&got) {
        check_frames(name, client, frames);
    }
    assert_eq!(advertised(&clients[0]), advertised(&clients[1]));
    let (a, b) = (controls(&got[0]), controls(&got[1]));
    let both: Vec<&u64> = a.keys().filter(|t| b.contains_key(t)).collect();
    assert!(!both.is_empty(), "no control frame at a time both saw");
    for t in both {
        assert_eq!(a[t], b[t], "the control frame at {t} ns");
    }
    assert_eq!(tx.counts().connects, 2);
    drop(clients);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_name_neither_protocol_has_is_refused() {
    let server = LiveServer::start(options()).await.unwrap();
    for offer in ["foxglove.websocket.v2", "x.y, foxglove.websocket"] {
        let refused = Client::connect_offering(server.address(), offer).await;
        let why = refused
            .err()
            .unwrap_or_else(|| panic!("{offer} was accepted"));
        assert_eq!(why, "HTTP 400 Bad Request", "{offer}");
    }
    // Both names at once: the SDK's is chosen, as the SDK alone would.
    let offer = format!("{SUBPROTOCOL_LEGACY}, {SUBPROTOCOL}");
    let (_client, agreed) = Client::connect_offering(server.address(), &offer)
        .await
        .unwrap();
    assert_eq!(agreed.as_deref(), Some(SUBPROTOCOL));
    server.stop().await;
}
