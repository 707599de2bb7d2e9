//! Running a lab: the simulator and one executive per real vehicle started, watched until the
//! mission ends or something stops it, and what the run left.

use std::future::Future;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, SystemTime};

use executive::run::Datagrams;
use executive::{ExecutiveConfig, RunOptions, RunReport};
use mission::config::MissionConfig;
use tokio::sync::watch;
use tokio::task::JoinSet;
use uvc_sim::{Endpoint, ServeOptions, Server};

use super::wiring::{fleet_clock, fleet_network, frontseat_transport};
use super::{
    io, missed_fraction, mission_text, wire_receivers, wire_transports, Demo, LabError, Pace,
    MAX_MISSED_FRACTION, OVERRUN_GRACE_S,
};

/// What the fleet run left.
#[derive(Debug)]
pub struct Outcome {
    pub reports: Vec<(u32, RunReport)>,
    /// Each real vehicle's ground-truth CSV, by id.
    pub truth: Vec<(u32, PathBuf)>,
    /// The tagged animal's ground-truth CSV, when the world has one.
    pub animal_truth: Option<PathBuf>,
    /// The UTC (Unix s) of the simulator's time 0, the truth files' time base: the executives'
    /// simulated UTC clock starts there.
    pub sim_epoch_unix: f64,
    pub interrupted: bool,
    /// The live view's counts, when it ran.
    pub live: Option<live::LiveCounts>,
}

impl Outcome {
    /// Refuses a run in which a vehicle missed more than [`MAX_MISSED_FRACTION`] of its
    /// periods, naming each such vehicle with its numbers.
    pub fn check_pace(&self) -> Result<(), LabError> {
        let behind: Vec<String> = self
            .reports
            .iter()
            .filter(|(_, r)| missed_fraction(r) > MAX_MISSED_FRACTION)
            .map(|(id, r)| {
                format!(
                    "vehicle {id} fell behind: {} periods never ran ({:.1} % > {:.0} %; {} of {} that ran started late); lower --time-scale",
                    r.missed,
                    100.0 * missed_fraction(r),
                    100.0 * MAX_MISSED_FRACTION,
                    r.overruns,
                    r.periods
                )
            })
            .collect();
        if behind.is_empty() {
            Ok(())
        } else {
            Err(LabError::Behind(behind))
        }
    }

    /// Refuses a run in which a vehicle never commanded or never circled, naming each with the
    /// reason that held it (the statistics of such a run would be of nothing).
    pub fn check_progress(&self) -> Result<(), LabError> {
        let short: Vec<String> = self
            .reports
            .iter()
            .filter_map(|(id, r)| r.shortfall.as_ref().map(|s| format!("vehicle {id} {s}")))
            .collect();
        if short.is_empty() {
            Ok(())
        } else {
            Err(LabError::ShortOfCircling(short))
        }
    }

    /// Every log file the executives wrote.
    pub fn logs(&self) -> Vec<PathBuf> {
        self.reports
            .iter()
            .flat_map(|(_, r)| r.log.files.iter().cloned())
            .collect()
    }
}

/// What a run is listening on once it has started, for the caller to print.
#[derive(Debug, Clone, Copy)]
pub struct Started<'a> {
    /// The simulator's endpoints, in the order of the demo's `ids`.
    pub endpoints: &'a [Endpoint],
    /// Each vehicle's fleet link address, likewise.
    pub fleet: &'a [SocketAddr],
    /// The vehicles' target-feed ports (none without `[executive.target_feed]`).
    pub feeds: &'a [crate::feed::FeedPort],
    /// The live view's address, when it runs.
    pub live: Option<SocketAddr>,
    /// The executives' simulated UTC at the simulator's time 0 (Unix s): what a shore station
    /// joining the run takes as `--epoch-unix` (with the same `--time-scale`).
    pub epoch_unix: f64,
}

/// Starts the simulator and one executive per real vehicle, runs them for `duration` mission
/// seconds at the demo's wall-clock time scale (the simulator's truth goes to `out`), and stops
/// everything when the mission ends, an executive fails, the grace runs out or `interrupt`
/// resolves. `started` is told where the run listens ([`Started`]) once that is known. A [`Pace::Virtual`] demo is refused: it needs a runtime
/// of its own ([`run_virtual`]).
pub async fn run_fleet(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    if demo.pace == Pace::Virtual {
        return Err(LabError::Mission(
            "a virtual-time demo runs on a paused runtime of its own: lab::demo::run_virtual"
                .into(),
        ));
    }
    run_parts(demo, out, duration, started, interrupt).await
}

/// [`run_fleet`] in virtual time: the same run on a current-thread runtime of its own whose
/// clock is paused (it jumps to the next timer whenever every task idles). Blocks the calling
/// thread until the run ends; each call has its own runtime, in-memory listeners and datagram
/// bus, so runs on several threads at once cannot meet.
pub fn run_virtual(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    if demo.pace != Pace::Virtual {
        return Err(LabError::Mission(
            "run_virtual runs a Pace::Virtual demo; a wall-clock one goes to run_fleet".into(),
        ));
    }
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .start_paused(true)
        .build()
        .map_err(io("cannot start the virtual-time runtime"))?;
    runtime.block_on(run_parts(demo, out, duration, started, interrupt))
}

async fn run_parts(
    demo: Demo,
    out: &Path,
    duration: f64,
    started: impl FnOnce(&Started),
    interrupt: impl Future<Output = ()>,
) -> Result<Outcome, LabError> {
    let time_scale = demo.pace.time_scale();
    let parts = start_parts(demo, out, started).await?;
    // Kept here until every executive has ended: a dropped sender would stop them all.
    let (stop_tx, stop_rx) = watch::channel(false);
    let tasks = spawn_executives(&parts, out, duration, time_scale, &stop_rx);
    let deadline = Duration::from_secs_f64(duration / time_scale + OVERRUN_GRACE_S);
    let ended = supervise(tasks, &stop_tx, &parts.server, deadline, interrupt).await;
    finish(parts, ended, out).await
}

/// A run's parts once the simulator, the links and the live view are up, before any executive.
struct Parts {
    server: Server,
    /// The simulated UTC of the simulator's time 0.
    epoch: SystemTime,
    clock: Arc<dyn executive::core::Clock>,
    ids: Vec<u32>,
    endpoints: Vec<Endpoint>,
    datagrams: Datagrams,
    config_text: String,
    live: Option<live::LiveServer>,
    shared: Arc<(MissionConfig, ExecutiveConfig)>,
}

/// Starts the simulator, wires the executives' links to it and starts the live view, then
/// tells `started` where the run listens.
async fn start_parts(
    demo: Demo,
    out: &Path,
    started: impl FnOnce(&Started),
) -> Result<Parts, LabError> {
    let Demo {
        pace,
        mission,
        executive: mut exec,
        sim,
        ids,
        live,
        live_any_port_if_taken,
        ..
    } = demo;
    if pace == Pace::Virtual && live.is_some() {
        return Err(LabError::Live(
            "the live view is served on the wall clock: a virtual-time run has none".into(),
        ));
    }
    let server = Server::start(
        sim,
        ServeOptions {
            truth_dir: Some(out.to_path_buf()),
            memory: pace == Pace::Virtual,
            ..ServeOptions::default()
        },
    )
    .await?;
    // The simulator's time 0 is now; the executives share one simulated UTC clock that starts
    // here.
    let (epoch, clock) = fleet_clock(pace);
    let endpoints = server.endpoints().to_vec();
    let frontseats = endpoints
        .iter()
        .map(|e| frontseat_transport(e, pace))
        .collect::<Result<Vec<_>, _>>()?;
    let (fleet, datagrams) = fleet_network(ids.len(), pace)?;
    if pace == Pace::Virtual {
        // The timed flush's fsync guards wall seconds of records against a power cut; a whole
        // virtual run takes less than that, and 1200 fsyncs (every 0.5 mission s) would be most
        // of its wall time. Chunks are still written whole on the same timer.
        exec.log.sync = false;
    }
    wire_transports(&mut exec, &ids, &frontseats, &fleet)?;
    wire_receivers(&mut exec, &ids, &endpoints, pace);
    let (feeds, datagrams) = crate::feed::wire_feeds(&mut exec, &ids, pace, datagrams)?;
    let config_text = mission_text(&mission, &exec)?;
    let live = match live {
        Some(config) => Some(start_live(&mission, &exec, config, live_any_port_if_taken).await?),
        None => None,
    };
    started(&Started {
        endpoints: &endpoints,
        fleet: &fleet,
        feeds: &feeds,
        live: live.as_ref().map(live::LiveServer::address),
        epoch_unix: executive::core::clock::unix_s(epoch),
    });
    Ok(Parts {
        server,
        epoch,
        clock,
        ids,
        endpoints,
        datagrams,
        config_text,
        live,
        shared: Arc::new((mission, exec)),
    })
}

/// What each executive task ends with: its vehicle and its run.
type Joined = (u32, Result<RunReport, executive::RunError>);

/// One executive task per real vehicle, each stopping when `stop_rx` turns true.
fn spawn_executives(
    parts: &Parts,
    out: &Path,
    duration: f64,
    time_scale: f64,
    stop_rx: &watch::Receiver<bool>,
) -> JoinSet<Joined> {
    let mut tasks = JoinSet::new();
    for &id in &parts.ids {
        let shared = Arc::clone(&parts.shared);
        let options = RunOptions {
            vehicle: id,
            time_scale,
            duration: Some(duration),
            log_dir: Some(out.to_path_buf()),
            config_text: parts.config_text.clone(),
            clock: Arc::clone(&parts.clock),
            run_id: telemetry::write::epoch_run_id(parts.epoch),
            start_mission: None,
            live: parts.live.as_ref().map(live::LiveServer::tx),
            datagrams: parts.datagrams.clone(),
        };
        let mut stop = stop_rx.clone();
        tasks.spawn(async move {
            let stopped = async move {
                let _ = stop.wait_for(|s| *s).await;
            };
            let (mission, exec) = &*shared;
            (id, executive::run(mission, exec, options, stopped).await)
        });
    }
    tasks
}

/// How the executives ended.
struct Ended {
    reports: Vec<(u32, RunReport)>,
    failures: Vec<String>,
    interrupted: bool,
}

/// Waits for every executive to end, stopping them all on the first failure, on `interrupt`,
/// when the simulator falls behind or once `deadline` (wall) has passed.
async fn supervise(
    mut tasks: JoinSet<Joined>,
    stop_tx: &watch::Sender<bool>,
    server: &Server,
    deadline: Duration,
    interrupt: impl Future<Output = ()>,
) -> Ended {
    let deadline = tokio::time::sleep(deadline);
    tokio::pin!(deadline);
    tokio::pin!(interrupt);
    let mut interrupted = false;
    let mut reports = Vec::new();
    let mut failures = Vec::new();
    loop {
        tokio::select! {
            joined = tasks.join_next() => match joined {
                None => break,
                Some(Ok((id, Ok(report)))) => reports.push((id, report)),
                Some(Ok((id, Err(e)))) => {
                    failures.push(format!("vehicle {id}: {e}"));
                    let _ = stop_tx.send(true);
                }
                Some(Err(e)) => {
                    failures.push(format!("an executive task failed: {e}"));
                    let _ = stop_tx.send(true);
                }
            },
            _ = &mut interrupt, if !interrupted => {
                interrupted = true;
                let _ = stop_tx.send(true);
            }
            // A simulator that fell behind: stop the executives; its error comes from shutdown.
            _ = server.failed(), if !*stop_tx.borrow() => {
                let _ = stop_tx.send(true);
            }
            _ = &mut deadline, if !*stop_tx.borrow() => {
                failures.push(format!(
                    "the executives ran {OVERRUN_GRACE_S} s past the mission's end; stopped them"
                ));
                let _ = stop_tx.send(true);
            }
        }
    }
    Ended {
        reports,
        failures,
        interrupted,
    }
}

/// Shuts the simulator and the live view down and gathers what the run left.
async fn finish(parts: Parts, ended: Ended, out: &Path) -> Result<Outcome, LabError> {
    let Ended {
        mut reports,
        failures,
        interrupted,
    } = ended;
    let truth = parts
        .ids
        .iter()
        .zip(&parts.endpoints)
        .filter_map(|(id, e)| Some((*id, e.truth_csv.clone()?)))
        .collect();
    let animal_truth = Some(out.join("animal1-truth.csv")).filter(|p| p.exists());
    parts.server.shutdown().await?;
    let live = match parts.live {
        Some(l) => Some(l.stop().await),
        None => None,
    };
    if !failures.is_empty() {
        return Err(LabError::Fleet(failures));
    }
    reports.sort_by_key(|(id, _)| *id);
    Ok(Outcome {
        reports,
        truth,
        animal_truth,
        sim_epoch_unix: executive::core::clock::unix_s(parts.epoch),
        interrupted,
        live,
    })
}

/// The fleet's live view; a taken port, when allowed, gives way to any free one.
async fn start_live(
    mission: &MissionConfig,
    exec: &ExecutiveConfig,
    config: live::LiveConfig,
    any_port_if_taken: bool,
) -> Result<live::LiveServer, LabError> {
    let name = "circum demo";
    match executive::live_view::start_live(mission, exec, config.clone(), name).await {
        Err(live::LiveError::Bind { .. }) if any_port_if_taken && config.bind.port() != 0 => {
            let mut any = config;
            any.bind.set_port(0);
            executive::live_view::start_live(mission, exec, any, name)
                .await
                .map_err(|e| LabError::Live(e.to_string()))
        }
        started => started.map_err(|e| LabError::Live(e.to_string())),
    }
}
