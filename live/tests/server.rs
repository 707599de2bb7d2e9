//! The live server with a real WebSocket client on loopback: the handshake, the advertisements
//! (same schema name and bytes as the MCAP log), the bytes of each message, the derived topics,
//! clients coming and going, and a client that stops reading (its slow-client episode counted).

mod support;

use std::time::{Duration, Instant};

use live::scene::SceneConfig;
use live::status::LinkSource;
use live::{LiveConfig, LiveOptions, LiveServer};
use support::Client;
use telemetry::{ControlState, PoseInFrame, Record, TargetPoint, TargetSet, Telemetry};
use tracing_subscriber::layer::SubscriberExt;

const WITHIN: Duration = Duration::from_secs(10);

fn options(config: LiveConfig) -> LiveOptions {
    LiveOptions {
        config,
        name: "circum test".into(),
        scene: SceneConfig {
            radius: 8.0,
            ..SceneConfig::default()
        },
        origin: Some(estimation::geodesy::Geodetic::new(40.3378, -74.6336, 0.0)),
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
        gamma: Some(0.0),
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

fn unlimited() -> LiveConfig {
    let mut config = LiveConfig::new("127.0.0.1:0".parse().unwrap());
    config.default_rate_hz = 1000.0;
    config
        .rate_hz
        .insert("/control".into(), live::config::RateSetting::Hz(1000.0));
    config
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_sees_the_logged_schemas_and_bytes_and_the_derived_topics() {
    let server = LiveServer::start(options(unlimited())).await.unwrap();
    let tx = server.tx();
    let mut client = Client::connect(server.address()).await;
    tx.publish(
        Some(1),
        0.0,
        Telemetry::TargetSet(TargetSet::new(
            0.0,
            telemetry::TargetOrigin::Config,
            [TargetPoint {
                x: 0.0,
                y: 0.0,
                theta: 0.0,
                v: 0.0,
                omega: 0.0,
            }],
        )),
    );
    tx.publish(
        Some(1),
        0.5,
        Telemetry::PoseInFrame(PoseInFrame::enu(0.5, 8.0, 0.0, 1.57)),
    );
    tx.publish(Some(1), 0.5, control(0.5));
    // No vehicle's (the station's own): the bare topic, as the layout's station log reads it.
    tx.publish(
        None,
        0.5,
        Telemetry::LogEvent(telemetry::LogEvent::new(
            0.5,
            telemetry::LogLevel::Warning,
            "station",
            "vehicle_silent",
            "vehicle 2 not heard from",
        )),
    );
    assert!(
        client
            .wait_for_topics(
                &[
                    "/auv1/control",
                    "/scene",
                    "/auv1/status",
                    "/auv1/location",
                    "/events"
                ],
                WITHIN
            )
            .await,
        "advertised: {:?}",
        client.channels.keys().collect::<Vec<_>>()
    );
    let info = client.server_info.clone().expect("serverInfo");
    assert_eq!(info["name"], "circum test");
    let control_channel = &client.channels["/auv1/control"];
    assert_eq!(control_channel.encoding, "json");
    assert_eq!(control_channel.schema_name, ControlState::SCHEMA_NAME);
    assert_eq!(control_channel.schema_encoding, "jsonschema");
    // The very bytes the MCAP writer stores as the schema.
    assert_eq!(
        control_channel.schema,
        ControlState::schema_json().to_string()
    );
    assert_eq!(
        client.channels["/scene"].schema_name,
        "foxglove.SceneUpdate"
    );
    assert_eq!(
        client.channels["/auv1/location"].schema_name,
        "foxglove.LocationFix"
    );

    client.subscribe("/auv1/control").await;
    client.subscribe("/scene").await;
    // Subscriptions take effect asynchronously: publish until frames come.
    let mut sent = Vec::new();
    let mut got = Vec::new();
    let started = Instant::now();
    let mut t = 1.0;
    while started.elapsed() < WITHIN
        && !(got
            .iter()
            .any(|(topic, _): &(String, support::Frame)| topic == "/scene")
            && got
                .iter()
                .filter(|(topic, _)| topic == "/auv1/control")
                .count()
                >= 3)
    {
        let record = control(t);
        sent.push((
            t,
            serde_json::to_vec(match &record {
                Telemetry::ControlState(c) => c,
                _ => unreachable!(),
            })
            .unwrap(),
        ));
        tx.publish(Some(1), t, record);
        t += 0.5;
        got.extend(client.collect(50, Duration::from_millis(200)).await);
    }
    let controls: Vec<_> = got
        .iter()
        .filter(|(topic, _)| topic == "/auv1/control")
        .collect();
    assert!(controls.len() >= 3, "{} control frames", controls.len());
    for (_, frame) in &controls {
        let (t, bytes) = sent
            .iter()
            .find(|(t, _)| telemetry::secs_to_ns(*t) == frame.log_time_ns)
            .expect("a frame at a published time");
        assert_eq!(&frame.payload, bytes, "t = {t}");
    }
    let (_, scene) = got.iter().find(|(topic, _)| topic == "/scene").unwrap();
    let scene: telemetry::live::SceneUpdate = serde_json::from_slice(&scene.payload).unwrap();
    assert!(scene.entities.iter().any(|e| e.id == "vehicle/1"));
    assert_eq!((tx.counts().connects, tx.counts().clients), (1, 1));
    drop(client);
    let deadline = Instant::now() + WITHIN;
    while tx.counts().disconnects == 0 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let counts = server.stop().await;
    assert_eq!(counts.queue_full, 0);
    assert!(counts.published > 0);
    assert_eq!(
        (counts.connects, counts.disconnects, counts.clients),
        (1, 1, 0),
        "{counts:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_rate_limit_decimates_and_counts() {
    let mut config = LiveConfig::new("127.0.0.1:0".parse().unwrap());
    config
        .rate_hz
        .insert("/control".into(), live::config::RateSetting::Hz(2.0));
    let server = LiveServer::start(options(config)).await.unwrap();
    let tx = server.tx();
    for i in 0..200 {
        tx.publish(Some(1), f64::from(i) * 0.01, control(f64::from(i) * 0.01));
    }
    // Let the task drain the queue.
    let deadline = Instant::now() + WITHIN;
    while tx.counts().limited < 190 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let counts = server.stop().await;
    assert_eq!(counts.queued, 200);
    assert!(counts.limited >= 190, "{counts:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn publishing_never_waits_for_a_stalled_client_and_a_full_queue_is_counted() {
    // The SDK tells of a full client backlog only through tracing: count it (once per binary).
    let _ = tracing::subscriber::set_global_default(
        tracing_subscriber::registry().with(live::slow_client_layer()),
    );
    let mut config = unlimited();
    config.queue = 64;
    config.client_backlog = 16;
    // Events unthrottled: 16 MB/s of them fill the client's socket buffers within seconds. The
    // burst lets all of the 20 000 below through: at 1000 Hz alone a loop faster than 20 s (a
    // quiet machine's took 0.28 s) passed only a few hundred, which the queue held (flaky).
    config.rate_hz.insert(
        "/events".into(),
        live::config::RateSetting::Rate(live::limit::Rate::burst(1000.0, 20_000)),
    );
    let server = LiveServer::start(options(config)).await.unwrap();
    let tx = server.tx();
    let mut stalled = Client::connect(server.address()).await;
    tx.publish(Some(1), 0.0, control(0.0));
    tx.publish(
        Some(1),
        0.0,
        Telemetry::LogEvent(telemetry::LogEvent::new(
            0.0,
            telemetry::LogLevel::Info,
            "test",
            "test",
            "first",
        )),
    );
    assert!(
        stalled
            .wait_for_topics(&["/auv1/control", "/auv1/events"], WITHIN)
            .await
    );
    stalled.subscribe("/auv1/control").await;
    stalled.subscribe("/auv1/events").await;
    // From here on the client reads nothing. A burst far beyond the queue must not block.
    let before = tx.counts();
    let big = "x".repeat(16 * 1024);
    let started = Instant::now();
    let mut accepted = 0u64;
    for i in 0..20_000u32 {
        let t = f64::from(i) * 0.001;
        // Big events: the stalled client's socket and backlog fill at once.
        let record = Telemetry::LogEvent(telemetry::LogEvent::new(
            t,
            telemetry::LogLevel::Info,
            "test",
            "test",
            big.clone(),
        ));
        if tx.publish(Some(1), t, record) {
            accepted += 1;
        }
    }
    let took = started.elapsed();
    assert!(
        took < Duration::from_secs(5),
        "20 000 publishes took {took:?}"
    );
    let counts = tx.counts();
    assert_eq!(counts.queued - before.queued, accepted);
    assert!(counts.queue_full > 0, "{counts:?}");
    assert_eq!(counts.queued - before.queued + counts.queue_full, 20_000);

    // Keep the stalled client's socket and then its backlog of 16 full until the SDK says so
    // (it drops the oldest, and warns at most once per 30 s per process).
    let deadline = Instant::now() + WITHIN;
    let mut t = 100.0;
    while tx.counts().slow_client_episodes == Some(0) && Instant::now() < deadline {
        for _ in 0..10 {
            let event =
                telemetry::LogEvent::new(t, telemetry::LogLevel::Info, "test", "test", big.clone());
            tx.publish(Some(1), t, Telemetry::LogEvent(event));
            t += 0.001;
        }
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    let counts = server.stop().await;
    assert!(counts.published > 0, "{counts:?}");
    assert_eq!(counts.connects, 1, "{counts:?}");
    assert!(
        counts.slow_client_episodes >= Some(1),
        "the SDK's full backlog was not counted: {counts:?}"
    );
    let record = counts.record();
    assert_eq!(record.link, "live");
    assert_eq!(
        record.counts.get("slow_client_episodes").copied(),
        counts.slow_client_episodes
    );
    drop(stalled);
}
