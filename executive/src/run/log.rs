//! The log task of a run: it writes records as they come, holding them until the ENU origin is
//! known (a first-fix origin) in a bounded buffer whose drops are logged, and the handle the
//! shell sends them through. The live view is
//! tapped here, after each write: it gets the same records as the log, off the control loop, and
//! never makes the log wait ([`live::LiveTx::publish`] drops and counts when it is behind).

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tokio::sync::{mpsc, oneshot};
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;

use super::RunError;
use crate::core::Clock;
use estimation::geodesy::Geodetic;
use telemetry::write::{LogConfig, LogError, LogFile, LogSummary, LogWriter, RunInfo};
use telemetry::{LogEvent, LogLevel, Telemetry};

/// Records the shell may queue before it waits for the writer.
const QUEUE: usize = 65_536;

/// Wall time between the writer's checks for a timed flush.
const FLUSH_CHECK: Duration = Duration::from_millis(100);

/// Records held at most before the ENU origin is known: at the lab's 1 Hz poll a frontseat
/// without a fix gives about 10 records a second (raw lines both ways, parsed records, events),
/// so about half an hour, a few MiB; a GPS that never locks cannot grow the executive's memory.
pub(super) const PRE_ORIGIN_CAP: usize = 16_384;

/// Records held until the ENU origin is known, at most `cap`; past it the oldest are dropped
/// (and counted): the log stays one unbroken stretch up to the first fix, the records that
/// explain it (the frontseat's last lines, the fix's own), and the start is kept anyway in the
/// file's metadata (vehicle, start time, config, run id).
#[derive(Debug)]
pub(super) struct PreOriginBuffer {
    cap: usize,
    held: VecDeque<(f64, Telemetry)>,
    dropped: u64,
}

impl PreOriginBuffer {
    pub(super) fn new(cap: usize) -> Self {
        PreOriginBuffer {
            cap: cap.max(1),
            held: VecDeque::new(),
            dropped: 0,
        }
    }

    pub(super) fn push(&mut self, t: f64, record: Telemetry) {
        if self.held.len() == self.cap {
            self.held.pop_front();
            self.dropped += 1;
        }
        self.held.push_back((t, record));
    }

    /// The records held, oldest first, then (when any were dropped) the event and the
    /// `/link/counters` record (link "log") that say how many, at the newest one's time.
    pub(super) fn drain(&mut self) -> Vec<(f64, Telemetry)> {
        let mut out: Vec<(f64, Telemetry)> = self.held.drain(..).collect();
        if self.dropped > 0 {
            let (dropped, cap) = (self.dropped, self.cap);
            let t = out.last().map_or(f64::NAN, |(t, _)| *t);
            let message = format!(
                "{dropped} records from before the ENU origin was known were dropped, the \
                 oldest first (at most {cap} are held)"
            );
            let event = LogEvent::new(t, LogLevel::Warning, "log", "pre_origin_dropped", message)
                .with_numbers(&[("dropped", dropped as f64), ("held", cap as f64)]);
            out.push((t, Telemetry::LogEvent(event)));
            let counts = [("pre_origin_dropped".to_string(), dropped)].into();
            let counters = telemetry::LinkCounters {
                link: "log".into(),
                counts,
            };
            out.push((t, Telemetry::LinkCounters(counters)));
            self.dropped = 0;
        }
        out
    }
}

// The origin goes once a run and every record by value: boxing the record would cost an
// allocation per message for a variant that is almost never the other one.
#[allow(clippy::large_enum_variant)]
enum LogMsg {
    Record { t: f64, record: Telemetry },
    Origin(Geodetic),
}

/// What the log file is opened with, besides its origin.
pub(super) struct LogSetup {
    pub(super) config: LogConfig,
    pub(super) vehicle: String,
    pub(super) config_text: String,
    /// Known from the configuration; else the first fix gives it.
    pub(super) origin: Option<Geodetic>,
    pub(super) clock: Arc<dyn Clock>,
    /// Shared by the executives of one run (see [`telemetry::write::epoch_run_id`]).
    pub(super) run_id: String,
    /// The live view, and the vehicle id its topics are named by.
    pub(super) live: Option<(live::LiveTx, u32)>,
}

/// The writer, once the origin is known, and what came before it.
struct LogSink {
    config: LogConfig,
    vehicle: String,
    config_text: String,
    start: SystemTime,
    run_id: String,
    /// The file opened at the start, until the origin is known.
    file: Option<LogFile>,
    writer: Option<LogWriter>,
    pending: PreOriginBuffer,
}

impl LogSink {
    /// Opens the file at `origin` and writes what was held; a second origin is ignored.
    fn open(&mut self, origin: Geodetic) -> Result<(), LogError> {
        if self.writer.is_some() {
            return Ok(());
        }
        let info = RunInfo {
            vehicle: self.vehicle.clone(),
            start: self.start,
            config_toml: self.config_text.clone(),
            origin,
            run_id: self.run_id.clone(),
        };
        let mut w = match self.file.take() {
            Some(file) => LogWriter::create_in(file, self.config.clone(), info)?,
            None => LogWriter::create(self.config.clone(), info)?,
        };
        for (t, r) in self.pending.drain() {
            w.write_telemetry(t, t, &r)?;
        }
        self.writer = Some(w);
        Ok(())
    }

    fn write(&mut self, t: f64, record: &Telemetry) -> Result<(), LogError> {
        match self.writer.as_mut() {
            Some(w) => w.write_telemetry(t, t, record),
            None => {
                self.pending.push(t, record.clone());
                Ok(())
            }
        }
    }

    fn finish(mut self) -> Result<LogSummary, LogError> {
        // No fix ever came: keep what was seen, with an unknown origin.
        self.open(Geodetic::new(f64::NAN, f64::NAN, f64::NAN))?;
        match self.writer {
            Some(w) => w.finish(),
            None => unreachable!("opened above"),
        }
    }
}

/// The log task; a write that fails is told to the shell at once (`failed`), which stops the
/// run: it never runs on unlogged.
async fn log_task(
    rx: mpsc::Receiver<LogMsg>,
    setup: LogSetup,
    start: SystemTime,
    file: LogFile,
    failed: oneshot::Sender<String>,
) -> Result<LogSummary, LogError> {
    let written = write_all(rx, setup, start, file).await;
    if let Err(e) = &written {
        let _ = failed.send(with_causes(e));
    }
    written
}

/// An error and its causes, each once (the OS's reason, e.g. "File too large (os error 27)", is
/// often two sources down, under an MCAP error that does not show it).
fn with_causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let part = c.to_string();
        if !text.contains(&part) {
            text = format!("{text}: {part}");
        }
        cause = c.source();
    }
    text
}

async fn write_all(
    mut rx: mpsc::Receiver<LogMsg>,
    setup: LogSetup,
    start: SystemTime,
    file: LogFile,
) -> Result<LogSummary, LogError> {
    let mut sink = LogSink {
        config: setup.config,
        vehicle: setup.vehicle,
        config_text: setup.config_text,
        start,
        run_id: setup.run_id,
        file: Some(file),
        writer: None,
        pending: PreOriginBuffer::new(PRE_ORIGIN_CAP),
    };
    if let Some(o) = setup.origin {
        sink.open(o)?;
    }
    let mut flush = tokio::time::interval(FLUSH_CHECK);
    flush.set_missed_tick_behavior(MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            msg = rx.recv() => match msg {
                None => break,
                Some(LogMsg::Origin(o)) => sink.open(o)?,
                Some(LogMsg::Record { t, record }) => {
                    sink.write(t, &record)?;
                    if let Some((live, vehicle)) = &setup.live {
                        live.publish(Some(*vehicle), t, record);
                    }
                }
            },
            _ = flush.tick() => {
                if let Some(w) = sink.writer.as_mut() {
                    w.maybe_flush(setup.clock.now())?;
                }
            }
        }
    }
    sink.finish()
}

/// The shell's end of the log task.
pub(super) struct Logger {
    tx: mpsc::Sender<LogMsg>,
    task: JoinHandle<Result<LogSummary, LogError>>,
    origin_sent: bool,
    /// Why the task stopped writing, once it has.
    failure: oneshot::Receiver<String>,
}

impl Logger {
    /// Creates the log file now (so a run whose log cannot be written never commands the
    /// vehicle), then starts the task that writes it.
    pub(super) fn start(setup: LogSetup) -> Result<Logger, LogError> {
        // The file's start is the run's UTC, not the wall's (the lab's simulated UTC).
        let start = UNIX_EPOCH + Duration::try_from_secs_f64(setup.clock.now()).unwrap_or_default();
        let file = LogWriter::reserve(&setup.config, &setup.vehicle, start)?;
        let (tx, rx) = mpsc::channel(QUEUE);
        let origin_sent = setup.origin.is_some();
        let (failed, failure) = oneshot::channel();
        let task = tokio::spawn(log_task(rx, setup, start, file, failed));
        Ok(Logger {
            tx,
            task,
            origin_sent,
            failure,
        })
    }

    /// Resolves when the log cannot be written any more, with why (poll it only until then).
    pub(super) async fn failed(&mut self) -> String {
        (&mut self.failure)
            .await
            .unwrap_or_else(|_| "the log task ended".to_string())
    }

    pub(super) async fn record(&self, t: f64, record: Telemetry) {
        // A failed log ends the run (`failed`); a record sent meanwhile is lost, never waited on.
        let _ = self.tx.send(LogMsg::Record { t, record }).await;
    }

    pub(super) async fn records(&self, t: f64, records: Vec<Telemetry>) {
        for r in records {
            self.record(t, r).await;
        }
    }

    /// An event of the executive itself, of `kind` with its numbers.
    pub(super) async fn event(&self, t: f64, kind: &str, numbers: &[(&str, f64)], message: String) {
        let e = LogEvent::new(t, LogLevel::Info, "executive", kind, message);
        self.record(t, Telemetry::LogEvent(e.with_numbers(numbers)))
            .await;
    }

    /// Gives the writer the core's frame origin once it is known.
    pub(super) async fn origin(&mut self, origin: Option<Geodetic>) {
        let Some(o) = origin.filter(|_| !self.origin_sent) else {
            return;
        };
        self.origin_sent = true;
        let _ = self.tx.send(LogMsg::Origin(o)).await;
    }

    /// Closes the log (with its index) once every record queued is written.
    pub(super) async fn finish(self) -> Result<LogSummary, RunError> {
        drop(self.tx);
        let written = self
            .task
            .await
            .map_err(|e| RunError::Mission(format!("log task failed: {e}")))?;
        Ok(written?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numbered(k: u32) -> Telemetry {
        Telemetry::LogEvent(LogEvent::new(
            f64::from(k),
            LogLevel::Info,
            "test",
            "test",
            k.to_string(),
        ))
    }

    fn message(r: &Telemetry) -> String {
        match r {
            Telemetry::LogEvent(e) => e.message.clone(),
            other => format!("{other:?}"),
        }
    }

    /// Past its cap the buffer drops the oldest records, and its drain says how many, once.
    #[test]
    fn the_pre_origin_buffer_keeps_the_newest_and_counts_the_dropped() {
        let mut held = PreOriginBuffer::new(3);
        for k in 0..5 {
            held.push(f64::from(k), numbered(k));
        }
        let out = held.drain();
        let kept: Vec<String> = out[..3].iter().map(|(_, r)| message(r)).collect();
        assert_eq!(kept, ["2", "3", "4"]);
        assert_eq!(out.len(), 5, "{out:?}");
        let (t, said) = (out[3].0, message(&out[3].1));
        assert_eq!(t, 4.0);
        assert_eq!(
            said,
            "2 records from before the ENU origin was known were dropped, the oldest first (at \
             most 3 are held)"
        );
        match &out[4].1 {
            Telemetry::LinkCounters(c) => {
                assert_eq!(c.link, "log");
                assert_eq!(c.counts["pre_origin_dropped"], 2);
            }
            other => panic!("not the counters: {other:?}"),
        }
        assert!(held.drain().is_empty(), "said once");
        // Under the cap: nothing dropped, nothing said.
        let mut held = PreOriginBuffer::new(3);
        held.push(0.0, numbered(0));
        assert_eq!(held.drain().len(), 1);
    }

    /// Through the writer: the log holds the kept records, then the drop's event and counter.
    #[test]
    fn dropped_pre_origin_records_are_reported_in_the_log() {
        let dir = tempfile::tempdir().expect("tempdir");
        let config = LogConfig {
            dir: dir.path().to_path_buf(),
            sync: false,
            ..LogConfig::default()
        };
        let start = UNIX_EPOCH + Duration::from_secs(1_800_000_000);
        let file = LogWriter::reserve(&config, "0", start).expect("reserve");
        let mut sink = LogSink {
            config,
            vehicle: "0".into(),
            config_text: String::new(),
            start,
            run_id: "test".into(),
            file: Some(file),
            writer: None,
            pending: PreOriginBuffer::new(4),
        };
        for k in 0..10 {
            sink.write(f64::from(k), &numbered(k)).expect("held");
        }
        sink.open(Geodetic {
            lat_deg: 40.0,
            lon_deg: -74.0,
            alt_m: 0.0,
        })
        .expect("open");
        sink.write(10.0, &numbered(10)).expect("write");
        let summary = sink.finish().expect("finish");
        let path = summary.files.last().expect("a file");
        let (_, messages, _) = telemetry::read::read_all(path).expect("read");
        let events: Vec<LogEvent> = messages
            .iter()
            .filter(|m| &*m.topic == "/events")
            .map(|m| m.decode().expect("an event"))
            .collect();
        let said: Vec<&str> = events.iter().map(|e| e.message.as_str()).collect();
        assert_eq!(&said[..4], ["6", "7", "8", "9"]);
        assert_eq!(events[4].kind, "pre_origin_dropped", "{said:?}");
        assert_eq!(events[4].number("dropped"), Some(6.0));
        assert_eq!(said[5], "10");
        let counters: Vec<serde_json::Value> = messages
            .iter()
            .filter(|m| &*m.topic == "/link/counters")
            .filter_map(|m| m.decode().ok())
            .collect();
        assert_eq!(counters.len(), 1);
        assert_eq!(counters[0]["counts"]["pre_origin_dropped"], 6);
    }
}
