//! Every end of a run hands the vehicle back with `$OMSTOP` until acknowledged, bounded: the
//! shell on tokio's paused time against a scripted frontseat on 127.0.0.1 (no wall clock), for
//! the end of the run, a service stop, a failed `$OMSTART` and an abort.

use std::sync::Arc;

use drivers::sentence::Sentence;
use executive::{ExecutiveConfig, RunOptions, TokioClock};
use mission::config::MissionConfig;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::time::Instant;

const LAB: &str = include_str!("../../configs/lab-one-vehicle.toml");
const SHIPPED: &str =
    "frontseat = { transport = { kind = \"tcp\", address = \"127.0.0.1:5000\" }, link = { \
         remote_helm_version_major = 5, oms_heading_reference = \"magnetic\" } }";

/// What the scripted frontseat answers.
#[derive(Clone, Copy)]
struct Script {
    /// `$OSI` mode.
    mode: &'static str,
    /// `$OPI` leak flag.
    leak: bool,
    /// The `$OMSTOP` (1-based) answered with an ok `$ACK,1`; None: none is.
    ack_omstop: Option<usize>,
}

/// A line as the frontseat writes it.
fn line(body: &str) -> String {
    Sentence::parse_body(body)
        .unwrap_or_else(|e| panic!("{body}: {e}"))
        .to_line()
}

/// Answers every `$OSD` with `$C`, `$OSI` and `$OPI`, acks the chosen `$OMSTOP`, never acks
/// `$OMSTART`; returns every line received with its (paused) time since `t0`.
async fn frontseat(listener: tokio::net::TcpListener, script: Script) -> Vec<(f64, String)> {
    let t0 = Instant::now();
    let (socket, _) = listener.accept().await.expect("accept");
    let (read, mut write) = socket.into_split();
    let mut lines = BufReader::new(read).lines();
    let mut got = Vec::new();
    let mut omstops = 0;
    let mut out = String::new();
    while let Ok(Some(l)) = lines.next_line().await {
        let t = t0.elapsed().as_secs_f64();
        if l.starts_with("$OSD") {
            let mode = script.mode;
            out += &line("C90.0P0.0R0.0T20.0D0.0");
            out += &line(&format!(
                "OSI,8080808F80,{mode},0,40.3378000,-74.6336000,1.09,0.0,N,0.0,P0.0,0.00,m,0,{t:.3}"
            ));
            let leak = u8::from(script.leak);
            out += &line(&format!("OPI,50.0,300.0,40.0,26.00,-1.50,120,D,{leak}"));
        } else if l.starts_with("$OMSTOP") {
            omstops += 1;
            if script.ack_omstop == Some(omstops) {
                out += &line("ACK,1,0,0");
            }
        }
        got.push((t, l));
        // The answers to all lines read at once go in one write: on paused time a second
        // write's bytes were read only at the next timer.
        if !out.is_empty() && lines.get_ref().buffer().is_empty() {
            if write.write_all(out.as_bytes()).await.is_err() {
                break;
            }
            out.clear();
        }
    }
    got
}

/// The lab mission on a frontseat at `address`, `$OMSTOP` every 1 s at most 3 times and
/// `$OMSTART` once a second at most twice.
fn mission_at(address: std::net::SocketAddr) -> (String, MissionConfig, ExecutiveConfig) {
    let table = format!(
        "frontseat = {{ transport = {{ kind = \"tcp\", address = \"{address}\" }}, link = {{ \
         remote_helm_version_major = 5, oms_heading_reference = \"magnetic\", omstop_resend_s = 1.0, omstop_attempts = 3, omstart_ack_timeout_s = 1.0, \
         omstart_attempts = 2 }} }}"
    );
    let text = LAB.replace(SHIPPED, &table);
    assert!(text.contains(&table), "the lab's frontseat table moved");
    let mission = MissionConfig::from_toml_str(&text).expect("lab config");
    let exec = ExecutiveConfig::from_mission(&mission)
        .expect("valid [executive]")
        .expect("[executive]");
    (text, mission, exec)
}

struct Ended {
    run: Result<executive::RunReport, executive::RunError>,
    /// When the run returned (s since the start).
    returned_s: f64,
    got: Vec<(f64, String)>,
    events: Vec<telemetry::LogEvent>,
}

impl Ended {
    fn times(&self, prefix: &str) -> Vec<f64> {
        self.got
            .iter()
            .filter(|(_, l)| l.starts_with(prefix))
            .map(|(t, _)| *t)
            .collect()
    }
    /// The attempts of the executive's end-of-run stop event of `kind` ("stop_acknowledged",
    /// "stop_unacknowledged", ...), if it logged one.
    fn stop_attempts(&self, kind: &str) -> Option<f64> {
        let end = self.events.iter().filter(|e| e.name == "executive");
        end.filter(|e| e.kind == kind)
            .find_map(|e| e.number("attempts"))
    }
    fn kinds(&self) -> Vec<&str> {
        self.events.iter().map(|e| e.kind.as_str()).collect()
    }
}

/// Runs the lab vehicle against `script` for `duration` s (or until `stop_after` s, a service
/// stop), with `start` given to `--start-mission`.
async fn run(
    script: Script,
    duration: f64,
    stop_after: Option<f64>,
    start: Option<String>,
) -> Ended {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let address = listener.local_addr().expect("address");
    let fake = tokio::spawn(frontseat(listener, script));
    let (text, mission, exec) = mission_at(address);
    let dir = tempfile::tempdir().expect("tempdir");
    let options = RunOptions {
        vehicle: 0,
        time_scale: 1.0,
        duration: Some(duration),
        log_dir: Some(dir.path().to_path_buf()),
        config_text: text,
        clock: Arc::new(TokioClock::starting_at(1.8e9, 1.0)),
        run_id: "ends".into(),
        start_mission: start,
        live: None,
        datagrams: executive::run::Datagrams::Udp,
    };
    let t0 = Instant::now();
    let stop = async move {
        match stop_after {
            Some(s) => tokio::time::sleep(std::time::Duration::from_secs_f64(s)).await,
            None => std::future::pending().await,
        }
    };
    let run = executive::run(&mission, &exec, options, stop).await;
    let returned_s = t0.elapsed().as_secs_f64();
    let got = fake.await.expect("frontseat task");
    let mut events = Vec::new();
    if let Some(path) = std::fs::read_dir(dir.path())
        .expect("log dir")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "mcap"))
    {
        let (_, messages, _) = telemetry::read::read_all(&path).expect("read log");
        events = messages
            .iter()
            .filter(|m| &*m.topic == "/events")
            .map(|m| m.decode::<telemetry::LogEvent>().expect("an event"))
            .collect();
    }
    Ended {
        run,
        returned_s,
        got,
        events,
    }
}

const RUNNING: Script = Script {
    mode: "N",
    leak: false,
    ack_omstop: Some(2),
};

/// The end of the run: `$OMSTOP` after the duration, resent 1 s later, none after its `$ACK`.
#[tokio::test(start_paused = true)]
async fn the_end_of_a_run_sends_omstop_until_acknowledged() {
    let ended = run(RUNNING, 6.0, None, None).await;
    let report = ended.run.as_ref().expect("run");
    assert!(report.periods > 0);
    let stops = ended.times("$OMSTOP");
    assert_eq!(stops.len(), 2, "{:?}", ended.got);
    assert!(stops[0] >= 6.0 && stops[0] < 6.5, "{stops:?}");
    assert!((stops[1] - stops[0] - 1.0).abs() < 0.1, "{stops:?}");
    assert_eq!(
        ended.stop_attempts("stop_acknowledged"),
        Some(2.0),
        "{:?}",
        ended.kinds()
    );
    assert!(ended.returned_s < 6.0 + 1.0 + 1.0, "{}", ended.returned_s);
}

/// A service stop (the shutdown future, as SIGTERM): `$OMSTOP` never answered is sent 3 times
/// (the bound), 1 s apart, then given up with the count, and the run still returns.
#[tokio::test(start_paused = true)]
async fn a_service_stop_sends_omstop_and_gives_up_after_the_bound() {
    let silent = Script {
        ack_omstop: None,
        ..RUNNING
    };
    let ended = run(silent, 100.0, Some(3.0), None).await;
    ended.run.as_ref().expect("run");
    let stops = ended.times("$OMSTOP");
    assert_eq!(stops.len(), 3, "{:?}", ended.got);
    assert!(stops[0] >= 3.0 && stops[0] < 3.5, "{stops:?}");
    assert_eq!(
        ended.stop_attempts("stop_unacknowledged"),
        Some(3.0),
        "{:?}",
        ended.kinds()
    );
    // three sends 1 s apart, given up 1 s after the last: well within the bound and its slack
    assert!(ended.returned_s < 3.0 + 3.0 + 2.5, "{}", ended.returned_s);
}

/// A failed start: `$OMSTART` unanswered with `$OSI` in `S` (no mission) is sent twice, the
/// start fails, and the run still ends with `$OMSTOP` until acknowledged.
#[tokio::test(start_paused = true)]
async fn a_failed_start_ends_with_omstop() {
    let stopped = Script {
        mode: "S",
        leak: false,
        ack_omstop: Some(1),
    };
    let ended = run(stopped, 100.0, None, Some("backseat.mis".into())).await;
    let err = ended.run.as_ref().expect_err("the start fails");
    assert!(matches!(err, executive::RunError::MissionStart(_)), "{err}");
    let (starts, stops) = (ended.times("$OMSTART"), ended.times("$OMSTOP"));
    assert_eq!(starts.len(), 2, "{:?}", ended.got);
    assert_eq!(stops.len(), 1, "{:?}", ended.got);
    assert!(stops[0] > starts[1], "{starts:?} {stops:?}");
    assert_eq!(
        ended.stop_attempts("stop_acknowledged"),
        Some(1.0),
        "{:?}",
        ended.kinds()
    );
}

/// An abort (a leak, `on_power_fault = "abort"`): `$OMSTOP` until acknowledged at the abort;
/// once acknowledged, the end of the run does not send it again.
#[tokio::test(start_paused = true)]
async fn an_abort_sends_omstop_until_acknowledged_and_the_end_not_again() {
    let leaking = Script {
        leak: true,
        ..RUNNING
    };
    let ended = run(leaking, 8.0, None, None).await;
    ended.run.as_ref().expect("run");
    let stops = ended.times("$OMSTOP");
    assert_eq!(stops.len(), 2, "{:?}", ended.got);
    assert!(stops[1] < 8.0, "the abort's, not the end's: {stops:?}");
    // The abort's stop, acknowledged at its second attempt, is not sent again at the end.
    assert_eq!(
        ended.stop_attempts("stop_acknowledged_already"),
        Some(2.0),
        "{:?}",
        ended.kinds()
    );
}
