//! The station on loopback at time scale 10: two fake vehicles report over the real fleet link
//! (one then falls silent, a third never reports), a fake vehicle's feed socket receives the
//! target sets (from the station file, or from a targets file rewritten mid-run); the station's
//! MCAP log, its report and the feed datagrams judge the result.

use std::net::UdpSocket;
use std::time::{Duration, Instant, SystemTime};

use drivers::fleet::{FleetKey, Receiver, Sender};
use executive::{FeedTargets, FleetReport};
use mission::agent::MissionState;
use mission::config::MissionConfig;
use station::{StationConfig, StationOptions};
use telemetry::read::read_all;

const SCALE: f64 = 10.0;
const FLEET_KEY_ENV: &str = "CIRCUM_STATION_TEST_FLEET_KEY";
const FEED_KEY_ENV: &str = "CIRCUM_STATION_TEST_FEED_KEY";
const FLEET_KEY: &str = "station-test-fleet-key-0123456789abcdef";
const FEED_KEY: &str = "station-test-feed-key-0123456789abcdef0";

/// The demo's mission with this test's keys: the fleet's, and the feed's (its own, at 20 s).
fn mission_text() -> String {
    let mut demo: toml::Table = toml::from_str(include_str!("../../configs/demo.toml")).unwrap();
    let exec = demo["executive"].as_table_mut().unwrap();
    exec["fleet"]["key_env"] = FLEET_KEY_ENV.into();
    let feed: toml::Table = toml::from_str(&format!(
        "bind = \"0.0.0.0:0\"\nrate_hz = 1.0\nkey_env = \"{FEED_KEY_ENV}\"\nmax_age_s = 20.0\n"
    ))
    .unwrap();
    exec.insert("target_feed".into(), feed.into());
    toml::to_string(&demo).unwrap()
}

fn report(id: u32, t: f64) -> FleetReport {
    FleetReport {
        id,
        t,
        x: f64::from(id) * 10.0,
        y: 5.0,
        yaw: 0.0,
        v: 0.5,
        omega: 0.0,
        cluster: Some(0),
        order: Some(id as usize),
        state: MissionState::Transit,
    }
}

#[test]
fn the_station_hears_the_fleet_warns_on_silence_sends_the_feed_and_logs_it_all() {
    std::env::set_var(FLEET_KEY_ENV, FLEET_KEY);
    std::env::set_var(FEED_KEY_ENV, FEED_KEY);
    let dir = tempfile::tempdir().unwrap();
    let mission_path = dir.path().join("mission.toml");
    std::fs::write(&mission_path, mission_text()).unwrap();
    let feed_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    feed_socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let station_text = format!(
        "mission = \"mission.toml\"\nid = 100\nsilent_after_s = 5.0\n[fleet]\nbind = \"127.0.0.1:0\"\n\
         [target_feed]\npeers = [\"{}\"]\nrate_hz = 1.0\ntargets = [{{ x = 45.0, y = 30.0 }}]\n\
         [live]\nbind = \"127.0.0.1:0\"\n[log]\ndir = \"{}\"\nsync = false\n",
        feed_socket.local_addr().unwrap(),
        dir.path().join("logs").display()
    );
    let station_path = dir.path().join("station.toml");
    std::fs::write(&station_path, &station_text).unwrap();
    let config = StationConfig::from_toml_str(&station_text).unwrap();
    let mission = MissionConfig::from_toml_str(
        &std::fs::read_to_string(config.mission_path(&station_path)).unwrap(),
    )
    .unwrap();

    let clock =
        executive::core::ScaledUtc::new(executive::core::clock::unix_s(SystemTime::now()), SCALE);
    // The station runs on the lab's simulated UTC; the test's schedule is in seconds from now.
    let utc_now = move || executive::core::Clock::now(&clock);
    let start = utc_now();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let (started_tx, started_rx) = tokio::sync::oneshot::channel();
    let options = StationOptions {
        clock: std::sync::Arc::new(clock),
        time_scale: SCALE,
        duration: Some(40.0),
        log_dir: None,
        config_text: station_text.clone(),
        targets_file: None,
        started: Some(started_tx),
    };
    let station = runtime.spawn(async move {
        station::run(&config, &mission, options, std::future::pending()).await
    });
    let started = runtime
        .block_on(async { tokio::time::timeout(Duration::from_secs(10), started_rx).await })
        .expect("the station did not start in time")
        .unwrap();
    assert!(started.live.is_some());

    // Vehicles 0 and 1 report every 0.5 mission s; 1 stops at 10 s; 2 never reports.
    let key = FleetKey::new(FLEET_KEY.as_bytes().to_vec()).unwrap();
    let socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut senders: Vec<Sender> = (0..2).map(|id| Sender::new(id, 1, &key)).collect();
    let feed_key = FleetKey::new(FEED_KEY.as_bytes().to_vec()).unwrap();
    let mut feed_rx = Receiver::new(0, &feed_key, 20.0);
    let mut feeds: Vec<FeedTargets> = Vec::new();
    let mut buffer = vec![0u8; 65_536];
    let mut sent = [0u64; 2];
    let wall_start = Instant::now();
    while utc_now() - start < 38.0 && wall_start.elapsed() < Duration::from_secs(20) {
        let now = utc_now();
        for (id, sender) in senders.iter_mut().enumerate() {
            if id == 1 && now - start > 10.0 {
                continue;
            }
            let bytes = sender.encode(now, &report(id as u32, now)).unwrap();
            socket.send_to(&bytes, started.fleet).unwrap();
            sent[id] += 1;
        }
        // Read any feed datagram (bounded by the socket's read timeout).
        if let Ok(len) = feed_socket.recv(&mut buffer) {
            if let Ok(a) = feed_rx.accept::<FeedTargets>(&buffer[..len], utc_now()) {
                feeds.push(a.datagram.payload);
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let report = runtime
        .block_on(async { tokio::time::timeout(Duration::from_secs(20), station).await })
        .expect("the station did not stop at its duration")
        .unwrap()
        .expect("the station failed");
    runtime.shutdown_timeout(Duration::from_secs(2));

    assert_eq!(
        report.reports.get(&0),
        Some(&sent[0]),
        "{:?}",
        report.reports
    );
    assert_eq!(report.reports.get(&1), Some(&sent[1]));
    assert_eq!(report.reports.get(&2), None);
    assert_eq!(report.fleet_counters.accepted, sent[0] + sent[1]);
    // Vehicle 2 from the start, vehicle 1 after it stopped; vehicle 0 never.
    assert_eq!(report.silence_warnings, 2);
    assert!(
        report.feeds_sent >= 10,
        "{} target sets sent",
        report.feeds_sent
    );
    assert!(!feeds.is_empty());
    assert!(feeds
        .iter()
        .all(|f| f.targets.len() == 1 && f.targets[0].x == 45.0 && f.targets[0].y == 30.0));
    let live = report.live.unwrap();
    assert_eq!(live.queue_full, 0);

    assert_eq!(report.log.files.len(), 1);
    let (_, messages, read) = read_all(&report.log.files[0]).unwrap();
    assert!(read.is_clean(), "{read}");
    let on = |topic: &str| {
        messages
            .iter()
            .filter(|m| &*m.topic == topic)
            .collect::<Vec<_>>()
    };
    assert_eq!(on("/fleet/rx").len() as u64, sent[0] + sent[1]);
    assert_eq!(on("/targets").len() as u64, report.feeds_sent);
    // The live view's counts, once, at the end; no counting layer here, so no episode count.
    let live_counters: Vec<telemetry::LinkCounters> = on("/link/counters")
        .iter()
        .map(|m| m.decode::<telemetry::LinkCounters>().unwrap())
        .filter(|c| c.link == "live")
        .collect();
    assert_eq!(live_counters.len(), 1, "{live_counters:?}");
    assert_eq!(live_counters[0].counts.get("connects"), Some(&0));
    assert!(!live_counters[0].counts.contains_key("slow_client_episodes"));
    let silent: Vec<f64> = on("/events")
        .iter()
        .map(|m| m.decode::<telemetry::LogEvent>().unwrap())
        .filter(|e| e.kind == "vehicle_silent")
        .filter_map(|e| e.number("id"))
        .collect();
    // Vehicles 1 and 2 went silent (2 never heard at all); vehicle 0 never did.
    assert!(silent.contains(&1.0) && silent.contains(&2.0), "{silent:?}");
    assert!(!silent.contains(&0.0), "{silent:?}");
}

/// `[target_feed] file`: the station re-reads the file before each send, so an operator's edit
/// mid-run changes what the vehicles are sent (and what the log says was sent).
#[test]
fn the_feed_from_a_file_follows_the_file_when_it_is_rewritten() {
    std::env::set_var(FLEET_KEY_ENV, FLEET_KEY);
    std::env::set_var(FEED_KEY_ENV, FEED_KEY);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("mission.toml"), mission_text()).unwrap();
    let targets_path = dir.path().join("targets.toml");
    let write_targets = |x: f64, y: f64| {
        // Whole or not at all: the station may read it at any moment.
        let partial = dir.path().join("targets.toml.partial");
        std::fs::write(
            &partial,
            format!("targets = [{{ x = {x:?}, y = {y:?} }}]\n"),
        )
        .unwrap();
        std::fs::rename(&partial, &targets_path).unwrap();
    };
    write_targets(45.0, 30.0);
    let feed_socket = UdpSocket::bind("127.0.0.1:0").unwrap();
    feed_socket
        .set_read_timeout(Some(Duration::from_millis(100)))
        .unwrap();
    let station_text = format!(
        "mission = \"mission.toml\"\n[fleet]\nbind = \"127.0.0.1:0\"\n\
         [target_feed]\npeers = [\"{}\"]\nrate_hz = 1.0\nfile = \"targets.toml\"\n\
         [log]\ndir = \"{}\"\nsync = false\n",
        feed_socket.local_addr().unwrap(),
        dir.path().join("logs").display()
    );
    let station_path = dir.path().join("station.toml");
    std::fs::write(&station_path, &station_text).unwrap();
    let config = StationConfig::from_toml_str(&station_text).unwrap();
    let targets_file = config.targets_path(&station_path);
    assert_eq!(targets_file.as_deref(), Some(targets_path.as_path()));
    let mission = MissionConfig::from_toml_str(&mission_text()).unwrap();

    let clock =
        executive::core::ScaledUtc::new(executive::core::clock::unix_s(SystemTime::now()), SCALE);
    let utc_now = move || executive::core::Clock::now(&clock);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .unwrap();
    let options = StationOptions {
        clock: std::sync::Arc::new(clock),
        time_scale: SCALE,
        // A set a mission second (0.1 s wall): 30 sets, the rewrite after the second.
        duration: Some(30.0),
        log_dir: None,
        config_text: station_text.clone(),
        targets_file,
        started: None,
    };
    let station = runtime.spawn(async move {
        station::run(&config, &mission, options, std::future::pending()).await
    });

    let feed_key = FleetKey::new(FEED_KEY.as_bytes().to_vec()).unwrap();
    let mut feed_rx = Receiver::new(0, &feed_key, 20.0);
    let mut received: Vec<[f64; 2]> = Vec::new();
    let mut buffer = vec![0u8; 65_536];
    let mut rewritten = false;
    let wall_start = Instant::now();
    let new_seen = |r: &[[f64; 2]]| r.iter().filter(|p| **p == [-20.0, 12.5]).count();
    while new_seen(&received) < 3 && wall_start.elapsed() < Duration::from_secs(20) {
        if let Ok(len) = feed_socket.recv(&mut buffer) {
            if let Ok(a) = feed_rx.accept::<FeedTargets>(&buffer[..len], utc_now()) {
                let t = &a.datagram.payload.targets;
                assert_eq!(t.len(), 1, "{t:?}");
                received.push([t[0].x, t[0].y]);
            }
        }
        if !rewritten && received.len() >= 2 {
            write_targets(-20.0, 12.5);
            rewritten = true;
        }
    }
    let report = runtime
        .block_on(async { tokio::time::timeout(Duration::from_secs(20), station).await })
        .expect("the station did not stop at its duration")
        .unwrap()
        .expect("the station failed");
    runtime.shutdown_timeout(Duration::from_secs(2));

    // The file's first set until the rewrite, the second from then on, never back.
    assert!(rewritten, "{received:?}");
    let first_new = received
        .iter()
        .position(|p| *p == [-20.0, 12.5])
        .unwrap_or_else(|| panic!("the rewritten set never came: {received:?}"));
    assert!(first_new >= 2, "{received:?}");
    assert!(
        received[..first_new].iter().all(|p| *p == [45.0, 30.0]),
        "{received:?}"
    );
    assert!(
        received[first_new..].iter().all(|p| *p == [-20.0, 12.5]),
        "{received:?}"
    );

    // The log says the same: the sets sent, in order, with no failed read between.
    let (_, messages, read) = read_all(&report.log.files[0]).unwrap();
    assert!(read.is_clean(), "{read}");
    let logged: Vec<[f64; 2]> = messages
        .iter()
        .filter(|m| &*m.topic == "/targets")
        .map(|m| {
            let set = m.decode::<telemetry::TargetSet>().unwrap();
            [set.targets[0].x, set.targets[0].y]
        })
        .collect();
    assert_eq!(logged.len() as u64, report.feeds_sent);
    let mut changes = logged.clone();
    changes.dedup();
    assert_eq!(changes, vec![[45.0, 30.0], [-20.0, 12.5]], "{logged:?}");
    let warnings: Vec<String> = messages
        .iter()
        .filter(|m| &*m.topic == "/events")
        .map(|m| m.decode::<telemetry::LogEvent>().unwrap())
        .filter(|e| e.kind.starts_with("feed_"))
        .map(|e| e.message)
        .collect();
    assert!(warnings.is_empty(), "{warnings:#?}");
}
