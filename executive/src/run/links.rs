//! The fleet link and the target feed of a run: their receive loops forward accepted payloads
//! and the link's counters, throttled, to the shell. Datagrams go over UDP, or over the lab's
//! in-memory bus ([`Datagrams::Memory`]) through the same sans-IO sender and receiver.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::net::SocketAddr;

use drivers::fleet::{
    boot_epoch_now, Accepted, Dropped, EncodeError, FleetConfig, FleetKey, FleetLink, FleetRx,
    FleetTx, Receiver, RxCounters, Sender,
};
use drivers::transport::memory::{DatagramBus, DatagramPort, DatagramSender};
use serde::{de::DeserializeOwned, Serialize};
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

use std::sync::Arc;

use super::RunError;
use crate::config::ExecutiveConfig;
use crate::core::clock::wall;
use crate::core::Clock;
use crate::core::{FeedTargets, FleetPayload, FleetReport, SharedDetection};
use telemetry::{LinkCounters, Telemetry};

/// Least mission time between two counters records of one link, so a flood of refused datagrams
/// cannot flood the log.
pub(super) const COUNTERS_INTERVAL_S: f64 = 1.0;

/// The shell's ends of the links.
pub(super) struct Links {
    pub(super) peers: mpsc::Receiver<FleetReport>,
    /// Peers' detections (tracking), off the same fleet link.
    pub(super) detections: mpsc::Receiver<SharedDetection>,
    /// This vehicle's receiver lines (none configured: never yields).
    pub(super) receiver: mpsc::Receiver<drivers::receiver::ReceivedLine>,
    pub(super) feed: mpsc::Receiver<FeedTargets>,
    pub(super) counters: mpsc::Receiver<Telemetry>,
    /// This vehicle's reports go out here (none without a fleet link).
    pub(super) fleet_tx: Option<FleetOut>,
    receivers: Vec<JoinHandle<()>>,
}

impl Links {
    /// Binds the fleet link and the target feed that `exec` configures for vehicle `me`.
    pub(super) async fn start(
        exec: &ExecutiveConfig,
        me: u32,
        clock: Arc<dyn Clock>,
        scale: f64,
        datagrams: &Datagrams,
    ) -> Result<Links, RunError> {
        let (peer_tx, peers) = mpsc::channel::<FleetReport>(1024);
        let (detection_tx, detections) = mpsc::channel::<SharedDetection>(1024);
        let (_receiver_tx, mut receiver) = mpsc::channel(1);
        let (feed_tx, feed) = mpsc::channel::<FeedTargets>(16);
        let (counters_tx, counters) = mpsc::channel::<Telemetry>(64);
        let mut fleet_tx = None;
        let mut receivers = Vec::new();
        if let Some(fc) = exec.fleet_link(me) {
            let (tx, rx) = bind_fleet::<FleetPayload>(&fc, me, datagrams).await?;
            fleet_tx = Some(tx);
            let (payload_tx, payload_rx) = mpsc::channel::<FleetPayload>(1024);
            let forward = forward_accepted(
                rx,
                clock.clone(),
                scale,
                payload_tx,
                counters_tx.clone(),
                "fleet",
            );
            receivers.push(tokio::spawn(forward));
            receivers.push(tokio::spawn(split_payloads(
                payload_rx,
                peer_tx,
                detection_tx,
            )));
        }
        if let Some(transport) = exec.vehicle(me).ok().and_then(|v| v.receiver.clone()) {
            let (rx, task) = super::receiver::spawn(transport);
            receiver = rx;
            receivers.push(task);
        }
        if let Some(fc) = exec.target_feed_link(me) {
            let (_tx, rx) = bind_fleet::<FeedTargets>(&fc, me, datagrams).await?;
            let forward = forward_accepted(rx, clock, scale, feed_tx, counters_tx, "targets");
            receivers.push(tokio::spawn(forward));
        }
        Ok(Links {
            peers,
            detections,
            receiver,
            feed,
            counters,
            fleet_tx,
            receivers,
        })
    }

    pub(super) fn stop(self) {
        for r in self.receivers {
            r.abort();
        }
    }
}

/// Reports to the peers' channel, detections to theirs.
async fn split_payloads(
    mut rx: mpsc::Receiver<FleetPayload>,
    reports: mpsc::Sender<FleetReport>,
    detections: mpsc::Sender<SharedDetection>,
) {
    while let Some(p) = rx.recv().await {
        let sent = match p {
            FleetPayload::Report(r) => reports.send(r).await.is_ok(),
            FleetPayload::Detection { detection } => detections.send(detection).await.is_ok(),
        };
        if !sent {
            return;
        }
    }
}

/// How a run's fleet link and target feed move datagrams.
#[derive(Debug, Clone, Default)]
pub enum Datagrams {
    /// UDP sockets at the configured addresses (the vehicle, the wall-clock lab).
    #[default]
    Udp,
    /// UDP, but a link configured at one of these addresses takes the caller's socket, bound
    /// there already (the lab holds the ports a shore station sends to, so no other process can
    /// take one between a check and the bind); others bind their own, as [`Datagrams::Udp`].
    UdpHeld(Arc<BTreeMap<SocketAddr, std::net::UdpSocket>>),
    /// Ports of this in-process bus at the configured addresses (the lab's virtual time).
    Memory(DatagramBus),
}

/// A fleet link's sending half, on either transport.
pub(super) enum FleetOut {
    Udp(FleetTx),
    Memory {
        sender: Sender,
        port: DatagramSender,
        destinations: Vec<SocketAddr>,
    },
}

impl FleetOut {
    /// Encodes `payload` stamped `now` and sends it to every destination.
    pub(super) async fn send<T: Serialize>(
        &mut self,
        now: f64,
        payload: &T,
    ) -> Result<(), EncodeError> {
        match self {
            FleetOut::Udp(tx) => tx.send(now, payload).await.map(|_| ()),
            FleetOut::Memory {
                sender,
                port,
                destinations,
            } => {
                let bytes = sender.encode(now, payload)?;
                for to in destinations.iter() {
                    // Lost like a UDP datagram to a port nobody listens on.
                    port.send_to(&bytes, *to);
                }
                Ok(())
            }
        }
    }
}

/// A fleet link's receiving half, on either transport.
pub(super) enum FleetIn<T> {
    Udp(FleetRx<T>),
    Memory {
        receiver: Receiver,
        port: DatagramPort,
        payload: PhantomData<fn() -> T>,
    },
}

impl<T: DeserializeOwned> FleetIn<T> {
    fn counters(&self) -> RxCounters {
        match self {
            FleetIn::Udp(rx) => rx.counters(),
            FleetIn::Memory { receiver, .. } => receiver.counters(),
        }
    }

    /// One datagram, judged at the time `clock` reads when it arrives (as
    /// [`FleetRx::recv_one`]); with that time (none: the receive failed before one came).
    async fn recv_one(&mut self, clock: &dyn Clock) -> (Option<f64>, Received<T>) {
        // Sync: the read happens inside the receive future, which is sent between threads.
        let at = std::sync::OnceLock::new();
        let read = || {
            let now = clock.now();
            let _ = at.set(now);
            now
        };
        let received = match self {
            FleetIn::Udp(rx) => rx.recv_one(read).await,
            FleetIn::Memory { receiver, port, .. } => match port.recv_from().await {
                Ok((bytes, from)) => Ok((from, receiver.accept(&bytes, read()))),
                Err(e) => Err(e),
            },
        };
        (at.get().copied(), received)
    }
}

async fn bind_fleet<T>(
    config: &FleetConfig,
    me: u32,
    datagrams: &Datagrams,
) -> Result<(FleetOut, FleetIn<T>), RunError> {
    let fleet_error = |e: &dyn std::fmt::Display| RunError::Fleet(e.to_string());
    let key = config.load_key().map_err(|e| fleet_error(&e))?;
    match datagrams {
        Datagrams::Udp => {
            let link = FleetLink::bind(config, me, boot_epoch_now(), &key)
                .await
                .map_err(|e| fleet_error(&e))?;
            let (tx, rx) = link.split();
            Ok((FleetOut::Udp(tx), FleetIn::Udp(rx)))
        }
        Datagrams::UdpHeld(held) => {
            let link = match held.get(&config.bind) {
                Some(socket) => {
                    let socket = socket.try_clone().map_err(|e| fleet_error(&e))?;
                    FleetLink::with_socket(config, socket, me, boot_epoch_now(), &key)
                }
                None => FleetLink::bind(config, me, boot_epoch_now(), &key).await,
            }
            .map_err(|e| fleet_error(&e))?;
            let (tx, rx) = link.split();
            Ok((FleetOut::Udp(tx), FleetIn::Udp(rx)))
        }
        Datagrams::Memory(bus) => bind_memory(config, me, &key, bus),
    }
}

/// The link of `config` on the bus: the same checks, sender and receiver as [`FleetLink::bind`].
fn bind_memory<T>(
    config: &FleetConfig,
    me: u32,
    key: &FleetKey,
    bus: &DatagramBus,
) -> Result<(FleetOut, FleetIn<T>), RunError> {
    config
        .validate()
        .map_err(|e| RunError::Fleet(format!("fleet config: {e}")))?;
    if config.multicast.is_some() {
        return Err(RunError::Fleet(
            "the in-memory fleet link has no multicast: give the peers' addresses".into(),
        ));
    }
    let port = bus
        .bind(config.bind)
        .map_err(|e| RunError::Fleet(format!("fleet port {}: {e}", config.bind)))?;
    let out = FleetOut::Memory {
        sender: Sender::new(me, boot_epoch_now(), key),
        port: port.sender(),
        destinations: config.destinations(),
    };
    let receiver = Receiver::new(me, key, config.max_age_s).with_clock_skew(config.clock_skew_s);
    let inbound = FleetIn::Memory {
        receiver,
        port,
        payload: PhantomData,
    };
    Ok((out, inbound))
}

fn counters_record(link: &str, c: &RxCounters) -> Telemetry {
    Telemetry::LinkCounters(LinkCounters {
        link: link.into(),
        counts: c.named().into_iter().map(|(k, v)| (k.into(), v)).collect(),
    })
}

/// When a link's counters are logged: when a datagram changed them, refused ones included, at
/// most every [`COUNTERS_INTERVAL_S`]; a change held back is logged when the interval is up.
#[derive(Debug, Clone, Copy)]
pub(super) struct CountersThrottle {
    logged: RxCounters,
    logged_t: f64,
}

impl CountersThrottle {
    pub(super) fn new(start: RxCounters) -> Self {
        CountersThrottle {
            logged: start,
            logged_t: f64::NEG_INFINITY,
        }
    }

    /// Mission seconds until a held-back change is due (none: nothing held back).
    pub(super) fn wait_s(&self, current: &RxCounters, now: f64) -> Option<f64> {
        (*current != self.logged).then_some(self.logged_t + COUNTERS_INTERVAL_S - now)
    }

    /// The counters to log at `now`, if they changed and the interval is up.
    pub(super) fn take(&mut self, current: RxCounters, now: f64) -> Option<RxCounters> {
        let due = current != self.logged && now - self.logged_t >= COUNTERS_INTERVAL_S;
        due.then(|| {
            self.logged = current;
            self.logged_t = now;
            current
        })
    }
}

type Received<T> = std::io::Result<(std::net::SocketAddr, Result<Accepted<T>, Dropped>)>;

/// The payload of an accepted datagram; a refusal or a failed receive is traced.
fn accepted<T>(received: Received<T>, link: &str) -> Option<T> {
    match received {
        Ok((_, Ok(a))) => Some(a.datagram.payload),
        Ok((from, Err(dropped))) => {
            tracing::debug!(%from, %dropped, "{link} datagram dropped");
            None
        }
        Err(e) => {
            tracing::warn!(error = %e, "{link} receive failed");
            None
        }
    }
}

/// A receive loop: forwards each accepted payload to `out` and `link`'s counters to `counters`
/// as [`CountersThrottle`] says (waiting for the next accepted datagram would hide refusals
/// after the last accepted one).
pub(super) async fn forward_accepted<T: DeserializeOwned>(
    mut rx: FleetIn<T>,
    clock: Arc<dyn Clock>,
    scale: f64,
    out: mpsc::Sender<T>,
    counters: mpsc::Sender<Telemetry>,
    link: &'static str,
) {
    let mut throttle = CountersThrottle::new(rx.counters());
    loop {
        let arrived = match throttle.wait_s(&rx.counters(), clock.now()) {
            // A change is held back: wait for a datagram only until it is due (recv is
            // cancel-safe: a datagram is judged only once it has been read).
            Some(wait_s) => tokio::time::timeout(wall(wait_s, scale), rx.recv_one(clock.as_ref()))
                .await
                .ok(),
            None => Some(rx.recv_one(clock.as_ref()).await),
        };
        // The clock is read once per event: a datagram's time is the one it was judged at.
        // None: timed out, the held-back change is due.
        let (now, received) = match arrived {
            Some((at, received)) => (at.unwrap_or_else(|| clock.now()), Some(received)),
            None => (clock.now(), None),
        };
        if let Some(payload) = received.and_then(|r| accepted(r, link)) {
            if out.send(payload).await.is_err() {
                break;
            }
        }
        if let Some(c) = throttle.take(rx.counters(), now) {
            if counters.send(counters_record(link, &c)).await.is_err() {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivers::fleet::{FleetKey, Sender};
    use std::time::Duration;

    const KEY: &[u8] = b"run-test-key-0123456789abcdef0123456789";

    fn forged(n: u64) -> RxCounters {
        RxCounters {
            forged: n,
            ..RxCounters::default()
        }
    }

    /// The throttle on its own: the first change at once, a flood's rest held back to the end
    /// of the interval and then logged in full.
    #[test]
    fn the_throttle_logs_a_change_at_once_then_at_most_every_interval() {
        let mut t = CountersThrottle::new(RxCounters::default());
        assert_eq!(
            t.wait_s(&RxCounters::default(), 0.0),
            None,
            "nothing held back"
        );
        assert_eq!(t.take(RxCounters::default(), 0.0), None, "unchanged");
        assert_eq!(t.take(forged(1), 5.0), Some(forged(1)));
        let mut logged = Vec::new();
        for k in 2..=50 {
            let now = 5.0 + k as f64 * 0.001;
            assert!(t.wait_s(&forged(k), now).is_some_and(|w| w > 0.0));
            logged.extend(t.take(forged(k), now));
        }
        assert!(logged.is_empty(), "the flood is held back: {logged:?}");
        assert_eq!(t.wait_s(&forged(50), 6.0), Some(0.0));
        assert_eq!(t.take(forged(50), 6.0), Some(forged(50)));
        assert_eq!(t.wait_s(&forged(50), 6.0), None);
    }

    /// A clock that counts its reads.
    #[derive(Debug, Default)]
    struct CountingClock {
        reads: std::sync::atomic::AtomicU64,
    }

    impl Clock for CountingClock {
        fn now(&self) -> f64 {
            self.reads.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
            1.8e9
        }
    }

    /// One datagram is one event: the clock is read once, to judge it, and that time comes
    /// with it (the counters' throttle uses it, not a second read).
    #[tokio::test]
    async fn a_datagram_is_judged_at_one_clock_read_that_comes_with_it() {
        let key = FleetKey::new(KEY.to_vec()).unwrap();
        let bus = DatagramBus::new();
        let to: SocketAddr = "127.0.0.1:7500".parse().unwrap();
        let mut rx = FleetIn::<FeedTargets>::Memory {
            receiver: Receiver::new(0, &key, 1000.0),
            port: bus.bind(to).unwrap(),
            payload: PhantomData,
        };
        let shore = bus.bind("127.0.0.1:7501".parse().unwrap()).unwrap();
        let payload = FeedTargets {
            t: 0.0,
            targets: vec![],
        };
        let bytes = Sender::new(100, 1, &key).encode(1.8e9, &payload).unwrap();
        assert!(shore.sender().send_to(&bytes, to));
        let clock = CountingClock::default();
        let (at, received) = rx.recv_one(&clock).await;
        assert_eq!(at, Some(1.8e9));
        assert_eq!(clock.reads.load(std::sync::atomic::Ordering::SeqCst), 1);
        assert!(matches!(received, Ok((_, Ok(_)))), "{received:?}");
    }

    /// A target feed on loopback running `forward_accepted` at time scale 10 (its 1 s counters
    /// interval is 0.1 s of tokio time), on a clock of tokio's (paused) time.
    struct Forwarder {
        address: std::net::SocketAddr,
        out_rx: mpsc::Receiver<FeedTargets>,
        counters_rx: mpsc::Receiver<Telemetry>,
        clock: Arc<dyn Clock>,
        task: tokio::task::JoinHandle<()>,
    }

    async fn forwarder(key: &FleetKey) -> Forwarder {
        let config: FleetConfig = toml::from_str(
            "bind = \"127.0.0.1:0\"\nrate_hz = 1.0\nkey_env = \"UNUSED\"\nmax_age_s = 1000.0\n",
        )
        .unwrap();
        let link = FleetLink::bind(&config, 0, 1, key).await.unwrap();
        let address = link.local_addr().unwrap();
        let (_tx, rx) = link.split::<FeedTargets>();
        let rx = FleetIn::Udp(rx);
        let (out_tx, out_rx) = mpsc::channel(4);
        let (counters_tx, counters_rx) = mpsc::channel(64);
        let clock: Arc<dyn Clock> = Arc::new(crate::run::TokioClock::starting_at(1.8e9, 10.0));
        let forward = forward_accepted(rx, clock.clone(), 10.0, out_tx, counters_tx, "targets");
        let task = tokio::spawn(forward);
        Forwarder {
            address,
            out_rx,
            counters_rx,
            clock,
            task,
        }
    }

    /// A refused datagram after the last accepted one reaches the counters channel (within the
    /// interval) though no datagram follows it; the accepted payload is forwarded.
    #[tokio::test(start_paused = true)]
    async fn refusals_after_the_last_accepted_datagram_are_reported() {
        let key = FleetKey::new(KEY.to_vec()).unwrap();
        let Forwarder {
            address,
            mut out_rx,
            mut counters_rx,
            clock,
            task,
        } = forwarder(&key).await;

        let socket = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let payload = FeedTargets {
            t: 0.0,
            targets: vec![mission::targets::Target::at(45.0, 30.0)],
        };
        let mut shore = Sender::new(100, 1, &key);
        let good = shore.encode(clock.now(), &payload).unwrap();
        let other = FleetKey::new(b"another-key-0123456789abcdef0123456789".to_vec()).unwrap();
        let forged = Sender::new(100, 1, &other)
            .encode(clock.now(), &payload)
            .unwrap();
        let within = Duration::from_secs(5);
        let counts = |r: Telemetry| match r {
            Telemetry::LinkCounters(c) => (c.link, c.counts["accepted"], c.counts["forged"]),
            other => panic!("not a counters record: {other:?}"),
        };

        socket.send_to(&good, address).await.unwrap();
        let got = tokio::time::timeout(within, out_rx.recv()).await.unwrap();
        assert_eq!(got, Some(payload));
        let r = tokio::time::timeout(within, counters_rx.recv())
            .await
            .unwrap();
        assert_eq!(counts(r.unwrap()), ("targets".to_string(), 1, 0));

        socket.send_to(&forged, address).await.unwrap();
        let r = tokio::time::timeout(within, counters_rx.recv())
            .await
            .unwrap();
        assert_eq!(counts(r.unwrap()), ("targets".to_string(), 1, 1));
        task.abort();
    }

    /// A flood of refused datagrams is logged at most every COUNTERS_INTERVAL_S, and the last
    /// change is logged when the interval is up even though no datagram follows it.
    #[tokio::test(start_paused = true)]
    async fn a_flood_of_refusals_is_logged_at_most_every_interval_and_in_full() {
        let Forwarder {
            address,
            mut counters_rx,
            clock,
            task,
            ..
        } = forwarder(&FleetKey::new(KEY.to_vec()).unwrap()).await;

        let socket = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
        let other = FleetKey::new(b"another-key-0123456789abcdef0123456789".to_vec()).unwrap();
        let mut forger = Sender::new(100, 1, &other);
        let payload = FeedTargets {
            t: 0.0,
            targets: vec![],
        };
        let flood = 50u64;
        for _ in 0..flood {
            let bytes = forger.encode(clock.now(), &payload).unwrap();
            socket.send_to(&bytes, address).await.unwrap();
        }
        let mut forged = Vec::new();
        while let Ok(Some(Telemetry::LinkCounters(c))) =
            tokio::time::timeout(Duration::from_millis(500), counters_rx.recv()).await
        {
            forged.push(c.counts["forged"]);
            if c.counts["forged"] == flood {
                break;
            }
        }
        task.abort();
        assert_eq!(forged.last(), Some(&flood), "{forged:?}");
        // On paused time the flood takes no time at all: the first datagram's record at once,
        // then the held-back rest in one when the interval is up.
        assert_eq!(forged, vec![1, flood]);
    }
}
