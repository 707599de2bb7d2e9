//! The fleet link over real UDP sockets on 127.0.0.1: two endpoints exchange reports; forged,
//! replayed, late and malformed datagrams arriving on the socket are refused and counted.

use std::net::SocketAddr;
use std::time::Duration;

use drivers::fleet::{Dropped, FleetConfig, FleetKey, FleetLink, FleetRx, RxCounters, Sender};
use serde::{Deserialize, Serialize};
use tokio::net::UdpSocket;
use tokio::time::timeout;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Report {
    id: u32,
    x: f64,
    y: f64,
    order: usize,
}

const WAIT: Duration = Duration::from_secs(5);
const NOW: f64 = 1_000.0;

fn key() -> FleetKey {
    FleetKey::new(b"0123456789abcdef0123456789abcdef".to_vec()).unwrap()
}

/// A free loopback port (bound, read, released).
fn free_port() -> SocketAddr {
    let probe = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    probe.local_addr().unwrap()
}

fn config(bind: SocketAddr, peers: Vec<SocketAddr>) -> FleetConfig {
    FleetConfig {
        bind,
        peers,
        multicast: None,
        rate_hz: 2.0,
        key_file: None,
        key_env: Some("CIRCUM_FLEET_KEY".into()),
        max_age_s: 5.0,
        clock_skew_s: None,
    }
}

async fn next(rx: &mut FleetRx<Report>) -> (SocketAddr, Result<Report, Dropped>) {
    let (from, verdict) = timeout(WAIT, rx.recv_one(|| NOW))
        .await
        .expect("a datagram within 5 s")
        .expect("socket ok");
    (from, verdict.map(|a| a.datagram.payload))
}

#[tokio::test]
async fn two_endpoints_exchange_reports() {
    let (a_addr, b_addr) = (free_port(), free_port());
    let a = FleetLink::bind(&config(a_addr, vec![b_addr]), 1, 10, &key())
        .await
        .unwrap();
    let b = FleetLink::bind(&config(b_addr, vec![a_addr]), 2, 20, &key())
        .await
        .unwrap();
    let (mut a_tx, mut a_rx) = a.split::<Report>();
    let (mut b_tx, mut b_rx) = b.split::<Report>();

    for i in 0..3 {
        let from_a = Report {
            id: 1,
            x: i as f64,
            y: 0.5,
            order: 0,
        };
        let sent = a_tx.send(NOW - 0.1, &from_a).await.unwrap();
        assert_eq!((sent.sent, sent.failed), (1, 0));
        let got = timeout(WAIT, b_rx.recv(|| NOW)).await.unwrap().unwrap();
        assert_eq!(got.datagram.payload, from_a);
        assert_eq!((got.datagram.sender, got.datagram.epoch), (1, 10));
        assert_eq!(got.datagram.seq, i);
        assert!((got.age_s - 0.1).abs() < 1e-9);

        let from_b = Report {
            id: 2,
            x: -(i as f64),
            y: 1.5,
            order: 1,
        };
        b_tx.send(NOW, &from_b).await.unwrap();
        let got = timeout(WAIT, a_rx.recv(|| NOW)).await.unwrap().unwrap();
        assert_eq!(got.datagram.payload, from_b);
        assert_eq!(got.datagram.sender, 2);
    }
    let expected = RxCounters {
        accepted: 3,
        ..RxCounters::default()
    };
    assert_eq!(a_rx.counters(), expected);
    assert_eq!(b_rx.counters(), expected);
}

#[tokio::test]
async fn forged_replayed_late_and_malformed_arrivals_are_refused_and_counted() {
    let b_addr = free_port();
    let b = FleetLink::bind(&config(b_addr, vec![]), 2, 1, &key())
        .await
        .unwrap();
    let (_, mut b_rx) = b.split::<Report>();
    let attacker = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let report = Report {
        id: 1,
        x: 3.0,
        y: 4.0,
        order: 0,
    };
    let mut genuine = Sender::new(1, 5, &key());
    let wrong_key = FleetKey::new(vec![0xAA; 32]).unwrap();
    let mut impostor = Sender::new(1, 5, &wrong_key);

    let first = genuine.encode(NOW, &report).unwrap();
    let mut flipped = genuine.encode(NOW, &report).unwrap();
    flipped[40] ^= 0x01;
    let stale = genuine.encode(NOW - 6.0, &report).unwrap();
    let fresh = genuine.encode(NOW, &report).unwrap();
    let sends: [&[u8]; 7] = [
        &first,
        &impostor.encode(NOW, &report).unwrap(),
        &flipped,
        &first,
        &stale,
        b"not a fleet datagram",
        &fresh,
    ];
    for bytes in sends {
        attacker.send_to(bytes, b_addr).await.unwrap();
    }
    assert_eq!(next(&mut b_rx).await.1, Ok(report.clone()));
    assert!(matches!(
        next(&mut b_rx).await.1,
        Err(Dropped::Forged { claimed_sender: 1 })
    ));
    assert!(matches!(
        next(&mut b_rx).await.1,
        Err(Dropped::Forged { .. })
    ));
    assert!(matches!(
        next(&mut b_rx).await.1,
        Err(Dropped::Replayed {
            seq: 0,
            last_seq: 0,
            ..
        })
    ));
    assert!(matches!(
        next(&mut b_rx).await.1,
        Err(Dropped::Late { age_s, .. }) if age_s == 6.0
    ));
    let (from, malformed) = next(&mut b_rx).await;
    assert_eq!(from, attacker.local_addr().unwrap());
    assert!(matches!(malformed, Err(Dropped::TooShort { len: 20, .. })));
    let last = timeout(WAIT, b_rx.recv(|| NOW)).await.unwrap().unwrap();
    assert_eq!(last.datagram.seq, 3);
    assert_eq!(
        b_rx.counters(),
        RxCounters {
            accepted: 2,
            forged: 2,
            replayed: 1,
            late: 1,
            malformed: 1,
            ..RxCounters::default()
        }
    );
}

#[tokio::test]
async fn recv_skips_drops_and_own_datagrams_are_from_self() {
    // An endpoint that lists itself among its peers (one config for the whole fleet).
    let addr = free_port();
    let link = FleetLink::bind(&config(addr, vec![addr]), 7, 1, &key())
        .await
        .unwrap();
    assert_eq!(link.local_addr().unwrap(), addr);
    let (mut tx, mut rx) = link.split::<Report>();
    let report = Report {
        id: 7,
        x: 0.0,
        y: 0.0,
        order: 0,
    };
    tx.send(NOW, &report).await.unwrap();
    let (_, verdict) = timeout(WAIT, rx.recv_one(|| NOW)).await.unwrap().unwrap();
    assert_eq!(verdict, Err(Dropped::FromSelf { sender: 7 }));
    // recv() passes over dropped datagrams to the next accepted one.
    let other = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    other.send_to(b"junk", addr).await.unwrap();
    tx.send(NOW, &report).await.unwrap();
    let bytes = Sender::new(8, 1, &key()).encode(NOW, &report).unwrap();
    other.send_to(&bytes, addr).await.unwrap();
    let got = timeout(WAIT, rx.recv(|| NOW)).await.unwrap().unwrap();
    assert_eq!(got.datagram.sender, 8);
    let c = rx.counters();
    assert_eq!((c.from_self, c.malformed, c.accepted), (2, 1, 1));
}

#[tokio::test]
async fn multicast_on_loopback_reaches_the_other_member() {
    // Two members of one group on this host, joined on the loopback interface.
    let group: SocketAddr = format!("239.255.70.1:{}", free_port().port())
        .parse()
        .unwrap();
    // Bound to the group address (not the wildcard), so only the group's datagrams arrive.
    let member = FleetConfig {
        multicast: Some(drivers::fleet::MulticastConfig {
            group: match group {
                SocketAddr::V4(v4) => v4,
                SocketAddr::V6(_) => unreachable!(),
            },
            interface: "127.0.0.1".parse().unwrap(),
            ttl: 0,
            loopback: true,
        }),
        ..config(group, vec![])
    };
    let a = FleetLink::bind(&member, 1, 1, &key()).await.unwrap();
    let b = FleetLink::bind(&member, 2, 1, &key()).await.unwrap();
    let (mut a_tx, mut a_rx) = a.split::<Report>();
    let (_, mut b_rx) = b.split::<Report>();
    let report = Report {
        id: 1,
        x: 1.0,
        y: 2.0,
        order: 0,
    };
    a_tx.send(NOW, &report).await.unwrap();
    let got = timeout(WAIT, b_rx.recv(|| NOW)).await.unwrap().unwrap();
    assert_eq!(got.datagram.payload, report);
    // The sender hears itself through the loopback and drops it.
    let (_, own) = timeout(WAIT, a_rx.recv_one(|| NOW)).await.unwrap().unwrap();
    assert_eq!(own, Err(Dropped::FromSelf { sender: 1 }));
}
