//! The async frontseat task against a small scripted fake frontseat, over TCP loopback and a
//! real pseudo-terminal pair. Every wait is bounded.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use drivers::codec::SentenceCodec;
use drivers::frontseat::*;
use drivers::sentence::*;
use drivers::transport::TransportConfig;
use futures::StreamExt;
use tokio::io::{AsyncRead, AsyncWrite, AsyncWriteExt};
use tokio::time::Instant;
use tokio_util::codec::Framed;

/// What the fake frontseat does; the test changes it while it runs.
#[derive(Debug, Default)]
struct Fake {
    silent: bool,
    refuse_omp: bool,
    hang_up: bool,
    mode: Option<Mode>,
    /// Every line received, in order.
    received: Vec<String>,
    /// Write the OSI answer in two pieces with a pause, and garbage between lines.
    split_writes: bool,
}

fn count(fake: &Arc<Mutex<Fake>>, prefix: &str) -> usize {
    fake.lock()
        .unwrap()
        .received
        .iter()
        .filter(|l| l.starts_with(prefix))
        .count()
}

fn osi_line(mode: &Mode) -> String {
    Sentence::Osi(Osi {
        actuators: Some(Actuators::NEUTRAL),
        mode: mode.clone(),
        next_waypoint: Some(1),
        lat_deg: Some(43.0712345),
        lon_deg: Some(-70.7112345),
        speed_kn: Some(2.5),
        distance_to_next_m: Some(50.0),
        error: SafetyError::None,
        altimeter_ft: Some(20.0),
        park_time_s: Some(0.0),
        declination_deg: Some(-15.5),
        extra: vec!["backseat.mis".into()],
        unreadable: Vec::new(),
    })
    .to_line()
}

/// Serves one connection: answers `$OSD` with `$OSI` and `$C`, `$OMP` with `$ACK`.
async fn serve<S: AsyncRead + AsyncWrite + Unpin>(stream: S, fake: Arc<Mutex<Fake>>) {
    let mut framed = Framed::new(stream, SentenceCodec::new());
    loop {
        if fake.lock().unwrap().hang_up {
            return;
        }
        let item = tokio::select! {
            item = framed.next() => item,
            _ = tokio::time::sleep(Duration::from_millis(20)) => continue,
        };
        let Some(Ok(d)) = item else { return };
        let (silent, refuse, mode, split) = {
            let mut f = fake.lock().unwrap();
            f.received.push(d.line.clone());
            (
                f.silent,
                f.refuse_omp,
                f.mode.clone().unwrap_or(Mode::Normal),
                f.split_writes,
            )
        };
        if silent {
            continue;
        }
        let reply: Vec<String> = match d.result {
            Ok(Sentence::Osd(_)) => {
                vec![osi_line(&mode), "$C82.8P-3.89R-2.63T20.3D3.2*78\r\n".into()]
            }
            Ok(Sentence::Omp(_)) => {
                let (status, error) = if refuse {
                    (AckStatus::Error, AckError::BadOmp)
                } else {
                    (AckStatus::Ok, AckError::None)
                };
                vec![Sentence::Ack(Ack {
                    command: AckType::Omp,
                    status,
                    error,
                    extra: vec![],
                })
                .to_line()]
            }
            _ => vec![],
        };
        for line in reply {
            let io = framed.get_mut();
            let result = if split {
                // serial semantics: a line arrives in pieces, with noise between lines
                let (a, b) = line.split_at(line.len() / 2);
                let mut r = io.write_all(a.as_bytes()).await;
                io.flush().await.ok();
                tokio::time::sleep(Duration::from_millis(15)).await;
                if r.is_ok() {
                    r = io.write_all(format!("{b}\x07~~").as_bytes()).await;
                }
                r
            } else {
                io.write_all(line.as_bytes()).await
            };
            if result.is_err() || io.flush().await.is_err() {
                return;
            }
        }
    }
}

fn fast_config(transport: TransportConfig) -> FrontseatConfig {
    let mut c = FrontseatConfig::new(transport);
    c.link.poll_period_s = 0.1;
    c.link.no_data_timeout_s = 0.5;
    c.link.min_command_interval_s = 0.05;
    c.connect_timeout_s = 1.0;
    c.reconnect_initial_s = 0.05;
    c.reconnect_max_s = 0.2;
    c.silence_reconnect_s = None;
    c
}

/// Waits (at most `secs`) for an event matching `pred`; panics with what it saw otherwise.
async fn wait_for(
    client: &mut FrontseatClient,
    secs: f64,
    pred: impl Fn(&FrontseatEvent) -> bool,
) -> FrontseatEvent {
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    let mut seen = Vec::new();
    loop {
        match tokio::time::timeout_at(deadline, client.next_event()).await {
            Ok(Some(e)) if pred(&e) => return e,
            Ok(Some(e)) => {
                if !matches!(e, FrontseatEvent::Line { .. }) {
                    seen.push(format!("{e:?}"));
                }
            }
            Ok(None) => panic!("task ended; saw {seen:#?}"),
            Err(_) => panic!("timed out after {secs} s; saw {seen:#?}"),
        }
    }
}

fn is_condition(e: &FrontseatEvent, raised: bool, c: &Condition) -> bool {
    match e {
        FrontseatEvent::Link(LinkEvent::ConditionRaised { condition, .. }) => {
            raised && condition == c
        }
        FrontseatEvent::Link(LinkEvent::ConditionCleared { condition, .. }) => {
            !raised && condition == c
        }
        _ => false,
    }
}

fn is_state(e: &FrontseatEvent, state: LinkState) -> bool {
    matches!(e, FrontseatEvent::Link(LinkEvent::StateChanged { to, .. }) if *to == state)
}

fn omp(motor: u8, timeout_s: u32) -> HelmCommand {
    HelmCommand::Primitive(Omp::from_actuators(
        Actuators {
            motor,
            ..Actuators::NEUTRAL
        },
        timeout_s,
    ))
}

async fn tcp_fake() -> (tokio::net::TcpListener, TransportConfig) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let address = listener.local_addr().unwrap().to_string();
    (listener, TransportConfig::Tcp { address })
}

/// Serves one connection on `listener` with `fake`, and a client connected to it that has seen
/// the first `$OSI`.
async fn serve_one(
    listener: tokio::net::TcpListener,
    transport: TransportConfig,
    fake: Arc<Mutex<Fake>>,
) -> (tokio::task::JoinHandle<()>, FrontseatClient) {
    let server = tokio::spawn(async move {
        if let Ok(Ok((stream, _))) =
            tokio::time::timeout(Duration::from_secs(5), listener.accept()).await
        {
            serve(stream, fake).await;
        }
    });
    let mut client = FrontseatClient::spawn(fast_config(transport), Instant::now());
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Osi { .. })
    })
    .await;
    (server, client)
}

#[tokio::test]
async fn tcp_reconnects_after_the_server_drops() {
    let (listener, transport) = tcp_fake().await;
    let fake = Arc::new(Mutex::new(Fake::default()));
    let server_fake = fake.clone();
    let server = tokio::spawn(async move {
        for _ in 0..2 {
            let Ok(Ok((stream, _))) =
                tokio::time::timeout(Duration::from_secs(5), listener.accept()).await
            else {
                return;
            };
            serve(stream, server_fake.clone()).await;
            server_fake.lock().unwrap().hang_up = false;
        }
    });
    let mut client = FrontseatClient::spawn(fast_config(transport), Instant::now());
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Connected { .. })
    })
    .await;
    wait_for(&mut client, 3.0, |e| is_state(e, LinkState::Listening)).await;
    wait_for(
        &mut client,
        3.0,
        |e| matches!(e, FrontseatEvent::Osi { osi, .. } if osi.lat_deg == Some(43.0712345)),
    )
    .await;
    fake.lock().unwrap().hang_up = true;
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Disconnected { .. })
    })
    .await;
    let e = wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Reconnecting { .. })
    })
    .await;
    assert!(
        matches!(e, FrontseatEvent::Reconnecting { attempt: 1, delay_s, .. } if delay_s == 0.05),
        "{e:?}"
    );
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Connected { .. })
    })
    .await;
    wait_for(&mut client, 3.0, |e| {
        is_condition(e, false, &Condition::LinkDown)
    })
    .await;
    wait_for(
        &mut client,
        3.0,
        |e| matches!(e, FrontseatEvent::Compass { compass, .. } if compass.heading_deg == 82.8),
    )
    .await;
    client.shutdown().await;
    server.abort();
}

/// The delays of the next `n` reconnect attempts.
async fn reconnect_delays(client: &mut FrontseatClient, n: usize) -> Vec<f64> {
    let mut delays = Vec::new();
    for _ in 0..n {
        if let FrontseatEvent::Reconnecting { delay_s, .. } = wait_for(client, 3.0, |e| {
            matches!(e, FrontseatEvent::Reconnecting { .. })
        })
        .await
        {
            delays.push(delay_s);
        }
    }
    delays
}

#[tokio::test]
async fn connect_failures_back_off_exponentially() {
    // a port with no listener: bind, read the port, close
    let (listener, transport) = tcp_fake().await;
    drop(listener);
    let mut client = FrontseatClient::spawn(fast_config(transport), Instant::now());
    assert_eq!(
        reconnect_delays(&mut client, 4).await,
        [0.05, 0.1, 0.2, 0.2]
    );
    client.shutdown().await;
}

/// A frontseat that accepts and hangs up at once (a dead bridge) backs off like a refused
/// connect: only a connection that brought a sentence resets the delay.
#[tokio::test]
async fn connections_that_bring_nothing_back_off_too() {
    let (listener, transport) = tcp_fake().await;
    let server = tokio::spawn(async move {
        for _ in 0..10 {
            match tokio::time::timeout(Duration::from_secs(5), listener.accept()).await {
                Ok(Ok((stream, _))) => drop(stream),
                _ => break,
            }
        }
    });
    let mut client = FrontseatClient::spawn(fast_config(transport), Instant::now());
    assert_eq!(
        reconnect_delays(&mut client, 4).await,
        [0.05, 0.1, 0.2, 0.2]
    );
    client.shutdown().await;
    server.abort();
}

#[tokio::test]
async fn silence_raises_no_data_which_clears_when_data_returns() {
    let (listener, transport) = tcp_fake().await;
    let fake = Arc::new(Mutex::new(Fake::default()));
    let (server, mut client) = serve_one(listener, transport, fake.clone()).await;
    client.hold(omp(0xA0, 1)).await.unwrap();
    wait_for(&mut client, 3.0, |e| is_state(e, LinkState::Commanding)).await;
    fake.lock().unwrap().silent = true;
    let raised = wait_for(&mut client, 3.0, |e| {
        is_condition(e, true, &Condition::NoData)
    })
    .await;
    wait_for(&mut client, 1.0, |e| is_state(e, LinkState::Error)).await;
    let omp_at_raise = count(&fake, "$OMP");
    tokio::time::sleep(Duration::from_millis(700)).await;
    assert_eq!(
        count(&fake, "$OMP"),
        omp_at_raise,
        "no command while NoData"
    );
    assert!(count(&fake, "$OSD") > 5, "polling goes on while silent");
    fake.lock().unwrap().silent = false;
    let cleared = wait_for(&mut client, 3.0, |e| {
        is_condition(e, false, &Condition::NoData)
    })
    .await;
    wait_for(&mut client, 1.0, |e| is_state(e, LinkState::Commanding)).await;
    let (
        FrontseatEvent::Link(LinkEvent::ConditionRaised { t: t0, .. }),
        FrontseatEvent::Link(LinkEvent::ConditionCleared { t: t1, .. }),
    ) = (raised, cleared)
    else {
        panic!()
    };
    assert!(t1 - t0 > 0.7, "raised at {t0}, cleared at {t1}");
    // commands resume
    tokio::time::timeout(Duration::from_secs(2), async {
        while count(&fake, "$OMP") == omp_at_raise {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    })
    .await
    .expect("OMP resumes after NoData clears");
    client.shutdown().await;
    server.abort();
}

#[tokio::test]
async fn a_silent_peer_is_dropped_and_reconnected_not_waited_on_forever() {
    let (listener, transport) = tcp_fake().await;
    let fake = Arc::new(Mutex::new(Fake {
        silent: true,
        ..Fake::default()
    }));
    let server_fake = fake.clone();
    let server = tokio::spawn(async move {
        let mut conns = Vec::new();
        for _ in 0..2 {
            let Ok(Ok((stream, _))) =
                tokio::time::timeout(Duration::from_secs(5), listener.accept()).await
            else {
                return;
            };
            conns.push(tokio::spawn(serve(stream, server_fake.clone())));
        }
        tokio::time::sleep(Duration::from_secs(5)).await;
    });
    let mut config = fast_config(transport);
    config.silence_reconnect_s = Some(0.6);
    let mut client = FrontseatClient::spawn(config, Instant::now());
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Connected { .. })
    })
    .await;
    let e = wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Disconnected { .. })
    })
    .await;
    assert!(
        matches!(&e, FrontseatEvent::Disconnected { reason, .. } if reason.contains("no bytes")),
        "{e:?}"
    );
    wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Connected { .. })
    })
    .await;
    client.shutdown().await;
    server.abort();
}

#[tokio::test]
async fn a_refused_command_is_not_resent_until_a_different_one() {
    let (listener, transport) = tcp_fake().await;
    let fake = Arc::new(Mutex::new(Fake {
        refuse_omp: true,
        ..Fake::default()
    }));
    let (server, mut client) = serve_one(listener, transport, fake.clone()).await;
    // timeout 1 s: re-sent every 0.5 s unless refused
    client.hold(omp(0xFF, 1)).await.unwrap();
    let refused = Condition::CommandRefused {
        command: AckType::Omp,
        error: AckError::BadOmp,
    };
    wait_for(&mut client, 3.0, |e| is_condition(e, true, &refused)).await;
    wait_for(&mut client, 1.0, |e| {
        is_state(e, LinkState::FrontseatInControl)
    })
    .await;
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_eq!(
        count(&fake, "$OMP"),
        1,
        "{:?}",
        fake.lock().unwrap().received
    );
    fake.lock().unwrap().refuse_omp = false;
    client.hold(omp(0xC0, 1)).await.unwrap();
    wait_for(&mut client, 3.0, |e| is_condition(e, false, &refused)).await;
    tokio::time::sleep(Duration::from_millis(1200)).await;
    let n = count(&fake, "$OMP");
    assert!(
        (3..=5).contains(&n),
        "first + new + re-sent every 0.5 s: {n}"
    );
    let last = fake
        .lock()
        .unwrap()
        .received
        .iter()
        .rev()
        .find(|l| l.starts_with("$OMP"))
        .cloned()
        .unwrap();
    assert_eq!(
        last,
        Sentence::Omp(Omp::from_actuators(
            Actuators {
                motor: 0xC0,
                ..Actuators::NEUTRAL
            },
            1
        ))
        .to_line()
        .trim_end()
    );
    client.shutdown().await;
    server.abort();
}

#[tokio::test]
async fn over_a_pseudo_terminal_pair() {
    let (master, slave) = tokio_serial::SerialStream::pair().expect("pty pair");
    use tokio_serial::SerialPort;
    let path = slave.name().expect("slave path");
    // The pair's slave holds the port's exclusive lock; the link opens the path itself.
    drop(slave);
    let fake = Arc::new(Mutex::new(Fake {
        split_writes: true,
        mode: Some(Mode::Park),
        ..Fake::default()
    }));
    let mut client = FrontseatClient::spawn(
        fast_config(TransportConfig::Serial {
            path: path.clone(),
            baud: 19200,
        }),
        Instant::now(),
    );
    let e = wait_for(&mut client, 3.0, |e| {
        matches!(e, FrontseatEvent::Connected { .. })
    })
    .await;
    assert!(
        matches!(&e, FrontseatEvent::Connected { target, .. } if target.contains(&path)),
        "{e:?}"
    );
    // the fake frontseat starts on the master once the slave is open (else reads give EIO)
    let server = tokio::spawn(serve(master, fake.clone()));
    // lines written in pieces with noise between them still decode; the noise is counted
    wait_for(
        &mut client,
        3.0,
        |e| matches!(e, FrontseatEvent::Osi { osi, .. } if osi.mode == Mode::Park),
    )
    .await;
    wait_for(&mut client, 3.0, |e| {
        is_condition(e, true, &Condition::Parked)
    })
    .await;
    wait_for(&mut client, 3.0, |e| {
        matches!(
            e,
            FrontseatEvent::DecodeError {
                error: SentenceError::Garbage { .. },
                ..
            }
        )
    })
    .await;
    client.hold(omp(0xA0, 2)).await.unwrap();
    tokio::time::sleep(Duration::from_millis(400)).await;
    assert_eq!(count(&fake, "$OMP"), 0, "no command while parked");
    fake.lock().unwrap().mode = Some(Mode::ManualOverride);
    wait_for(&mut client, 3.0, |e| {
        is_condition(e, false, &Condition::Parked)
    })
    .await;
    wait_for(&mut client, 3.0, |e| matches!(e, FrontseatEvent::Ack { ack, .. } if ack.command == AckType::Omp && ack.is_ok())).await;
    assert!(count(&fake, "$OMP") >= 1);
    assert!(
        fake.lock()
            .unwrap()
            .received
            .iter()
            .all(|l| Sentence::parse(l).is_ok()),
        "the frontseat got only valid lines"
    );
    client.shutdown().await;
    server.abort();
}
