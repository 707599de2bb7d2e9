//! The running shell: its main loop, the periods, the mission start and the shutdown.

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use message_text::Num;
use tokio::time::Instant;

use super::frontseat_task::FrontseatTask;
use super::links::Links;
use super::log::Logger;
use super::{Checked, RunError, RunOptions, RunReport, Setup, MAX_LATENCY_SAMPLES};
use crate::config::ExecutiveConfig;
use crate::core::clock::wall;
use crate::core::{
    AbortProgress, Clock, ExecutiveCore, FeedTargets, FleetReport, HelmAction, PeriodScheduler,
};
use crate::vehicle::{CommandWritten, Frontseat, MissionRequest, RequestProgress};
use mission::config::MissionConfig;
use telemetry::Telemetry;

/// Wall seconds from a frontseat answer to the command computed from it being written.
#[derive(Debug, Default)]
struct LatencyProbe {
    /// Link time of the answer whose command is not written yet.
    pending: Option<f64>,
    samples: Vec<f64>,
}

impl LatencyProbe {
    /// The core said a helm command went out.
    fn on_command(&mut self, written: CommandWritten) {
        if let Some(a) = self.pending.take() {
            if self.samples.len() < MAX_LATENCY_SAMPLES {
                self.samples.push(written.t - a);
            }
        }
    }
}

/// One event's time, read once: UTC for the core, and the scheduler's monotonic time.
#[derive(Debug, Clone, Copy)]
struct Now {
    utc: f64,
    /// Since the scheduler's time zero.
    mono: Duration,
}

/// What woke the main loop.
enum Wake<E> {
    Shutdown,
    LogFailed(String),
    Frontseat(Option<E>),
    /// Boxed: a peer's report or a feed set is far larger than the other wakes.
    Input(Box<Input>),
    Timer,
}

/// An input that runs no period.
enum Input {
    Peer(FleetReport),
    PeerDetection(crate::core::SharedDetection),
    Receiver(drivers::receiver::ReceivedLine),
    Feed(FeedTargets),
    /// A link's counters, for the log only.
    Counters(Telemetry),
}

/// A period to run, and the link time of the answer it acts on (none for the fallback).
struct Due {
    answer_t: Option<f64>,
}

/// A running executive: the core and everything the shell moves its inputs and outputs with,
/// for any frontseat protocol `F` whose link task is `T`.
struct Shell<F: Frontseat, T> {
    core: ExecutiveCore<F>,
    clock: Arc<dyn Clock>,
    log: Logger,
    frontseat: T,
    links: Links,
    scheduler: PeriodScheduler,
    /// Monotonic time zero of the scheduler.
    started: Instant,
    /// When the core's end is due ([`ExecutiveCore::end_t`]), on the same clock.
    end_at: Instant,
    periods: u64,
    latency: LatencyProbe,
    /// The live view and this vehicle's id in it, told directly when the log fails.
    live: Option<(live::LiveTx, u32)>,
}

/// How the end of a run's `$OMSTOP` went: its event's kind, the attempts, and the words.
struct StopOutcome {
    kind: &'static str,
    attempts: u32,
    message: String,
}

impl StopOutcome {
    fn new(kind: &'static str, attempts: u32, message: String) -> StopOutcome {
        StopOutcome {
            kind,
            attempts,
            message,
        }
    }
}

/// Why the main loop ended.
enum End {
    /// The log is still written: close it and report.
    Logged(&'static str),
    /// The log cannot be written: stop, say so everywhere else, and fail the run.
    LogFailed(String),
}

impl<F, T> Shell<F, T>
where
    F: Frontseat,
    T: FrontseatTask<Event = F::Event, Command = F::Command>,
{
    /// The time of an event, read once: every record of it has the same time.
    fn now(&self) -> Now {
        Now {
            utc: self.clock.now(),
            mono: self.started.elapsed(),
        }
    }

    /// Runs until the mission ends; why it ended.
    async fn main_loop(&mut self, shutdown: impl Future<Output = ()>) -> End {
        tokio::pin!(shutdown);
        loop {
            let wake = self.wait(&mut shutdown).await;
            let now = self.now();
            let due = match wake {
                Wake::Shutdown => return End::Logged("shutdown requested"),
                Wake::LogFailed(reason) => return End::LogFailed(reason),
                Wake::Frontseat(None) => return End::Logged("frontseat task ended"),
                Wake::Frontseat(Some(ev)) => self.on_frontseat(now, ev).await,
                Wake::Timer => {
                    let fallback = self.scheduler.handle_timeout(now.mono);
                    fallback.map(|_| Due { answer_t: None })
                }
                Wake::Input(input) => {
                    self.on_input(now.utc, *input).await;
                    None
                }
            };
            if let Some(end) = self.core.end(now.utc) {
                return End::Logged(end.reason());
            }
            if let Some(due) = due {
                if let Err(reason) = self.period(now.utc, due).await {
                    return End::Logged(reason);
                }
            }
        }
    }

    /// An input that runs no period: to the core (or, the link's counters, to the log).
    async fn on_input(&mut self, now: f64, input: Input) {
        let records = match input {
            Input::Peer(report) => self.core.on_peer_report(now, report),
            Input::PeerDetection(d) => self.core.on_peer_detection(now, d),
            Input::Receiver(line) => self.core.on_receiver_line(now, &line),
            Input::Feed(feed) => self.core.on_target_set(now, feed),
            Input::Counters(record) => vec![record],
        };
        self.log.records(now, records).await;
    }

    /// Sleeps until an input comes or the scheduler's timeout (or the mission's end) is up.
    async fn wait(&mut self, shutdown: &mut (impl Future<Output = ()> + Unpin)) -> Wake<F::Event> {
        let fallback = self.started + self.scheduler.poll_timeout().unwrap_or_default();
        // Once passed, the end is checked at each wake; a past deadline would spin.
        let deadline = if self.end_at > Instant::now() {
            fallback.min(self.end_at)
        } else {
            fallback
        };
        let links = &mut self.links;
        tokio::select! {
            _ = shutdown => Wake::Shutdown,
            reason = self.log.failed() => Wake::LogFailed(reason),
            ev = self.frontseat.next_event() => Wake::Frontseat(ev),
            Some(report) = links.peers.recv() => Wake::Input(Box::new(Input::Peer(report))),
            Some(feed) = links.feed.recv() => Wake::Input(Box::new(Input::Feed(feed))),
            Some(d) = links.detections.recv() => Wake::Input(Box::new(Input::PeerDetection(d))),
            Some(line) = links.receiver.recv() => Wake::Input(Box::new(Input::Receiver(line))),
            Some(record) = links.counters.recv() => Wake::Input(Box::new(Input::Counters(record))),
            _ = tokio::time::sleep_until(deadline) => Wake::Timer,
        }
    }

    /// Asks the frontseat to start mission `name` and waits (feeding the core every event
    /// meanwhile) until it is confirmed or the link gives up; Err with the reason.
    async fn start_mission(&mut self, name: &str) -> Result<(), String> {
        let request = F::START;
        self.frontseat
            .start_mission(name)
            .await
            .map_err(|e| format!("start mission {name}: {e}"))?;
        let wait = self.frontseat.start_bound() + START_MISSION_SLACK;
        let until = Instant::now() + wait;
        loop {
            let ev = match tokio::time::timeout_at(until, self.frontseat.next_event()).await {
                Ok(Some(ev)) => ev,
                Ok(None) => return Err(format!("start mission {name}: frontseat task ended")),
                Err(_) => {
                    return Err(format!(
                        "start mission {name}: no outcome within {:.1} s",
                        wait.as_secs_f64()
                    ))
                }
            };
            let outcome = match F::request_progress(&ev) {
                Some((MissionRequest::Start, RequestProgress::Confirmed)) => Some(Ok(())),
                Some((MissionRequest::Start, RequestProgress::Failed { attempts })) => {
                    Some(Err(format!(
                        "start mission {name}: the frontseat confirmed no {request} after \
                         {attempts} attempt(s) (neither acknowledged nor shown running)"
                    )))
                }
                _ => None,
            };
            let _ = self.on_frontseat(self.now(), ev).await;
            if let Some(outcome) = outcome {
                return outcome;
            }
        }
    }

    async fn on_frontseat(&mut self, now: Now, ev: F::Event) -> Option<Due> {
        let records = self.core.on_frontseat(now.utc, &ev);
        self.log.records(now.utc, records).await;
        let origin = self.core.frame().map(|f| f.origin());
        self.log.origin(origin).await;
        if let Some(written) = F::command_written(&ev) {
            self.latency.on_command(written);
        }
        let answer_t = F::answer_t(&ev)?;
        let answer = self.scheduler.on_answer(now.mono);
        answer.map(|_| Due {
            answer_t: Some(answer_t),
        })
    }

    /// One period: the core's, timed; its helm to the frontseat when it changed, its records to
    /// the log, its report to the fleet when due. Err: the frontseat task ended.
    async fn period(&mut self, now: f64, due: Due) -> Result<(), &'static str> {
        self.core
            .on_frontseat_dropped(self.frontseat.dropped_events());
        let started = std::time::Instant::now();
        let period = self.core.period(now);
        let period = period.timed(started.elapsed());
        self.periods += 1;
        if period.helm_changed {
            let sent = match period.helm {
                HelmAction::Hold(c) => self.frontseat.hold(c).await,
                HelmAction::Release => self.frontseat.release().await,
                // The core logs how it goes (acknowledged, failed) from the link's events.
                HelmAction::Abort => self.frontseat.stop_mission().await,
            };
            if sent.is_err() {
                return Err("frontseat task ended");
            }
            if matches!(period.helm, HelmAction::Hold(_)) {
                self.latency.pending = due.answer_t;
            }
        }
        self.log.records(now, period.records).await;
        if let (Some(tx), Some(report)) = (self.links.fleet_tx.as_mut(), period.send_report) {
            if let Err(e) = tx.send(now, &report).await {
                tracing::warn!(error = %e, "fleet report not sent");
            }
        }
        if let Some(tx) = self.links.fleet_tx.as_mut() {
            for detection in period.share {
                let payload = crate::core::FleetPayload::Detection { detection };
                if let Err(e) = tx.send(now, &payload).await {
                    tracing::warn!(error = %e, "detection not sent");
                }
            }
        }
        Ok(())
    }

    /// Hands the vehicle back, as every end does (the run's end, an abort's, a failed start, a
    /// service stop, a failed log): the helm released and the protocol's stop (`F::STOP`, the
    /// Iver2's `$OMSTOP`) through the link until confirmed, or until the link gives up after its
    /// own attempts, and never longer than those plus [`STOP_SLACK`]. An abort's stop already
    /// confirmed is not sent again. Each link event goes to the core, and its records to the
    /// log when `logged`. Returns the outcome.
    async fn stop_frontseat(&mut self, logged: bool) -> StopOutcome {
        let stop = F::STOP;
        if let AbortProgress::Acknowledged { attempts } = self.core.abort_progress() {
            let message =
                format!("the abort's {stop} was acknowledged already ({attempts} attempt(s))");
            return StopOutcome::new("stop_acknowledged_already", attempts, message);
        }
        if self.frontseat.stop_mission().await.is_err() {
            let message = format!("{stop} not sent: the frontseat task has ended");
            return StopOutcome::new("stop_not_sent", 0, message);
        }
        // The link's own times are wall seconds (scaled at the start, as the task's).
        let bound = self.frontseat.stop_bound();
        let wait = bound.saturating_add(STOP_SLACK);
        let until = Instant::now() + wait;
        let mut attempts = 0;
        let unacknowledged = |attempts: u32, why: String| {
            let message = format!(
                "{stop} not acknowledged after {attempts} attempt(s){why}: the frontseat's \
                 mission may still run"
            );
            StopOutcome::new("stop_unacknowledged", attempts, message)
        };
        loop {
            let ev = match tokio::time::timeout_at(until, self.frontseat.next_event()).await {
                Ok(Some(ev)) => ev,
                Ok(None) => return unacknowledged(attempts, ", the frontseat task ended".into()),
                Err(_) => {
                    let within = format!(" within {} s", Num(wait.as_secs_f64()));
                    return unacknowledged(attempts, within);
                }
            };
            let outcome = match F::request_progress(&ev) {
                Some((MissionRequest::Stop, RequestProgress::Sent { attempt })) => {
                    attempts = attempt;
                    None
                }
                Some((MissionRequest::Stop, RequestProgress::Confirmed)) => {
                    let message = format!(
                        "{stop} acknowledged after {attempts} attempt(s): the frontseat's \
                         mission is stopped"
                    );
                    Some(StopOutcome::new("stop_acknowledged", attempts, message))
                }
                Some((MissionRequest::Stop, RequestProgress::Failed { attempts })) => {
                    let within = format!(" in {} s", Num(bound.as_secs_f64()));
                    Some(unacknowledged(attempts, within))
                }
                _ => None,
            };
            let now = self.clock.now();
            let records = self.core.on_frontseat(now, &ev);
            if logged {
                self.log.records(now, records).await;
            }
            if let Some(outcome) = outcome {
                return outcome;
            }
        }
    }

    /// Hands the vehicle back ([`Self::stop_frontseat`]), drains what the link still reports,
    /// and closes the log.
    async fn shut_down(mut self, end_reason: &str) -> Result<RunReport, RunError> {
        let end = self.clock.now();
        let _ = self.frontseat.release().await;
        let periods = self.periods;
        let late = self.scheduler.lateness();
        let message = format!(
            "stopping: {end_reason}; commanding released after {periods} periods \
             ({} late by more than a quarter period, {} missed); sending {}",
            late.late,
            late.missed,
            F::STOP
        );
        let numbers = [
            ("periods", periods as f64),
            ("late", late.late as f64),
            ("missed", late.missed as f64),
        ];
        self.log.event(end, "stopping", &numbers, message).await;
        let stopped = self.stop_frontseat(true).await;
        let numbers = [("attempts", f64::from(stopped.attempts))];
        let (t, kind) = (self.clock.now(), stopped.kind);
        self.log.event(t, kind, &numbers, stopped.message).await;
        // Let the stop's last words go out, then drain what the link still reports.
        let drain_until = Instant::now() + SHUTDOWN_DRAIN;
        while let Ok(Some(ev)) =
            tokio::time::timeout_at(drain_until, self.frontseat.next_event()).await
        {
            let now = self.clock.now();
            let records = self.core.on_frontseat(now, &ev);
            self.log.records(now, records).await;
        }
        let now = self.clock.now();
        let dropped = self.frontseat.dropped_events();
        self.core.on_frontseat_dropped(dropped);
        let mut records = self.core.on_end(now);
        // The live view's counts so far: its clients, drops and slow-client episodes.
        if let Some((live, _)) = &self.live {
            records.push(Telemetry::LinkCounters(live.counts().record()));
        }
        self.log.records(now, records).await;
        self.frontseat.shutdown().await;
        self.links.stop();
        let progress = self.core.progress().clone();
        let shortfall = self.core.shortfall();
        Ok(RunReport {
            log: self.log.finish().await?,
            periods,
            end_time: end,
            overruns: late.late,
            missed: late.missed,
            answer_to_command_s: self.latency.samples,
            frontseat_events_dropped: dropped,
            progress,
            shortfall,
        })
    }
}

impl<F, T> Shell<F, T>
where
    F: Frontseat,
    T: FrontseatTask<Event = F::Event, Command = F::Command>,
{
    /// The log failed: release the helm first, then say so on every channel still open (the
    /// tracing output, the live view, the fleet as this vehicle's last report in state abort),
    /// drain the link without logging, and fail the run with the reason.
    async fn stop_unlogged(mut self, reason: String) -> RunError {
        let now = self.clock.now();
        let _ = self.frontseat.release().await;
        let periods = self.periods;
        let message = format!(
            "log write failed: {reason}; commanding released after {periods} periods, the run stops"
        );
        tracing::error!("{message}");
        if let Some((live, me)) = &self.live {
            let level = telemetry::LogLevel::Error;
            let event = telemetry::LogEvent::new(now, level, "log", "log_failed", &message);
            live.publish(Some(*me), now, Telemetry::LogEvent(event));
        }
        if let (Some(tx), Some(report)) = (self.links.fleet_tx.as_mut(), self.core.stop_report()) {
            if let Err(e) = tx.send(now, &report).await {
                tracing::warn!(error = %e, "last fleet report not sent");
            }
        }
        let stopped = self.stop_frontseat(false).await;
        tracing::error!("{}", stopped.message);
        // Let the release go out; what the link still says cannot be logged.
        let drain_until = Instant::now() + SHUTDOWN_DRAIN;
        while let Ok(Some(_)) =
            tokio::time::timeout_at(drain_until, self.frontseat.next_event()).await
        {}
        self.frontseat.shutdown().await;
        self.links.stop();
        let _ = self.log.finish().await;
        RunError::LogFailed(reason)
    }
}

/// Wall time the shell still listens to the frontseat after releasing it.
const SHUTDOWN_DRAIN: Duration = Duration::from_millis(200);

/// Wall time an end of run waits for the `$OMSTOP`'s outcome beyond the link's own attempts.
const STOP_SLACK: Duration = Duration::from_secs(2);

/// Runs vehicle `options.vehicle`'s mission on its Iver2 until its duration ends or `shutdown`
/// resolves; then stops commanding and closes the log (with its index). The vehicle is chosen
/// here (the Iver2's core and link task); the shell below is any vehicle's.
pub async fn run(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    options: RunOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<RunReport, RunError> {
    let Checked { setup, core } = Setup::check(mission, exec, &options)?;
    let log = setup.start_log(&options).await?;
    let links = Links::start(
        &setup.exec,
        setup.me,
        setup.clock.clone(),
        setup.scale,
        &options.datagrams,
    );
    let links = match links.await {
        Ok(links) => links,
        Err(e) => {
            let message = format!("not started: {e}");
            log.event(setup.t0, "not_started", &[], message).await;
            let _ = log.finish().await;
            return Err(e);
        }
    };
    let frontseat = setup.start_frontseat(&log).await;
    let clock = setup.clock.clone();
    let scale = setup.scale;
    let started = Instant::now();
    let mut shell = Shell {
        end_at: started + wall(core.end_t() - clock.now(), scale),
        scheduler: PeriodScheduler::new(wall(setup.dt, scale)),
        core,
        clock,
        log,
        frontseat,
        links,
        started,
        periods: 0,
        latency: LatencyProbe::default(),
        live: options.live.clone().map(|tx| (tx, setup.me)),
    };
    if let Some(name) = options.start_mission.clone() {
        if let Err(why) = shell.start_mission(&name).await {
            shell.shut_down(&why).await?;
            return Err(RunError::MissionStart(why));
        }
    }
    match shell.main_loop(shutdown).await {
        End::Logged(reason) => shell.shut_down(reason).await,
        End::LogFailed(reason) => Err(shell.stop_unlogged(reason).await),
    }
}

/// Wall time `--start-mission` waits beyond the link's own attempts for the outcome.
const START_MISSION_SLACK: Duration = Duration::from_secs(5);
