//! The frontseat link: a sans-IO state machine ([`FrontseatLink`]) and the async task around it
//! ([`FrontseatClient`] / [`run`]) that owns the transport, reconnects, and talks to the executive.
//!
//! The state machine decides what to send and when (the `$OSD` poll, re-sending the held
//! `$OMP`/`$OMS` before its timeout lapses, never re-sending a refused command) and keeps the
//! link's state and its named conditions. Time is an argument (f64 seconds).
//!
//! The executive's use of the async part:
//!
//! ```no_run
//! # async fn demo() {
//! use drivers::frontseat::{FrontseatClient, FrontseatConfig, FrontseatEvent, HelmCommand};
//! use drivers::sentence::{Actuators, Omp};
//! use drivers::transport::TransportConfig;
//!
//! let config = FrontseatConfig::new(TransportConfig::Tcp { address: "127.0.0.1:5000".into() });
//! let mut client = FrontseatClient::spawn(config, tokio::time::Instant::now());
//! let omp = Omp::from_actuators(Actuators { motor: 0xA0, ..Actuators::NEUTRAL }, 4);
//! client.hold(HelmCommand::Primitive(omp)).await.unwrap();
//! while let Some(event) = client.next_event().await {
//!     if let FrontseatEvent::Osi { t, osi } = event {
//!         println!("{t}: mode {:?} at {} {}", osi.mode, osi.lat_deg, osi.lon_deg);
//!     }
//! }
//! client.shutdown().await;
//! # }
//! ```

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::{SinkExt, StreamExt};
use tokio::sync::mpsc;
use tokio::time::Instant;

use crate::codec::DEFAULT_MAX_LINE;
use crate::sentence::{
    Ack, AckError, AckType, Compass, DataRequest, Gprmc, Mode, Omp, Oms, Opi, Osd, Osi,
    SafetyError, Sentence, SentenceError,
};
use crate::transport::{FramedTransport, TransportConfig};

// ---------------------------------------------------------------------------------------------
// Sans-IO state machine

/// Settings of the link state machine.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// `$OSD` poll period (s).
    pub poll_period_s: f64,
    /// The letters asked for in each `$OSD`.
    pub osd_fields: Vec<String>,
    /// No valid sentence for longer than this raises `NoData` and stops commanding (s).
    pub no_data_timeout_s: f64,
    /// A held command is re-sent after this fraction of its own timeout.
    pub resend_fraction: f64,
    /// Commands are never sent closer together than this (s); a new command waits for it.
    pub min_command_interval_s: f64,
    /// Whether commands are sent while the vehicle reports `P` (park). The protocol page says
    /// park means the frontseat is in control, so the default is no (unconfirmed: a setting).
    pub command_while_parked: bool,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            poll_period_s: 1.0,
            osd_fields: ["C", "G", "Y", "S", "D"].map(String::from).to_vec(),
            no_data_timeout_s: 10.0,
            resend_fraction: 0.5,
            min_command_interval_s: 0.2,
            command_while_parked: false,
        }
    }
}

/// A helm command the backseat holds (re-sends) until it gives another or releases.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum HelmCommand {
    /// `$OMP`: raw fins and motor.
    Primitive(Omp),
    /// `$OMS`: heading, depth and speed for the UVC's own autopilot.
    Servo(Oms),
}

impl HelmCommand {
    /// The `$ACK` type that answers this command.
    pub fn ack_type(&self) -> AckType {
        match self {
            HelmCommand::Primitive(_) => AckType::Omp,
            HelmCommand::Servo(_) => AckType::Oms,
        }
    }
    pub fn timeout_s(&self) -> u32 {
        match self {
            HelmCommand::Primitive(c) => c.timeout_s,
            HelmCommand::Servo(c) => c.timeout_s,
        }
    }
    pub fn sentence(&self) -> Sentence {
        match self {
            HelmCommand::Primitive(c) => Sentence::Omp(*c),
            HelmCommand::Servo(c) => Sentence::Oms(*c),
        }
    }
}

/// The link's state, derived from connection, conditions and the held command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum LinkState {
    /// No transport (link down).
    Connecting,
    /// Connected, data flowing, no command held: we only listen (and poll).
    Listening,
    /// Connected, data flowing, a command held and being sent.
    Commanding,
    /// The frontseat has control: parked, stopped, a safety error, or our command refused.
    FrontseatInControl,
    /// Connected but no data for too long (`NoData`).
    Error,
}

/// A named condition; each is raised by its cause and clears itself when the cause clears.
#[derive(Debug, Clone, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Condition {
    /// No transport. Clears on connect.
    LinkDown,
    /// No valid sentence for longer than `no_data_timeout_s`. Clears on the next valid sentence.
    NoData,
    /// `$OSI` mode `P`. Clears when `$OSI` reports another mode.
    Parked,
    /// `$OSI` mode `S`. Clears when `$OSI` reports another mode.
    Stopped,
    /// `$OSI` error field other than `N`. Clears when it reads `N` again.
    SafetyError(SafetyError),
    /// An `$ACK` with status error for the held command's type. Clears when a different command
    /// is given or the command is released, or (except for bad-value errors 18-22, which only a
    /// different command can fix) when `$OSI` reports a different mode or safety error than
    /// when the refusal came: the command is then tried once more, never blindly. A reconnect
    /// does not clear it.
    CommandRefused { command: AckType, error: AckError },
}

/// What the state machine reports.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum LinkEvent {
    StateChanged {
        t: f64,
        from: LinkState,
        to: LinkState,
    },
    ConditionRaised {
        t: f64,
        condition: Condition,
    },
    ConditionCleared {
        t: f64,
        condition: Condition,
    },
}

#[derive(Debug, Clone)]
struct Refusal {
    ack_type: AckType,
    error: AckError,
    /// (mode, safety error) of the last `$OSI` when the refusal came.
    frontseat: Option<(Mode, SafetyError)>,
}

fn is_bad_value(error: AckError) -> bool {
    matches!(
        error,
        AckError::BadOpos
            | AckError::BadOjw
            | AckError::BadOms
            | AckError::BadOmp
            | AckError::BadOpk
    )
}

/// The sans-IO frontseat link. Feed it connection changes, received sentences, commands and
/// time; take from it the sentences to send and the events.
#[derive(Debug)]
pub struct FrontseatLink {
    config: LinkConfig,
    osd: Osd,
    connected: bool,
    last_rx: f64,
    next_poll: f64,
    held: Option<HelmCommand>,
    /// The held command changed and has not been sent yet.
    held_new: bool,
    last_command_sent: Option<f64>,
    frontseat: Option<(Mode, SafetyError)>,
    refusal: Option<Refusal>,
    state: LinkState,
    conditions: Vec<Condition>,
    transmits: Vec<Sentence>,
    events: Vec<LinkEvent>,
}

impl FrontseatLink {
    pub fn new(config: LinkConfig) -> Self {
        let osd = Osd {
            requests: config
                .osd_fields
                .iter()
                .map(|f| DataRequest::from_code(f))
                .collect(),
        };
        FrontseatLink {
            config,
            osd,
            connected: false,
            last_rx: 0.0,
            next_poll: 0.0,
            held: None,
            held_new: false,
            last_command_sent: None,
            frontseat: None,
            refusal: None,
            state: LinkState::Connecting,
            conditions: vec![Condition::LinkDown],
            transmits: Vec::new(),
            events: Vec::new(),
        }
    }

    pub fn config(&self) -> &LinkConfig {
        &self.config
    }
    pub fn state(&self) -> LinkState {
        self.state
    }
    /// The conditions now active.
    pub fn conditions(&self) -> &[Condition] {
        &self.conditions
    }
    pub fn has(&self, condition: &Condition) -> bool {
        self.conditions.contains(condition)
    }
    /// The command held (whether or not it may be sent now).
    pub fn held(&self) -> Option<&HelmCommand> {
        self.held.as_ref()
    }
    /// Mode and safety error of the last `$OSI`.
    pub fn frontseat_status(&self) -> Option<&(Mode, SafetyError)> {
        self.frontseat.as_ref()
    }

    /// The transport is up: poll at once, restart the no-data clock.
    pub fn on_connected(&mut self, now: f64) {
        self.connected = true;
        self.last_rx = now;
        self.next_poll = now;
        self.last_command_sent = None;
        self.update(now);
    }

    /// The transport is gone.
    pub fn on_disconnected(&mut self, now: f64) {
        self.connected = false;
        self.transmits.clear();
        self.update(now);
    }

    /// A valid sentence arrived.
    pub fn on_sentence(&mut self, now: f64, sentence: &Sentence) {
        self.last_rx = now;
        match sentence {
            Sentence::Osi(osi) => {
                let status = (osi.mode.clone(), osi.error.clone());
                if let Some(r) = &self.refusal {
                    if !is_bad_value(r.error) && r.frontseat.as_ref() != Some(&status) {
                        self.refusal = None;
                    }
                }
                self.frontseat = Some(status);
            }
            Sentence::Ack(ack) => self.on_ack(ack),
            _ => {}
        }
        self.update(now);
    }

    fn on_ack(&mut self, ack: &Ack) {
        let Some(held) = &self.held else { return };
        // Only an answer to a command we sent counts against it.
        if ack.is_ok() || ack.command != held.ack_type() || self.held_new || self.refusal.is_some()
        {
            return;
        }
        self.refusal = Some(Refusal {
            ack_type: ack.command,
            error: ack.error,
            frontseat: self.frontseat.clone(),
        });
    }

    /// Hold a command: sent now (or after `min_command_interval_s`) and re-sent until changed.
    /// Giving the same command again changes nothing (a refused one stays refused).
    pub fn hold(&mut self, now: f64, command: HelmCommand) {
        if self.held == Some(command) {
            return;
        }
        self.held = Some(command);
        self.held_new = true;
        self.refusal = None;
        self.update(now);
    }

    /// Stop commanding: nothing more is sent; the frontseat's override lapses on its timeout.
    pub fn release(&mut self, now: f64) {
        self.held = None;
        self.held_new = false;
        self.refusal = None;
        self.update(now);
    }

    /// Advance time: raise time-driven conditions and queue what is due to be sent.
    pub fn poll(&mut self, now: f64) {
        self.update(now);
        if !self.connected {
            return;
        }
        if now >= self.next_poll {
            self.transmits.push(Sentence::Osd(self.osd.clone()));
            self.next_poll += self.config.poll_period_s;
            if self.next_poll <= now {
                self.next_poll = now + self.config.poll_period_s;
            }
        }
        if let Some(due) = self.command_due() {
            if now >= due {
                if let Some(held) = self.held {
                    self.transmits.push(held.sentence());
                    self.last_command_sent = Some(now);
                    self.held_new = false;
                }
            }
        }
    }

    /// When `poll` should next be called (None while disconnected).
    pub fn next_deadline(&self) -> Option<f64> {
        if !self.connected {
            return None;
        }
        let mut t = self.next_poll;
        if !self.has(&Condition::NoData) {
            // just past the limit: the condition needs strictly more than it
            t = t.min(self.last_rx + self.config.no_data_timeout_s + 1e-3);
        }
        if let Some(due) = self.command_due() {
            t = t.min(due);
        }
        Some(t)
    }

    /// Sentences to send, in order.
    pub fn take_transmits(&mut self) -> Vec<Sentence> {
        std::mem::take(&mut self.transmits)
    }

    /// Events since the last call, in order.
    pub fn take_events(&mut self) -> Vec<LinkEvent> {
        std::mem::take(&mut self.events)
    }

    /// Whether the held command may be sent now (nothing blocks it).
    pub fn may_command(&self) -> bool {
        self.held.is_some()
            && self.connected
            && self.conditions.iter().all(|c| match c {
                Condition::Parked => self.config.command_while_parked,
                _ => false,
            })
    }

    fn command_due(&self) -> Option<f64> {
        let held = self.held.as_ref()?;
        if !self.may_command() {
            return None;
        }
        let min = self.config.min_command_interval_s;
        Some(match self.last_command_sent {
            None => f64::NEG_INFINITY,
            Some(sent) if self.held_new => sent + min,
            Some(sent) => {
                let resend = (f64::from(held.timeout_s()) * self.config.resend_fraction).max(min);
                sent + resend
            }
        })
    }

    fn active_conditions(&self, now: f64) -> Vec<Condition> {
        let mut c = Vec::new();
        if !self.connected {
            c.push(Condition::LinkDown);
        } else if now - self.last_rx > self.config.no_data_timeout_s {
            c.push(Condition::NoData);
        }
        if let Some((mode, error)) = &self.frontseat {
            match mode {
                Mode::Park => c.push(Condition::Parked),
                Mode::Stopped => c.push(Condition::Stopped),
                _ => {}
            }
            if !error.is_none() {
                c.push(Condition::SafetyError(error.clone()));
            }
        }
        if let Some(r) = &self.refusal {
            c.push(Condition::CommandRefused {
                command: r.ack_type,
                error: r.error,
            });
        }
        c
    }

    fn derive_state(&self) -> LinkState {
        let has = |c: &Condition| self.conditions.contains(c);
        if !self.connected {
            LinkState::Connecting
        } else if has(&Condition::NoData) {
            LinkState::Error
        } else if self.conditions.iter().any(|c| match c {
            Condition::Parked => !self.config.command_while_parked || self.held.is_none(),
            Condition::Stopped | Condition::SafetyError(_) | Condition::CommandRefused { .. } => {
                true
            }
            _ => false,
        }) {
            LinkState::FrontseatInControl
        } else if self.held.is_some() {
            LinkState::Commanding
        } else {
            LinkState::Listening
        }
    }

    fn update(&mut self, now: f64) {
        let after = self.active_conditions(now);
        for c in &self.conditions {
            if !after.contains(c) {
                self.events.push(LinkEvent::ConditionCleared {
                    t: now,
                    condition: c.clone(),
                });
            }
        }
        for c in &after {
            if !self.conditions.contains(c) {
                self.events.push(LinkEvent::ConditionRaised {
                    t: now,
                    condition: c.clone(),
                });
            }
        }
        self.conditions = after;
        let state = self.derive_state();
        if state != self.state {
            self.events.push(LinkEvent::StateChanged {
                t: now,
                from: self.state,
                to: state,
            });
            self.state = state;
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Async task

/// Settings of the async frontseat task. TOML table, e.g.
/// `transport = { kind = "tcp", address = "127.0.0.1:5000" }`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrontseatConfig {
    pub transport: TransportConfig,
    #[serde(default)]
    pub link: LinkConfig,
    /// Longest line accepted (bytes).
    #[serde(default = "default_max_line")]
    pub max_line: usize,
    #[serde(default = "default_connect_timeout")]
    pub connect_timeout_s: f64,
    #[serde(default = "default_write_timeout")]
    pub write_timeout_s: f64,
    /// First reconnect delay; doubles per failed attempt up to `reconnect_max_s`.
    #[serde(default = "default_reconnect_initial")]
    pub reconnect_initial_s: f64,
    #[serde(default = "default_reconnect_max")]
    pub reconnect_max_s: f64,
    /// Drop and reopen the transport after this long without any bytes (None: never).
    #[serde(default = "default_silence_reconnect")]
    pub silence_reconnect_s: Option<f64>,
    /// Events buffered for the executive; more are dropped (and counted) rather than stall the link.
    #[serde(default = "default_event_capacity")]
    pub event_capacity: usize,
}

fn default_max_line() -> usize {
    DEFAULT_MAX_LINE
}
fn default_connect_timeout() -> f64 {
    5.0
}
fn default_write_timeout() -> f64 {
    2.0
}
fn default_reconnect_initial() -> f64 {
    0.5
}
fn default_reconnect_max() -> f64 {
    10.0
}
fn default_silence_reconnect() -> Option<f64> {
    Some(30.0)
}
fn default_event_capacity() -> usize {
    4096
}

impl FrontseatConfig {
    /// Defaults around a transport.
    pub fn new(transport: TransportConfig) -> Self {
        FrontseatConfig {
            transport,
            link: LinkConfig::default(),
            max_line: default_max_line(),
            connect_timeout_s: default_connect_timeout(),
            write_timeout_s: default_write_timeout(),
            reconnect_initial_s: default_reconnect_initial(),
            reconnect_max_s: default_reconnect_max(),
            silence_reconnect_s: default_silence_reconnect(),
            event_capacity: default_event_capacity(),
        }
    }

    /// Delay before reconnect attempt `attempt` (0-based): initial * 2^attempt, capped.
    pub fn backoff_s(&self, attempt: u32) -> f64 {
        (self.reconnect_initial_s * 2f64.powi(attempt.min(30) as i32)).min(self.reconnect_max_s)
    }
}

/// What the executive sends to the task.
#[derive(Debug, Clone, PartialEq)]
pub enum FrontseatCommand {
    Hold(HelmCommand),
    Release,
    Shutdown,
}

/// Direction of a raw line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Direction {
    /// From the frontseat.
    In,
    /// To the frontseat.
    Out,
}

/// What the task reports. `t` is seconds since the task's epoch.
#[derive(Debug, Clone, PartialEq)]
pub enum FrontseatEvent {
    /// Every line in or out, as on the wire without `\r\n` (bad ones too).
    Line {
        t: f64,
        direction: Direction,
        line: String,
    },
    /// A received line that did not decode.
    DecodeError {
        t: f64,
        error: SentenceError,
    },
    Osi {
        t: f64,
        osi: Osi,
    },
    Compass {
        t: f64,
        compass: Compass,
    },
    Gprmc {
        t: f64,
        gprmc: Gprmc,
    },
    Opi {
        t: f64,
        opi: Opi,
    },
    Ack {
        t: f64,
        ack: Ack,
    },
    /// State changes and conditions raised or cleared.
    Link(LinkEvent),
    Connected {
        t: f64,
        target: String,
    },
    Disconnected {
        t: f64,
        reason: String,
    },
    /// The next connection attempt, `attempt` (1-based) after `delay_s`.
    Reconnecting {
        t: f64,
        attempt: u32,
        delay_s: f64,
    },
}

/// Sends events without ever blocking the link; counts what a full channel drops.
#[derive(Debug, Clone)]
pub struct EventSink {
    tx: mpsc::Sender<FrontseatEvent>,
    dropped: Arc<AtomicU64>,
}

impl EventSink {
    pub fn new(tx: mpsc::Sender<FrontseatEvent>) -> Self {
        EventSink {
            tx,
            dropped: Arc::new(AtomicU64::new(0)),
        }
    }
    fn send(&self, event: FrontseatEvent) {
        if let Err(mpsc::error::TrySendError::Full(_)) = self.tx.try_send(event) {
            if self.dropped.fetch_add(1, Ordering::Relaxed) == 0 {
                tracing::warn!("frontseat event channel full: dropping events");
            }
        }
    }
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The executive's handle on a running frontseat task.
#[derive(Debug)]
pub struct FrontseatClient {
    commands: mpsc::Sender<FrontseatCommand>,
    events: mpsc::Receiver<FrontseatEvent>,
    dropped: Arc<AtomicU64>,
    task: tokio::task::JoinHandle<()>,
}

/// The task has ended (shut down or panicked).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the frontseat task has ended")]
pub struct TaskEnded;

impl FrontseatClient {
    /// Spawns the task on the current tokio runtime; event times count from `epoch`.
    pub fn spawn(config: FrontseatConfig, epoch: Instant) -> Self {
        let (cmd_tx, cmd_rx) = mpsc::channel(64);
        let (ev_tx, ev_rx) = mpsc::channel(config.event_capacity.max(16));
        let sink = EventSink::new(ev_tx);
        let dropped = sink.dropped.clone();
        let task = tokio::spawn(run(config, epoch, cmd_rx, sink));
        FrontseatClient {
            commands: cmd_tx,
            events: ev_rx,
            dropped,
            task,
        }
    }
    /// Hold `$OMP`/`$OMS` (re-sent until changed or released).
    pub async fn hold(&self, command: HelmCommand) -> Result<(), TaskEnded> {
        self.send(FrontseatCommand::Hold(command)).await
    }
    /// Stop commanding.
    pub async fn release(&self) -> Result<(), TaskEnded> {
        self.send(FrontseatCommand::Release).await
    }
    pub async fn send(&self, command: FrontseatCommand) -> Result<(), TaskEnded> {
        self.commands.send(command).await.map_err(|_| TaskEnded)
    }
    /// A sender for commands (for other tasks).
    pub fn command_sender(&self) -> mpsc::Sender<FrontseatCommand> {
        self.commands.clone()
    }
    /// The next event; None once the task has ended and all events are read.
    pub async fn next_event(&mut self) -> Option<FrontseatEvent> {
        self.events.recv().await
    }
    /// Events dropped because the channel was full.
    pub fn dropped_events(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
    /// Asks the task to stop and waits for it.
    pub async fn shutdown(self) {
        let _ = self.commands.send(FrontseatCommand::Shutdown).await;
        let _ = self.task.await;
    }
}

enum SessionEnd {
    Shutdown,
    Lost(String),
}

fn secs(epoch: Instant) -> f64 {
    epoch.elapsed().as_secs_f64()
}

fn flush_link_events(link: &mut FrontseatLink, events: &EventSink) {
    for e in link.take_events() {
        match &e {
            LinkEvent::StateChanged { from, to, .. } => {
                tracing::info!(?from, ?to, "frontseat link state")
            }
            LinkEvent::ConditionRaised { condition, .. } => {
                tracing::warn!(?condition, "frontseat condition raised")
            }
            LinkEvent::ConditionCleared { condition, .. } => {
                tracing::info!(?condition, "frontseat condition cleared")
            }
        }
        events.send(FrontseatEvent::Link(e));
    }
}

/// Applies a command; false on shutdown (or when every command sender is gone).
fn apply(link: &mut FrontseatLink, now: f64, command: Option<FrontseatCommand>) -> bool {
    match command {
        Some(FrontseatCommand::Hold(c)) => link.hold(now, c),
        Some(FrontseatCommand::Release) => link.release(now),
        Some(FrontseatCommand::Shutdown) | None => return false,
    }
    true
}

/// The task body: connect, run the link, reconnect with backoff, until `Shutdown` (or every
/// command sender is dropped).
pub async fn run(
    config: FrontseatConfig,
    epoch: Instant,
    mut commands: mpsc::Receiver<FrontseatCommand>,
    events: EventSink,
) {
    let mut link = FrontseatLink::new(config.link.clone());
    let target = config.transport.to_string();
    let connect_timeout = Duration::from_secs_f64(config.connect_timeout_s.max(0.001));
    let mut failures: u32 = 0;
    loop {
        flush_link_events(&mut link, &events);
        let connect = config
            .transport
            .connect_with_max_line(connect_timeout, config.max_line);
        tokio::pin!(connect);
        let result = loop {
            tokio::select! {
                r = &mut connect => break r,
                c = commands.recv() => {
                    if !apply(&mut link, secs(epoch), c) {
                        return;
                    }
                }
            }
        };
        match result {
            Ok(framed) => {
                let t = secs(epoch);
                tracing::info!(%target, "frontseat connected");
                events.send(FrontseatEvent::Connected {
                    t,
                    target: target.clone(),
                });
                link.on_connected(t);
                let mut heard = false;
                let end = session(
                    framed,
                    &mut link,
                    &mut commands,
                    &events,
                    &config,
                    epoch,
                    &mut heard,
                )
                .await;
                // Only a connection that brought a sentence resets the backoff: a peer that
                // accepts and hangs up at once (a dead serial bridge) is a failure too.
                if heard {
                    failures = 0;
                } else {
                    failures += 1;
                }
                let t = secs(epoch);
                link.on_disconnected(t);
                flush_link_events(&mut link, &events);
                match end {
                    SessionEnd::Shutdown => return,
                    SessionEnd::Lost(reason) => {
                        tracing::warn!(%target, %reason, "frontseat connection lost");
                        events.send(FrontseatEvent::Disconnected { t, reason });
                    }
                }
            }
            Err(e) => {
                tracing::warn!(error = %e, "frontseat connect failed");
                failures += 1;
            }
        }
        let delay_s = config.backoff_s(failures.saturating_sub(1));
        let t = secs(epoch);
        tracing::info!(%target, attempt = failures + 1, delay_s, "frontseat reconnecting");
        events.send(FrontseatEvent::Reconnecting {
            t,
            attempt: failures + 1,
            delay_s,
        });
        let wake = tokio::time::sleep(Duration::from_secs_f64(delay_s.max(0.0)));
        tokio::pin!(wake);
        loop {
            tokio::select! {
                _ = &mut wake => break,
                c = commands.recv() => {
                    if !apply(&mut link, secs(epoch), c) {
                        return;
                    }
                    flush_link_events(&mut link, &events);
                }
            }
        }
    }
}

async fn session(
    mut framed: FramedTransport,
    link: &mut FrontseatLink,
    commands: &mut mpsc::Receiver<FrontseatCommand>,
    events: &EventSink,
    config: &FrontseatConfig,
    epoch: Instant,
    heard: &mut bool,
) -> SessionEnd {
    let write_timeout = Duration::from_secs_f64(config.write_timeout_s.max(0.001));
    let mut last_bytes = secs(epoch);
    link.poll(last_bytes);
    loop {
        for s in link.take_transmits() {
            let line = s.to_line();
            events.send(FrontseatEvent::Line {
                t: secs(epoch),
                direction: Direction::Out,
                line: line.trim_end().to_string(),
            });
            match tokio::time::timeout(write_timeout, framed.send(s)).await {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return SessionEnd::Lost(format!("write failed: {e}")),
                Err(_) => {
                    return SessionEnd::Lost(format!(
                        "write took longer than {} s",
                        config.write_timeout_s
                    ))
                }
            }
        }
        flush_link_events(link, events);

        let now = secs(epoch);
        let mut wake = link.next_deadline().unwrap_or(now + 1.0);
        if let Some(silence) = config.silence_reconnect_s {
            wake = wake.min(last_bytes + silence);
        }
        let sleep =
            tokio::time::sleep_until(epoch + Duration::from_secs_f64(wake.max(now).max(0.0)));
        tokio::select! {
            item = framed.next() => {
                let t = secs(epoch);
                match item {
                    Some(Ok(d)) => {
                        last_bytes = t;
                        events.send(FrontseatEvent::Line { t, direction: Direction::In, line: d.line });
                        match d.result {
                            Ok(s) => {
                                *heard = true;
                                link.on_sentence(t, &s);
                                if let Some(e) = parsed_event(t, s) {
                                    events.send(e);
                                }
                            }
                            Err(error) => {
                                tracing::debug!(%error, "frontseat decode error");
                                events.send(FrontseatEvent::DecodeError { t, error });
                            }
                        }
                    }
                    Some(Err(e)) => return SessionEnd::Lost(format!("read failed: {e}")),
                    None => return SessionEnd::Lost("end of stream".to_string()),
                }
            }
            c = commands.recv() => {
                if !apply(link, secs(epoch), c) {
                    return SessionEnd::Shutdown;
                }
            }
            _ = sleep => {}
        }
        let now = secs(epoch);
        link.poll(now);
        if let Some(silence) = config.silence_reconnect_s {
            if now - last_bytes > silence {
                flush_link_events(link, events);
                return SessionEnd::Lost(format!("no bytes for {silence} s"));
            }
        }
    }
}

fn parsed_event(t: f64, s: Sentence) -> Option<FrontseatEvent> {
    Some(match s {
        Sentence::Osi(osi) => FrontseatEvent::Osi { t, osi },
        Sentence::Compass(compass) => FrontseatEvent::Compass { t, compass },
        Sentence::Gprmc(gprmc) => FrontseatEvent::Gprmc { t, gprmc },
        Sentence::Opi(opi) => FrontseatEvent::Opi { t, opi },
        Sentence::Ack(ack) => FrontseatEvent::Ack { t, ack },
        _ => return None,
    })
}
