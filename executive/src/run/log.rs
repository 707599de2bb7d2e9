//! The log task of a run: it writes records as they come, holding them until the ENU origin is
//! known (a first-fix origin), and the handle the shell sends them through. The live view is
//! tapped here, after each write: it gets the same records as the log, off the control loop, and
//! never makes the log wait ([`live::LiveTx::publish`] drops and counts when it is behind).

use std::sync::Arc;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio::time::MissedTickBehavior;

use super::RunError;
use crate::core::Clock;
use estimation::geodesy::Geodetic;
use telemetry::write::{GeoOrigin, LogConfig, LogError, LogFile, LogSummary, LogWriter, RunInfo};
use telemetry::{LogEvent, LogLevel, Telemetry};

/// Records the shell may queue before it waits for the writer.
const QUEUE: usize = 65_536;

/// Wall time between the writer's checks for a timed flush.
const FLUSH_CHECK: Duration = Duration::from_millis(100);

enum LogMsg {
    Record { t: f64, record: Telemetry },
    Origin(GeoOrigin),
}

/// What the log file is opened with, besides its origin.
pub(super) struct LogSetup {
    pub(super) config: LogConfig,
    pub(super) vehicle: String,
    pub(super) config_text: String,
    /// Known from the configuration; else the first fix gives it.
    pub(super) origin: Option<GeoOrigin>,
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
    pending: Vec<(f64, Telemetry)>,
}

impl LogSink {
    /// Opens the file at `origin` and writes what was held; a second origin is ignored.
    fn open(&mut self, origin: GeoOrigin) -> Result<(), LogError> {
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
        for (t, r) in self.pending.drain(..) {
            w.write_telemetry(t, t, &r)?;
        }
        self.writer = Some(w);
        Ok(())
    }

    fn write(&mut self, t: f64, record: &Telemetry) -> Result<(), LogError> {
        match self.writer.as_mut() {
            Some(w) => w.write_telemetry(t, t, record),
            None => {
                self.pending.push((t, record.clone()));
                Ok(())
            }
        }
    }

    fn finish(mut self) -> Result<LogSummary, LogError> {
        // No fix ever came: keep what was seen, with an unknown origin.
        self.open(GeoOrigin {
            lat_deg: f64::NAN,
            lon_deg: f64::NAN,
            alt_m: f64::NAN,
        })?;
        match self.writer {
            Some(w) => w.finish(),
            None => unreachable!("opened above"),
        }
    }
}

async fn log_task(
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
        pending: Vec::new(),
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
        let task = tokio::spawn(log_task(rx, setup, start, file));
        Ok(Logger {
            tx,
            task,
            origin_sent,
        })
    }

    pub(super) async fn record(&self, t: f64, record: Telemetry) {
        // A closed log ends the run at its next error; a record lost meanwhile is no worse.
        let _ = self.tx.send(LogMsg::Record { t, record }).await;
    }

    pub(super) async fn records(&self, t: f64, records: Vec<Telemetry>) {
        for r in records {
            self.record(t, r).await;
        }
    }

    /// An event of the executive itself.
    pub(super) async fn event(&self, t: f64, message: String) {
        let e = LogEvent::new(t, LogLevel::Info, "executive", message);
        self.record(t, Telemetry::LogEvent(e)).await;
    }

    /// Gives the writer the core's frame origin once it is known.
    pub(super) async fn origin(&mut self, origin: Option<Geodetic>) {
        let Some(o) = origin.filter(|_| !self.origin_sent) else {
            return;
        };
        self.origin_sent = true;
        let origin = GeoOrigin {
            lat_deg: o.lat_deg,
            lon_deg: o.lon_deg,
            alt_m: o.alt_m,
        };
        let _ = self.tx.send(LogMsg::Origin(origin)).await;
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
