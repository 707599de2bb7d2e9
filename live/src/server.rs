//! The live view's process side: the Foxglove WebSocket server (the official SDK) and the task
//! that feeds it.
//!
//! Publishing never waits: [`LiveTx::publish`] puts the record in a bounded queue with `try_send`
//! and counts it as dropped when the queue is full. The live task takes records off the queue,
//! keeps the [`FleetView`] up, and sends each through its topic's rate limit; what passes is
//! serialized to the same JSON bytes the MCAP log writes, on a channel registered with the same
//! schema name and JSON schema bytes. A slow client is the SDK's to handle: each client has its
//! own bounded backlog, and when it is full that client's oldest messages are dropped. The SDK
//! counts none of those; it only says so, throttled, which [`crate::slow_clients`] counts as
//! episodes. The server's own queue, the rate limits and the clients coming and going are
//! counted here ([`LiveCounts`]).
//!
//! Clients connect to [`crate::front`], which relays each to the SDK's server on a loopback port
//! of its own, so a client offering the published protocol's name `foxglove.websocket.v1` is
//! served as well as one offering the SDK's `foxglove.sdk.v1` (why: see that module).
//!
//! Topics are namespaced by vehicle (`/auv1/control`), so one server can show a whole fleet (the
//! demo, the shore station) with the same layout as a single vehicle. Derived topics: `/scene`,
//! `/auvN/status`, `/auvN/location` (`foxglove.LocationFix` of the vehicle's pose, for the map),
//! and `/live/counters` (this server's own counts).

use std::collections::{BTreeMap, HashMap};
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use estimation::geodesy::{Enu, Geodetic, LocalFrame};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use telemetry::live::{TOPIC_SCENE, TOPIC_STATUS};
use telemetry::{secs_to_ns, LinkCounters, LocationFix, Record, Telemetry};
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::config::{LiveConfig, LiveConfigError};
use crate::front::{Front, FrontCounts};
use crate::limit::RateLimiter;
use crate::scene::{build_scene, Parts, SceneConfig};
use crate::slow_clients::slow_client_episodes;
use crate::status::{status_row, LinkSource};
use crate::view::FleetView;

/// Base topic of each vehicle's map fix.
pub const TOPIC_LOCATION: &str = "/location";
/// The server's own counts (`circum.LinkCounters`, link [`LIVE_LINK`]).
pub const TOPIC_LIVE_COUNTERS: &str = "/live/counters";
/// The `link` of the live view's counters record, live and in the log's last one.
pub const LIVE_LINK: &str = "live";
/// The WebSocket subprotocol the SDK's server speaks: Foxglove's v1 protocol, which the
/// published spec names `foxglove.websocket.v1`; the view accepts that name too ([`crate::front`]).
pub const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// How often the derived topics are considered (each still under its own rate limit).
const DERIVED_TICK: Duration = Duration::from_millis(100);
/// A full scene (targets, region) at least this often, for viewers that missed the last.
const FULL_SCENE_EVERY: Duration = Duration::from_secs(10);

/// `/auv{id}{topic}`: a vehicle's copy of a topic.
pub fn vehicle_topic(vehicle: u32, topic: &str) -> String {
    format!("/auv{vehicle}{topic}")
}

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(transparent)]
    Config(#[from] LiveConfigError),
    #[error("the live view cannot listen on {bind}: {source}")]
    Bind {
        bind: SocketAddr,
        source: foxglove::FoxgloveError,
    },
    #[error("the live view's ENU origin: {0}")]
    Origin(String),
}

/// What the server is for, beyond its [`LiveConfig`].
#[derive(Debug, Clone)]
pub struct LiveOptions {
    pub config: LiveConfig,
    /// Advertised to clients as the server's name.
    pub name: String,
    pub scene: SceneConfig,
    /// The mission's ENU origin, for the map fixes (none: no `/auvN/location`).
    pub origin: Option<Geodetic>,
    /// How the status rows judge the link.
    pub link: LinkSource,
    /// Vehicles to show a status row for before anything is heard from them.
    pub vehicles: Vec<u32>,
    /// Mission time now, for the ages in the status rows (none: the newest record's time, which
    /// stands still when nothing comes; the shore station passes its clock).
    pub clock: Option<MissionNow>,
}

/// A reader of mission time (seconds).
#[derive(Clone)]
pub struct MissionNow(pub Arc<dyn Fn() -> f64 + Send + Sync>);

impl std::fmt::Debug for MissionNow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("MissionNow")
    }
}

/// The server's counts so far.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LiveCounts {
    /// Records the publish queue took.
    pub queued: u64,
    /// Records dropped because the queue was full (the live task fell behind).
    pub queue_full: u64,
    /// Messages dropped by the rate limits.
    pub limited: u64,
    /// Messages handed to the server.
    pub published: u64,
    /// Clients connected now.
    pub clients: u64,
    /// Clients that connected, and that went away (or were dropped by the SDK), since the start.
    pub connects: u64,
    pub disconnects: u64,
    /// Connections the front door closed at once (its relays at their bound), and accepts that
    /// failed (no descriptor left), since the start.
    pub refused: u64,
    pub accept_failed: u64,
    /// Slow-client episodes since the start: the SDK's throttled "outbox full" warnings (see
    /// [`crate::slow_clients`]), not messages; none when no counting layer is installed.
    pub slow_client_episodes: Option<u64>,
}

impl LiveCounts {
    /// The counts as the `/live/counters` record (link `live`), as shown and as logged last.
    pub fn record(&self) -> LinkCounters {
        let mut counts: BTreeMap<String, u64> = [
            ("queued", self.queued),
            ("queue_full", self.queue_full),
            ("limited", self.limited),
            ("published", self.published),
            ("clients", self.clients),
            ("connects", self.connects),
            ("disconnects", self.disconnects),
            ("refused", self.refused),
            ("accept_failed", self.accept_failed),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        if let Some(n) = self.slow_client_episodes {
            counts.insert("slow_client_episodes".into(), n);
        }
        LinkCounters {
            link: LIVE_LINK.into(),
            counts,
        }
    }
}

/// `published P rate-limited L queue full Q clients C (connected N, disconnected D[, refused R,
/// accepts failed A]) slow-client episodes E` (R and A when not 0; E `unknown` without the
/// counting layer), as each command prints it at the end.
impl std::fmt::Display for LiveCounts {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "published {} rate-limited {} queue full {} clients {} (connected {}, disconnected {}",
            self.published,
            self.limited,
            self.queue_full,
            self.clients,
            self.connects,
            self.disconnects
        )?;
        if self.refused > 0 || self.accept_failed > 0 {
            write!(
                f,
                ", refused {}, accepts failed {}",
                self.refused, self.accept_failed
            )?;
        }
        f.write_str(") slow-client episodes ")?;
        match self.slow_client_episodes {
            Some(n) => write!(f, "{n}"),
            None => f.write_str("unknown"),
        }
    }
}

#[derive(Debug, Default)]
struct SharedCounts {
    queued: AtomicU64,
    queue_full: AtomicU64,
    limited: AtomicU64,
    published: AtomicU64,
    clients: AtomicU64,
    connects: AtomicU64,
    disconnects: AtomicU64,
    front: Arc<FrontCounts>,
    /// The process's slow-client episodes when this server started (the count is process-wide).
    slow_episodes_before: u64,
}

impl SharedCounts {
    fn starting_now() -> SharedCounts {
        SharedCounts {
            slow_episodes_before: slow_client_episodes().unwrap_or(0),
            ..SharedCounts::default()
        }
    }

    fn get(&self) -> LiveCounts {
        LiveCounts {
            queued: self.queued.load(Ordering::Relaxed),
            queue_full: self.queue_full.load(Ordering::Relaxed),
            limited: self.limited.load(Ordering::Relaxed),
            published: self.published.load(Ordering::Relaxed),
            clients: self.clients.load(Ordering::Relaxed),
            connects: self.connects.load(Ordering::Relaxed),
            disconnects: self.disconnects.load(Ordering::Relaxed),
            refused: self.front.refused.load(Ordering::Relaxed),
            accept_failed: self.front.accept_failed.load(Ordering::Relaxed),
            slow_client_episodes: slow_client_episodes()
                .map(|n| n.saturating_sub(self.slow_episodes_before)),
        }
    }
}

struct LiveMsg {
    vehicle: Option<u32>,
    t: f64,
    record: Telemetry,
}

/// The publishing handle: cheap to clone, never blocks.
#[derive(Clone)]
pub struct LiveTx {
    tx: mpsc::Sender<LiveMsg>,
    counts: Arc<SharedCounts>,
}

impl std::fmt::Debug for LiveTx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveTx")
            .field("counts", &self.counts.get())
            .finish()
    }
}

impl LiveTx {
    /// Hands `record` (logged by `vehicle` at mission time `t`) to the live view; false if the
    /// queue was full (counted) or the view has stopped.
    pub fn publish(&self, vehicle: Option<u32>, t: f64, record: Telemetry) -> bool {
        match self.tx.try_send(LiveMsg { vehicle, t, record }) {
            Ok(()) => {
                self.counts.queued.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(mpsc::error::TrySendError::Full(_)) => {
                self.counts.queue_full.fetch_add(1, Ordering::Relaxed);
                false
            }
            Err(mpsc::error::TrySendError::Closed(_)) => false,
        }
    }

    pub fn counts(&self) -> LiveCounts {
        self.counts.get()
    }
}

/// Marks a full scene due when a client subscribes to `/scene`, and counts clients.
struct Listener {
    full_scene_due: Arc<AtomicBool>,
    counts: Arc<SharedCounts>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        if channel.topic() == TOPIC_SCENE {
            self.full_scene_due.store(true, Ordering::Relaxed);
        }
    }
    fn on_client_connect(&self) {
        self.counts.clients.fetch_add(1, Ordering::Relaxed);
        self.counts.connects.fetch_add(1, Ordering::Relaxed);
    }
    fn on_client_disconnect(&self) {
        self.counts.clients.fetch_sub(1, Ordering::Relaxed);
        self.counts.disconnects.fetch_add(1, Ordering::Relaxed);
    }
}

/// A running live view: the server, its feeding task and the publishing handle.
pub struct LiveServer {
    handle: Option<WebSocketServerHandle>,
    front: Option<Front>,
    address: SocketAddr,
    tx: LiveTx,
    task: tokio::task::JoinHandle<()>,
}

impl LiveServer {
    /// Starts the server on `options.config.bind` (port 0: any free one; see [`Self::address`])
    /// and its task on the current tokio runtime.
    pub async fn start(options: LiveOptions) -> Result<LiveServer, LiveError> {
        options.config.validate()?;
        let frame = match options.origin {
            Some(o) => Some(LocalFrame::new(o).map_err(|e| LiveError::Origin(e.to_string()))?),
            None => None,
        };
        let bind = options.config.bind;
        // The front door first: a taken port fails before the SDK's server starts.
        let listener = Front::bind(bind).await.map_err(|e| LiveError::Bind {
            bind,
            source: foxglove::FoxgloveError::Bind(e),
        })?;
        let context = Context::new();
        let counts = Arc::new(SharedCounts::starting_now());
        let full_scene_due = Arc::new(AtomicBool::new(true));
        let handle = context
            .websocket_server()
            .name(options.name.clone())
            .bind(Ipv4Addr::LOCALHOST.to_string(), 0)
            .message_backlog_size(options.config.client_backlog)
            .listener(Arc::new(Listener {
                full_scene_due: full_scene_due.clone(),
                counts: counts.clone(),
            }))
            .start()
            .await
            .map_err(|source| LiveError::Bind { bind, source })?;
        let backend = SocketAddr::from((Ipv4Addr::LOCALHOST, handle.port()));
        let address = listener.address();
        let front = listener.start(backend, counts.front.clone());
        let (tx, rx) = mpsc::channel(options.config.queue);
        let limiter = RateLimiter::new(
            crate::limit::Rate::hz(options.config.default_rate_hz),
            options.config.limits(),
        );
        let mut view = FleetView::new(options.config.trail_points, options.config.trail_spacing_s);
        for &id in &options.vehicles {
            view.vehicles.entry(id).or_default();
        }
        let feeder = Feeder {
            context,
            channels: HashMap::new(),
            limiter,
            view,
            frame,
            options,
            counts: counts.clone(),
            full_scene_due,
            started: Instant::now(),
            json: Vec::with_capacity(4096),
        };
        let task = tokio::spawn(feeder.run(rx));
        Ok(LiveServer {
            handle: Some(handle),
            front: Some(front),
            address,
            tx: LiveTx { tx, counts },
            task,
        })
    }

    /// Where clients connect (`ws://{address}`).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// A publishing handle.
    pub fn tx(&self) -> LiveTx {
        self.tx.clone()
    }

    pub fn counts(&self) -> LiveCounts {
        self.tx.counts()
    }

    /// Stops the feeding task and the server (clients are disconnected).
    pub async fn stop(mut self) -> LiveCounts {
        self.task.abort();
        let _ = (&mut self.task).await;
        if let Some(front) = self.front.take() {
            front.stop().await;
        }
        if let Some(handle) = self.handle.take() {
            let shutdown = handle.stop();
            let _ = tokio::time::timeout(Duration::from_secs(2), shutdown.wait()).await;
        }
        self.tx.counts()
    }
}

/// The live task's state.
struct Feeder {
    context: Arc<Context>,
    channels: HashMap<String, Arc<RawChannel>>,
    limiter: RateLimiter,
    view: FleetView,
    frame: Option<LocalFrame>,
    options: LiveOptions,
    counts: Arc<SharedCounts>,
    full_scene_due: Arc<AtomicBool>,
    started: Instant,
    json: Vec<u8>,
}

impl Feeder {
    async fn run(mut self, mut rx: mpsc::Receiver<LiveMsg>) {
        let mut tick = tokio::time::interval(DERIVED_TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut last_full = self.started;
        loop {
            tokio::select! {
                msg = rx.recv() => match msg {
                    Some(m) => self.record(m),
                    None => break,
                },
                _ = tick.tick() => {
                    if last_full.elapsed() >= FULL_SCENE_EVERY {
                        self.full_scene_due.store(true, Ordering::Relaxed);
                        last_full = Instant::now();
                    }
                    self.derived();
                }
            }
        }
    }

    fn now(&self) -> Duration {
        self.started.elapsed()
    }

    fn record(&mut self, m: LiveMsg) {
        let LiveMsg { vehicle, t, record } = m;
        let base = record.topic();
        let topic = match vehicle {
            Some(id) => {
                self.view.ingest(id, t, &record);
                vehicle_topic(id, base)
            }
            None => {
                self.view.ingest_shared(t, &record);
                base.to_string()
            }
        };
        if self.admit(base, &topic) {
            publish_telemetry(self, &topic, t, &record);
        }
    }

    fn admit(&mut self, base: &str, topic: &str) -> bool {
        let now = self.now();
        let passed = self.limiter.admit(base, topic, now);
        if !passed {
            self.counts.limited.fetch_add(1, Ordering::Relaxed);
        }
        passed
    }

    /// The scene, status rows, map fixes and the server's counters, each under its limit.
    fn derived(&mut self) {
        let t = match &self.options.clock {
            Some(clock) => (clock.0)(),
            None if self.view.latest_t.is_finite() => self.view.latest_t,
            None => return,
        };
        if self.admit(TOPIC_SCENE, TOPIC_SCENE) {
            let full = self.full_scene_due.swap(false, Ordering::Relaxed)
                | self.view.take_targets_changed();
            let parts = Parts {
                full,
                particles: full | self.view.take_particles_changed(),
            };
            let scene = build_scene(&self.view, &self.options.scene, parts);
            self.publish(TOPIC_SCENE, t, &scene);
        }
        let ids: Vec<u32> = self.view.vehicles.keys().copied().collect();
        for id in ids {
            let topic = vehicle_topic(id, TOPIC_STATUS);
            if self.admit(TOPIC_STATUS, &topic) {
                let row = status_row(&self.view, id, t, self.options.link);
                self.publish(&topic, t, &row);
            }
            let Some(frame) = &self.frame else { continue };
            let Some(pose) = self.view.vehicles[&id].pose else {
                continue;
            };
            let geo = frame.to_geodetic(&Enu::new(pose.x, pose.y, 0.0));
            let topic = vehicle_topic(id, TOPIC_LOCATION);
            if self.admit(TOPIC_LOCATION, &topic) {
                let mut fix = LocationFix::new(pose.t, geo.lat_deg, geo.lon_deg, 0.0);
                fix.frame_id = format!("auv{id}");
                self.publish(&topic, t, &fix);
            }
        }
        if self.admit(TOPIC_LIVE_COUNTERS, TOPIC_LIVE_COUNTERS) {
            let record = self.counts.get().record();
            self.publish(TOPIC_LIVE_COUNTERS, t, &record);
        }
    }

    /// Serializes `record` as the log does and logs it on `topic`'s channel at mission time `t`.
    fn publish<R: Record>(&mut self, topic: &str, t: f64, record: &R) {
        self.json.clear();
        if let Err(e) = serde_json::to_writer(&mut self.json, record) {
            tracing::warn!(topic, error = %e, "live view: record not serialized");
            return;
        }
        let channel = match self.channels.get(topic) {
            Some(c) => c.clone(),
            None => {
                // The schema bytes the MCAP writer stores for this type.
                let schema = Schema::new(
                    R::SCHEMA_NAME,
                    "jsonschema",
                    R::schema_json().to_string().into_bytes(),
                );
                let built = self
                    .context
                    .channel_builder(topic)
                    .message_encoding("json")
                    .schema(schema)
                    .build_raw();
                match built {
                    Ok(c) => {
                        self.channels.insert(topic.to_string(), c.clone());
                        c
                    }
                    Err(e) => {
                        tracing::warn!(topic, error = %e, "live view: channel not registered");
                        return;
                    }
                }
            }
        };
        channel.log_with_meta(
            &self.json,
            PartialMetadata {
                log_time: Some(secs_to_ns(t)),
            },
        );
        self.counts.published.fetch_add(1, Ordering::Relaxed);
    }
}

/// [`Feeder::publish`] for any telemetry record, by its type.
fn publish_telemetry(f: &mut Feeder, topic: &str, t: f64, record: &Telemetry) {
    match record {
        Telemetry::FrontseatSentence(r) => f.publish(topic, t, r),
        Telemetry::LocationFix(r) => f.publish(topic, t, r),
        Telemetry::EnuFix(r) => f.publish(topic, t, r),
        Telemetry::CompassHeading(r) => f.publish(topic, t, r),
        Telemetry::PoseInFrame(r) => f.publish(topic, t, r),
        Telemetry::MotionEstimate(r) => f.publish(topic, t, r),
        Telemetry::ControlState(r) => f.publish(topic, t, r),
        Telemetry::Command(r) => f.publish(topic, t, r),
        Telemetry::PeerReport(r) => f.publish(topic, t, r),
        Telemetry::TargetSet(r) => f.publish(topic, t, r),
        Telemetry::LinkState(r) => f.publish(topic, t, r),
        Telemetry::LinkCounters(r) => f.publish(topic, t, r),
        Telemetry::LogEvent(r) => f.publish(topic, t, r),
        Telemetry::Condition(r) => f.publish(topic, t, r),
        Telemetry::FrontseatState(r) => f.publish(topic, t, r),
        Telemetry::Truth(r) => f.publish(topic, t, r),
        Telemetry::ReceiverLine(r) => f.publish(topic, t, r),
        Telemetry::TagDetection(r) => f.publish(topic, t, r),
        Telemetry::TrackerEstimate(r) => f.publish(topic, t, r),
        Telemetry::TrackerState(r) => f.publish(topic, t, r),
        Telemetry::PointCloud(r) => f.publish(topic, t, r),
        Telemetry::AnimalTruth(r) => f.publish(topic, t, r),
    }
}
