//! The async frontseat task around [`FrontseatLink`]: owns the transport, reconnects with
//! backoff, feeds the link its bytes and time, writes what it asks, and reports to the executive.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use futures::{SinkExt, StreamExt};
use message_text::Num;
use tokio::sync::mpsc;
use tokio::time::Instant;

use super::config::FrontseatConfig;
use super::event::{Direction, FrontseatEvent};
use super::link::{FrontseatLink, LinkEvent};
use super::settings::HelmCommand;
use crate::codec::Decoded;
use crate::sentence::{OmStart, Sentence};
use crate::transport::{FramedTransport, TransportError};

/// What the executive sends to the task.
#[derive(Debug, Clone, PartialEq)]
pub enum FrontseatCommand {
    Hold(HelmCommand),
    Release,
    /// `$OMSTART` until acknowledged or out of attempts ([`FrontseatLink::start_mission`]).
    StartMission(OmStart),
    /// Release, then `$OMSTOP` until acknowledged ([`FrontseatLink::stop_mission`]).
    StopMission,
    /// `$OJW` ([`FrontseatLink::jump_to_waypoint`]).
    JumpToWaypoint(u32),
    Shutdown,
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
    /// Start the frontseat's mission; the answer comes as `Link(Mission { .. })` events.
    pub async fn start_mission(&self, start: OmStart) -> Result<(), TaskEnded> {
        self.send(FrontseatCommand::StartMission(start)).await
    }
    /// Release the helm and send `$OMSTOP` until it is acknowledged (`Link(Mission {
    /// event: Acknowledged { command: OmStop } })`).
    pub async fn stop_mission(&self) -> Result<(), TaskEnded> {
        self.send(FrontseatCommand::StopMission).await
    }
    pub async fn jump_to_waypoint(&self, waypoint: u32) -> Result<(), TaskEnded> {
        self.send(FrontseatCommand::JumpToWaypoint(waypoint)).await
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
                tracing::warn!(%condition, "frontseat condition raised")
            }
            LinkEvent::ConditionCleared { condition, .. } => {
                tracing::info!(%condition, "frontseat condition cleared")
            }
            LinkEvent::Mission { event, .. } => {
                tracing::info!(%event, "frontseat mission control")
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
        Some(FrontseatCommand::StartMission(start)) => link.start_mission(now, start),
        Some(FrontseatCommand::StopMission) => link.stop_mission(now),
        Some(FrontseatCommand::JumpToWaypoint(wp)) => link.jump_to_waypoint(now, wp),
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
    let mut failures: u32 = 0;
    loop {
        flush_link_events(&mut link, &events);
        let Some(result) = connect(&config, &mut link, &mut commands, epoch).await else {
            return;
        };
        match result {
            Ok(framed) => {
                let (end, heard) =
                    connected(framed, &mut link, &mut commands, &events, &config, epoch).await;
                // Only a connection that brought a sentence resets the backoff: a peer that
                // accepts and hangs up at once (a dead serial bridge) is a failure too.
                failures = if heard { 0 } else { failures + 1 };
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
        if !wait_to_reconnect(&config, &mut link, &mut commands, &events, epoch, failures).await {
            return;
        }
    }
}

/// One connection attempt, taking the executive's commands meanwhile; `None`: shut down.
async fn connect(
    config: &FrontseatConfig,
    link: &mut FrontseatLink,
    commands: &mut mpsc::Receiver<FrontseatCommand>,
    epoch: Instant,
) -> Option<Result<FramedTransport, TransportError>> {
    let timeout = Duration::from_secs_f64(config.connect_timeout_s.max(0.001));
    let connect = config
        .transport
        .connect_with_max_line(timeout, config.max_line);
    tokio::pin!(connect);
    loop {
        tokio::select! {
            r = &mut connect => return Some(r),
            c = commands.recv() => {
                if !apply(link, secs(epoch), c) {
                    return None;
                }
            }
        }
    }
}

/// A connection from its first byte to its end: how it ended and whether it brought a sentence.
async fn connected(
    mut framed: FramedTransport,
    link: &mut FrontseatLink,
    commands: &mut mpsc::Receiver<FrontseatCommand>,
    events: &EventSink,
    config: &FrontseatConfig,
    epoch: Instant,
) -> (SessionEnd, bool) {
    framed.codec_mut().set_checksum_policy(config.checksum);
    let t = secs(epoch);
    let target = config.transport.to_string();
    tracing::info!(%target, "frontseat connected");
    events.send(FrontseatEvent::Connected { t, target });
    link.on_connected(t);
    let mut heard = false;
    let end = session(framed, link, commands, events, config, epoch, &mut heard).await;
    (end, heard)
}

/// The back-off before the next attempt, taking commands meanwhile; false: shut down.
async fn wait_to_reconnect(
    config: &FrontseatConfig,
    link: &mut FrontseatLink,
    commands: &mut mpsc::Receiver<FrontseatCommand>,
    events: &EventSink,
    epoch: Instant,
    failures: u32,
) -> bool {
    let delay_s = config.backoff_s(failures.saturating_sub(1));
    let t = secs(epoch);
    let target = config.transport.to_string();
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
            _ = &mut wake => return true,
            c = commands.recv() => {
                if !apply(link, secs(epoch), c) {
                    return false;
                }
                flush_link_events(link, events);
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
    let mut last_bytes = secs(epoch);
    link.poll(last_bytes);
    loop {
        if let Err(end) = write_transmits(&mut framed, link, events, config, epoch).await {
            return end;
        }
        flush_link_events(link, events);

        let now = secs(epoch);
        let mut wake = link.next_deadline().unwrap_or(now + 1.0);
        if let Some(silence) = config.silence_reconnect_s {
            wake = wake.min(last_bytes + silence);
        }
        let sleep = tokio::time::sleep_until(instant_at(epoch, wake.max(now)));
        tokio::select! {
            item = framed.next() => {
                let t = secs(epoch);
                match item {
                    Some(Ok(d)) => {
                        last_bytes = t;
                        *heard |= on_line(link, events, t, d);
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
            // At the deadline, not after: the wake is set to it, and on tokio's paused time a
            // strict test looped there forever (the clock never moved on).
            if now - last_bytes >= silence {
                flush_link_events(link, events);
                return SessionEnd::Lost(format!("no bytes for {} s", Num(silence)));
            }
        }
    }
}

/// Writes what the link has to send, each line's event at the time its last byte left.
async fn write_transmits(
    framed: &mut FramedTransport,
    link: &mut FrontseatLink,
    events: &EventSink,
    config: &FrontseatConfig,
    epoch: Instant,
) -> Result<(), SessionEnd> {
    let write_timeout = Duration::from_secs_f64(config.write_timeout_s.max(0.001));
    for s in link.take_transmits() {
        let line = s.to_line();
        match tokio::time::timeout(write_timeout, framed.send(s)).await {
            Ok(Ok(())) => events.send(FrontseatEvent::Line {
                t: secs(epoch) + config.transport.wire_seconds(line.len()),
                direction: Direction::Out,
                line: line.trim_end().to_string(),
            }),
            Ok(Err(e)) => return Err(SessionEnd::Lost(format!("write failed: {e}"))),
            Err(_) => {
                return Err(SessionEnd::Lost(format!(
                    "write took longer than {} s",
                    Num(config.write_timeout_s)
                )))
            }
        }
    }
    Ok(())
}

/// A line read at `t`: its events, and the link told of its sentence; whether it was one.
fn on_line(link: &mut FrontseatLink, events: &EventSink, t: f64, d: Decoded) -> bool {
    events.send(FrontseatEvent::Line {
        t,
        direction: Direction::In,
        line: d.line,
    });
    match d.result {
        Ok(s) => {
            link.on_sentence(t, &s);
            if let Some(e) = parsed_event(t, s) {
                events.send(e);
            }
            true
        }
        Err(error) => {
            tracing::debug!(%error, "frontseat decode error");
            events.send(FrontseatEvent::DecodeError { t, error });
            false
        }
    }
}

/// The first instant at which `epoch.elapsed()` reads at least `t` seconds: where to sleep to
/// for a [`FrontseatLink::next_deadline`] counted from `epoch`. A deadline of 0.2 + 0.2 + 0.2 s
/// is one ulp past 0.6 s: slept to the nanosecond it rounds to, the clock then read 0.6 s, short
/// of it, and on tokio's paused time the session woke there forever (the clock never moved on).
pub fn instant_at(epoch: Instant, t: f64) -> Instant {
    let t = t.max(0.0);
    let mut d = Duration::try_from_secs_f64(t).unwrap_or(Duration::MAX / 4);
    // a nanosecond is more than an ulp of any mission time under about 10^7 s: one step, rarely two
    for _ in 0..1000 {
        if d.as_secs_f64() >= t {
            break;
        }
        d += Duration::from_nanos(1);
    }
    epoch + d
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_deadline_is_slept_to_an_instant_that_reads_at_least_it() {
        // the calibration mission's poll deadline: past 0.6 s by an ulp, which the nearest
        // nanosecond is not
        let sum = 0.2 + 0.2 + 0.2;
        assert!(sum > 0.6 && Duration::from_secs_f64(sum).as_secs_f64() < sum);
        let epoch = Instant::now();
        let mut t = 0.0;
        for _ in 0..20_000 {
            t += 0.2;
            let slept = (instant_at(epoch, t) - epoch).as_secs_f64();
            assert!(slept >= t && slept - t < 2e-9, "{t}: slept to {slept}");
        }
        assert_eq!(instant_at(epoch, -1.0), epoch);
    }
}
