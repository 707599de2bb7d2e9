//! The live view end to end: `circum demo --live 127.0.0.1:0` with a real Foxglove WebSocket
//! client (tokio-tungstenite, Foxglove's v1 protocol; the SDK names it `foxglove.sdk.v1`, the
//! protocol once named `foxglove.websocket.v1`). The server's info and advertisements (topics,
//! schema names, the schema bytes the log stores), `/auv0/control` and `/scene` frames decoded and
//! `/auv0/control` byte for byte against vehicle 0's MCAP log at the same times; and clients that
//! stop reading do not cost the demo control periods, and are counted (connects, the SDK's
//! slow-client episodes) in the printed counts and each vehicle's log; a flood of idle
//! connections under a descriptor limit is turned away at the door and counted, and the view
//! stays open. Loopback only, every wait bounded.

#[path = "../live/tests/support/mod.rs"]
mod support;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use support::{Client, SUBPROTOCOL};
use telemetry::live::{SceneUpdate, VehicleStatus};
use telemetry::read::read_all;
use telemetry::{ControlState, LocationFix, Record};

const WITHIN: Duration = Duration::from_secs(20);

/// A running demo and its stdout lines.
struct Demo {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Demo {
    fn start(out: &Path, extra: &[&str]) -> Demo {
        let mut command = Command::new(env!("CARGO_BIN_EXE_circum"));
        command.arg("demo").arg("--out").arg(out);
        Demo::spawn(command, extra)
    }

    /// [`Demo::start`] under `ulimit -n descriptors`.
    fn start_limited(out: &Path, descriptors: u32, extra: &[&str]) -> Demo {
        let mut command = Command::new("sh");
        command
            .arg("-c")
            .arg(format!("ulimit -n {descriptors} && exec \"$0\" \"$@\""))
            .arg(env!("CARGO_BIN_EXE_circum"))
            .arg("demo")
            .arg("--out")
            .arg(out);
        Demo::spawn(command, extra)
    }

    fn spawn(mut command: Command, extra: &[&str]) -> Demo {
        let mut child = command
            .args(["--live", "127.0.0.1:0", "--time-scale", "40"])
            .args(extra)
            .env("RUST_LOG", "warn")
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("start circum demo");
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Demo {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// The live view's address from the demo's header.
    fn live_address(&mut self) -> SocketAddr {
        let deadline = Instant::now() + WITHIN;
        while Instant::now() < deadline {
            if let Ok(line) = self.lines.recv_timeout(Duration::from_millis(100)) {
                self.seen.push(line.clone());
                if let Some(a) = line.trim().strip_prefix("live view ws://") {
                    return a.parse().unwrap();
                }
            }
        }
        panic!("no live view address in {:#?}", self.seen);
    }

    /// Waits for the exit (at most 90 s) and returns every stdout line.
    fn finish(mut self) -> Vec<String> {
        let deadline = Instant::now() + Duration::from_secs(90);
        loop {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(line) => self.seen.push(line),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) if Instant::now() > deadline => {
                    let _ = self.child.kill();
                    panic!("the demo did not finish: {:#?}", self.seen);
                }
                Err(_) => {}
            }
        }
        let status = self.child.wait().unwrap();
        assert!(status.success(), "demo failed: {:#?}", self.seen);
        self.seen
    }
}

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

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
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

/// The numbers of the demo's `live view: published ... (connected N, ...) slow-client episodes E`.
struct LiveLine {
    connected: u64,
    slow_episodes: u64,
    /// `refused R`, printed only when not 0.
    refused: Option<u64>,
}

fn live_counts(lines: &[String]) -> LiveLine {
    let line = lines
        .iter()
        .find_map(|l| l.strip_prefix("live view: published "))
        .unwrap_or_else(|| panic!("no live view counts in {lines:#?}"));
    let after = |key: &str| -> u64 {
        let (_, rest) = line
            .split_once(key)
            .unwrap_or_else(|| panic!("{key} in {line}"));
        let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
        digits.parse().unwrap_or_else(|_| panic!("{key} in {line}"))
    };
    LiveLine {
        connected: after("(connected "),
        slow_episodes: after("slow-client episodes "),
        refused: line.contains("refused ").then(|| after("refused ")),
    }
}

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
