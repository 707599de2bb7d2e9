//! The shipped pair end to end, as a user starts it in two terminals: `circum demo` with
//! configs/demo.toml and `circum station` with configs/station.toml, both given one fleet key in
//! the environment, the station started as the demo prints it (its --time-scale and
//! --epoch-unix). The station hears all three vehicles, shows them in its live view (a real
//! Foxglove client sees each vehicle's status row), sends its target set, and every vehicle logs
//! that set as taken from the feed. The files' ports are moved to free loopback ports first (the
//! same files otherwise), so the test cannot meet another process on the shipped ones; that the
//! shipped files agree on them is `circum check`'s (station::check's tests). Every wait is
//! bounded.

#[path = "../live/tests/support/mod.rs"]
mod support;

mod common;

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::{topic, Proc, BIN};

const KEY_ENV: &str = "CIRCUM_DEMO_FLEET_KEY";
const KEY: &str = "station-demo-test-key-0123456789abcdef0123";
const WITHIN: Duration = Duration::from_secs(60);

/// `n` free loopback UDP ports (held together while picked).
fn free_ports(n: usize) -> Vec<SocketAddr> {
    let sockets: Vec<UdpSocket> = (0..n)
        .map(|_| UdpSocket::bind("127.0.0.1:0").unwrap())
        .collect();
    sockets.iter().map(|s| s.local_addr().unwrap()).collect()
}

/// `text` with each `(from, to)` replaced; each must occur.
fn moved(text: &str, pairs: &[(String, String)]) -> String {
    pairs.iter().fold(text.to_string(), |t, (from, to)| {
        assert!(t.contains(from.as_str()), "{from} is not in the file");
        t.replace(from.as_str(), to)
    })
}

/// The shipped files with their ports moved, written into `dir`: (demo, station) paths.
fn write_pair(dir: &Path) -> (PathBuf, PathBuf) {
    let free = free_ports(4);
    let mut ports = vec![("127.0.0.1:7410".to_string(), free[0].to_string())];
    for (i, to) in free[1..].iter().enumerate() {
        ports.push((format!("127.0.0.1:750{i}"), to.to_string()));
    }
    let demo = moved(include_str!("../configs/demo.toml"), &ports);
    let mut station_ports = ports.clone();
    station_ports.push(("127.0.0.1:8766".into(), "127.0.0.1:0".into()));
    station_ports.push(("\"logs/station\"".into(), "\"station-logs\"".into()));
    let station = moved(include_str!("../configs/station.toml"), &station_ports);
    let station = format!("{station}sync = false\n");
    std::fs::write(dir.join("demo.toml"), demo).unwrap();
    std::fs::write(dir.join("station.toml"), station).unwrap();
    (dir.join("demo.toml"), dir.join("station.toml"))
}

/// A child whose stdout lines come through a channel.
fn spawn(args: &[&str], dir: &Path) -> (Proc, mpsc::Receiver<String>) {
    let mut child = Command::new(BIN)
        .args(args)
        .current_dir(dir)
        .env(KEY_ENV, KEY)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                return;
            }
        }
    });
    (Proc(child), rx)
}

/// Lines from `rx` until one contains `needle` (returned) or `WITHIN` passes; `seen` gets all.
fn line_with(rx: &mpsc::Receiver<String>, needle: &str, seen: &mut Vec<String>) -> String {
    let deadline = Instant::now() + WITHIN;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(line) => {
                seen.push(line.clone());
                if line.contains(needle) {
                    return line;
                }
            }
            Err(e) => panic!("no line with {needle:?} ({e}); saw {seen:#?}"),
        }
    }
}

/// Every remaining line, until the process closes its stdout (at most `WITHIN`).
fn rest(rx: &mpsc::Receiver<String>, seen: &mut Vec<String>) {
    let deadline = Instant::now() + WITHIN;
    while let Ok(line) = rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        seen.push(line);
    }
}

/// The words after `flag` in `line`.
fn flag_value<'a>(line: &'a str, flag: &str) -> &'a str {
    let after = line
        .split(flag)
        .nth(1)
        .unwrap_or_else(|| panic!("{flag} in {line}"));
    after.split_whitespace().next().unwrap()
}

/// A Foxglove client of the station's live view sees every vehicle's status row.
fn watch_the_fleet(live: SocketAddr) {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap();
    runtime.block_on(async {
        let mut client = support::Client::connect(live).await;
        let topics = ["/scene", "/auv0/status", "/auv1/status", "/auv2/status"];
        let seen = client.wait_for_topics(&topics, WITHIN).await;
        assert!(seen, "station live view: {:?}", client.channels.keys());
    });
}

#[test]
fn the_demo_and_the_shipped_station_see_each_other_and_the_targets_go_through() {
    let dir = tempfile::tempdir().unwrap();
    let (demo, station) = write_pair(dir.path());
    let out = dir.path().join("demo-out");
    let demo_args = [
        "demo",
        "--config",
        demo.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--live",
        "off",
        "--duration",
        "200",
        "--time-scale",
        "20",
    ];
    let (mut demo_proc, demo_lines) = spawn(&demo_args, dir.path());
    let mut demo_seen = Vec::new();
    let hint = line_with(&demo_lines, "shore station", &mut demo_seen);
    let (scale, epoch) = (
        flag_value(&hint, "--time-scale"),
        flag_value(&hint, "--epoch-unix"),
    );
    assert_eq!(scale, "20", "{hint}");
    let station_args = [
        "station",
        station.to_str().unwrap(),
        "--time-scale",
        scale,
        "--epoch-unix",
        epoch,
        "--duration",
        "150",
    ];
    let (mut station_proc, station_lines) = spawn(&station_args, dir.path());
    let mut station_seen = Vec::new();
    let listening = line_with(&station_lines, "station listening", &mut station_seen);
    let live: SocketAddr = flag_value(&listening, "live ws://").parse().unwrap();
    watch_the_fleet(live);

    assert!(station_proc.wait_for(WITHIN).success(), "{station_seen:#?}");
    rest(&station_lines, &mut station_seen);
    let reports = line_with_prefix(&station_seen, "reports ");
    for id in 0..3 {
        let heard: u64 = flag_value(reports, &format!("{id}: "))
            .trim_matches([',', '}'])
            .parse()
            .unwrap();
        assert!(heard >= 20, "vehicle {id}: {reports}");
    }
    let sent: u64 = flag_value(reports, "target sets sent").parse().unwrap();
    assert!(sent >= 10, "{reports}");

    assert!(demo_proc.wait_for(WITHIN).success(), "{demo_seen:#?}");
    rest(&demo_lines, &mut demo_seen);
    for id in 0..3 {
        let (_, messages, _) = telemetry::read::read_all(vehicle_log(&demo_seen, id)).unwrap();
        let fed: Vec<_> = topic(&messages, "/targets")
            .into_iter()
            .filter(|t| t["source"] == "feed")
            .collect();
        let first = fed
            .first()
            .unwrap_or_else(|| panic!("vehicle {id} took no target set"));
        assert_eq!(
            (
                first["targets"][0]["x"].as_f64(),
                first["targets"][0]["y"].as_f64()
            ),
            (Some(24.0), Some(4.0))
        );
    }
}

fn line_with_prefix<'a>(lines: &'a [String], prefix: &str) -> &'a str {
    let line = lines.iter().find(|l| l.starts_with(prefix));
    line.unwrap_or_else(|| panic!("no {prefix:?} line in {lines:#?}"))
}

/// Vehicle `id`'s log, from the demo's `vehicle N: ... logged to FILE` line.
fn vehicle_log(lines: &[String], id: u32) -> PathBuf {
    let line = line_with_prefix(lines, &format!("vehicle {id}: "));
    let files = line.rsplit("logged to ").next().unwrap();
    PathBuf::from(files.split(", ").next().unwrap())
}
